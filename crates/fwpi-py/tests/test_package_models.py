"""FleetGP as a model object: its params round-trip through evaluate, it predicts any member,
standard deviations and full covariances, takes a 1-d x when D = 1, saves, loads and pickles."""

import copy
import pickle

import numpy as np
import pytest

import fwpi

MODELS = ["fleet", "icm", "single", "joint"]


def fleet(seed=4, sizes=(12, 40, 30)):
    rng = np.random.default_rng(seed)
    xs = [rng.uniform(0, 5, (n, 1)) for n in sizes]
    ys = [np.sin(xs[0][:, 0]), 1.1 * np.sin(xs[1][:, 0]) + 0.2, np.cos(xs[2][:, 0])]
    ys = [y + 0.05 * rng.standard_normal(len(y)) for y in ys]
    return xs, ys


def se(a, b, lengthscales):
    d = (a[:, None, :] - b[None, :, :]) / np.asarray(lengthscales)
    return np.exp(-0.5 * np.sum(d * d, axis=-1))


def reference(xs, ys, g, lengthscales, noise, member, x):
    """Mean and covariance of member `member` under C = G ⊗ K + σ² I, in numpy."""
    owner = np.concatenate([np.full(len(y), a) for a, y in enumerate(ys)])
    stacked, y = np.vstack(xs), np.concatenate(ys)
    c = g[np.ix_(owner, owner)] * se(stacked, stacked, lengthscales) + noise * np.eye(len(y))
    ks = g[member, owner][:, None] * se(stacked, x, lengthscales)
    mean = ks.T @ np.linalg.solve(c, y)
    cov = g[member, member] * se(x, x, lengthscales) - ks.T @ np.linalg.solve(c, ks)
    return mean, cov


@pytest.mark.parametrize("model", MODELS)
def test_params_are_what_evaluate_takes_so_a_fit_round_trips(model):
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys, target=0, model=model, restarts=1, seed=2)
    assert gp.jitter == 0.0
    again = fwpi.FleetGP.evaluate(xs, ys, gp.params, gp.noise_variance, target=gp.target,
                                  model=gp.model)
    assert np.isclose(again.log_marginal_likelihood, gp.log_marginal_likelihood, rtol=1e-12,
                      atol=0)
    x = np.linspace(0, 5, 17)[:, None]
    for a, b in zip(gp.predict(x), again.predict(x)):
        assert np.allclose(a, b, rtol=1e-10, atol=1e-12)
    assert set(gp.params) == {"fleet": {"lengthscales", "w_target", "w_source", "alpha"},
                              "icm": {"lengthscales", "w", "kappa"},
                              "single": {"lengthscales", "variance"},
                              "joint": {"lengthscales", "variance"}}[model]


def test_a_sparse_fit_has_no_params():
    xs, ys = fleet()
    assert fwpi.FleetGP.fit(xs, ys, model="single", inducing=5).params is None


@pytest.mark.parametrize("model", ["fleet", "icm"])
@pytest.mark.parametrize("member", [0, 1, 2])
def test_any_member_is_predicted_with_its_covariance(model, member):
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys, target=0, model=model, restarts=1, seed=1)
    x = np.linspace(0.1, 4.9, 9)[:, None]
    want_mean, want_cov = reference(xs, ys, gp.coregionalization, gp.lengthscales,
                                    gp.noise_variance, member, x)
    mean, variance = gp.predict(x, member=member)
    assert np.allclose(mean, want_mean, rtol=1e-7, atol=1e-9)
    assert np.allclose(variance, np.diag(want_cov), rtol=1e-6, atol=1e-9)
    mean_c, cov = gp.predict(x, full_cov=True, member=member)
    assert cov.shape == (9, 9) and np.allclose(cov, cov.T)
    assert np.array_equal(mean_c, mean)
    assert np.allclose(cov, want_cov, rtol=1e-6, atol=1e-9)
    assert np.allclose(np.diag(cov), variance, rtol=1e-8, atol=1e-12)


def test_the_other_members_predictions_follow_their_own_data():
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys, target=0, model="icm", restarts=1, seed=1)
    x = np.linspace(0.5, 4.5, 9)[:, None]
    assert np.max(np.abs(gp.predict(x, member=2)[0] - np.cos(x[:, 0]))) < 0.1
    assert np.max(np.abs(gp.predict(x, member=1)[0] - 1.1 * np.sin(x[:, 0]) - 0.2)) < 0.1
    assert np.array_equal(gp.predict(x, member=0)[0], gp.predict(x)[0])


def test_joint_predicts_every_member_alike_and_single_only_its_target():
    xs, ys = fleet()
    x = np.linspace(0, 5, 5)[:, None]
    joint = fwpi.FleetGP.fit(xs, ys, model="joint")
    assert np.array_equal(joint.predict(x, member=2)[0], joint.predict(x)[0])
    single = fwpi.FleetGP.fit(xs, ys, model="single")
    with pytest.raises(fwpi.FwpiError, match="only its target"):
        single.predict(x, member=1)
    with pytest.raises(ValueError, match="out of range"):
        single.predict(x, member=3)


def test_the_covariance_of_a_plain_gp_is_numpys():
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys, model="single", restarts=1)
    x = np.linspace(0, 5, 7)[:, None]
    v = gp.params["variance"]
    want_mean, want_cov = reference(xs[:1], ys[:1], np.array([[v]]), gp.lengthscales,
                                    gp.noise_variance, 0, x)
    mean, cov = gp.predict(x, full_cov=True)
    assert np.allclose(mean, want_mean, rtol=1e-8) and np.allclose(cov, want_cov, atol=1e-10)
    _, noisy = gp.predict(x, noisy=True, full_cov=True)
    assert np.allclose(noisy - cov, gp.noise_variance * np.eye(7), atol=1e-15)


def test_return_std_is_the_square_root_and_the_old_call_is_kept():
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys)
    x = np.linspace(0, 5, 6)[:, None]
    mean, variance = gp.predict(x)
    mean_s, std = gp.predict(x, return_std=True)
    assert np.array_equal(mean, mean_s) and np.array_equal(std, np.sqrt(variance))
    _, noisy = gp.predict(x, True)
    assert np.allclose(noisy, variance + gp.noise_variance)
    with pytest.raises(ValueError, match="not both"):
        gp.predict(x, return_std=True, full_cov=True)


def test_a_sparse_fit_refuses_a_full_covariance_and_other_members():
    xs, ys = fleet()
    sparse = fwpi.FleetGP.fit(xs, ys, model="fleet", inducing=8, seed=0)
    x = np.zeros((2, 1))
    with pytest.raises(fwpi.FwpiError, match="full_cov"):
        sparse.predict(x, full_cov=True)
    with pytest.raises(fwpi.FwpiError, match="only its target"):
        sparse.predict(x, member=1)


def test_a_1d_input_is_n_inputs_when_d_is_1():
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys)
    x = np.linspace(0, 5, 6)
    for a, b in zip(gp.predict(x), gp.predict(x[:, None])):
        assert np.array_equal(a, b)
    rng = np.random.default_rng(0)
    xs2 = [rng.uniform(0, 1, (10, 2)), rng.uniform(0, 1, (10, 2))]
    gp2 = fwpi.FleetGP.fit(xs2, [x[:, 0] for x in xs2], model="single")
    with pytest.raises(ValueError, match="2-d"):
        gp2.predict(np.zeros(2))


def test_noise_variance_is_the_one_name_and_noise_a_deprecated_alias():
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys, noise_variance=1e-3)
    assert gp.noise_variance == 1e-3
    with pytest.warns(DeprecationWarning, match="noise_variance"):
        old = fwpi.FleetGP.fit(xs, ys, noise=1e-3)
    assert old.log_marginal_likelihood == gp.log_marginal_likelihood
    with pytest.raises(ValueError, match="both"):
        fwpi.FleetGP.fit(xs, ys, noise_variance=1e-3, noise=1e-3)


def same_model(a, b, x):
    assert (a.model, a.target, a.members, a.inducing) == (b.model, b.target, b.members,
                                                          b.inducing)
    assert a.log_marginal_likelihood == b.log_marginal_likelihood
    assert a.noise_variance == b.noise_variance
    for p, q in zip(a.predict(x), b.predict(x)):
        assert np.array_equal(p, q)


@pytest.mark.parametrize("model, inducing", [(m, None) for m in MODELS] + [("fleet", 8)])
def test_a_model_saves_loads_and_pickles_to_the_same_numbers(model, inducing, tmp_path):
    xs, ys = fleet()
    gp = fwpi.FleetGP.fit(xs, ys, target=1, model=model, inducing=inducing, seed=0)
    x = np.linspace(0, 5, 11)[:, None]
    same_model(gp, pickle.loads(pickle.dumps(gp)), x)
    same_model(gp, copy.deepcopy(gp), x)
    path = tmp_path / "gp.json"
    gp.save(str(path))
    same_model(gp, fwpi.FleetGP.load(str(path)), x)
    assert [p.name for p in tmp_path.iterdir()] == ["gp.json"]


def test_loading_a_missing_or_foreign_file_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        fwpi.FleetGP.load(str(tmp_path / "none.json"))
    path = tmp_path / "gp.json"
    path.write_text('{"format": "something else"}')
    with pytest.raises(fwpi.DataError):
        fwpi.FleetGP.load(str(path))


def test_a_dense_covariance_or_member_model_too_large_is_refused_before_any_work():
    rng = np.random.default_rng(0)
    m = 1001  # 1001 members of 48 samples: C would take 8 · 48048² bytes > fwpi::MAX_RUN_BYTES
    xs = [rng.uniform(0, 5, (48, 1)) for _ in range(m)]
    ys = [np.sin(x[:, 0]) for x in xs]
    params = {"lengthscales": [1.0], "w_target": [0.01] * (m - 1), "w_source": [1.0] * (m - 1),
              "alpha": [1.0] * m}
    gp = fwpi.FleetGP.evaluate(xs, ys, params, 0.01)
    assert gp.predict([[1.0]])[1][0] > 0
    with pytest.raises(MemoryError) as caught:
        gp.predict([[1.0]], full_cov=True)
    assert isinstance(caught.value, fwpi.TooLargeError) and caught.value.bytes > 1.8e10
    with pytest.raises(fwpi.TooLargeError, match="member 1"):
        gp.predict([[1.0]], member=1)

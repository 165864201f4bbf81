"""FleetGP against the Rust crates (`gp eval|fit`) and GPy on the fixture."""

import json

import numpy as np
import pytest

import fwpi
from conftest import run


def members(doc):
    return ([np.array(m["x"]) for m in doc["members"]], [np.array(m["y"]) for m in doc["members"]])


def rust(xtask_bin, command, doc, tmp_path):
    path = tmp_path / "input.json"
    path.write_text(json.dumps(doc))
    return json.loads(run([xtask_bin, "gp", command, path]))


def close(a, b, rel):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.all(np.abs(a - b) <= rel * np.maximum(np.abs(b), 1.0))


def test_evaluate_gives_the_rust_numbers_and_gpys(xtask_bin, gpy_fixture, tmp_path):
    doc = gpy_fixture["eval"]["input"]
    xs, ys = members(doc)
    gp = fwpi.FleetGP.evaluate(xs, ys, doc["params"], doc["noise_variance"], target=doc["target"])
    mean, variance = gp.predict(np.array(doc["test_x"]))
    want = rust(xtask_bin, "eval", doc, tmp_path)
    assert close(gp.log_marginal_likelihood, want["log_marginal_likelihood"], 1e-10)
    assert close(mean, want["mean"], 1e-10) and close(variance, want["variance"], 1e-10)
    assert close(gp.correlation, want["correlation"], 1e-10)
    gpy = gpy_fixture["eval"]["expected"]
    assert close(gp.log_marginal_likelihood, gpy["log_marginal_likelihood"], 1e-8)
    assert close(mean, gpy["mean"], 1e-8) and close(variance, gpy["variance"], 1e-8)


@pytest.mark.parametrize("model", ["fleet", "icm", "single", "joint"])
def test_fit_gives_the_rust_fit(xtask_bin, gpy_fixture, tmp_path, model):
    doc = dict(gpy_fixture["fit"]["input"], model=model, restarts=2, seed=3)
    xs, ys = members(doc)
    gp = fwpi.FleetGP.fit(xs, ys, target=doc["target"], model=model,
                          noise_variance=doc["noise_variance"], restarts=2, seed=3)
    want = rust(xtask_bin, "fit", doc, tmp_path)
    assert close(gp.log_marginal_likelihood, want["log_marginal_likelihood"], 1e-10)
    assert close(gp.lengthscales, want["params"]["lengthscales"], 1e-10)
    mean, variance = gp.predict(np.array(doc["test_x"]))
    assert close(mean, want["mean"], 1e-10) and close(variance, want["variance"], 1e-10)
    assert gp.model == model and (gp.correlation is None) == (model in ("single", "joint"))


def test_fit_reaches_gpys_best_likelihood(gpy_fixture):
    doc = gpy_fixture["fit"]["input"]
    xs, ys = members(doc)
    gp = fwpi.FleetGP.fit(xs, ys, target=doc["target"], noise_variance=doc["noise_variance"], restarts=5)
    best = gpy_fixture["fit"]["gpy_best_log_marginal_likelihood"]
    assert gp.log_marginal_likelihood >= best - 1e-6 * abs(best)
    g = gp.coregionalization
    assert g.shape == (3, 3) and np.allclose(g, g.T)
    c = gp.correlation
    assert np.allclose(np.diag(c), 1.0)


def test_fit_learns_the_noise_when_none_is_given():
    rng = np.random.default_rng(4)
    xs = [rng.uniform(0, 6, (n, 1)) for n in (30, 60)]
    ys = [np.sin(x[:, 0]) + 0.1 * rng.standard_normal(len(x)) for x in xs]
    gp = fwpi.FleetGP.fit(xs, ys, restarts=2)
    assert 0.01 / 3 < gp.noise_variance < 0.01 * 3
    held = fwpi.FleetGP.fit(xs, ys, noise_variance=1e-6, restarts=2)
    assert held.noise_variance == 1e-6
    assert gp.log_marginal_likelihood >= held.log_marginal_likelihood


def test_bad_input_raises_value_error():
    x, y = np.zeros((3, 1)), np.zeros(3)
    with pytest.raises(ValueError, match="3 rows but ys\\[0\\] has 2"):
        fwpi.FleetGP.fit([x], [np.zeros(2)])
    with pytest.raises(ValueError, match="expected a 2-d array"):
        fwpi.FleetGP.fit([np.zeros(3)], [y])
    with pytest.raises(ValueError, match="not an array of numbers"):
        fwpi.FleetGP.fit([[["a"], ["b"], ["c"]]], [y])
    with pytest.raises(ValueError, match="non-finite"):
        fwpi.FleetGP.fit([x], [np.array([0.0, np.nan, 1.0])])
    with pytest.raises(ValueError, match="model"):
        fwpi.FleetGP.fit([x], [y], model="gpy")
    with pytest.raises(ValueError, match="same non-zero length"):
        fwpi.FleetGP.fit([], [])
    gp = fwpi.FleetGP.fit([np.arange(4.0).reshape(-1, 1)], [np.sin(np.arange(4.0))], model="single")
    with pytest.raises(ValueError, match="dimension"):
        gp.predict(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="params"):
        fwpi.FleetGP.evaluate([x], [y], {"lengthscales": [1.0]}, 0.1, model="single")
    with pytest.raises(ValueError, match="variance"):
        fwpi.FleetGP.evaluate([x], [y], {"lengthscales": [1.0], "variance": 1.0}, -1.0, model="single")


def test_sparse_fits_predict_like_the_exact_fit_and_say_so():
    rng = np.random.default_rng(4)
    xs = [rng.uniform(0, 5, (n, 1)) for n in (8, 150, 150)]
    ys = [np.sin(xs[0][:, 0]), 1.1 * np.sin(xs[1][:, 0]), np.cos(xs[2][:, 0])]
    exact = fwpi.FleetGP.fit(xs, ys, model="fleet", noise_variance=1e-4, seed=0)
    x = np.linspace(0.2, 4.8, 25)[:, None]
    for method in ("vfe", "fitc"):
        sparse = fwpi.FleetGP.fit(xs, ys, model="fleet", noise_variance=1e-4, seed=0, inducing=30,
                                  sparse_method=method)
        assert sparse.inducing == 30 and exact.inducing is None
        mean, variance = sparse.predict(x)
        # The target has 8 points of its own: what it predicts between them comes from the
        # source it trusts, as the exact fleet GP's does.
        assert np.max(np.abs(mean - np.sin(x[:, 0]))) < 0.05, method
        assert np.all(variance >= 0)
        assert sparse.correlation[0, 1] > 0.9, sparse.correlation
    single = fwpi.FleetGP.fit(xs, ys, model="single", inducing=5, seed=0)
    assert single.inducing == 5 and single.correlation is None
    icm = fwpi.FleetGP.fit(xs, ys, model="icm", inducing=10, noise_variance=1e-4, seed=0)
    assert icm.inducing == 10 and icm.correlation.shape == (3, 3)
    with pytest.raises(ValueError, match="^inducing"):
        fwpi.FleetGP.fit(xs, ys, inducing=0)
    with pytest.raises(ValueError, match="^sparse_method"):
        fwpi.FleetGP.fit(xs, ys, inducing=10, sparse_method="dtc")


def test_long_logs_are_fitted_sparse_unless_exact_is_asked_for():
    # Joint pools every row: 2,210 rows in one factorisation is past the limit, so the fit is
    # sparse with 500 inducing inputs; exact=True keeps it exact.
    rng = np.random.default_rng(5)
    xs = [rng.uniform(0, 5, (n, 1)) for n in (10, 1100, 1100)]
    ys = [np.sin(x[:, 0]) for x in xs]
    auto = fwpi.FleetGP.fit(xs, ys, model="joint", noise_variance=1e-4, seed=0)
    assert auto.inducing == 500
    exact = fwpi.FleetGP.fit(xs, ys, model="joint", noise_variance=1e-4, seed=0, exact=True)
    assert exact.inducing is None
    x = np.linspace(0.2, 4.8, 25)[:, None]
    assert np.max(np.abs(auto.predict(x)[0] - exact.predict(x)[0])) < 1e-3
    # The target's own 10 rows stay exact.
    assert fwpi.FleetGP.fit(xs, ys, model="single", noise_variance=1e-4).inducing is None
    with pytest.raises(ValueError, match="^exact=True with inducing"):
        fwpi.FleetGP.fit(xs, ys, inducing=10, exact=True)
    with pytest.raises(ValueError, match="exact=True"):
        auto.predict(x, member=1)


def test_a_fit_reports_its_progress_and_is_unchanged_by_it():
    rng = np.random.default_rng(8)
    xs = [rng.uniform(0, 5, (n, 1)) for n in (8, 40, 40)]
    ys = [np.sin(x[:, 0]) + 0.1 * k for k, x in enumerate(xs)]
    steps = []
    gp = fwpi.FleetGP.fit(xs, ys, seed=1, restarts=1, progress=steps.append)
    plain = fwpi.FleetGP.fit(xs, ys, seed=1, restarts=1)
    x = np.linspace(0.2, 4.8, 9)[:, None]
    assert np.array_equal(gp.predict(x)[0], plain.predict(x)[0])
    assert {s["start"] for s in steps} == {0, 1} and all(s["starts"] == 2 for s in steps)
    assert all(s["output"] is None for s in steps)
    for start in (0, 1):
        fit = [s for s in steps if s["start"] == start]
        assert [s["evaluation"] for s in fit] == list(range(1, len(fit) + 1))
    with pytest.raises(ZeroDivisionError):
        fwpi.FleetGP.fit(xs, ys, progress=lambda step: 1 / 0)

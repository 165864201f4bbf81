"""Property tests of the package's entry points: whatever the arguments, each call returns a
result or raises an ordinary Python exception (ValueError, TypeError, OverflowError), never
pyo3's PanicException (a BaseException that `except Exception` does not catch) and never an
abort of the interpreter. hypothesis draws the arguments; it is a test dependency only."""

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import fwpi  # noqa: E402

# Values that break naive code: huge, tiny, signed zeros, non-finite.
NASTY = st.sampled_from(
    [0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e300, 1e308, -1e308, math.inf, -math.inf, math.nan]
)
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), NASTY)
ORDINARY = (ValueError, TypeError, OverflowError)
SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,  # the same cases in every run: a failure can be replayed
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def ordinary(call):
    """Runs `call`; an ordinary exception is a fine answer, anything else propagates."""
    try:
        return call()
    except ORDINARY:
        return None


def matrix(rows, cols):
    return st.lists(st.lists(NUMBER, min_size=cols, max_size=cols), min_size=rows, max_size=rows)


@st.composite
def fleet_arrays(draw):
    dims = draw(st.integers(0, 3))
    members = draw(st.integers(0, 3))
    xs, ys = [], []
    for _ in range(members):
        n = draw(st.integers(0, 6))
        xs.append(np.array(draw(matrix(n, dims)), dtype=float).reshape(n, dims))
        # Sometimes a wrong length of outputs.
        m = n if draw(st.booleans()) else draw(st.integers(0, 6))
        ys.append(np.array(draw(st.lists(NUMBER, min_size=m, max_size=m)), dtype=float))
    return xs, ys


@SETTINGS
@given(
    data=fleet_arrays(),
    model=st.sampled_from(["fleet", "icm", "single", "joint", "oracle", "nonsense"]),
    target=st.integers(-2, 4),
    noise=st.one_of(st.none(), NUMBER),
)
def test_fleet_gp_fit_returns_or_raises(data, model, target, noise):
    xs, ys = data
    gp = ordinary(lambda: fwpi.FleetGP.fit(xs, ys, target=target, model=model, noise_variance=noise,
                                           restarts=0, seed=0))
    if gp is not None:
        # A fitted model has finite numbers where it reports them.
        assert math.isfinite(gp.log_marginal_likelihood)
        assert np.all(np.isfinite(gp.lengthscales))
        x = np.zeros((2, xs[0].shape[1]))
        mean, variance = gp.predict(x)
        assert mean.shape == (2,) and np.all(np.isfinite(mean)) and np.all(variance >= 0)


@SETTINGS
@given(
    data=fleet_arrays(),
    lengthscales=st.lists(NUMBER, min_size=0, max_size=4),
    variance=NUMBER,
    noise=NUMBER,
    model=st.sampled_from(["single", "joint"]),
)
def test_fleet_gp_evaluate_returns_or_raises(data, lengthscales, variance, noise, model):
    xs, ys = data
    params = {"lengthscales": lengthscales, "variance": variance}
    ordinary(lambda: fwpi.FleetGP.evaluate(xs, ys, params, noise, model=model))


@SETTINGS
@given(
    name=st.sampled_from(["mountain-car", "cart-pole", "wind-farm", "yaw-row-3", "acrobot", ""]),
    samples=st.one_of(
        st.none(),
        st.lists(st.integers(-3, 40), max_size=10),
        st.lists(st.sampled_from([0, 2**40, 2**63, 2**64 - 1, 2**64]), min_size=1, max_size=3),
    ),
    seed=st.one_of(st.integers(-1, 2**64), st.floats(allow_nan=True)),
)
def test_simulate_returns_or_raises(name, samples, seed):
    fleet = ordinary(lambda: fwpi.simulate(name, samples=samples, seed=seed))
    if fleet is not None:
        for states, actions, nexts in fleet.values():
            assert states.shape[0] == actions.shape[0] == nexts.shape[0]
            assert np.all(np.isfinite(states)) and np.all(np.isfinite(nexts))


# Edits of a spec: a path of keys into the dict and a value put there.
SPEC_EDITS = st.lists(
    st.tuples(
        st.sampled_from([
            ("state", 0, "low"), ("state", 1, "high"), ("state", 0, "periodic"),
            ("action", "dims", 0, "low"), ("action", "grid"), ("reward", 0, "width"),
            ("reward", 0, "goal"), ("support", "design"), ("learn", "lookahead"),
            ("learn", "policy_iteration", "gamma"), ("learn", "model"), ("termination",),
            ("planner",), ("state",), ("nonsense",),
        ]),
        st.one_of(NUMBER, st.integers(-5, 10**12), st.text(max_size=5), st.booleans(), st.none(),
                  st.just({"kind": "grid", "points_per_dim": [1000, 1000]}),
                  st.just({"kind": "maximin-latin-hypercube", "points": 10**6, "candidates": 1}),
                  st.just({"kind": "latin-hypercube", "points": 3}),
                  st.lists(st.integers(-1, 3), max_size=3)),
    ),
    max_size=3,
)


def apply(spec, path, value):
    node = spec
    for key in path[:-1]:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            return
    if isinstance(node, dict) or (isinstance(node, list) and isinstance(path[-1], int)
                                  and path[-1] < len(node)):
        node[path[-1]] = value


@SETTINGS
@given(edits=SPEC_EDITS, target=st.sampled_from(["target", "source-1", "nobody"]),
       target_type=st.sampled_from(["fleet", "single", "oracle", "x"]))
def test_learn_with_edited_specs_returns_or_raises(shipped_csv, edits, target, target_type):
    spec = fwpi.spec("mountain-car")
    for path, value in edits:
        apply(spec, path, value)
    # A few rows keep every learned case short.
    data = {m: (s[:8], a[:8], n[:8])
            for m, (s, a, n) in fwpi.simulate("mountain-car", samples=[8, 8, 8]).items()}
    agent = ordinary(lambda: fwpi.learn(data, spec, target, target_type=target_type))
    if agent is not None:
        assert np.all(np.isfinite(agent.act([-0.5, 0.0])))


@SETTINGS
@given(state=st.one_of(
    st.lists(NUMBER, max_size=4),
    st.lists(st.lists(NUMBER, max_size=2), max_size=2),
    st.text(max_size=4),
    st.none(),
))
def test_agent_act_returns_or_raises(state):
    agent = small_agent()
    action = ordinary(lambda: agent.act(state))
    if action is not None:
        # One action per state: (1,) for a state, (n, 1) for a batch of n.
        given = np.asarray(state, dtype=float)
        expected = (1,) if given.ndim == 1 else (given.shape[0], 1)
        assert action.shape == expected and np.all(np.isfinite(action))


_AGENT = []


def small_agent():
    if not _AGENT:
        data = fwpi.simulate("mountain-car", samples=[10, 10, 10])
        _AGENT.append(fwpi.learn(data, fwpi.spec("mountain-car"), "target"))
    return _AGENT[0]

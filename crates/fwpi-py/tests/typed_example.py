"""A typed use of the package: `mypy --strict` checks it against fwpi's stubs
(scripts/python-tests.sh), and test_package_typing.py runs it."""

from __future__ import annotations

import os
import pickle
import tempfile
from typing import Optional, Tuple

import numpy as np
from numpy.typing import NDArray

import fwpi


def fit_and_predict() -> Tuple[NDArray[np.float64], NDArray[np.float64], float]:
    rng = np.random.default_rng(0)
    xs = [rng.uniform(0, 5, (n, 1)) for n in (8, 30)]
    ys = [np.sin(x[:, 0]) for x in xs]
    gp: fwpi.FleetGP = fwpi.FleetGP.fit(xs, ys, target=0, model="icm", noise_variance=1e-4)
    params = gp.params
    assert params is not None
    again = fwpi.FleetGP.evaluate(xs, ys, params, gp.noise_variance, target=gp.target,
                                  model=gp.model)
    mean, std = again.predict(np.linspace(0, 5, 4), return_std=True, member=1)
    _, cov = gp.predict(np.linspace(0, 5, 4), full_cov=True)
    restored: fwpi.FleetGP = pickle.loads(pickle.dumps(gp))
    return mean, cov, restored.log_marginal_likelihood + float(std.sum())


def misspelt_field() -> Optional[str]:
    spec = fwpi.spec("mountain-car")
    spec["learn"]["policy_iteration"]["gama"] = 0.9
    try:
        fwpi.learn(fwpi.simulate("mountain-car", samples=[5, 5, 5]), spec, "target")
    except fwpi.SpecError as e:
        return e.field
    return None


def missing_agent() -> Tuple[Optional[int], str]:
    path = os.path.join(tempfile.gettempdir(), "fwpi-typed-example-no-such-agent.json")
    try:
        fwpi.Agent.load(path)
    except FileNotFoundError as e:
        return e.errno, str(e)
    return None, ""


def act_like_stable_baselines3() -> Tuple[int, ...]:
    agent: fwpi.Agent = fwpi.learn(fwpi.simulate("mountain-car", samples=[10, 10, 10]),
                                   fwpi.spec("mountain-car"), "target")
    action, state = agent.predict(np.zeros(2, dtype=np.float32), deterministic=True)
    assert state is None
    return tuple(action.shape)


def version() -> str:
    return fwpi.__version__

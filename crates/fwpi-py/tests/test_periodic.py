"""A periodic (angle) dimension from Python: the same agent from wrapped and unwrapped data, and
a warning naming an angle recorded wrapped but not declared periodic."""

import math
import warnings

import numpy as np
import pytest

import fwpi


def pendulum_spec(periodic):
    spec = fwpi.spec("mountain-car")
    spec["name"] = "pendulum"
    theta, omega = spec["state"]
    theta.update(name="theta", low=-math.pi, high=math.pi, scale=1.0, offset=0.0)
    if periodic:
        theta["periodic"] = True
    omega.update(name="omega", low=-8.0, high=8.0, scale=8.0, offset=0.0)
    spec["action"]["dims"][0].update(name="torque", low=-2.0, high=2.0, scale=2.0)
    spec["action"]["grid"] = [[-2.0], [0.0], [2.0]]
    spec["reward"] = [{"dim": "theta", "goal": 0.0, "width": 0.5}]
    spec["termination"] = {"kind": "never"}
    # No goal region, so no absorbing goal (the mountain car's setting is refused here).
    spec["learn"]["goal"] = "ignore"
    spec["support"] = {"design": {"kind": "grid", "points_per_dim": [8, 6]}, "bounds": None}
    spec["learn"]["policy_iteration"]["max_iterations"] = 4
    return spec


def pendulum_data(n, seed, wrapped):
    """gymnasium's pendulum dynamics (dt 0.05, g 10, m = l = 1) from uniform states; θ read
    wrapped into [−π, π) or counted in turns."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-math.pi, math.pi, n)
    omega = rng.uniform(-8.0, 8.0, n)
    u = rng.uniform(-2.0, 2.0, n)
    next_omega = np.clip(omega + (15.0 * np.sin(theta) + 3.0 * u) * 0.05, -8.0, 8.0)
    next_theta = theta + next_omega * 0.05
    if wrapped:
        next_theta = (next_theta + math.pi) % (2 * math.pi) - math.pi
    else:
        turns = 2 * math.pi * rng.integers(-2, 3, n)
        theta, next_theta = theta + turns, next_theta + turns
    return {"target": (np.column_stack([theta, omega]), u[:, None],
                       np.column_stack([next_theta, next_omega]))}


def test_wrapped_and_unwrapped_angles_give_the_same_agent():
    spec = pendulum_spec(periodic=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = fwpi.learn(pendulum_data(60, 3, wrapped=True), spec, "target", "single", seed=5)
        b = fwpi.learn(pendulum_data(60, 3, wrapped=False), spec, "target", "single", seed=5)
    for k in range(20):
        theta = -math.pi + 2 * math.pi * (k + 0.5) / 20
        state = np.array([theta, -6.0 + 0.6 * k])
        np.testing.assert_array_equal(a.act(state), b.act(state))
        np.testing.assert_array_equal(a.act(state), a.act(state + [2 * math.pi, 0.0]))


def test_an_undeclared_wrapped_angle_draws_a_warning():
    data = pendulum_data(200, 6, wrapped=True)
    with pytest.warns(UserWarning, match=r'"theta".*periodic'):
        fwpi.learn(data, pendulum_spec(periodic=False), "target", "single", seed=0)

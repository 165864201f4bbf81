"""fwpi.gym's collectors: rollouts of real episodes (for environments whose state cannot be set),
observation-to-state functions for every collector, seeded draws and clear errors."""

import math

import numpy as np
import pytest

import fwpi

gymnasium = pytest.importorskip("gymnasium")
from fwpi import gym as fgym  # noqa: E402  (needs gymnasium)

from test_periodic import pendulum_spec  # noqa: E402


def pendulum_state(obs):
    """Pendulum-v1 observes (cos θ, sin θ, θ̇); the spec's state is (θ, θ̇)."""
    return np.array([math.atan2(float(obs[1]), float(obs[0])), float(obs[2])])


def episode_breaks(states, nexts):
    """The rows after which the next row does not continue the same trajectory."""
    return [t for t in range(len(states) - 1) if not np.array_equal(nexts[t], states[t + 1])]


def test_rollouts_are_consecutive_steps_of_seeded_episodes():
    spec = fwpi.spec("mountain-car")
    env = gymnasium.make("MountainCarContinuous-v0")
    s, a, n = fgym.collect_rollouts(env, spec, 120, 3, max_steps=50)
    assert s.shape == (120, 2) and a.shape == (120, 1) and n.shape == (120, 2)
    assert s.dtype == a.dtype == n.dtype == np.float64
    # Random actions do not reach the goal in 50 steps: an episode ends at the step cap.
    assert episode_breaks(s, n) == [49, 99]
    # Each episode is gymnasium's own from its reset seed (drawn from the generator before the
    # episode's actions): replaying the recorded actions gives the recorded states.
    rng = np.random.default_rng(3)
    for start in (0, 50, 100):
        reset_seed = int(rng.integers(2**31))
        obs, _ = env.reset(seed=reset_seed)
        np.testing.assert_array_equal(s[start], obs)
        for t in range(start, min(start + 50, 120)):
            np.testing.assert_array_equal(s[t], obs)
            obs, *_ = env.step(a[t].astype(np.float32))
            np.testing.assert_array_equal(n[t], obs)
        rng.uniform(size=50)  # the episode's 50 action draws
    # Random actions are uniform in the spec's action box, in float32 as gymnasium gets them.
    assert np.all(np.abs(a) <= 1.0) and a.min() < -0.5 and a.max() > 0.5
    np.testing.assert_array_equal(a, a.astype(np.float32))


def test_the_same_seed_gives_the_same_rollouts_and_another_seed_others():
    spec = fwpi.spec("mountain-car")
    env = gymnasium.make("MountainCarContinuous-v0")
    first = fgym.collect_rollouts(env, spec, 60, 11, max_steps=25)
    again = fgym.collect_rollouts(gymnasium.make("MountainCarContinuous-v0"), spec, 60,
                                  np.random.default_rng(11), max_steps=25)
    other = fgym.collect_rollouts(env, spec, 60, 12, max_steps=25)
    for x, y in zip(first, again):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(first[0], other[0])


def test_rollouts_of_a_discrete_environment_end_where_it_terminates():
    spec = fwpi.spec("cart-pole")
    env = gymnasium.make("CartPole-v1")
    s, a, n = fgym.collect_rollouts(env, spec, 150, 0, max_steps=None)
    assert set(np.unique(a)) == {-10.0, 10.0}  # the grid's entries, gymnasium's actions 0, 1
    breaks = episode_breaks(s, n)
    assert len(breaks) >= 3  # random pushes drop the pole within a few dozen steps
    for t in breaks:  # an episode ends only where gymnasium terminates it
        x, theta = n[t][0], n[t][2]
        assert abs(x) > 2.4 or abs(theta) > 12 * 2 * math.pi / 360
    # A policy's action is mapped to the nearest grid entry (gymnasium's action index).
    s, a, n = fgym.collect_rollouts(env, spec, 20, 0, policy=lambda state: [3.0])
    assert np.all(a == 10.0)
    assert np.all(n[:, 1] >= s[:, 1] - 1e-12)  # always pushed right: the cart speeds up


def test_a_policy_drives_the_rollouts_and_a_bad_one_is_named():
    spec = fwpi.spec("mountain-car")
    env = gymnasium.make("MountainCarContinuous-v0")
    s, a, n = fgym.collect_rollouts(env, spec, 30, 0, policy=lambda state: 1.0 if state[1] >= 0
                                    else -1.0)
    assert np.all(a[:, 0] == np.where(s[:, 1] >= 0, 1.0, -1.0))
    with pytest.raises(ValueError, match="policy: an action of 2 values"):
        fgym.collect_rollouts(env, spec, 5, 0, policy=lambda state: [0.0, 0.0])
    with pytest.raises(ValueError, match="policy: its action 'left' is not an array"):
        fgym.collect_rollouts(env, spec, 5, 0, policy=lambda state: "left")
    with pytest.raises(ValueError, match="policy"):
        fgym.collect_rollouts(env, spec, 5, 0, policy="right")


def test_an_agent_learned_from_pendulum_rollouts_swings_up():
    """Pendulum-v1: its state cannot be read from the observation without a function, and its
    rollouts from random torques teach an agent that beats doing nothing by far."""
    spec = pendulum_spec(periodic=True)
    env = gymnasium.make("Pendulum-v1")
    with pytest.raises(ValueError, match="observation_to_state"):
        fgym.collect_rollouts(env, spec, 5, 0)
    s, a, n = fgym.collect_rollouts(env, spec, 200, 0, max_steps=50,
                                    observation_to_state=pendulum_state)
    assert np.all(np.abs(s[:, 0]) <= math.pi) and np.all(np.abs(a) <= 2.0)
    assert episode_breaks(s, n) == [49, 99, 149]
    agent = fwpi.learn({"target": (s, a, n)}, spec, "target", "single", seed=0)
    # Just off upright, gravity pulls the pendulum further: the agent pushes back.
    assert agent.act(np.array([0.3, 0.0]))[0] < 0 < agent.act(np.array([-0.3, 0.0]))[0]

    class Idle:
        def act(self, state):
            return np.zeros(1)

    # The agent itself can drive rollouts: the actions recorded are its own.
    s2, a2, _ = fgym.collect_rollouts(env, spec, 30, 1, policy=agent,
                                      observation_to_state=pendulum_state)
    np.testing.assert_array_equal(a2, agent.act(s2).astype(np.float32))
    learned, _ = fgym.evaluate_policy(agent, env, 5, seed=100,
                                      observation_to_state=pendulum_state)
    idle, _ = fgym.evaluate_policy(Idle(), env, 5, seed=100, observation_to_state=pendulum_state)
    assert learned > idle + 500, (learned, idle)


def test_collect_takes_an_observation_to_state_function():
    spec = pendulum_spec(periodic=True)
    env = gymnasium.make("Pendulum-v1")
    s, a, stored = fgym.collect(env, spec, 40, np.random.default_rng(2))
    s2, a2, observed = fgym.collect(env, spec, 40, np.random.default_rng(2),
                                    observation_to_state=pendulum_state)
    np.testing.assert_array_equal(s, s2)
    np.testing.assert_array_equal(a, a2)
    # The stored angle is not wrapped, the observed one is (and is float32).
    wrapped = (stored[:, 0] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(observed[:, 0], wrapped, atol=1e-5)
    np.testing.assert_allclose(observed[:, 1], stored[:, 1], atol=1e-5)
    assert np.abs(stored[:, 0]).max() > math.pi  # some steps crossed ±π
    assert np.abs(observed[:, 0]).max() <= math.pi

    def make(m):
        e = gymnasium.make("Pendulum-v1")
        e.unwrapped.m = (1.0, 2.0)[m]
        return e

    data = fgym.fleet(make, spec, (10, 30), ("target", "heavy"), 4,
                      observation_to_state=pendulum_state)
    assert [d[0].shape for d in data.values()] == [(10, 2), (30, 2)]


class Stateless(gymnasium.Env):
    """A one-dimensional integrator that keeps its state to itself."""
    observation_space = gymnasium.spaces.Box(-10.0, 10.0, (1,), np.float64)
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._x = self.np_random.uniform(-1.0, 1.0, 1)
        return self._x.copy(), {}

    def step(self, action):
        self._x = self._x + 0.1 * float(action[0])
        return self._x.copy(), 0.0, False, False, {}


def integrator_spec():
    spec = fwpi.spec("mountain-car")
    spec["state"] = spec["state"][:1]
    spec["state"][0].update(name="x", low=-2.0, high=2.0, scale=2.0)
    return spec


def test_collect_refuses_an_environment_without_a_state_and_rollouts_work_there():
    spec = integrator_spec()
    with pytest.raises(ValueError, match="collect_rollouts"):
        fgym.collect(Stateless(), spec, 3, np.random.default_rng(0))
    s, a, n = fgym.collect_rollouts(Stateless(), spec, 30, 0, max_steps=10)
    np.testing.assert_allclose(n - s, 0.1 * a, rtol=1e-9, atol=1e-15)


def test_rollout_fleet_gives_fleet_data_that_learns():
    spec = fwpi.spec("mountain-car")
    powers = (0.0015, 0.001, 0.0001)

    def make(m):
        env = gymnasium.make("MountainCarContinuous-v0")
        env.unwrapped.power = powers[m]
        return env

    data = fgym.rollout_fleet(make, spec, (20, 60, 60), fgym.NAMES, seed=5, max_steps=20)
    assert list(data) == list(fgym.NAMES)
    assert [d[0].shape[0] for d in data.values()] == [20, 60, 60]
    again = fgym.rollout_fleet(make, spec, (20, 60, 60), fgym.NAMES, seed=5, max_steps=20)
    for name in data:
        for x, y in zip(data[name], again[name]):
            np.testing.assert_array_equal(x, y)
    # Each member steps with its own power: a recorded row replays only with it.
    env = make(2)
    env.reset(seed=0)
    s, a, n = data["source-b"]
    env.unwrapped.state = s[1].astype(np.float32)
    obs, *_ = env.step(a[1].astype(np.float32))
    np.testing.assert_array_equal(obs, n[1])
    agent = fwpi.learn(data, spec, "target", seed=0)
    assert agent.act(np.array([-0.5, 0.0])).shape == (1,)
    # One policy per member.
    pushes = fgym.rollout_fleet(make, spec, (3, 3), ("left", "right"), 0,
                                policy=[lambda x: -1.0, lambda x: 1.0])
    assert np.all(pushes["left"][1] == -1.0) and np.all(pushes["right"][1] == 1.0)
    with pytest.raises(ValueError, match="1 policies for 2 members"):
        fgym.rollout_fleet(make, spec, (3, 3), ("left", "right"), 0, policy=[lambda x: 1.0])


@pytest.mark.parametrize("call, message", [
    (lambda env, spec: fgym.collect_rollouts(env, spec, -1, 0), "^n: a non-negative"),
    (lambda env, spec: fgym.collect_rollouts(env, spec, 5, None), "^rng: every random draw"),
    (lambda env, spec: fgym.collect_rollouts(env, spec, 5, 0, max_steps=0), "^max_steps"),
    (lambda env, spec: fgym.collect_rollouts(env, {"state": []}, 5, 0), "^spec: needs"),
    (lambda env, spec: fgym.collect(env, {**spec, "state": [{"low": 1.0, "high": 0.0}]}, 5,
                                    np.random.default_rng(0)), "state dimension 0"),
    (lambda env, spec: fgym.rollout_fleet(lambda m: env, spec, (1, 1), ("a", "a"), 0),
     "distinct"),
    (lambda env, spec: fgym.fleet(lambda m: env, spec, (1,), ("a",), -3), "^seed"),
    (lambda env, spec: fgym.mountain_car_fleet(powers=(0.0015, 0.0, 0.001)), "^powers"),
    (lambda env, spec: fgym.collect(env, {**spec, "state": spec["state"] * 2}, 1,
                                    np.random.default_rng(0)), "4 values"),
    (lambda env, spec: fgym.collect_rollouts(
        env, {**spec, "action": {"dims": spec["action"]["dims"] * 2, "grid": [[0.0, 0.0]]}},
        1, 0), "2 action dimensions, the environment's action space 1"),
])
def test_bad_arguments_are_value_errors_that_name_them(call, message):
    env = gymnasium.make("MountainCarContinuous-v0")
    with pytest.raises(ValueError, match=message):
        call(env, fwpi.spec("mountain-car"))


def test_gym_names_its_public_api():
    assert {"collect", "collect_rollouts", "fleet", "rollout_fleet", "run_episode",
            "evaluate_policy", "Episode"} <= set(fgym.__all__)
    assert all(hasattr(fgym, name) for name in fgym.__all__)

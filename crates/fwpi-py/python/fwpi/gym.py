"""Fleet data from gymnasium's classic-control environments (gymnasium is optional).

Each member is one environment with its own physics setting; each transition starts from a
state drawn uniformly in the spec's state box, takes an action drawn uniformly in the spec's
action box (a uniformly chosen grid action for a discrete action space: the grid's k-th entry is
gymnasium's action k), and steps once. The recorded state is the one gymnasium stepped from and
the next state the one it stored, so a row is exactly what gymnasium computed.

>>> from fwpi import gym as fgym          # doctest: +SKIP
>>> data = fgym.mountain_car_fleet(seed=0)  # {"target": (states, actions, next_states), ...}
"""

from __future__ import annotations

from typing import Callable, Dict, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

import fwpi

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - exercised only without gymnasium
    raise ImportError("fwpi.gym needs gymnasium: pip install gymnasium") from e

Batch = Tuple[np.ndarray, np.ndarray, np.ndarray]

NAMES = ("target", "source-a", "source-b")


def _boxes(spec: Mapping) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    state = np.array([[d["low"], d["high"]] for d in spec["state"]], dtype=np.float64)
    action = np.array([[d["low"], d["high"]] for d in spec["action"]["dims"]], dtype=np.float64)
    grid = np.array(spec["action"]["grid"], dtype=np.float64)
    return state[:, 0], state[:, 1], action[:, 0], action[:, 1], grid


def _inside(values: np.ndarray, low: np.ndarray, high: np.ndarray, dtype) -> np.ndarray:
    """values rounded to dtype, moved one step inwards where rounding left [low, high]."""
    v = values.astype(dtype)
    v = np.where(v < low, np.nextafter(v, dtype(np.inf)), v)
    v = np.where(v > high, np.nextafter(v, dtype(-np.inf)), v)
    return v.astype(dtype)


def collect(env, spec: Mapping, n: int, rng: np.random.Generator, state_dtype=np.float64) -> Batch:
    """``n`` transitions of ``env`` (a gymnasium environment whose ``unwrapped.state`` can be
    set) from states and actions drawn uniformly in ``spec``'s boxes; ``state_dtype`` is the
    dtype the environment keeps its state in (float32 for MountainCarContinuous, float64 for
    CartPole)."""
    s_lo, s_hi, a_lo, a_hi, grid = _boxes(spec)
    discrete = isinstance(env.action_space, gymnasium.spaces.Discrete)
    if discrete and env.action_space.n != len(grid):
        raise ValueError(
            f"a discrete action space of {env.action_space.n} actions needs a grid of as many "
            f"entries, the spec has {len(grid)}")
    states, actions, nexts = [], [], []
    for _ in range(n):
        env.reset()
        s = _inside(rng.uniform(s_lo, s_hi), s_lo, s_hi, state_dtype)
        if discrete:
            k = int(rng.integers(len(grid)))
            a, env_action = grid[k], k
        else:
            a = _inside(rng.uniform(a_lo, a_hi), a_lo, a_hi, np.float32)
            env_action = a.astype(np.float32)
        env.unwrapped.state = s.copy()
        env.step(env_action)
        states.append(s.astype(np.float64))
        actions.append(np.asarray(a, dtype=np.float64))
        nexts.append(np.asarray(env.unwrapped.state, dtype=np.float64))
    return np.array(states), np.array(actions).reshape(n, -1), np.array(nexts)


def fleet(make: Callable[[int], "gymnasium.Env"], spec: Mapping, samples: Sequence[int],
          names: Sequence[str], seed: int, state_dtype=np.float64) -> Dict[str, Batch]:
    """One batch per member from ``make(member_index)``, all drawn from ``default_rng(seed)``
    in member order."""
    if not len(samples) == len(names):
        raise ValueError(f"{len(samples)} sample counts for {len(names)} members")
    rng = np.random.default_rng(seed)
    out = {}
    for m, (name, n) in enumerate(zip(names, samples)):
        env = make(m)
        env.reset(seed=seed + m)
        out[name] = collect(env, spec, n, rng, state_dtype)
        env.close()
    return out


def mountain_car_fleet(seed: int = 0, samples: Sequence[int] = (20, 100, 100),
                       powers: Sequence[float] = (0.0015, 0.001, 0.0001),
                       names: Sequence[str] = NAMES, spec: Mapping | None = None) -> Dict[str, Batch]:
    """The paper's mountain-car fleet from ``MountainCarContinuous-v0``: one ``power`` per
    member (target first)."""
    if len(powers) != len(names):
        raise ValueError(f"{len(powers)} powers for {len(names)} members")

    def make(m):
        env = gymnasium.make("MountainCarContinuous-v0")
        env.unwrapped.power = powers[m]
        return env

    # gymnasium stores the state as float32 after each step and computes the step in float32.
    return fleet(make, spec or fwpi.spec("mountain-car"), samples, names, seed, np.float32)


def cart_pole_fleet(seed: int = 0, samples: Sequence[int] = (5, 50, 50),
                    masspoles: Sequence[float] = (0.1, 0.2, 0.5),
                    names: Sequence[str] = NAMES, spec: Mapping | None = None) -> Dict[str, Batch]:
    """The paper's cart-pole fleet from ``CartPole-v1``: one ``masspole`` per member (target
    first), ``total_mass`` and ``polemass_length`` recomputed. The spec's grid (force −10, +10 N)
    is gymnasium's actions 0 and 1."""
    if len(masspoles) != len(names):
        raise ValueError(f"{len(masspoles)} pole masses for {len(names)} members")

    def make(m):
        env = gymnasium.make("CartPole-v1")
        u = env.unwrapped
        u.masspole = masspoles[m]
        u.total_mass = u.masspole + u.masscart
        u.polemass_length = u.masspole * u.length
        return env

    return fleet(make, spec or fwpi.spec("cart-pole"), samples, names, seed, np.float64)


def wind_farm_fleet(seed: int = 0, samples: Sequence[int] | None = None) -> Dict[str, Batch]:
    """The paper's wind-farm fleet (eight two-turbine rows). gymnasium has no wind farm: these
    are fwpi's own wake-model simulators (``fwpi.simulate``)."""
    return fwpi.simulate("wind-farm", samples, seed)


class Episode(NamedTuple):
    """One episode: its length, whether it ended in a terminal state (rather than by truncation
    or the step cap), and its return (the sum of the environment's rewards)."""
    steps: int
    terminated: bool
    episode_return: float


def run_episode(agent: "fwpi.Agent", env, seed: int, max_steps: int = 200, discrete_grid=None,
                observation_to_state: Optional[Callable[[np.ndarray], np.ndarray]] = None
                ) -> Episode:
    """One episode of ``env`` driven by ``agent`` from ``env.reset(seed=seed)``.

    For a discrete action space give the spec's grid: the agent's action is mapped to its index.
    ``observation_to_state`` turns an observation into the spec's state when they differ (a
    pendulum observes cos θ, sin θ, θ̇; its spec's state is θ, θ̇); by default the observation
    is the state.
    """
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for step in range(1, max_steps + 1):
        state = obs if observation_to_state is None else observation_to_state(obs)
        action = agent.act(np.asarray(state, dtype=np.float64))
        if discrete_grid is not None:
            env_action = int(np.argmin([np.abs(np.asarray(g) - action).sum() for g in discrete_grid]))
        else:
            env_action = action.astype(np.float32)
        obs, reward, terminated, truncated, _info = env.step(env_action)
        total += float(reward)
        if terminated or truncated:
            return Episode(step, bool(terminated), total)
    return Episode(max_steps, False, total)


def evaluate_policy(agent: "fwpi.Agent", env, n_episodes: int = 10, seed: int = 0,
                    max_steps: int = 200, discrete_grid=None,
                    observation_to_state: Optional[Callable[[np.ndarray], np.ndarray]] = None
                    ) -> Tuple[float, float]:
    """The mean and standard deviation of the returns of ``n_episodes`` episodes (as
    stable-baselines3's ``evaluate_policy``), episode k reset with ``seed + k``."""
    if n_episodes < 1:
        raise ValueError("n_episodes: at least 1")
    returns = [run_episode(agent, env, seed + k, max_steps, discrete_grid,
                           observation_to_state).episode_return for k in range(n_episodes)]
    return float(np.mean(returns)), float(np.std(returns))

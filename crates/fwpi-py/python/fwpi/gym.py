"""Fleet data from gymnasium environments (gymnasium is optional).

Two ways to collect a member's transitions, both giving ``(states, actions, next_states)`` in
the spec's data units (the shape ``fwpi.learn`` takes):

* ``collect`` / ``fleet`` (and the paper's fleets built on them) write a state drawn uniformly
  in the spec's state box into ``env.unwrapped.state``, take an action drawn uniformly in the
  spec's action box (a uniformly chosen grid action for a discrete action space: the grid's k-th
  entry is gymnasium's action k), and step once. The recorded state is the one gymnasium stepped
  from and the next state the one it stored, so a row is exactly what gymnasium computed. This
  covers the spec's box evenly, but needs an environment whose state can be written.
* ``collect_rollouts`` / ``rollout_fleet`` run whole episodes from ``env.reset(seed=...)`` under
  a policy (actions drawn uniformly in the spec's action box by default) and record each step:
  the only way for an environment (or a real system) that gives trajectories only. The data
  covers what the policy visits.

All of them take ``observation_to_state`` where the observation is not the spec's state (a
pendulum observes cos θ, sin θ, θ̇; its spec's state is θ, θ̇), and draw every random number
from the generator or seed they are given.

>>> from fwpi import gym as fgym          # doctest: +SKIP
>>> data = fgym.mountain_car_fleet(seed=0)  # {"target": (states, actions, next_states), ...}
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

import fwpi

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - exercised only without gymnasium
    raise ImportError("fwpi.gym needs gymnasium: pip install gymnasium") from e

__all__ = [
    "Batch", "Episode", "NAMES", "cart_pole_fleet", "collect", "collect_rollouts",
    "evaluate_policy", "fleet", "mountain_car_fleet", "rollout_fleet", "run_episode",
    "wind_farm_fleet",
]

Batch = Tuple[np.ndarray, np.ndarray, np.ndarray]
ObservationToState = Callable[[np.ndarray], np.ndarray]
Spec = Union[Mapping, str, os.PathLike]

NAMES = ("target", "source-a", "source-b")


def _spec(spec: Spec) -> Mapping:
    """A spec dict, or the spec file at that path read."""
    if isinstance(spec, Mapping):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        try:
            with open(spec, encoding="utf-8") as f:
                return json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"spec {os.fspath(spec)}: cannot read it as JSON ({e})") from None
    raise TypeError("spec must be a dict (as fwpi.spec returns) or the path of a spec file")


def _box_of(dims: Any, what: str) -> np.ndarray:
    try:
        box = np.array([[float(d["low"]), float(d["high"])] for d in dims], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"spec: every {what} dimension needs numbers low and high ({e!r})") from None
    if box.shape[0] == 0:
        raise ValueError(f"spec: no {what} dimensions")
    bad = ~(np.isfinite(box).all(axis=1) & (box[:, 0] < box[:, 1]))
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"spec: {what} dimension {k} has no finite box low < high: "
                         f"[{box[k, 0]}, {box[k, 1]}]")
    return box


def _boxes(spec: Mapping) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    try:
        state_dims, action = spec["state"], spec["action"]
        action_dims, grid = action["dims"], action["grid"]
    except (KeyError, TypeError) as e:
        raise ValueError("spec: needs \"state\": [...] and \"action\": {\"dims\": [...], "
                         f"\"grid\": [...]}} (missing {e})") from None
    state = _box_of(state_dims, "state")
    act = _box_of(action_dims, "action")
    try:
        grid = np.array(grid, dtype=np.float64).reshape(len(grid), -1)
    except (TypeError, ValueError) as e:
        raise ValueError(f"spec: action grid is not a list of actions ({e})") from None
    if len(grid) and grid.shape[1] != len(act):
        raise ValueError(f"spec: action grid entries have {grid.shape[1]} values, the action "
                         f"{len(act)} dimensions")
    return state[:, 0], state[:, 1], act[:, 0], act[:, 1], grid


def _inside(values: np.ndarray, low: np.ndarray, high: np.ndarray, dtype) -> np.ndarray:
    """values rounded to dtype, moved one step inwards where rounding left [low, high]."""
    v = values.astype(dtype)
    v = np.where(v < low, np.nextafter(v, dtype(np.inf)), v)
    v = np.where(v > high, np.nextafter(v, dtype(-np.inf)), v)
    return v.astype(dtype)


def _generator(rng: Union[np.random.Generator, int], what: str = "rng") -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ValueError(f"{what}: a seed must be non-negative, got {rng}")
        return np.random.default_rng(int(rng))
    raise ValueError(f"{what}: every random draw is seeded: give a numpy Generator or an int seed, "
                     f"not {rng!r}")


def _count(n: Any, what: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"{what}: a non-negative whole number of transitions, got {n!r}")
    return int(n)


def _discrete(env, grid: np.ndarray, action_dims: int) -> bool:
    """Whether ``env``'s actions are discrete (the spec's grid entries); refuses a spec whose
    actions do not fit the action space."""
    discrete = isinstance(env.action_space, gymnasium.spaces.Discrete)
    if discrete and env.action_space.n != len(grid):
        raise ValueError(
            f"a discrete action space of {env.action_space.n} actions needs a grid of as many "
            f"entries, the spec has {len(grid)}")
    shape = getattr(env.action_space, "shape", None)
    if not discrete and shape is not None and int(np.prod(shape)) != action_dims:
        raise ValueError(f"the spec has {action_dims} action dimensions, the environment's "
                         f"action space {int(np.prod(shape))}")
    return discrete


def _grid_index(grid, action: np.ndarray) -> int:
    """The index of the grid entry nearest ``action`` (in the sum of absolute differences)."""
    return int(np.argmin([np.abs(np.asarray(g, dtype=np.float64) - action).sum() for g in grid]))


def _as_state(obs, observation_to_state: Optional[ObservationToState], d: int) -> np.ndarray:
    """The spec's state (float64, D values) of an observation."""
    raw = obs if observation_to_state is None else observation_to_state(obs)
    try:
        state = np.asarray(raw, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as e:
        raise ValueError(f"the state of an observation is not an array of numbers ({e})") from None
    if state.size != d:
        if observation_to_state is None:
            raise ValueError(
                f"the observation has {state.size} values and the spec's state {d} dimensions: "
                f"give observation_to_state to turn one into the other")
        raise ValueError(f"observation_to_state gave {state.size} values for a spec of {d} "
                         f"state dimensions")
    return state


def collect(env, spec: Spec, n: int, rng: np.random.Generator, state_dtype=np.float64,
            observation_to_state: Optional[ObservationToState] = None) -> Batch:
    """``n`` transitions of ``env`` (a gymnasium environment whose ``unwrapped.state`` can be
    set) from states and actions drawn uniformly in ``spec``'s boxes; ``state_dtype`` is the
    dtype the environment keeps its state in (float32 for MountainCarContinuous, float64 for
    CartPole and Pendulum).

    The drawn state is written to ``env.unwrapped.state``, so the spec's state must be the
    environment's own (in its order). The next state is the state the environment stored, or,
    with ``observation_to_state``, that function of the observation the step returned.
    """
    spec = _spec(spec)
    n = _count(n, "n")
    rng = _generator(rng)
    s_lo, s_hi, a_lo, a_hi, grid = _boxes(spec)
    discrete = _discrete(env, grid, len(a_lo))
    states, actions, nexts = [], [], []
    for _ in range(n):
        env.reset()
        held = getattr(env.unwrapped, "state", None)
        if held is None or np.size(held) != len(s_lo):
            raise ValueError(
                f"collect writes the spec's state ({len(s_lo)} values) into env.unwrapped.state, "
                f"which this environment does not have ({'none' if held is None else np.size(held)}"
                f" values): use collect_rollouts for an environment that gives trajectories only")
        s = _inside(rng.uniform(s_lo, s_hi), s_lo, s_hi, state_dtype)
        if discrete:
            k = int(rng.integers(len(grid)))
            a, env_action = grid[k], k
        else:
            a = _inside(rng.uniform(a_lo, a_hi), a_lo, a_hi, np.float32)
            env_action = a.astype(np.float32)
        env.unwrapped.state = s.copy()
        obs, *_ = env.step(env_action)
        states.append(s.astype(np.float64))
        actions.append(np.asarray(a, dtype=np.float64))
        if observation_to_state is None:
            nexts.append(np.asarray(env.unwrapped.state, dtype=np.float64))
        else:
            nexts.append(_as_state(obs, observation_to_state, len(s_lo)))
    return (np.array(states).reshape(n, len(s_lo)), np.array(actions).reshape(n, len(a_lo)),
            np.array(nexts).reshape(n, len(s_lo)))


def _action_dtype(env):
    """The float type of a continuous action space's actions (float32 for gymnasium's Box)."""
    dtype = getattr(env.action_space, "dtype", None)
    if dtype is None or not np.issubdtype(dtype, np.floating):
        return np.float32
    return np.dtype(dtype).type


def _seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: a non-negative int (every random draw is seeded), got {seed!r}")
    return int(seed)


def _policy_of(policy) -> Optional[Callable[[np.ndarray], Any]]:
    if policy is None:
        return None
    if hasattr(policy, "act"):  # an fwpi.Agent (or anything with its act)
        return policy.act
    if callable(policy):
        return policy
    raise ValueError(f"policy: a function of the state (or an fwpi.Agent), not {policy!r}")


def collect_rollouts(env, spec: Spec, n: int, rng: Union[np.random.Generator, int],
                     policy=None, max_steps: Optional[int] = 200,
                     observation_to_state: Optional[ObservationToState] = None) -> Batch:
    """``n`` transitions of ``env`` from whole episodes: each episode starts with
    ``env.reset(seed=...)`` (a seed drawn from ``rng``) and runs until the environment
    terminates or truncates it, or for ``max_steps`` steps (None: no cap of our own), and the
    next episode starts until ``n`` transitions are recorded. Needs no writable state.

    ``policy`` maps the spec's state (float64, (D,)) to an action in the spec's units: a
    function, or an ``fwpi.Agent``; by default actions are drawn uniformly in the spec's action
    box (a uniformly chosen grid entry for a discrete action space, whose k-th entry is
    gymnasium's action k; a policy's action is mapped to its nearest grid entry). ``rng`` is a
    numpy Generator or an int seed: the same seed gives the same data. The recorded action is
    the one the environment received; the states are ``observation_to_state`` of the
    observations (by default the observation itself), so within an episode a row's next state
    is the next row's state.
    """
    spec = _spec(spec)
    n = _count(n, "n")
    rng = _generator(rng)
    if max_steps is not None and (_count(max_steps, "max_steps") == 0):
        raise ValueError("max_steps: at least 1 step per episode (or None)")
    act = _policy_of(policy)
    s_lo, _s_hi, a_lo, a_hi, grid = _boxes(spec)
    d, a_dims = len(s_lo), len(a_lo)
    discrete = _discrete(env, grid, len(a_lo))
    dtype = _action_dtype(env)
    states: List[np.ndarray] = []
    actions: List[np.ndarray] = []
    nexts: List[np.ndarray] = []
    while len(states) < n:
        obs, _info = env.reset(seed=int(rng.integers(2**31)))
        state = _as_state(obs, observation_to_state, d)
        step = 0
        while len(states) < n and (max_steps is None or step < max_steps):
            step += 1
            if act is None:
                if discrete:
                    k = int(rng.integers(len(grid)))
                else:
                    a = _inside(rng.uniform(a_lo, a_hi), a_lo, a_hi, dtype)
            else:
                answer = act(state.copy())
                try:
                    a = np.asarray(answer, dtype=np.float64).reshape(-1)
                except (TypeError, ValueError) as e:
                    raise ValueError(f"policy: its action {answer!r} is not an array of numbers "
                                     f"({e})") from None
                if a.size != a_dims:
                    raise ValueError(f"policy: an action of {a.size} values for a spec of "
                                     f"{a_dims} action dimensions")
                if discrete:
                    k = _grid_index(grid, a)
                else:
                    a = a.astype(dtype)
            if discrete:
                a, env_action = grid[k], k
            else:
                env_action = np.asarray(a, dtype=dtype)
            obs, _reward, terminated, truncated, _info = env.step(env_action)
            nxt = _as_state(obs, observation_to_state, d)
            states.append(state)
            actions.append(np.asarray(a, dtype=np.float64))
            nexts.append(nxt)
            state = nxt
            if terminated or truncated:
                break
    return (np.array(states).reshape(n, d), np.array(actions).reshape(n, a_dims),
            np.array(nexts).reshape(n, d))


def _positive(values: Sequence[float], what: str) -> None:
    try:
        ok = all(np.isfinite(float(v)) and float(v) > 0 for v in values)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{what}: finite positive numbers, got {list(values)}")


def _members(samples: Sequence[int], names: Sequence[str]) -> List[Tuple[str, int]]:
    if len(samples) != len(names):
        raise ValueError(f"{len(samples)} sample counts for {len(names)} members")
    if any(not isinstance(m, str) or not m for m in names) or len(set(names)) != len(names):
        raise ValueError(f"member names must be distinct non-empty strings: {list(names)}")
    return [(m, _count(k, f"samples of {m!r}")) for m, k in zip(names, samples)]


def fleet(make: Callable[[int], "gymnasium.Env"], spec: Spec, samples: Sequence[int],
          names: Sequence[str], seed: int, state_dtype=np.float64,
          observation_to_state: Optional[ObservationToState] = None) -> Dict[str, Batch]:
    """One ``collect`` batch per member from ``make(member_index)``, all drawn from
    ``default_rng(seed)`` in member order (member m's environment seeded with ``seed + m``)."""
    members = _members(samples, names)
    spec = _spec(spec)
    seed = _seed(seed)
    rng = np.random.default_rng(seed)
    out = {}
    for m, (name, n) in enumerate(members):
        env = make(m)
        env.reset(seed=seed + m)
        out[name] = collect(env, spec, n, rng, state_dtype, observation_to_state)
        env.close()
    return out


def rollout_fleet(make: Callable[[int], "gymnasium.Env"], spec: Spec, samples: Sequence[int],
                  names: Sequence[str], seed: int, policy=None, max_steps: Optional[int] = 200,
                  observation_to_state: Optional[ObservationToState] = None) -> Dict[str, Batch]:
    """One ``collect_rollouts`` batch per member from ``make(member_index)``, all drawn from
    ``default_rng(seed)`` in member order; ``policy`` is one policy for every member, or a
    sequence of one per member."""
    members = _members(samples, names)
    spec = _spec(spec)
    seed = _seed(seed)
    rng = np.random.default_rng(seed)
    if policy is not None and not callable(policy) and not hasattr(policy, "act"):
        try:
            policies = list(policy)
        except TypeError:
            raise ValueError(f"policy: a function of the state, an fwpi.Agent, or one of them "
                             f"per member, not {policy!r}") from None
        if len(policies) != len(members):
            raise ValueError(f"{len(policies)} policies for {len(members)} members")
    else:
        policies = [policy] * len(members)
    out = {}
    for m, ((name, n), pol) in enumerate(zip(members, policies)):
        env = make(m)
        try:
            out[name] = collect_rollouts(env, spec, n, rng, pol, max_steps, observation_to_state)
        finally:
            env.close()
    return out


def mountain_car_fleet(seed: int = 0, samples: Sequence[int] = (20, 100, 100),
                       powers: Sequence[float] = (0.0015, 0.001, 0.0001),
                       names: Sequence[str] = NAMES, spec: Mapping | None = None) -> Dict[str, Batch]:
    """The paper's mountain-car fleet from ``MountainCarContinuous-v0``: one ``power`` per
    member (target first)."""
    if len(powers) != len(names):
        raise ValueError(f"{len(powers)} powers for {len(names)} members")
    _positive(powers, "powers")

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
    _positive(masspoles, "masspoles")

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
            env_action = _grid_index(discrete_grid, action)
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

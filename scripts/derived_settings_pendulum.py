#!/usr/bin/env python3
"""Derived planner settings on a system outside the study: gymnasium's Pendulum-v1 made into a
fleet of three by its gravity (target g = 10, sources 9 and 11), against a sweep of hand-made
stable-planner variants on the same data and seeds.

    PYTHONPATH=<fwpi package> python scripts/derived_settings_pendulum.py [--seeds 0-5]
        [--target 30 --sources 100] [--episodes 5] [--jobs 2] [--out results.csv]

Each run collects the fleet's transitions from uniform states and torques (the angle read from
the observation, wrapped, as a user reading cos θ and sin θ would), learns a fleet agent with one
spec, and scores it by gymnasium's own return over 200 steps, averaged over `--episodes` starts
of the target's environment. The spec's angle is periodic; the reward is a Gaussian on θ (goal
upright, width 0.5 rad); the torque grid is {−2, 0, 2}. The variants differ only in the planner's
settings: the derived ones (no `support` in the spec) and a grid of hand-made ones (support grid,
value-GP length scales in grid spacings, action hold), plus the mountain car's stable settings
copied. Needs gymnasium and the fwpi package (a release build of the extension is much faster).
"""
import argparse
import copy
import csv
import itertools
import math
import multiprocessing
import statistics
import sys
import time

import numpy as np

import fwpi

G = (10.0, 9.0, 11.0)


def base_spec():
    spec = fwpi.spec("mountain-car")
    spec["name"] = "pendulum"
    theta, omega = spec["state"]
    theta.update(name="theta", low=-math.pi, high=math.pi, scale=1.0, offset=0.0, periodic=True)
    omega.update(name="omega", low=-8.0, high=8.0, scale=8.0, offset=0.0)
    spec["action"]["dims"][0].update(name="torque", low=-2.0, high=2.0, scale=2.0, offset=0.0)
    spec["action"]["grid"] = [[-2.0], [0.0], [2.0]]
    spec["reward"] = [{"dim": "theta", "goal": 0.0, "width": 0.5}]
    spec["termination"] = {"kind": "never"}
    spec["learn"]["goal"] = "ignore"
    return spec


def derived_spec():
    spec = base_spec()
    del spec["support"]
    return spec


def hand_spec(points, spacings, hold):
    """A grid of `points`² cell centres over the state box, the value GP's length scales
    `spacings` grid spacings (model units: θ in radians, ω / 8), actions held `hold` steps."""
    spec = base_spec()
    spec["support"] = {"design": {"kind": "grid", "points_per_dim": [points, points]}, "bounds": None}
    pi = spec["learn"]["policy_iteration"]
    pi["value_gp"]["hyperparameters"]["lengthscales"] = {
        "absolute": [spacings * 2 * math.pi / points, spacings * 2.0 / points]}
    pi["action_repeat"] = hold
    return spec


def mountain_car_copied():
    """The mountain car's stable settings as they are (grid 16 × 16, λ = (0.6, 0.5), noise 0.15,
    one step)."""
    spec = base_spec()
    spec["support"] = copy.deepcopy(fwpi.spec("mountain-car")["support"])
    spec["support"]["bounds"] = None
    return spec


def continuous_spec():
    """Derived settings and continuous torques: no grid, so the grid is the box's low, middle
    and high and the agent searches the box when it acts."""
    spec = derived_spec()
    del spec["action"]["grid"]
    return spec


def planned_spec():
    """Continuous torques, searched in planning too (`action.search.planning`): every
    improvement searches the box from each support state's greedy grid torque."""
    spec = continuous_spec()
    spec["action"]["search"] = {"rounds": 12, "planning": True}
    return spec


def variants():
    out = [("derived", derived_spec()), ("derived, continuous torque", continuous_spec()),
           ("derived, continuous torque, planned", planned_spec()),
           ("mountain-car settings", mountain_car_copied())]
    for points, spacings, hold in itertools.product((12, 16, 20), (1, 2, 3), (1, 2, 3)):
        out.append((f"grid {points}², λ = {spacings} spacings, hold {hold}",
                    hand_spec(points, spacings, hold)))
    return out


def collect(env, n, rng):
    u = env.unwrapped
    states, actions, nexts = [], [], []
    for _ in range(n):
        th, om, a = rng.uniform(-math.pi, math.pi), rng.uniform(-8, 8), rng.uniform(-2, 2)
        u.state = np.array([th, om])
        obs, *_ = env.step(np.array([a], dtype=np.float32))
        states.append([th, om])
        actions.append([a])
        nexts.append([math.atan2(obs[1], obs[0]), float(obs[2])])
    return np.array(states), np.array(actions), np.array(nexts)


def fleet_data(seed, target, sources):
    import gymnasium as gym
    rng = np.random.default_rng(seed)
    data = {}
    for m, g in enumerate(G):
        env = gym.make("Pendulum-v1", g=g)
        env.reset(seed=seed * 10 + m)
        name = "target" if m == 0 else f"source-{'ab'[m - 1]}"
        data[name] = collect(env, target if m == 0 else sources, rng)
    return data


def episode_return(agent, seed):
    import gymnasium as gym
    env = gym.make("Pendulum-v1", g=G[0])
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for _ in range(200):
        state = np.array([math.atan2(obs[1], obs[0]), obs[2]])
        action = np.asarray(agent.act(state), dtype=np.float32)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += reward
        if terminated or truncated:
            break
    return total


def zero_torque_return(seed):
    import gymnasium as gym
    env = gym.make("Pendulum-v1", g=G[0])
    env.reset(seed=seed)
    total = 0.0
    for _ in range(200):
        _, reward, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        total += reward
        if terminated or truncated:
            break
    return total


def one(job):
    label, spec, seed, args = job
    data = fleet_data(seed, args.target, args.sources)
    clock = time.perf_counter()
    agent = fwpi.learn(data, spec, "target", "fleet", seed=seed)
    seconds = time.perf_counter() - clock
    returns = [episode_return(agent, 1000 * seed + e) for e in range(args.episodes)]
    derived = agent.derived_settings
    hold = derived["hold"] if derived else None
    return label, seed, statistics.mean(returns), seconds, hold


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", default="0-5")
    p.add_argument("--target", type=int, default=30)
    p.add_argument("--sources", type=int, default=100)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=None)
    p.add_argument("--only", default=None,
                   help="variant labels to run, separated by semicolons (default: all)")
    args = p.parse_args()
    lo, hi = (int(x) for x in args.seeds.split("-"))
    seeds = range(lo, hi + 1)
    chosen = [v for v in variants() if args.only is None or v[0] in args.only.split(";")]
    jobs = [(label, spec, seed, args) for label, spec in chosen for seed in seeds]
    with multiprocessing.Pool(args.jobs) as pool:
        rows = pool.map(one, jobs)
    zero = statistics.mean(statistics.mean(zero_torque_return(1000 * s + e)
                                           for e in range(args.episodes)) for s in seeds)
    if args.out:
        with open(args.out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["variant", "seed", "mean_return", "learn_seconds", "derived_hold"])
            w.writerows(rows)
    by = {}
    for label, seed, ret, secs, hold in rows:
        by.setdefault(label, []).append((ret, secs, hold))
    hand = [statistics.mean(r for r, _, _ in v) for k, v in by.items() if not k.startswith("derived")]
    best = max(hand) if hand else max(statistics.mean(r for r, _, _ in v) for v in by.values())
    print(f"zero torque: mean return {zero:.1f}")
    print("| variant | mean return | sd | fraction of the best hand-made variant's gain over zero torque | learn s |")
    print("|---|---|---|---|---|")
    for label, v in sorted(by.items(), key=lambda kv: -statistics.mean(r for r, _, _ in kv[1])):
        mean = statistics.mean(r for r, _, _ in v)
        sd = statistics.stdev(r for r, _, _ in v) if len(v) > 1 else 0.0
        frac = (mean - zero) / (best - zero)
        holds = sorted({h for _, _, h in v if h is not None})
        extra = f" (held {holds})" if holds else ""
        print(f"| {label}{extra} | {mean:.1f} | {sd:.1f} | {frac:.3f} | "
              f"{statistics.mean(s for _, s, _ in v):.2f} |")


if __name__ == "__main__":
    sys.exit(main())

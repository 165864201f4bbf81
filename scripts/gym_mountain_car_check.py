#!/usr/bin/env python3
"""Check fwpi against gymnasium's own MountainCarContinuous-v0.

The collection and the episodes are the Python package's (``fwpi.gym``); what this script adds is
the experiment around them, its command line and its report. It has two subcommands.

``collect`` writes a fleet data set in the CSV layout ``fwpi learn --data`` reads:
``fwpi.gym.mountain_car_fleet`` (for each member a ``gymnasium.make("MountainCarContinuous-v0")``
environment whose ``env.unwrapped.power`` is that member's power; for each transition a state and
an action drawn uniformly in the spec's boxes, rounded to float32 as gymnasium keeps them and
nudged one float32 step into the box where rounding left it, written into the environment, and
one ``env.step``; the row is exactly what gymnasium computed). Everything is seeded from
``--seed``, so the same arguments give a byte-identical file. Floats are written with ``repr``
(full precision).

``evaluate`` runs, for each seed ``S``: the ``mountain-car`` spec (edited by ``--track``), that
fleet collected with seed ``S``, learning with seed ``S``, and then episodes of gymnasium's own,
unmodified ``MountainCarContinuous-v0`` (power 0.0015) driven by the agent
(``fwpi.gym.run_episode``), reset with seed ``S`` (and ``S + 1000 k`` for episode ``k``). An
episode succeeds when gymnasium reports ``terminated`` within 200 steps. With ``--fwpi`` the spec
comes from ``fwpi spec``, the data goes through a CSV file to ``fwpi learn`` and the agent file
it writes is loaded (``fwpi.Agent.load``; its actions are ``fwpi act``'s, tests/test_learn.py);
without it ``fwpi.learn`` learns in this process from the same arrays (the same agent). It prints
one line per seed and the success rate, and exits non-zero when a step fails (2, with the
failing command's stderr) or the rate is below ``--min-success-rate`` (1).

Setup (Python 3.11 with gymnasium, numpy and the fwpi package, docs/python.md)::

    python3.11 -m venv .venv-gym
    .venv-gym/bin/pip install gymnasium numpy
    # and the fwpi package: maturin develop in crates/fwpi-py, or PYTHONPATH=crates/fwpi-py/python

Commands::

    # a data set by itself (the spec from fwpi, or any file with the same state/action fields)
    fwpi spec mountain-car > spec.json
    .venv-gym/bin/python scripts/gym_mountain_car_check.py collect \\
        --spec spec.json --out fleet.csv --seed 0 \\
        --samples 20,100,100 --powers 0.0015,0.001,0.0001 --names target,source-a,source-b
    fwpi learn --data fleet.csv --spec spec.json --target target --target-type fleet \\
        --seed 0 --out agent.json

    # the whole check: 20 seeds, one episode each
    .venv-gym/bin/python scripts/gym_mountain_car_check.py evaluate \\
        --fwpi target/release/fwpi --seeds 0-19 --episodes 1 --target-type fleet \\
        --workdir /tmp/gym-check --json /tmp/gym-check/results.json
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

try:
    import fwpi
    from fwpi import gym as fgym
except ImportError as e:  # pragma: no cover - a setup error, reported plainly
    sys.exit(f"error: this script needs the fwpi Python package ({e}); see docs/python.md")

ENV_ID = "MountainCarContinuous-v0"
DEFAULT_SAMPLES = "20,100,100"
DEFAULT_POWERS = "0.0015,0.001,0.0001"
DEFAULT_NAMES = "target,source-a,source-b"
TARGET_NAME = "target"
MAX_STEPS = 200


class CheckError(Exception):
    """A failure that ends the run with a message (and exit code 2)."""


# --------------------------------------------------------------------------- data


def _parse_list(text: str, what: str, conv):
    try:
        return [conv(s.strip()) for s in text.split(",")]
    except ValueError as e:
        raise CheckError(f"--{what}: {e}")


def read_spec(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CheckError(f"cannot read spec {path}: {e}")


def fleet_data(spec: dict, seed: int, samples, powers, names) -> dict:
    """The fleet of fwpi.gym.mountain_car_fleet, its ValueErrors as CheckErrors."""
    try:
        return fgym.mountain_car_fleet(seed=seed, samples=samples, powers=powers, names=names,
                                       spec=spec)
    except ValueError as e:
        raise CheckError(str(e))


def write_csv(data: dict, spec: dict, out: Path) -> None:
    """``data`` in the layout of ``fwpi learn --data``, written whole or not at all."""
    state = [d["name"] for d in spec["state"]]
    action = [d["name"] for d in spec["action"]["dims"]]
    out = Path(out)
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["member"] + state + action + [f"next_{n}" for n in state])
        for name, (s, a, n) in data.items():
            for row in np.hstack([s, a, n]):
                w.writerow([name] + [repr(float(v)) for v in row])
    os.replace(tmp, out)


def collect(spec_path: Path, out: Path, seed: int, samples, powers, names) -> None:
    spec = read_spec(spec_path)
    write_csv(fleet_data(spec, seed, samples, powers, names), spec, out)


# --------------------------------------------------------------------------- evaluate


def parse_seeds(text: str) -> list[int]:
    """'0-19', '3', '0-4,10,12-13' -> the seeds in order (duplicates dropped)."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError(part)
                seeds.extend(range(lo, hi + 1))
            else:
                seeds.append(int(part))
    except ValueError as e:
        raise CheckError(f"--seeds: cannot read {text!r} ({e}); use e.g. 0-19 or 0,3,5-7")
    if any(s < 0 for s in seeds):
        raise CheckError(f"--seeds must be non-negative: {text!r}")
    return list(dict.fromkeys(seeds))


def _tail(text: str, limit: int = 4000) -> str:
    return text if len(text) <= limit else "...\n" + text[-limit:]


def run_command(cmd: list[str], timeout: float, stdout_path: Path | None = None) -> float:
    """Run cmd to completion; its stdout to stdout_path (or discarded). Returns seconds taken."""
    started = time.monotonic()
    try:
        with open(stdout_path, "wb") if stdout_path else open(os.devnull, "wb") as out:
            proc = subprocess.run(
                cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.PIPE, timeout=timeout
            )
    except FileNotFoundError as e:
        raise CheckError(f"cannot run {cmd[0]}: {e}")
    except subprocess.TimeoutExpired as e:
        err = (e.stderr or b"").decode(errors="replace")
        raise CheckError(f"timed out after {timeout} s: {' '.join(cmd)}\nstderr:\n{_tail(err)}")
    elapsed = time.monotonic() - started
    if proc.returncode != 0:
        raise CheckError(
            f"exit code {proc.returncode}: {' '.join(cmd)}\n"
            f"stderr:\n{_tail(proc.stderr.decode(errors='replace'))}"
        )
    return elapsed


def edit_track(spec: dict, track: str) -> dict:
    """``--track``: ``box`` keeps the spec's state box (the benchmark's sampling box);
    ``whole`` widens the position box to gymnasium's whole track [-1.2, 0.6], walls included;
    ``whole-limit`` does so and declares gymnasium's limits in the spec (the position clipped at
    the left wall, -1.2, where a negative velocity is set to 0; the velocity clipped to +-0.07),
    so that the models learn the free dynamics and apply the limits (the right end, 0.6, lies in
    the goal region, where episodes end)."""
    if track == "box":
        return spec
    spec = json.loads(json.dumps(spec))
    position, velocity = spec["state"]
    position["low"], position["high"] = -1.2, 0.6
    if track == "whole-limit":
        position["limit"] = {"low": -1.2, "stops": [velocity["name"]]}
        velocity["limit"] = {"low": -0.07, "high": 0.07}
    return spec


def learn_with_cli(fwpi_bin: str, spec: dict, data: dict, d: Path, seed: int, args):
    """``fwpi learn`` on the data written as CSV; the agent file it wrote, loaded."""
    spec_path, data_path, agent_path = d / "spec.json", d / "fleet.csv", d / "agent.json"
    spec_path.write_text(json.dumps(spec))
    write_csv(data, spec, data_path)
    learn_cmd = [
        fwpi_bin, "learn", "--data", str(data_path), "--spec", str(spec_path),
        "--target", args.target, "--target-type", args.target_type,
        "--seed", str(seed), "--out", str(agent_path),
    ]
    seconds = run_command(learn_cmd, args.learn_timeout, stdout_path=d / "learn.out")
    if not agent_path.is_file():
        raise CheckError(f"fwpi learn exited 0 but wrote no {agent_path}")
    try:
        return fwpi.Agent.load(str(agent_path)), seconds
    except (OSError, ValueError) as e:
        raise CheckError(f"cannot load the agent {agent_path}: {e}")


def learn_in_process(spec: dict, data: dict, seed: int, args):
    started = time.monotonic()
    try:
        agent = fwpi.learn(data, spec, args.target, args.target_type, seed)
    except ValueError as e:
        raise CheckError(f"fwpi.learn: {e}")
    return agent, time.monotonic() - started


def evaluate(args) -> int:
    fwpi_bin = None
    if args.fwpi:
        fwpi_bin = str(Path(args.fwpi).resolve()) if os.sep in args.fwpi else args.fwpi
        if os.sep in args.fwpi and not os.access(fwpi_bin, os.X_OK):
            raise CheckError(f"--fwpi {args.fwpi}: not an executable file")
    seeds = parse_seeds(args.seeds)
    if args.episodes < 1:
        raise CheckError("--episodes must be at least 1")
    workdir = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="fwpi-gym-"))
    workdir.mkdir(parents=True, exist_ok=True)
    workdir = workdir.resolve()
    print(f"workdir {workdir}", flush=True)
    samples = _parse_list(args.samples, "samples", int)
    powers = _parse_list(args.powers, "powers", float)
    names = _parse_list(args.names, "names", str)
    if args.target not in names:
        raise CheckError(f"--target {args.target!r} is not one of --names {names}")

    results: list[dict] = []
    error: str | None = None
    env = gym.make(ENV_ID)  # gymnasium's default car, power 0.0015
    try:
        for seed in seeds:
            d = workdir / f"seed-{seed}"
            d.mkdir(parents=True, exist_ok=True)
            if fwpi_bin:
                run_command([fwpi_bin, "spec", "mountain-car"], args.command_timeout,
                            stdout_path=d / "spec.json")
                spec = read_spec(d / "spec.json")
            else:
                spec = fwpi.spec("mountain-car")
            spec = edit_track(spec, args.track)
            data = fleet_data(spec, seed, samples, powers, names)
            if fwpi_bin:
                agent, learn_seconds = learn_with_cli(fwpi_bin, spec, data, d, seed, args)
            else:
                agent, learn_seconds = learn_in_process(spec, data, seed, args)
            episodes = []
            for k in range(args.episodes):
                e = fgym.run_episode(agent, env, seed + 1000 * k, MAX_STEPS)
                episodes.append({"reset_seed": seed + 1000 * k, "steps": e.steps,
                                 "success": e.terminated, "return": e.episode_return})
            result = {
                "seed": seed,
                "learn_seconds": learn_seconds,
                "episodes": episodes,
                "successes": sum(e["success"] for e in episodes),
            }
            results.append(result)
            steps = ",".join(str(e["steps"]) for e in episodes)
            print(
                f"seed {seed:>4}  steps {steps:>8}  success {result['successes']}/{len(episodes)}"
                f"  learn {learn_seconds:8.2f} s",
                flush=True,
            )
    except CheckError as e:
        error = str(e)
    finally:
        env.close()

    n_episodes = sum(len(r["episodes"]) for r in results)
    n_success = sum(r["successes"] for r in results)
    rate = n_success / n_episodes if n_episodes else 0.0
    returns = [e["return"] for r in results for e in r["episodes"]]
    summary = {
        "env": ENV_ID,
        "max_steps": MAX_STEPS,
        "target_type": args.target_type,
        "track": args.track,
        "learner": "fwpi learn" if fwpi_bin else "fwpi.learn",
        "seeds": seeds,
        "episodes_per_seed": args.episodes,
        "episodes": n_episodes,
        "successes": n_success,
        "success_rate": rate,
        "mean_return": float(np.mean(returns)) if returns else None,
        "std_return": float(np.std(returns)) if returns else None,
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "results": results,
        "error": error,
    }
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    if error is not None:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"success rate {n_success}/{n_episodes} = {rate:.3f}  "
          f"return {summary['mean_return']:.2f} +- {summary['std_return']:.2f}", flush=True)
    if args.min_success_rate is not None and rate < args.min_success_rate:
        print(f"success rate {rate:.3f} is below --min-success-rate {args.min_success_rate}",
              file=sys.stderr)
        return 1
    return 0


# --------------------------------------------------------------------------- main


def _add_fleet_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--samples", default=DEFAULT_SAMPLES, help="transitions per member")
    p.add_argument("--powers", default=DEFAULT_POWERS, help="env.unwrapped.power per member")
    p.add_argument("--names", default=DEFAULT_NAMES, help="member names (the CSV's member column)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    c = sub.add_parser("collect", help="write a fleet CSV from gymnasium transitions")
    c.add_argument("--spec", required=True, type=Path, help="problem spec (fwpi spec mountain-car)")
    c.add_argument("--out", required=True, type=Path, help="CSV to write")
    c.add_argument("--seed", required=True, type=int)
    _add_fleet_args(c)

    e = sub.add_parser("evaluate", help="learn with fwpi and run episodes in gymnasium")
    e.add_argument("--fwpi", help="the fwpi binary to learn with (default: fwpi.learn in Python)")
    e.add_argument("--seeds", required=True, help="e.g. 0-19 or 0,3,5-7")
    e.add_argument("--episodes", type=int, default=1, help="episodes per seed")
    e.add_argument("--target-type", default="fleet")
    e.add_argument("--track", choices=("box", "whole", "whole-limit"), default="box",
                   help="the state box to collect in: the spec's, gymnasium's whole track, or the "
                        "whole track with its limits declared in the spec")
    e.add_argument("--target", default=TARGET_NAME, help="member to learn for")
    e.add_argument("--workdir", help="where each seed's files go (default: a new temp dir)")
    e.add_argument("--json", help="write the per-seed results to this file")
    e.add_argument("--learn-timeout", type=float, default=3600.0, help="seconds per fwpi learn")
    e.add_argument("--command-timeout", type=float, default=60.0, help="seconds for fwpi spec")
    e.add_argument("--min-success-rate", type=float, help="exit 1 below this success rate")
    _add_fleet_args(e)

    args = parser.parse_args(argv)
    try:
        if args.command == "collect":
            collect(
                args.spec,
                args.out,
                args.seed,
                _parse_list(args.samples, "samples", int),
                _parse_list(args.powers, "powers", float),
                _parse_list(args.names, "names", str),
            )
            return 0
        return evaluate(args)
    except CheckError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Check fwpi against gymnasium's own MountainCarContinuous-v0.

The script has two subcommands.

``collect`` writes a fleet data set in the CSV layout ``fwpi learn --data`` reads: for each fleet
member a ``gymnasium.make("MountainCarContinuous-v0")`` environment whose
``env.unwrapped.power`` is that member's power, and for each transition a state drawn uniformly
in the spec's state box, an action drawn uniformly in the spec's action box, and one
``env.step``. The row holds the state exactly as gymnasium stepped from it, the action exactly
as gymnasium received it, and the observation gymnasium returned as ``next_*``. Everything is
seeded from ``--seed`` (numpy ``default_rng(seed)`` and the environments' reset seed), so the
same arguments give a byte-identical file. Floats are written with ``repr`` (full precision).

``evaluate`` runs, for each seed: ``fwpi spec mountain-car`` (to ``spec.json``), ``collect``
with that seed, ``fwpi learn ... --seed S``, and then episodes in gymnasium's own, unmodified
``MountainCarContinuous-v0`` (power 0.0015), reset with seed ``S`` (and ``S + 1000 k`` for
episode ``k``), driving one ``fwpi act`` process over stdin/stdout one JSON line at a time. An
episode succeeds when gymnasium reports ``terminated`` within 200 steps. It prints one line per
seed and the success rate, and exits non-zero when a command fails (with that command's
stderr).

How gymnasium's MountainCarContinuous keeps its state (gymnasium 1.x with numpy 2, read from
the installed ``gymnasium/envs/classic_control/continuous_mountain_car.py``):

* ``step`` reads ``self.state[0]`` and ``self.state[1]``, updates the velocity first (from the
  old position: ``v += force * power - 0.0025 * cos(3 x)``, clipped to +-0.07), then the
  position (``x += v``, clipped to [-1.2, 0.6]; at the left wall a negative velocity is set to
  0), and stores ``self.state = np.array([x, v], dtype=np.float32)``; the observation it returns
  is that very array. ``reset`` stores a *float64* state ``[uniform(-0.6, -0.4), 0]`` and returns
  a float32 copy. So apart from the first step of an episode gymnasium steps from a float32
  state, and under numpy 2's promotion rules (NEP 50) the arithmetic of such a step is float32.
  ``collect`` therefore rounds each drawn state (and action) to float32, nudged inwards by one
  float32 step where rounding would leave the spec's box, sets
  ``env.unwrapped.state = np.array([x, v], dtype=np.float32)`` and records those float32 values
  (exact as Python floats): the recorded row is exactly what gymnasium computed from exactly the
  state written.
* The observations are float32, so a next state at a bound lies just outside the spec's box in
  float64 terms: float32(-1.2) = -1.2000000476837158, float32(0.6) = 0.6000000238418579 and
  float32(+-0.07) = +-0.07000000029802322.
* ``gymnasium.make`` wraps the environment in TimeLimit (999 steps), OrderEnforcing and
  PassiveEnvChecker. ``collect`` resets before every transition, so no wrapper state carries
  over from one transition to the next; ``evaluate`` stops at 200 steps, before TimeLimit.

Setup (Python 3.11; gymnasium and numpy only)::

    python3.11 -m venv .venv-gym
    .venv-gym/bin/pip install gymnasium numpy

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
import math
import os
import selectors
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ENV_ID = "MountainCarContinuous-v0"
DEFAULT_SAMPLES = "20,100,100"
DEFAULT_POWERS = "0.0015,0.001,0.0001"
DEFAULT_NAMES = "target,source-a,source-b"
TARGET_NAME = "target"
MAX_STEPS = 200
# gymnasium's own order of the state and the action of this environment.
GYM_STATE = ("position", "velocity")
GYM_ACTION = ("force",)


class CheckError(Exception):
    """A failure that ends the run with a message (and a non-zero exit code)."""


# --------------------------------------------------------------------------- spec


def _box(entry: dict, what: str) -> tuple[str, float, float]:
    try:
        name = entry["name"]
        low = float(entry["low"])
        high = float(entry["high"])
    except (KeyError, TypeError, ValueError) as e:
        raise CheckError(f"spec: {what} needs a name and finite low/high: {entry!r} ({e})")
    if not isinstance(name, str) or not name:
        raise CheckError(f"spec: {what} has no name: {entry!r}")
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise CheckError(f"spec: {what} {name!r} has no finite box low < high: [{low}, {high}]")
    return name, low, high


def read_spec(path: Path) -> tuple[list[tuple[str, float, float]], list[tuple[str, float, float]]]:
    """The state and action dimensions (name, low, high) of a problem spec, in the spec's order."""
    try:
        spec = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CheckError(f"cannot read spec {path}: {e}")
    try:
        state = [_box(d, "state dimension") for d in spec["state"]]
        action = [_box(d, "action dimension") for d in spec["action"]["dims"]]
    except (KeyError, TypeError) as e:
        raise CheckError(
            f"spec {path}: needs \"state\": [...] and \"action\": {{\"dims\": [...]}} ({e})"
        )
    if len(state) != len(GYM_STATE) or len(action) != len(GYM_ACTION):
        raise CheckError(
            f"spec {path}: {len(state)} state and {len(action)} action dimensions; "
            f"{ENV_ID} has {len(GYM_STATE)} and {len(GYM_ACTION)}"
        )
    names = tuple(d[0] for d in state), tuple(d[0] for d in action)
    if names != (GYM_STATE, GYM_ACTION):
        print(
            f"warning: spec names {names} differ from gymnasium's {(GYM_STATE, GYM_ACTION)}; "
            "taking the spec's order as gymnasium's",
            file=sys.stderr,
        )
    return state, action


# --------------------------------------------------------------------------- collect


def _f32_in_box(x: float, low: float, high: float) -> np.float32:
    """x rounded to float32, moved one float32 step inwards where rounding left [low, high]."""
    f = np.float32(x)
    if float(f) < low:
        f = np.nextafter(f, np.float32(np.inf))
    if float(f) > high:
        f = np.nextafter(f, np.float32(-np.inf))
    if not (low <= float(f) <= high):
        raise CheckError(f"no float32 value in [{low}, {high}]")
    return f


def _parse_list(text: str, what: str, conv):
    items = [s.strip() for s in text.split(",")]
    try:
        return [conv(s) for s in items]
    except ValueError as e:
        raise CheckError(f"--{what}: {e}")


def make_env(power: float | None = None):
    env = gym.make(ENV_ID)
    if power is not None:
        env.unwrapped.power = power
    return env


def collect(
    spec_path: Path,
    out: Path,
    seed: int,
    samples: list[int],
    powers: list[float],
    names: list[str],
) -> None:
    if not (len(samples) == len(powers) == len(names)):
        raise CheckError(
            f"--samples, --powers and --names need one entry per member: "
            f"{len(samples)}, {len(powers)} and {len(names)}"
        )
    if len(set(names)) != len(names) or any(not n for n in names):
        raise CheckError(f"--names must be distinct and non-empty: {names}")
    if any(n < 0 for n in samples):
        raise CheckError(f"--samples must be non-negative: {samples}")
    if any(not (math.isfinite(p) and p > 0) for p in powers):
        raise CheckError(f"--powers must be finite and positive: {powers}")
    state_dims, action_dims = read_spec(spec_path)
    header = (
        ["member"]
        + [d[0] for d in state_dims]
        + [d[0] for d in action_dims]
        + [f"next_{d[0]}" for d in state_dims]
    )
    rng = np.random.default_rng(seed)
    rows = []
    for member, (name, n, power) in enumerate(zip(names, samples, powers)):
        env = make_env(power)
        # Seeded once per member (the step itself draws nothing; this keeps the reset's own
        # draw reproducible too), then reset before every transition so that the wrappers
        # (TimeLimit's step count, OrderEnforcing) start afresh each time.
        env.reset(seed=seed + member)
        for _ in range(n):
            env.reset()
            s = np.array(
                [_f32_in_box(rng.uniform(lo, hi), lo, hi) for (_, lo, hi) in state_dims],
                dtype=np.float32,
            )
            a = np.array(
                [_f32_in_box(rng.uniform(lo, hi), lo, hi) for (_, lo, hi) in action_dims],
                dtype=np.float32,
            )
            env.unwrapped.state = s.copy()
            obs, _reward, _terminated, _truncated, _info = env.step(a)
            obs = np.asarray(obs)
            if obs.dtype != np.float32 or obs.shape != (len(state_dims),):
                raise CheckError(f"unexpected observation {obs!r} ({obs.dtype}, {obs.shape})")
            rows.append(
                [name]
                + [repr(float(v)) for v in s]
                + [repr(float(v)) for v in a]
                + [repr(float(v)) for v in obs]
            )
        env.close()
    out = Path(out)
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    os.replace(tmp, out)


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


class Actor:
    """One `fwpi act` process, asked one JSON line at a time with a timeout on each answer."""

    def __init__(self, cmd: list[str], stderr_path: Path, timeout: float):
        self.cmd = cmd
        self.timeout = timeout
        self.stderr_path = stderr_path
        self._stderr = open(stderr_path, "wb")
        try:
            self.proc = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, bufsize=0
            )
        except OSError as e:
            self._stderr.close()
            raise CheckError(f"cannot run {cmd[0]}: {e}")
        self._buf = b""
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.proc.stdout, selectors.EVENT_READ)

    def _stderr_text(self) -> str:
        self._stderr.flush()
        try:
            return _tail(self.stderr_path.read_text(errors="replace"))
        except OSError:
            return ""

    def _fail(self, what: str) -> CheckError:
        self.proc.poll()
        code = self.proc.returncode
        status = "still running" if code is None else f"exit code {code}"
        return CheckError(
            f"fwpi act: {what} ({status}): {' '.join(self.cmd)}\nstderr:\n{self._stderr_text()}"
        )

    def _readline(self) -> bytes:
        deadline = time.monotonic() + self.timeout
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._fail(f"no answer within {self.timeout} s")
            if not self._sel.select(timeout=left):
                continue
            chunk = os.read(self.proc.stdout.fileno(), 65536)
            if not chunk:
                raise self._fail("closed its output before answering")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line

    def act(self, state: list[float]) -> float:
        request = json.dumps({"state": state}) + "\n"
        try:
            self.proc.stdin.write(request.encode())
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError) as e:
            raise self._fail(f"cannot write the state ({e})")
        raw = self._readline()
        try:
            answer = json.loads(raw)
            action = answer["action"]
            if not isinstance(action, list) or len(action) != len(GYM_ACTION):
                raise ValueError(f"action must be a list of {len(GYM_ACTION)} number")
            force = float(action[0])
            if isinstance(action[0], bool) or not math.isfinite(force):
                raise ValueError(f"action {action[0]!r} is not a finite number")
        except (ValueError, KeyError, TypeError) as e:
            raise self._fail(f"bad answer {raw[:500]!r} to {request.strip()} ({e})")
        return force

    def close(self) -> None:
        try:
            self._sel.close()
            if self.proc.stdin and not self.proc.stdin.closed:
                self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        finally:
            if self.proc.stdout:
                self.proc.stdout.close()
            self._stderr.close()


def run_episode(actor: Actor, reset_seed: int) -> dict:
    """One episode of gymnasium's default MountainCarContinuous-v0 driven by the actor."""
    env = make_env()
    try:
        obs, _ = env.reset(seed=reset_seed)
        total = 0.0
        for t in range(1, MAX_STEPS + 1):
            force = actor.act([float(v) for v in obs])
            obs, reward, terminated, truncated, _ = env.step(np.array([force], dtype=np.float32))
            total += float(reward)
            if terminated:
                return {"reset_seed": reset_seed, "steps": t, "success": True, "return": total}
            if truncated:
                break
        return {"reset_seed": reset_seed, "steps": t, "success": False, "return": total}
    finally:
        env.close()


def edit_track(spec_path: Path, track: str) -> None:
    """``--track``: ``box`` keeps the spec's state box (the benchmark's sampling box);
    ``whole`` widens the position box to gymnasium's whole track [-1.2, 0.6], walls included;
    ``whole-limit`` does so and declares gymnasium's limits in the spec (the position clipped at
    the left wall, -1.2, where a negative velocity is set to 0; the velocity clipped to +-0.07),
    so that the models learn the free dynamics and apply the limits (the right end, 0.6, lies in
    the goal region, where episodes end)."""
    if track == "box":
        return
    spec = json.loads(spec_path.read_text())
    position, velocity = spec["state"]
    position["low"], position["high"] = -1.2, 0.6
    if track == "whole-limit":
        position["limit"] = {"low": -1.2, "stops": [velocity["name"]]}
        velocity["limit"] = {"low": -0.07, "high": 0.07}
    spec_path.write_text(json.dumps(spec))


def evaluate(args) -> int:
    fwpi = str(Path(args.fwpi).resolve()) if os.sep in args.fwpi else args.fwpi
    if os.sep in args.fwpi and not os.access(fwpi, os.X_OK):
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
    try:
        for seed in seeds:
            d = workdir / f"seed-{seed}"
            d.mkdir(parents=True, exist_ok=True)
            spec, data, agent = d / "spec.json", d / "fleet.csv", d / "agent.json"
            run_command([fwpi, "spec", "mountain-car"], args.command_timeout, stdout_path=spec)
            edit_track(spec, args.track)
            collect(spec, data, seed, samples, powers, names)
            learn_cmd = [
                fwpi, "learn", "--data", str(data), "--spec", str(spec),
                "--target", args.target, "--target-type", args.target_type,
                "--seed", str(seed), "--out", str(agent),
            ]
            learn_seconds = run_command(learn_cmd, args.learn_timeout, stdout_path=d / "learn.out")
            if not agent.is_file():
                raise CheckError(f"fwpi learn exited 0 but wrote no {agent}")
            actor = Actor([fwpi, "act", "--agent", str(agent)], d / "act.err", args.act_timeout)
            try:
                episodes = [run_episode(actor, seed + 1000 * k) for k in range(args.episodes)]
            finally:
                actor.close()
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

    n_episodes = sum(len(r["episodes"]) for r in results)
    n_success = sum(r["successes"] for r in results)
    rate = n_success / n_episodes if n_episodes else 0.0
    summary = {
        "env": ENV_ID,
        "max_steps": MAX_STEPS,
        "target_type": args.target_type,
        "seeds": seeds,
        "episodes_per_seed": args.episodes,
        "episodes": n_episodes,
        "successes": n_success,
        "success_rate": rate,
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
    print(f"success rate {n_success}/{n_episodes} = {rate:.3f}", flush=True)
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
    e.add_argument("--fwpi", required=True, help="path to the fwpi binary")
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
    e.add_argument("--act-timeout", type=float, default=30.0, help="seconds per fwpi act answer")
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

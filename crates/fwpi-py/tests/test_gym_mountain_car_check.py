"""scripts/gym_mountain_car_check.py on fwpi.gym: its CSV is mountain_car_fleet's data, its
episodes are run_episode's, and the command line and the package learn the same agent."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fwpi
from conftest import REPO

pytest.importorskip("gymnasium")
from fwpi import gym as fgym  # noqa: E402  (needs gymnasium)

SCRIPT = REPO / "scripts" / "gym_mountain_car_check.py"


def script(*args, cwd):
    env = dict(os.environ)
    package = str(Path(fwpi.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([package] + [p for p in [env.get("PYTHONPATH")] if p])
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=600)


def test_collect_writes_mountain_car_fleet_exactly(tmp_path):
    spec = fwpi.spec("mountain-car")
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    out = script("collect", "--spec", "spec.json", "--out", "fleet.csv", "--seed", 4,
                 "--samples", "5,7,6", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    rows = list(csv.reader(open(tmp_path / "fleet.csv")))
    assert rows[0] == ["member", "position", "velocity", "force", "next_position",
                       "next_velocity"]
    data = fgym.mountain_car_fleet(seed=4, samples=(5, 7, 6), spec=spec)
    expected = [[m] + [repr(float(v)) for v in row]
                for m, (s, a, n) in data.items() for row in np.hstack([s, a, n])]
    assert rows[1:] == expected
    # Bad arguments end the script with a message and exit code 2, not a traceback.
    bad = script("collect", "--spec", "spec.json", "--out", "x.csv", "--seed", 0,
                 "--names", "a,a,b", cwd=tmp_path)
    assert bad.returncode == 2 and "distinct" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "x.csv").exists()


def test_evaluate_learns_in_process_or_with_the_command_line_alike(tmp_path, fwpi_bin):
    runs = {}
    for name, extra in (("python", ()), ("cli", ("--fwpi", fwpi_bin))):
        out = script("evaluate", "--seeds", "0,3", "--track", "whole-limit", "--workdir",
                     tmp_path / name, "--json", tmp_path / f"{name}.json", *extra, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert "success rate 2/2" in out.stdout
        runs[name] = json.loads((tmp_path / f"{name}.json").read_text())
    assert runs["python"]["learner"] == "fwpi.learn" and runs["cli"]["learner"] == "fwpi learn"
    episodes = {k: [r["episodes"] for r in v["results"]] for k, v in runs.items()}
    assert episodes["python"] == episodes["cli"]
    # The episodes are run_episode's in gymnasium's default car with the agent of fwpi.learn.
    import gymnasium
    spec = json.loads((tmp_path / "cli" / "seed-3" / "spec.json").read_text())
    assert spec["state"][0]["low"] == -1.2 and "limit" in spec["state"][1]
    agent = fwpi.learn(fgym.mountain_car_fleet(seed=3, spec=spec), spec, "target", seed=3)
    e = fgym.run_episode(agent, gymnasium.make("MountainCarContinuous-v0"), 3)
    assert episodes["python"][1] == [{"reset_seed": 3, "steps": e.steps, "success": e.terminated,
                                      "return": e.episode_return}]
    # A rate below --min-success-rate is exit code 1.
    low = script("evaluate", "--seeds", "0", "--episodes", "2", "--min-success-rate", "1.5",
                 "--workdir", tmp_path / "low", cwd=tmp_path)
    assert low.returncode == 1 and "below --min-success-rate" in low.stderr

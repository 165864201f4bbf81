#!/usr/bin/env python3
"""Sweep of the action search (acting only, and acting and planning) on the stable planner's
built-in benchmarks, beside the grid alone, on seeds other than the reported ones.

    python3 scripts/action_search_sweep.py config OUT.json [--seeds 100 --runs 20]
        [--benchmarks mountain-car] [--targets single,fleet] [--rounds 12]
    cargo xtask reproduce --config OUT.json --out DIR --jobs 2
    python3 scripts/action_search_sweep.py summary DIR

Variants per benchmark (experiment names): `-grid` (the stable planner as it is), `-act` (a
compass search of `--rounds` rounds from the greedy grid action when acting), `-plan` (the same
search in every policy-iteration improvement too, the evaluation following the searched actions).
The benchmarks' configs come from `cargo xtask reproduce --print-config` (built first with
`cargo build --release -p xtask`). Only benchmarks whose environment takes any action in its box
can search it (the mountain car; cart-pole and the wind farms take their grids' actions only).
"""
import argparse
import collections
import json
import pathlib
import statistics
import sys

# The benchmarks' configs as the derived-settings sweep reads them (the same directory).
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from derived_settings_sweep import stable_benchmarks  # noqa: E402


VARIANTS = {"grid": None, "act": False, "plan": True}


def config(a):
    names = a.benchmarks.split(",")
    experiments = stable_benchmarks(names)
    out = []
    for name in names:
        for label, planning in VARIANTS.items():
            e = json.loads(json.dumps(experiments[name]))
            e["name"] = f"{name}-{label}"
            e["targets"] = a.targets.split(",")
            e["runs"] = a.runs
            e["first_seed"] = a.seeds
            for case in e["cases"]:
                if planning is not None:
                    case["benchmark"]["action_search"] = {"rounds": a.rounds, "planning": planning}
            out.append(e)
    pathlib.Path(a.out).write_text(json.dumps(out, indent=1))


def summary(a):
    runs = collections.defaultdict(list)
    for path in sorted(pathlib.Path(a.dir).glob("**/runs*.jsonl")):
        for line in path.read_text().splitlines():
            r = json.loads(line)
            runs[(r["experiment"], r["case"], r["target"])].append(r)
    print("| experiment | case | target | n | success | median metric | mean metric | converged | mean s | mean policy-iteration s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (exp, case, target), rs in sorted(runs.items()):
        n = len(rs)
        success = sum(bool(r["success"]) for r in rs)
        metrics = [r["metric"] for r in rs]
        converged = sum(bool(r["converged"]) for r in rs)
        seconds = statistics.mean(r["seconds"] for r in rs)
        pi = statistics.mean(r["policy_iteration_seconds"] for r in rs)
        print(f"| {exp} | {case} | {target} | {n} | {success}/{n} | {statistics.median(metrics):.4f} | "
              f"{statistics.mean(metrics):.4f} | {converged}/{n} | {seconds:.2f} | {pi:.3f} |")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("config")
    c.add_argument("out")
    c.add_argument("--seeds", type=int, default=100)
    c.add_argument("--runs", type=int, default=20)
    c.add_argument("--rounds", type=int, default=12)
    c.add_argument("--benchmarks", default="mountain-car")
    c.add_argument("--targets", default="single,fleet")
    s = sub.add_parser("summary")
    s.add_argument("dir")
    a = p.parse_args()
    {"config": config, "summary": summary}[a.command](a)


if __name__ == "__main__":
    sys.exit(main())

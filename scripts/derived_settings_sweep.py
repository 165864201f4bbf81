#!/usr/bin/env python3
"""Sweep of the rule that derives the stable planner's settings (fwpi::DerivationRule) on the
built-in benchmarks, beside the hand-tuned stable planner, on seeds other than the reported ones.

    python3 scripts/derived_settings_sweep.py config OUT.json [--seeds 100 --runs 20]
        [--rules 400:1:1,625:1:1] [--benchmarks mountain-car,cart-pole,wind-farm]
        [--targets oracle,single,fleet] [--tuned]
    cargo xtask reproduce --config OUT.json --out DIR --jobs 2
    python3 scripts/derived_settings_sweep.py summary DIR

A rule is support_points:lengthscale_spacings:hold_spacings[:value_noise]. --tuned adds the stable planner's
own settings on the same seeds (experiment names ending in "-tuned"). The benchmarks' configs come
from `cargo xtask reproduce --print-config` (built first with `cargo build --release -p xtask`).
"""
import argparse
import collections
import json
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def stable_benchmarks(names):
    args = [str(ROOT / "target/release/xtask"), "reproduce", "--planner", "stable", "--print-config"]
    for n in names:
        args += ["--experiment", f"{n}-stable"]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    return {e["name"].removesuffix("-stable"): e for e in json.loads(out)}


def config(a):
    names = a.benchmarks.split(",")
    experiments = stable_benchmarks(names)
    targets = a.targets.split(",")
    out = []
    for name in names:
        base = experiments[name]
        variants = []
        if a.tuned:
            variants.append(("tuned", None))
        for rule in filter(None, a.rules.split(",")):
            points, spacings, hold, *noise = rule.split(":")
            r = {"support_points": int(points), "lengthscale_spacings": float(spacings),
                 "hold_spacings": float(hold)}
            if noise:
                r["value_noise"] = float(noise[0])
            variants.append((f"derived-{rule.replace(':', '-')}", r))
        for label, rule in variants:
            e = json.loads(json.dumps(base))
            e["name"] = f"{name}-{label}"
            e["targets"] = targets
            e["runs"] = a.runs
            e["first_seed"] = a.seeds
            for case in e["cases"]:
                if rule is not None:
                    case["benchmark"]["derived"] = rule
            out.append(e)
    pathlib.Path(a.out).write_text(json.dumps(out, indent=1))


def summary(a):
    runs = collections.defaultdict(list)
    for path in sorted(pathlib.Path(a.dir).glob("**/runs*.jsonl")):
        for line in path.read_text().splitlines():
            r = json.loads(line)
            runs[(r["experiment"], r["case"], r["target"])].append(r)
    print("| experiment | case | target | n | success | median metric | converged | negative values | mean s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (exp, case, target), rs in sorted(runs.items()):
        n = len(rs)
        success = sum(bool(r["success"]) for r in rs)
        metric = statistics.median(r["metric"] for r in rs)
        converged = sum(bool(r["converged"]) for r in rs)
        negative = sum(bool(r["negative_values"]) for r in rs)
        seconds = statistics.mean(r["seconds"] for r in rs)
        print(f"| {exp} | {case} | {target} | {n} | {success}/{n} | {metric:.4f} | {converged}/{n} | "
              f"{negative}/{n} | {seconds:.2f} |")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("config")
    c.add_argument("out")
    c.add_argument("--seeds", type=int, default=100)
    c.add_argument("--runs", type=int, default=20)
    c.add_argument("--rules", default="400:1:1")
    c.add_argument("--benchmarks", default="mountain-car,cart-pole,wind-farm")
    c.add_argument("--targets", default="oracle,single,fleet")
    c.add_argument("--tuned", action="store_true")
    s = sub.add_parser("summary")
    s.add_argument("dir")
    a = p.parse_args()
    {"config": config, "summary": summary}[a.command](a)


if __name__ == "__main__":
    sys.exit(main())

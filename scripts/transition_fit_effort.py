#!/usr/bin/env python3
"""Measure what capping the transition fits' L-BFGS effort would cost and save.

The fleet target's transition fits are most of a fleet run's time (docs/results.md, "Where a
run's time goes"), and fewer optimiser iterations is the lever that changes the records. This
script puts numbers beside that decision without touching the defaults: it takes the built-in
experiments (``cargo xtask reproduce --print-config``), keeps the fleet target only, moves them
to seeds the report does not use (``--first-seed``, default 100), and runs them once as they are
and once per variant of the transition model's optimiser settings (``--variant
NAME:max_iters=200`` etc., repeatable; fields of ``fwpi::OptimiserConfig``). Then it prints, per
experiment, the successes, how many runs kept their outcome, the median metric and the mean fit
and run seconds beside the unchanged settings.

Every run is seeded, so the outcomes are exact; the seconds are wall seconds of runs sharing the
machine (two at a time on two cores) and move by ±20%.

    python3 scripts/transition_fit_effort.py --out /tmp/effort \\
        --variant iters200:max_iters=200 --variant tol:grad_tol=1e-3,cost_tol=1e-5
"""

import argparse
import copy
import json
import pathlib
import statistics
import subprocess
import sys

EXPERIMENTS = ["mountain-car", "cart-pole", "wind-farm"]


def parse_variant(text):
    name, _, settings = text.partition(":")
    if not name or not settings:
        raise argparse.ArgumentTypeError(f"expected NAME:field=value,..., got {text!r}")
    changes = {}
    for item in settings.split(","):
        field, _, value = item.partition("=")
        if not value:
            raise argparse.ArgumentTypeError(f"expected field=value in {text!r}, got {item!r}")
        changes[field] = int(value) if field in ("max_iters", "memory") else float(value)
    return name, changes


def xtask(args):
    return subprocess.run(["cargo", "xtask", *args], check=True, capture_output=True, text=True)


def load(directory):
    records = {}
    for path in directory.glob("*/runs*.jsonl"):
        for line in path.read_text().splitlines():
            r = json.loads(line)
            records[(r["experiment"], r["seed"])] = r
    return records


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=pathlib.Path, required=True, help="where the studies go")
    p.add_argument("--variant", type=parse_variant, action="append", required=True)
    p.add_argument("--first-seed", type=int, default=100)
    p.add_argument("--runs", type=int, default=50)
    args = p.parse_args()

    selected = [a for e in EXPERIMENTS for a in ("--experiment", e)]
    experiments = json.loads(xtask(["reproduce", "--print-config", *selected]).stdout)
    args.out.mkdir(parents=True, exist_ok=True)
    studies = [("unchanged", {})] + args.variant
    for name, changes in studies:
        config = []
        for e in experiments:
            e = copy.deepcopy(e)
            e["targets"], e["first_seed"], e["runs"] = ["fleet"], args.first_seed, args.runs
            for case in e["cases"]:
                optimiser = case["benchmark"]["learn"]["model"]["optimiser"]
                unknown = set(changes) - set(optimiser)
                if unknown:
                    sys.exit(f"{name}: no optimiser setting {sorted(unknown)}")
                optimiser.update(changes)
            config.append(e)
        path = args.out / f"{name}.json"
        path.write_text(json.dumps(config, indent=1))
        print(f"running {name} {changes or ''}", file=sys.stderr)
        xtask(["reproduce", "--config", str(path), "--out", str(args.out / name), "--quiet"])

    base = load(args.out / "unchanged")
    for name, changes in studies[1:]:
        other = load(args.out / name)
        print(f"\n{name} {changes}")
        print("| experiment | successes | same outcome | median metric | fit s | run s |")
        print("|---|---|---|---|---|---|")
        for e in sorted({k[0] for k in base}):
            keys = sorted(k for k in base if k[0] == e and k in other)
            a, b = [base[k] for k in keys], [other[k] for k in keys]
            wins = lambda rs: sum(bool(r["success"]) for r in rs)
            same = sum(x["success"] == y["success"] for x, y in zip(a, b))
            med = lambda rs: statistics.median(r["metric"] for r in rs)
            mean = lambda rs, f: statistics.mean(r[f] for r in rs)
            print(
                f"| {e} | {wins(a)} → {wins(b)} of {len(keys)} | {same} | "
                f"{med(a):.4g} → {med(b):.4g} | "
                f"{mean(a, 'fit_seconds'):.3f} → {mean(b, 'fit_seconds'):.3f} | "
                f"{mean(a, 'seconds'):.3f} → {mean(b, 'seconds'):.3f} |"
            )


if __name__ == "__main__":
    main()

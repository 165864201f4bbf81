#!/usr/bin/env python3
"""Measure what capping the transition fits' L-BFGS effort would cost and save.

The fleet target's transition fits are most of a fleet run's time (docs/results.md, "Where a
run's time goes"), and fewer optimiser iterations is the lever that changes the records. This
script puts numbers beside that decision without touching the defaults: it takes built-in
experiments (``cargo xtask reproduce --print-config``; ``--experiment NAME``, repeatable, default
the paper's three flat ones), keeps the fleet target only (``--targets all`` keeps every target
type of the experiment, ``--targets fleet,icm`` a list), moves them to seeds the report does not use (``--first-seed``, default
100), and runs them once as they are and once per variant (``--variant NAME:max_iters=200`` etc.,
repeatable). A variant's settings are fields of the transition model's ``fwpi::OptimiserConfig``
(``max_iters``, ``memory``, ``grad_tol``, ``cost_tol``) or dotted paths into the benchmark's JSON
(``learn.model.restarts=2``). Then it prints, per experiment, level and target type, the
successes, how many runs kept their outcome, the median metric and the mean fit and run seconds
beside the unchanged settings, and lists the seeds whose outcome changed.

Every run is seeded, so the outcomes are exact; the seconds are wall seconds of runs sharing the
machine (two at a time on two cores) and move by ±20%. A study whose directory exists is resumed
(`cargo xtask reproduce` skips the runs it holds), so a second call with more variants reruns
only the new ones.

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
OPTIMISER_FIELDS = ("max_iters", "memory", "grad_tol", "cost_tol")


def parse_variant(text):
    name, _, settings = text.partition(":")
    if not name or not settings:
        raise argparse.ArgumentTypeError(f"expected NAME:field=value,..., got {text!r}")
    changes = {}
    for item in settings.split(","):
        field, _, value = item.partition("=")
        if not value:
            raise argparse.ArgumentTypeError(f"expected field=value in {text!r}, got {item!r}")
        changes[field] = json.loads(value)
    return name, changes


def apply(benchmark, field, value):
    """Sets an optimiser field, or the value at a dotted path of the benchmark's JSON."""
    if field in OPTIMISER_FIELDS:
        path = ["learn", "model", "optimiser", field]
    else:
        path = field.split(".")
    node = benchmark
    for part in path[:-1]:
        if not isinstance(node, dict) or part not in node:
            sys.exit(f"no setting {field!r} in the benchmark (stopped at {part!r})")
        node = node[part]
    if not isinstance(node, dict) or path[-1] not in node:
        sys.exit(f"no setting {field!r} in the benchmark")
    node[path[-1]] = value


XTASK = ["cargo", "xtask"]


def xtask(args):
    done = subprocess.run([*XTASK, *args], capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"cargo xtask {' '.join(args)} failed:\n{done.stderr}")
    return done


def outcome(record):
    """Success where the benchmark has a criterion; else the metric to four digits (the wind
    farm's final power in MW, higher is better)."""
    if record["success"] is not None:
        return record["success"]
    return round(record["metric"], 4)


def load(directory):
    records = {}
    for path in directory.glob("*/runs*.jsonl"):
        for line in path.read_text().splitlines():
            r = json.loads(line)
            key = (r["experiment"], r["benchmark"], r["level"] or 0.0, r["target"], r["seed"])
            records[key] = r
    return records


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=pathlib.Path, required=True, help="where the studies go")
    p.add_argument("--variant", type=parse_variant, action="append", required=True)
    p.add_argument("--first-seed", type=int, default=100)
    p.add_argument("--runs", type=int, default=50)
    p.add_argument("--experiment", action="append", help="default: " + ", ".join(EXPERIMENTS))
    p.add_argument(
        "--targets", default="fleet", help="target types, comma-separated (default fleet), or all"
    )
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument(
        "--xtask",
        help="a built xtask binary to run instead of `cargo xtask` (e.g. one built at another "
        "commit, so that the sources can change while the studies run)",
    )
    args = p.parse_args()
    if args.xtask:
        XTASK[:] = [args.xtask]

    selected = [a for e in (args.experiment or EXPERIMENTS) for a in ("--experiment", e)]
    experiments = json.loads(xtask(["reproduce", "--print-config", *selected]).stdout)
    args.out.mkdir(parents=True, exist_ok=True)
    studies = [("unchanged", {})] + args.variant
    for name, changes in studies:
        config = []
        for e in experiments:
            e = copy.deepcopy(e)
            if args.targets != "all":
                wanted = args.targets.split(",")
                e["targets"] = [t for t in e["targets"] if t in wanted]
                if not e["targets"]:
                    continue
            e["first_seed"], e["runs"] = args.first_seed, args.runs
            for case in e["cases"]:
                for field, value in changes.items():
                    apply(case["benchmark"], field, value)
            config.append(e)
        path = args.out / f"{name}.json"
        path.write_text(json.dumps(config, indent=1))
        print(f"running {name} {changes or ''}", file=sys.stderr)
        xtask([
            "reproduce", "--config", str(path), "--out", str(args.out / name), "--quiet",
            "--jobs", str(args.jobs),
        ])

    base = load(args.out / "unchanged")
    for name, changes in studies[1:]:
        other = load(args.out / name)
        print(f"\n{name} {changes}")
        print(
            "| experiment | benchmark | level | target | successes | same outcome "
            "| median metric | fit s | run s |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        changed = []
        for group in sorted({k[:4] for k in base}):
            keys = sorted(k for k in base if k[:4] == group and k in other)
            if not keys:
                continue
            a, b = [base[k] for k in keys], [other[k] for k in keys]
            wins = lambda rs: sum(bool(r["success"]) for r in rs)
            same = sum(outcome(x) == outcome(y) for x, y in zip(a, b))
            changed += [
                f"{k[0]} {k[1]} {k[2] or ''} {k[3]} seed {k[4]}: {outcome(x)} → {outcome(y)}"
                for k, x, y in zip(keys, a, b)
                if outcome(x) != outcome(y)
            ]
            med = lambda rs: statistics.median(r["metric"] for r in rs)
            mean = lambda rs, f: statistics.mean(r[f] for r in rs)
            print(
                f"| {group[0]} | {group[1]} | {group[2] or '—'} | {group[3]} | "
                f"{wins(a)} → {wins(b)} of {len(keys)} | {same} | "
                f"{med(a):.4g} → {med(b):.4g} | "
                f"{mean(a, 'fit_seconds'):.3f} → {mean(b, 'fit_seconds'):.3f} | "
                f"{mean(a, 'seconds'):.3f} → {mean(b, 'seconds'):.3f} |"
            )
        print("\noutcomes changed:" if changed else "\nno outcome changed")
        for line in changed:
            print("  " + line)


if __name__ == "__main__":
    main()

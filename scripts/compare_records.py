#!/usr/bin/env python3
"""Compares the run records of two study directories, timings and hashes aside.

    scripts/compare_records.py BEFORE_DIR AFTER_DIR [--tolerance REL]

Records are matched by (experiment, planner, benchmark, target, seed, level); fields that measure time
(`seconds`, `fit_seconds`, `policy_iteration_seconds`) or name the code (`config`,
`computation`, `computed_by`) are ignored, and so are fields that only one side has (a newer
record format). Prints, per experiment, how many records are bit-identical, and for the others
the fields that differ with the largest relative difference; with --tolerance, differences
below it count as equal (reported separately). Exit status 1 when a record differs beyond the
tolerance or is missing on one side.
"""

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

IGNORED = {"seconds", "fit_seconds", "policy_iteration_seconds", "config", "computation",
           "computed_by", "case"}


def records(directory: Path) -> dict:
    out = {}
    for path in sorted(directory.glob("*/runs*.jsonl")):
        for line in path.read_text().splitlines():
            if not line.strip():
                continue
            r = json.loads(line)
            # Not the case index: records written before it existed have none, and the
            # benchmark tells the cases of the built-in experiments apart.
            key = (r["experiment"], r.get("planner"), r["benchmark"], r["target"], r["seed"],
                   json.dumps(r.get("level")))
            if key in out:
                raise SystemExit(f"{path}: two records of {key} (two cases of one benchmark "
                                 "and level): compare such studies by case")
            out[key] = r
    return out


def relative(a, b) -> float:
    """The largest relative difference between two JSON values (inf when not comparable)."""
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float, list)):
        return 0.0 if a == b else math.inf
    if isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            return math.inf
        return max((relative(x, y) for x, y in zip(a, b)), default=0.0)
    if not isinstance(b, (int, float)):
        return math.inf
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--tolerance", type=float, default=0.0)
    args = parser.parse_args()
    before, after = records(args.before), records(args.after)
    bad = False
    missing = sorted(set(before) ^ set(after))
    for key in missing:
        side = "before" if key in before else "after"
        print(f"only {side}: {key}")
        bad = True
    counts = defaultdict(lambda: [0, 0, 0])  # identical, within tolerance, different
    fields = defaultdict(float)
    for key in sorted(set(before) & set(after)):
        a, b = before[key], after[key]
        shared = (set(a) & set(b)) - IGNORED
        diffs = {f: relative(a[f], b[f]) for f in shared if a[f] != b[f]}
        experiment = key[0]
        if not diffs:
            counts[experiment][0] += 1
        elif max(diffs.values()) <= args.tolerance:
            counts[experiment][1] += 1
        else:
            counts[experiment][2] += 1
            bad = True
        for f, d in diffs.items():
            fields[(experiment, f)] = max(fields[(experiment, f)], d)
    total = [sum(c[i] for c in counts.values()) for i in range(3)]
    print(f"{'experiment':<28} {'identical':>9} {'within tol':>10} {'different':>9}")
    for experiment, (same, close, other) in sorted(counts.items()):
        print(f"{experiment:<28} {same:>9} {close:>10} {other:>9}")
    print(f"{'all':<28} {total[0]:>9} {total[1]:>10} {total[2]:>9}")
    for (experiment, f), d in sorted(fields.items()):
        print(f"  {experiment}: {f} differs (largest relative difference {d:.3g})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

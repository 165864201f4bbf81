#!/usr/bin/env python3
"""A subset of the long-logs-stable experiment as a `cargo xtask reproduce --config` file.

The whole experiment (docs/experiments.md §18) includes 10⁵ transitions per source, whose fleet
fits take minutes per output dimension; docs/results.md ("Sources with long logs") ran these
subsets instead:

    xtask reproduce --experiment long-logs-stable --print-config > full.json
    scripts/long_logs_subset.py full.json mountain-car --sources 100,1000,10000 \
        --first-seed 0 --runs 3 > mc.json
    xtask reproduce --config mc.json --out results-long-logs --jobs 2

Options keep the cases of one benchmark and the given source counts (the cases' levels), the
target types given (default: all of the experiment's) and the seeds first_seed … first_seed +
runs − 1.
"""

import argparse
import json
import sys


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", help="the --print-config output of long-logs-stable")
    parser.add_argument("benchmark", help="mountain-car or cart-pole")
    parser.add_argument("--sources", default="100,1000,10000",
                        help="source counts to keep, comma-separated")
    parser.add_argument("--targets", default=None, help="target types to keep, comma-separated")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()

    with open(args.config) as f:
        experiments = json.load(f)
    if len(experiments) != 1:
        sys.exit(f"expected one experiment, found {len(experiments)}")
    experiment = experiments[0]
    sources = {float(s) for s in args.sources.split(",")}
    experiment["cases"] = [
        c for c in experiment["cases"]
        if c["benchmark"]["name"] == args.benchmark and c["level"] in sources
    ]
    if not experiment["cases"]:
        sys.exit(f"no case of {args.benchmark} with sources {sorted(sources)}")
    if args.targets:
        keep = args.targets.split(",")
        experiment["targets"] = [t for t in experiment["targets"] if t in keep]
    experiment["first_seed"] = args.first_seed
    experiment["runs"] = args.runs
    json.dump(experiments, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()

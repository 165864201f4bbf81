#!/usr/bin/env bash
# The sweep behind the choice of sources for fleets of many similar members (docs/results.md,
# "Every member its own target"): `cargo xtask bench fleet-wide` on seeds other than the
# reported one (seed 0), every source choice side by side.
# Usage: scripts/fleet_wide_sweep.sh [SEEDS...]   (default: 1 2); output under results/sweep-fleet-wide/
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --quiet --release -p xtask
for seed in "${@:-1 2}"; do
    for s in $seed; do
        target/release/xtask bench fleet-wide --members 100 --samples 20 --seed "$s" \
            --sources all,nearest-1,nearest-2,nearest-5,nearest-10 \
            --out "results/sweep-fleet-wide/seed-$s"
    done
done

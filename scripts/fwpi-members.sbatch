#!/usr/bin/env bash
# Every member of a fleet its own target, one member per task of a Slurm job array (see
# docs/cluster.md, "Every member its own target").
#
#   cargo build --release -p fwpi-cli
#   n=$(tail -n +2 fleet.csv | cut -d, -f1 | awk '!seen[$0]++' | wc -l)
#   FWPI_DATA=fleet.csv FWPI_SPEC=spec.json sbatch --array=0-$((n - 1)) scripts/fwpi-members.sbatch
#
# Task i learns for the i-th member in the order of first appearance in the data file (the
# order `fwpi learn --target all` uses) and writes FWPI_OUT/MEMBER.json; each agent is the one
# `fwpi learn --target MEMBER` learns. The member column must be the first and hold plain names
# (no quotes, no commas). Environment (sbatch passes the submitting shell's environment on):
#   FWPI_DATA    the fleet's CSV file, on a file system every node sees (required)
#   FWPI_SPEC    the problem spec (required)
#   FWPI_OUT     the agents' directory (default: agents; made if missing)
#   FWPI_BIN     the fwpi binary (default: target/release/fwpi in the submit directory)
#   FWPI_ARGS    further `fwpi learn` options, e.g. "--target-type single --seed 3"
#SBATCH --job-name=fwpi-members
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-fwpi-members-%A_%a.out
set -euo pipefail

bin=${FWPI_BIN:-${SLURM_SUBMIT_DIR:-.}/target/release/fwpi}
data=${FWPI_DATA:?set FWPI_DATA to the fleet CSV}
spec=${FWPI_SPEC:?set FWPI_SPEC to the problem spec}
out=${FWPI_OUT:-agents}
task=${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array=0-N}
member=$(tail -n +2 "$data" | cut -d, -f1 | awk '!seen[$0]++' | sed -n "$((task + 1))p")
if [[ -z $member ]]; then
    echo "task $task: the data have fewer members than tasks" >&2
    exit 1
fi
mkdir -p "$out"
# shellcheck disable=SC2086 # FWPI_ARGS is a list of options
"$bin" learn --data "$data" --spec "$spec" --target "$member" --out "$out/$member.json" ${FWPI_ARGS:-}

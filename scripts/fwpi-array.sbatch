#!/usr/bin/env bash
# One shard of an fwpi study per task of a Slurm job array (see docs/cluster.md).
#
#   cargo build --release -p xtask
#   jid=$(sbatch --parsable --array=0-3 scripts/fwpi-array.sbatch)
#   sbatch --dependency=afterok:${jid%%;*} scripts/fwpi-merge.sbatch
#
# Arguments after the script name are `cargo xtask reproduce` options that select the study
# (--quick, --experiment, --planner, --runs, --config); every task of the array must get the
# same ones, or the shards do not add up to one study. Environment (sbatch passes the submitting
# shell's environment on):
#   FWPI_OUT     results directory on a file system every node sees (default: results)
#   FWPI_XTASK   the xtask binary (default: target/release/xtask in the submit directory); the
#                binary rather than `cargo xtask` so that the nodes do not each build, or queue
#                on the lock of one shared target directory
#   FWPI_SHARDS  N, the number of shards (default: the array's task count); set it when
#                resubmitting only some tasks, whose array is then smaller than N
# Task numbers must run from 0: --array=0-(N-1).
#SBATCH --job-name=fwpi
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-fwpi-%A_%a.out
set -euo pipefail

xtask=${FWPI_XTASK:-${SLURM_SUBMIT_DIR:-.}/target/release/xtask}
out=${FWPI_OUT:-results}
shards=${FWPI_SHARDS:-${SLURM_ARRAY_TASK_COUNT:?not an array task: submit with sbatch --array=0-N}}
# Task numbers other than 0..count−1 mean an array of some tasks only (a resubmission): the
# task count is then not the study's N, and guessing would deal the runs out anew.
if [[ -z ${FWPI_SHARDS:-} && (${SLURM_ARRAY_TASK_MIN:-0} != 0 ||
    ${SLURM_ARRAY_TASK_MAX:-0} != $((SLURM_ARRAY_TASK_COUNT - 1))) ]]; then
    echo "fwpi: array tasks ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX} are not 0-$((SLURM_ARRAY_TASK_COUNT - 1)):" \
        "when resubmitting some tasks, set FWPI_SHARDS to the number of shards of the study" >&2
    exit 2
fi

echo "fwpi shard $SLURM_ARRAY_TASK_ID/$shards on $(hostname), ${SLURM_CPUS_PER_TASK:-1} CPUs" >&2
exec "$xtask" reproduce "$@" --out "$out" --shard "$SLURM_ARRAY_TASK_ID/$shards" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}"

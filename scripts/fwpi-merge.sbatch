#!/usr/bin/env bash
# The merge job of an fwpi job array (see docs/cluster.md): `cargo xtask report` over the
# shards' runs files, submitted to start once every array task has succeeded:
#
#   sbatch --dependency=afterok:<array job id> scripts/fwpi-merge.sbatch
#
# Arguments are passed to `report` (e.g. --no-value-contours). FWPI_OUT and FWPI_XTASK as in
# fwpi-array.sbatch; FWPI_OUT must name the same directory.
#SBATCH --job-name=fwpi-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-fwpi-merge-%j.out
set -euo pipefail

xtask=${FWPI_XTASK:-${SLURM_SUBMIT_DIR:-.}/target/release/xtask}
out=${FWPI_OUT:-results}

exec "$xtask" report --out "$out" "$@"

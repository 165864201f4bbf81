#!/usr/bin/env bash
# Where a fit becomes sparse (fwpi::ModelConfig::SPARSE_ABOVE): `fwpi fit` of the built-in
# mountain-car fleet, exact against 500 inducing inputs (fwpi::Approximation::LONG_LOGS), with
# the spec's settings (noise held at 1e-8, GPy's 1,000 L-BFGS iterations), at growing source
# logs; the target has a tenth of a source's transitions. Prints wall seconds, peak memory and
# each output's log likelihood (the exact one, or the sparse bound).
#
#   scripts/sparse_threshold_sweep.sh [FWPI_BINARY] [OUT_DIR] [SOURCE_COUNTS...]
#
# Run it on an idle machine: the two fits of a size run one after the other.
set -euo pipefail
fwpi=${1:-target/release/fwpi}
out=${2:-results/sparse-threshold}
sizes=("${@:3}")
[ ${#sizes[@]} -eq 0 ] && sizes=(500 1000 1500 2000)
mkdir -p "$out"
"$fwpi" spec mountain-car > "$out/spec.json"
printf 'target,source,fit,seconds,peak_mb,log_likelihoods\n' > "$out/summary.csv"
for s in "${sizes[@]}"; do
  t=$((s / 10))
  data="$out/data-$s.csv"
  "$fwpi" simulate mountain-car --samples "$t,$s,$s" --seed 1 --out "$data"
  for fit in exact sparse; do
    args=()
    [ "$fit" = sparse ] && args=(--inducing 500) || args=(--exact)
    log="$out/fit-$s-$fit"
    /usr/bin/time -f '%e %M' -o "$log.time" \
      "$fwpi" fit --data "$data" --spec "$out/spec.json" --target target "${args[@]}" \
      > "$log.txt" 2> "$log.err"
    read -r seconds kb < "$log.time"
    lls=$(grep 'log likelihood' "$log.txt" | awk '{print $3}' | paste -sd ' ')
    printf '%s,%s,%s,%s,%s,%s\n' "$t" "$s" "$fit" "$seconds" "$((kb / 1000))" "$lls" \
      | tee -a "$out/summary.csv"
  done
done

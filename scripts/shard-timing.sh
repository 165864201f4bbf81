#!/usr/bin/env bash
# How a study's wall time divides over shards (the measurements of docs/cluster.md): the study
# is run as 1, 2, 4, … shards one after the other on this machine, each shard with all of its
# cores, as if each were a node of its own, and every shard's wall and CPU time, longest run and
# peak memory (resident set) are printed.
#
#   scripts/shard-timing.sh [DIR] [SHARD COUNTS…] [-- reproduce options]
#   scripts/shard-timing.sh target/shard-timing 1 2 4 -- --quick      (the default)
#
# With N nodes the array takes about as long as its slowest shard; the table shows that and how
# far the shards are from an even split (total / N).
set -euo pipefail
cd "$(dirname "$0")/.."

dir=${1:-target/shard-timing}
shift || true
counts=()
while [[ $# -gt 0 && $1 != -- ]]; do
    counts+=("$1")
    shift
done
[[ ${1:-} == -- ]] && shift
study=("$@")
[[ ${#counts[@]} -gt 0 ]] || counts=(1 2 4)
[[ ${#study[@]} -gt 0 ]] || study=(--quick)

cargo build --release -p xtask --quiet
xtask=target/release/xtask
jobs=$(nproc)
rm -rf "$dir"
mkdir -p "$dir"

printf '%-7s %-6s %5s %9s %9s %9s %9s\n' shards shard runs "wall s" "CPU s" "max run s" "RSS MB"
for n in "${counts[@]}"; do
    out=$dir/$n-shards
    for ((i = 0; i < n; i++)); do
        /usr/bin/time -f '%e %U %S %M' -o "$dir/time" \
            "$xtask" reproduce "${study[@]}" --quiet --out "$out" --shard "$i/$n" --jobs "$jobs" \
            2>"$dir/shard-$n-$i.log"
        read -r wall user sys rss <"$dir/time"
        # The shard's own records: how many, and its longest run (the floor of its wall time).
        stats=$(cat "$out"/*/runs.shard-"$i"-of-"$n".jsonl |
            jq -s '"\(length) \(map(.seconds) | max)"' -r)
        read -r runs longest <<<"$stats"
        printf '%-7s %-6s %5s %9.1f %9.1f %9.1f %9.0f\n' "$n" "$i" "$runs" "$wall" \
            "$(awk "BEGIN { print $user + $sys }")" "$longest" "$((rss / 1024))"
    done
done
echo "load average during the measurement: $(cut -d' ' -f1-3 /proc/loadavg)"

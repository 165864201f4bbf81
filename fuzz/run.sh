#!/usr/bin/env bash
# Fuzz one target for a while: fuzz/run.sh TARGET [SECONDS]   (docs/fuzzing.md)
# Findings land in fuzz/out/TARGET/default/crashes (and hangs); replay one with
#   fuzz/target/release/TARGET < FILE
set -euo pipefail
cd "$(dirname "$0")"
target="$1"
seconds="${2:-600}"
mkdir -p out
cargo afl build --release --bin "$target"
AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_NO_UI=1 \
    cargo afl fuzz -i "seeds/$target" -o "out/$target" -V "$seconds" -t 2000 \
    "target/release/$target"

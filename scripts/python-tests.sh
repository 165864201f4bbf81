#!/usr/bin/env bash
# The Python package's tests: a virtual environment with maturin, numpy, gymnasium and pytest
# from the package registry, the extension built into it, then pytest against the Rust binaries.
# Usage: scripts/python-tests.sh [VENV_DIR]   (default .venv-ci; python3 must be 3.9 or newer)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-.venv-ci}"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
venv="$(cd "$venv" && pwd)"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "maturin>=1.9,<2" numpy gymnasium pytest

# The binaries the tests compare against (the dev profile is optimised in this workspace).
cargo build --quiet -p fwpi-cli -p xtask

# maturin develop installs the extension into the active virtual environment.
(
    cd crates/fwpi-py
    VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --quiet
)

FWPI_BIN="$PWD/target/debug/fwpi" XTASK_BIN="$PWD/target/debug/xtask" \
    "$venv/bin/python" -m pytest crates/fwpi-py/tests crates/fwpi-py/python/fwpi/__init__.py \
    --doctest-modules -q

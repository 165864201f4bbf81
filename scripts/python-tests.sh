#!/usr/bin/env bash
# The Python package's tests: a virtual environment with numpy, gymnasium, FLORIS, pytest and
# hypothesis from the package registry, the extension built into the package's source tree, then
# pytest against the Rust binaries.
# Usage: scripts/python-tests.sh [VENV_DIR]   (default .venv-ci; python3 must be 3.9 or newer)
#
# The extension, `fwpi` and `xtask` are built by one cargo invocation that selects the whole
# workspace with its test targets, so that every dependency is resolved with the same features as
# `cargo test --workspace` and nothing it built is compiled again (`maturin develop`, which
# selects the Python package alone, would rebuild the dependency graph under other features).
# What maturin adds for a development install is done here: the extension is built for the
# virtual environment's interpreter and not linked to libpython (PYO3_PYTHON,
# PYO3_BUILD_EXTENSION_MODULE), copied next to the package's Python sources under the name the
# interpreter imports, and the sources are put on the path.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-.venv-ci}"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
venv="$(cd "$venv" && pwd)"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet numpy gymnasium "floris>=4.7,<5" pytest hypothesis mypy

PYO3_PYTHON="$venv/bin/python" PYO3_BUILD_EXTENSION_MODULE=1 \
    cargo build --quiet --workspace --lib --bins --tests
# The extension is built against the stable ABI (abi3): `.abi3.so` is the name a wheel gives it
# and every CPython ≥ 3.9 imports.
package="$PWD/crates/fwpi-py/python"
rm -f "$package"/fwpi/_fwpi.*.so
cp target/debug/lib_fwpi.so "$package/fwpi/_fwpi.abi3.so"

# The stub of the extension (python/fwpi/_fwpi.pyi): stubtest compares every class, function,
# signature and default with the built extension, and mypy --strict checks the package's
# __init__.py and a typed use of the package (tests/typed_example.py; pytest runs it too)
# against it. About 10 s.
# mypy's caches go under target/ (stubtest writes .mypy_cache in its working directory).
(cd target && MYPYPATH="$package" PYTHONPATH="$package" "$venv/bin/python" -m mypy.stubtest fwpi._fwpi)
MYPYPATH="$package" "$venv/bin/python" -m mypy --strict --follow-imports=silent \
    --cache-dir "$PWD/target/mypy-cache" "$package/fwpi/__init__.py" \
    crates/fwpi-py/tests/typed_example.py

PYTHONPATH="$package${PYTHONPATH:+:$PYTHONPATH}" \
    FWPI_BIN="$PWD/target/debug/fwpi" XTASK_BIN="$PWD/target/debug/xtask" \
    "$venv/bin/python" -m pytest crates/fwpi-py/tests crates/fwpi-py/python/fwpi/__init__.py \
    --doctest-modules -q

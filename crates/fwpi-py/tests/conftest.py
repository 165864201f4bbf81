"""Shared fixtures: the repository's files and the Rust binaries the tests compare against."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def _binary(env_var: str, name: str) -> Path:
    if os.environ.get(env_var):
        return Path(os.environ[env_var])
    for profile in ("debug", "release"):
        path = REPO / "target" / profile / name
        if path.is_file():
            return path
    pytest.skip(f"{name} is not built (cargo build -p {'fwpi-cli' if name == 'fwpi' else name}) "
                f"and {env_var} is not set")


@pytest.fixture(scope="session")
def fwpi_bin() -> Path:
    """The `fwpi` command line (FWPI_BIN, or target/{debug,release}/fwpi)."""
    return _binary("FWPI_BIN", "fwpi")


@pytest.fixture(scope="session")
def xtask_bin() -> Path:
    """xtask, for `gp eval|fit` (XTASK_BIN, or target/{debug,release}/xtask)."""
    return _binary("XTASK_BIN", "xtask")


@pytest.fixture(scope="session")
def gpy_fixture() -> dict:
    """GPy's numbers for a three-member fleet (20/100/100 samples, three inputs)."""
    with open(REPO / "crates/fleet-coreg/tests/data/gpy_fleet_m3.json") as f:
        return json.load(f)


@pytest.fixture(scope="session")
def shipped_csv() -> Path:
    return REPO / "examples/data/mountain-car-fleet.csv"


def run(cmd, **kwargs) -> str:
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kwargs)
    assert out.returncode == 0, out.stderr
    return out.stdout

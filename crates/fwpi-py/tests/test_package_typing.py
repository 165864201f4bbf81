"""The package's face: its version, what each module exports, and the typed example that
`mypy --strict` checks (typed_example.py), which also runs and gives what its types say."""

import importlib
import re

import numpy as np
import pytest

import fwpi
import typed_example
from conftest import REPO


def test_the_version_is_the_crates():
    cargo = (REPO / "Cargo.toml").read_text()
    assert fwpi.__version__ == re.search(r'^version = "([^"]+)"', cargo, re.M).group(1)


@pytest.mark.parametrize("module, needs", [("fwpi", None), ("fwpi.gym", "gymnasium"),
                                           ("fwpi.floris", "floris")])
def test_every_module_exports_what_its_all_names(module, needs):
    if needs:
        pytest.importorskip(needs)
    m = importlib.import_module(module)
    assert m.__all__ and len(set(m.__all__)) == len(m.__all__)
    for name in m.__all__:
        assert hasattr(m, name), f"{module}.{name}"
    assert {"FleetGP", "Agent", "FwpiError", "SpecError", "learn", "__version__"} <= set(
        fwpi.__all__)


def test_the_typed_example_runs():
    mean, cov, total = typed_example.fit_and_predict()
    assert mean.dtype == np.float64 and mean.shape == (4,) and cov.shape == (4, 4)
    assert np.isfinite(total)
    assert typed_example.misspelt_field() == "learn.policy_iteration.gama"
    errno, message = typed_example.missing_agent()
    assert errno == 2 and "no-such-agent" in message
    assert typed_example.act_like_stable_baselines3() == (1,)
    assert typed_example.version().count(".") == 2

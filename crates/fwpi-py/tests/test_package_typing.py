"""The typed example that `mypy --strict` checks (typed_example.py) also runs and gives what
its types say."""

import numpy as np

import typed_example


def test_the_typed_example_runs():
    mean, cov, total = typed_example.fit_and_predict()
    assert mean.dtype == np.float64 and mean.shape == (4,) and cov.shape == (4, 4)
    assert np.isfinite(total)
    assert typed_example.misspelt_field() == "learn.policy_iteration.gama"
    errno, message = typed_example.missing_agent()
    assert errno == 2 and "no-such-agent" in message
    assert typed_example.act_like_stable_baselines3() == (1,)
    assert typed_example.version().count(".") == 2

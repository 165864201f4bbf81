"""Bad arguments, absurd sizes and broken files from Python: each a Python exception that names
its argument (never an abort of the interpreter, never pyo3's PanicException)."""

import json
import math
import os
import stat

import numpy as np
import pytest

import fwpi


def small_fleet():
    rng = np.random.default_rng(0)
    xs = [rng.uniform(0, 5, (n, 1)) for n in (6, 20)]
    ys = [np.sin(x[:, 0]) for x in xs]
    return xs, ys


@pytest.mark.parametrize("samples", [[10**12, 1, 1], [2**64 - 1, 1, 1]])
def test_sizes_that_cannot_be_allocated_raise(samples):
    with pytest.raises(ValueError, match="bytes"):
        fwpi.simulate("mountain-car", samples=samples)


def test_a_data_file_that_never_ends_raises():
    with pytest.raises(ValueError, match="longer than"):
        fwpi.learn("/dev/zero", fwpi.spec("mountain-car"), "target")


def test_a_support_grid_too_large_raises_before_the_work(shipped_csv):
    spec = fwpi.spec("mountain-car")
    spec["support"]["design"] = {"kind": "grid", "points_per_dim": [1000, 1000]}
    with pytest.raises(ValueError, match="bytes"):
        fwpi.learn(shipped_csv, spec, "target")


@pytest.mark.parametrize(
    "xs, ys, match",
    [
        (None, None, "xs"),
        ("abc", "def", "xs"),
        (42, [1.0], "xs"),
    ],
)
def test_fit_arguments_that_are_not_lists_name_themselves(xs, ys, match):
    with pytest.raises(TypeError, match=match):
        fwpi.FleetGP.fit(xs, ys)


def test_a_generator_of_arrays_is_a_list_of_arrays():
    xs, ys = small_fleet()
    gp = fwpi.FleetGP.fit((x for x in xs), (y for y in ys), model="single")
    assert gp.model == "single"


@pytest.mark.parametrize("name", ["target", "restarts", "seed"])
def test_negative_integers_name_their_argument(name):
    xs, ys = small_fleet()
    with pytest.raises(ValueError, match=f"^{name}: expected an integer"):
        fwpi.FleetGP.fit(xs, ys, **{name: -1})


def test_seeds_of_learn_and_simulate_name_themselves(shipped_csv):
    with pytest.raises(ValueError, match="^seed"):
        fwpi.learn(shipped_csv, fwpi.spec("mountain-car"), "target", seed=-1)
    with pytest.raises(ValueError, match=r"^samples\[1\]"):
        fwpi.simulate("mountain-car", samples=[3, -1, 3])
    with pytest.raises(TypeError, match="^samples"):
        fwpi.simulate("mountain-car", samples=5)


def test_nan_in_params_or_in_a_spec_names_where():
    xs, ys = small_fleet()
    with pytest.raises(ValueError, match="^params: every hyperparameter must be a finite"):
        fwpi.FleetGP.evaluate(xs, ys, {"lengthscales": [math.nan], "variance": 1.0}, 0.1,
                              model="single")
    spec = fwpi.spec("mountain-car")
    spec["state"][0]["low"] = math.nan
    with pytest.raises(ValueError, match=r"spec\['state'\]\[0\]\['low'\] is not a finite"):
        fwpi.learn({"target": ([[0.0, 0.0]], [[0.0]], [[0.0, 0.0]])}, spec, "target")


def test_a_huge_value_names_its_member_row_and_column():
    spec = fwpi.spec("mountain-car")
    states = np.zeros((5, 2))
    states[3, 1] = 1e308
    data = {"target": (states, np.zeros((5, 1)), np.zeros((5, 2)))}
    with pytest.raises(ValueError, match=r'"velocity".*transition 3: 1e308'):
        fwpi.learn(data, spec, "target")


def test_save_replaces_whole_files_and_refuses_devices(shipped_csv, tmp_path):
    spec = fwpi.spec("mountain-car")
    agent = fwpi.learn(shipped_csv, spec, "target")
    path = tmp_path / "agent.json"
    agent.save(str(path))
    first = path.read_text()
    agent.save(str(path))
    assert path.read_text() == first
    json.loads(first)
    assert [p.name for p in tmp_path.iterdir()] == ["agent.json"]
    with pytest.raises(ValueError, match="not a regular file"):
        agent.save("/dev/null")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    with pytest.raises(ValueError, match="does not exist"):
        agent.save(str(tmp_path / "no" / "such" / "agent.json"))


def test_an_agent_whose_values_would_overflow_is_refused(shipped_csv, tmp_path):
    agent = fwpi.learn(shipped_csv, fwpi.spec("mountain-car"), "target")
    path = tmp_path / "agent.json"
    agent.save(str(path))
    saved = json.loads(path.read_text())
    beta = saved["policy"]["value"]["beta"]
    saved["policy"]["value"]["beta"] = [1e308 for _ in beta]
    path.write_text(json.dumps(saved))
    with pytest.raises(ValueError, match="overflow"):
        fwpi.Agent.load(str(path))

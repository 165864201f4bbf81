"""fwpi.floris: rows of turbines in FLORIS as a fleet, and an agent's gain measured in FLORIS
(skipped where FLORIS is not installed; CI's virtual environment installs it)."""

import numpy as np
import pytest

pytest.importorskip("floris")

import fwpi  # noqa: E402
from fwpi import floris as ffl  # noqa: E402
from floris import FlorisModel  # noqa: E402


def test_the_rows_power_is_floris_weighted_by_the_factors():
    row = ffl.Row(3, power_factors=(1.0, 0.9, 0.5))
    yaws = np.array([[20.0, -10.0], [0.0, 0.0], [-25.0, 15.0]])
    fmodel = FlorisModel("defaults")
    d = float(np.ravel(fmodel.core.farm.rotor_diameters)[0])
    fmodel.set(layout_x=[0.0, 5 * d, 10 * d], layout_y=[0.0] * 3, wind_speeds=[8.0] * 3,
               wind_directions=[270.0] * 3, turbulence_intensities=[0.06] * 3,
               yaw_angles=np.hstack([yaws, np.zeros((3, 1))]))
    fmodel.run()
    expected = fmodel.get_turbine_powers() @ np.array([1.0, 0.9, 0.5])
    np.testing.assert_allclose(ffl.row_power(row, yaws), expected, rtol=1e-12)


def test_a_row_along_any_wind_direction_is_the_same_row():
    yaws = np.array([[15.0, 5.0]])
    west = ffl.row_power(ffl.Row(3), yaws)
    south = ffl.row_power(ffl.Row(3, wind_direction=180.0), yaws)
    np.testing.assert_allclose(south, west, rtol=1e-6)


def test_collected_transitions_follow_the_row():
    row = ffl.Row(3, power_factors=(1.0, 1.0, 0.8))
    spec = ffl.row_spec(ffl.Row(3), yaw_limit=30.0)
    states, actions, nexts = ffl.fleet([row], spec, samples=[40], seed=3)["target"]
    assert states.shape == (40, 3) and actions.shape == (40, 2) and nexts.shape == (40, 3)
    assert np.all(np.abs(states[:, :2]) <= 30.0) and np.all(np.abs(nexts[:, :2]) <= 30.0)
    grid = {tuple(g) for g in spec["action"]["grid"]}
    assert all(tuple(a) in grid for a in actions)
    np.testing.assert_array_equal(nexts[:, :2], np.clip(states[:, :2] + actions, -30.0, 30.0))
    np.testing.assert_allclose(states[:, 2], ffl.row_power(row, states[:, :2]), rtol=1e-12)
    np.testing.assert_allclose(nexts[:, 2], ffl.row_power(row, nexts[:, :2]), rtol=1e-12)
    # The same seed, the same data.
    again = ffl.fleet([row], spec, samples=[40], seed=3)["target"]
    for a, b in zip(again, (states, actions, nexts)):
        np.testing.assert_array_equal(a, b)


def test_the_spec_is_the_builtin_rows_on_the_sites_numbers():
    spec = ffl.row_spec(ffl.Row(3), yaw_limit=25.0)
    builtin = fwpi.spec("yaw-row-3")
    assert spec["learn"] == builtin["learn"] and spec["action"] == builtin["action"]
    assert [d["name"] for d in spec["state"]] == [d["name"] for d in builtin["state"]]
    assert all(d["low"] == -25.0 and d["high"] == 25.0 for d in spec["state"][:2])
    power = spec["state"][2]
    assert power["low"] < power["offset"] < power["high"] == spec["reward"][0]["goal"]


def test_rows_refuse_what_is_not_a_row():
    with pytest.raises(ValueError, match="turbines"):
        ffl.Row(1)
    with pytest.raises(ValueError, match="power_factors"):
        ffl.Row(3, power_factors=(1.0, 1.2, 1.0))
    with pytest.raises(ValueError, match="wind_speed"):
        ffl.Row(3, wind_speed=-1.0)
    with pytest.raises(ValueError, match="sample counts"):
        ffl.fleet([ffl.Row(3)], ffl.row_spec(ffl.Row(3)), samples=[10, 10])


def test_a_fleet_agent_reaches_floriss_optimum_on_three_turbines():
    # The issue's FLORIS check: 50 target transitions, 200 per source, the sources' last
    # turbine at generator efficiency 0.9 and 0.8; 100 steps from zero yaw in FLORIS.
    target = ffl.Row(3)
    rows = [target, ffl.Row(3, power_factors=(1, 1, 0.9)), ffl.Row(3, power_factors=(1, 1, 0.8))]
    spec = ffl.row_spec(target)
    data = ffl.fleet(rows, spec, samples=(50, 200, 200), seed=0)
    agent = fwpi.learn(data, spec, "target", target_type="fleet", seed=0)
    result = ffl.run_agent(agent, target, spec)
    assert result["yaws"].shape == (101, 2)
    assert result["optimum_gain"] > 0.2
    assert result["fraction_of_optimum"] >= 0.95, result

"""Rows of wind turbines simulated by FLORIS, as a fleet for fwpi (FLORIS is optional).

A :class:`Row` is one fleet member: N turbines on a line along the wind, a FLORIS site (wind
speed and direction, turbulence intensity) and a power factor per turbine (a worn generator
produces that share of what FLORIS computes). The first N − 1 turbines are yawed; the last one
never is (yawing it deflects a wake onto nothing). The problem is the built-in ``yaw-row-N``'s
(``fwpi.spec("yaw-row-N")``), with its numbers taken from the site:

- state: the controlled yaws ``yaw_1 … yaw_{N−1}`` in degrees, then the row's ``power`` in watts
  (the sum of the turbines' powers times their factors);
- action: ``turn_k``, the yaw change of turbine k in degrees (the grid {−1, 0, 1}° per turbine),
  the yaws then clipped to the yaw box;
- reward: a Gaussian on the power, peaking at the power box's high end.

:func:`row_spec` writes that spec for a site (the power box from FLORIS's powers over the yaw
box), :func:`fleet` collects transitions (states uniform in the yaw box, actions uniform over the
grid, one FLORIS evaluation per state and next state), and :func:`run_agent` drives a learned
agent in FLORIS from zero yaw and compares it with FLORIS's own serial-refine optimiser
(:func:`optimum`).

>>> from fwpi import floris as ffl                                   # doctest: +SKIP
>>> target, worn = ffl.Row(3), ffl.Row(3, power_factors=(1, 1, 0.9))  # doctest: +SKIP
>>> spec = ffl.row_spec(target)                                       # doctest: +SKIP
>>> data = ffl.fleet([target, worn], spec, samples=(50, 200), seed=0) # doctest: +SKIP
>>> agent = fwpi.learn(data, spec, "target", target_type="fleet")     # doctest: +SKIP
>>> ffl.run_agent(agent, target, spec)["fraction_of_optimum"]         # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

import fwpi

try:
    from floris import FlorisModel
    from floris.optimization.yaw_optimization.yaw_optimizer_sr import YawOptimizationSR
except ImportError as e:  # pragma: no cover - exercised only without FLORIS
    raise ImportError("fwpi.floris needs FLORIS: pip install floris") from e

__all__ = ["Row", "row_spec", "fleet", "row_power", "run_agent", "optimum", "NAMES"]

Batch = Tuple[np.ndarray, np.ndarray, np.ndarray]

#: Member names of a fleet of rows, target first.
NAMES = ("target",) + tuple(f"source-{chr(ord('a') + k)}" for k in range(25))

# The yaw box of the built-in rows, where the wake model is fitted (degrees).
_BUILTIN_YAW_LIMIT = 45.0


@dataclass(frozen=True)
class Row:
    """One row of ``turbines`` turbines ``spacing`` rotor diameters apart along the wind.

    ``model`` is what :class:`floris.FlorisModel` is built from (``"defaults"``: FLORIS's
    Gauss-curl hybrid model with the NREL 5-MW turbine, or a path to an input file);
    ``power_factors`` (one per turbine, in (0, 1]; None: all 1) scale each turbine's power, as a
    worn generator would.
    """

    turbines: int
    spacing: float = 5.0
    wind_speed: float = 8.0
    wind_direction: float = 270.0
    turbulence_intensity: float = 0.06
    power_factors: Optional[Sequence[float]] = None
    model: str = "defaults"

    def __post_init__(self):
        if not (isinstance(self.turbines, int) and 2 <= self.turbines <= 8):
            raise ValueError(f"turbines: a row of 2 to 8 turbines, got {self.turbines!r}")
        for name in ("spacing", "wind_speed", "turbulence_intensity"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: a positive finite number, got {v!r}")
        if not math.isfinite(self.wind_direction):
            raise ValueError(f"wind_direction: a finite angle in degrees, got {self.wind_direction!r}")
        factors = self.factors()
        if factors.shape != (self.turbines,) or not np.all((factors > 0) & (factors <= 1)):
            raise ValueError(
                f"power_factors: one factor in (0, 1] per turbine ({self.turbines}), got "
                f"{self.power_factors!r}")

    def factors(self) -> np.ndarray:
        """The power factor of each turbine."""
        if self.power_factors is None:
            return np.ones(self.turbines)
        return np.asarray(self.power_factors, dtype=np.float64)

    def floris_model(self) -> "FlorisModel":
        """A FLORIS model of the row at its site: turbines along the wind direction, the first
        upwind."""
        fmodel = FlorisModel(self.model)
        diameter = float(np.ravel(fmodel.core.farm.rotor_diameters)[0])
        # FLORIS's wind direction is where the wind comes from, 270° from the west (−x).
        theta = math.radians(270.0 - self.wind_direction)
        along = np.arange(self.turbines) * self.spacing * diameter
        fmodel.set(layout_x=along * math.cos(theta), layout_y=along * math.sin(theta),
                   wind_speeds=[self.wind_speed], wind_directions=[self.wind_direction],
                   turbulence_intensities=[self.turbulence_intensity])
        return fmodel


def _controlled(row: Row) -> int:
    return row.turbines - 1


def row_power(row: Row, yaws, fmodel: "FlorisModel" | None = None) -> np.ndarray:
    """The row's power (W, each turbine's times its factor) at each row of ``yaws`` (shape
    (n, N − 1), degrees; the last turbine at zero yaw), computed by FLORIS in one run."""
    yaws = np.atleast_2d(np.asarray(yaws, dtype=np.float64))
    if yaws.shape[1] != _controlled(row):
        raise ValueError(f"yaws: {_controlled(row)} controlled yaws per row, got shape {yaws.shape}")
    fmodel = fmodel or row.floris_model()
    n = len(yaws)
    full = np.hstack([yaws, np.zeros((n, 1))])
    fmodel.set(wind_speeds=np.full(n, row.wind_speed),
               wind_directions=np.full(n, row.wind_direction),
               turbulence_intensities=np.full(n, row.turbulence_intensity), yaw_angles=full)
    fmodel.run()
    return fmodel.get_turbine_powers() @ row.factors()


def row_spec(row: Row, yaw_limit: float = 30.0, probe: int = 400, seed: int = 0) -> dict:
    """The problem spec of ``row`` (the target's row: the site every member shares): the
    built-in ``yaw-row-N`` spec and its stable-planner settings, with the yaw box ±``yaw_limit``
    degrees and the power box, reward and units taken from FLORIS's powers at ``probe`` yaws
    drawn uniformly in the box (seeded) and at zero yaw.

    The built-in spec's power dimension is mapped affinely onto the site's, so the learner sees
    the same problem in model units: the power box's ends are the smallest and largest probed
    power (the high end 5% beyond), the reward's width and the unit scale the built-in ones in
    the same proportion to the box, the offset the power at zero yaw.
    """
    if not (math.isfinite(yaw_limit) and 0 < yaw_limit <= _BUILTIN_YAW_LIMIT):
        raise ValueError(f"yaw_limit: degrees in (0, {_BUILTIN_YAW_LIMIT}], got {yaw_limit!r}")
    n = _controlled(row)
    spec = fwpi.spec(f"yaw-row-{row.turbines}")
    spec["name"] = f"floris-row-{row.turbines}"
    rng = np.random.default_rng(seed)
    fmodel = row.floris_model()
    probed = row_power(row, rng.uniform(-yaw_limit, yaw_limit, (probe, n)), fmodel)
    zero = float(row_power(row, np.zeros((1, n)), fmodel)[0])
    low, high = float(min(probed.min(), zero)), float(max(probed.max(), zero))
    high = high + 0.05 * (high - low)
    power = spec["state"][n]
    reward = spec["reward"][0]
    ratio = (high - low) / (power["high"] - power["low"])
    power.update(low=low, high=high, scale=power["scale"] * ratio, offset=zero)
    reward.update(goal=high, width=reward["width"] * ratio)
    for d in spec["state"][:n]:
        d.update(low=-yaw_limit, high=yaw_limit)
    spec["support"]["bounds"] = [[d["low"], d["high"]] for d in spec["state"]]
    return spec


def _grid(spec: dict) -> np.ndarray:
    return np.asarray(spec["action"]["grid"], dtype=np.float64)


def _yaw_limit(spec: dict, n: int) -> Tuple[np.ndarray, np.ndarray]:
    lo = np.array([d["low"] for d in spec["state"][:n]])
    hi = np.array([d["high"] for d in spec["state"][:n]])
    return lo, hi


def collect(row: Row, spec: dict, n: int, rng: np.random.Generator) -> Batch:
    """``n`` transitions of ``row``: yaws uniform in the spec's yaw box, a grid action drawn
    uniformly, the next yaws clipped to the box; the powers from FLORIS (data units)."""
    c = _controlled(row)
    if len(spec["state"]) != c + 1:
        raise ValueError(f"the spec has {len(spec['state'])} state dimensions, a row of "
                         f"{row.turbines} turbines {c + 1}")
    lo, hi = _yaw_limit(spec, c)
    grid = _grid(spec)
    yaws = rng.uniform(lo, hi, (n, c))
    actions = grid[rng.integers(len(grid), size=n)]
    next_yaws = np.clip(yaws + actions, lo, hi)
    fmodel = row.floris_model()
    power = row_power(row, yaws, fmodel)
    next_power = row_power(row, next_yaws, fmodel)
    return (np.column_stack([yaws, power]), actions, np.column_stack([next_yaws, next_power]))


def fleet(rows: Sequence[Row], spec: dict, samples: Sequence[int], seed: int = 0,
          names: Sequence[str] = NAMES) -> Dict[str, Batch]:
    """One batch per row (target first), all drawn from ``numpy.random.default_rng(seed)`` in
    member order: ``{name: (states, actions, next_states)}`` for :func:`fwpi.learn`."""
    if len(samples) != len(rows):
        raise ValueError(f"{len(samples)} sample counts for {len(rows)} rows")
    if len(rows) > len(names):
        raise ValueError(f"{len(rows)} rows for {len(names)} names")
    rng = np.random.default_rng(seed)
    return {name: collect(row, spec, int(k), rng) for name, row, k in zip(names, rows, samples)}


def optimum(row: Row, yaw_limit: float = 30.0) -> Tuple[np.ndarray, float]:
    """FLORIS's serial-refine optimum of the row's weighted power over yaws in ±``yaw_limit``
    (the last turbine at zero): ``(yaws, power)`` in degrees and watts."""
    fmodel = row.floris_model()
    optimiser = YawOptimizationSR(fmodel, minimum_yaw_angle=-yaw_limit, maximum_yaw_angle=yaw_limit,
                                  turbine_weights=row.factors())
    result = optimiser.optimize()
    yaws = np.asarray(result["yaw_angles_opt"].iloc[0], dtype=np.float64)[:-1]
    # The optimiser's power is FLORIS's; weigh it as the row does.
    return yaws, float(row_power(row, yaws[None, :])[0])


def run_agent(agent: "fwpi.Agent", row: Row, spec: dict, steps: int = 100,
              compare: bool = True) -> dict:
    """``steps`` steps of ``agent`` on ``row`` in FLORIS from zero yaw: each action's yaw
    changes added and clipped to the spec's yaw box, every power computed by FLORIS.

    Returns ``final_power`` and ``zero_yaw_power`` (W), ``gain`` (the final power over zero
    yaw's, minus one), the ``yaws`` trajectory ((steps + 1) × (N − 1), degrees) and, with
    ``compare``, FLORIS's serial-refine ``optimum_yaws``, ``optimum_gain`` and the
    ``fraction_of_optimum`` of the gain the agent reached.
    """
    c = _controlled(row)
    lo, hi = _yaw_limit(spec, c)
    fmodel = row.floris_model()
    yaws = np.zeros(c)
    zero = float(row_power(row, yaws[None, :], fmodel)[0])
    power = zero
    trajectory: List[np.ndarray] = [yaws.copy()]
    for _ in range(steps):
        action = np.asarray(agent.act(np.append(yaws, power)), dtype=np.float64)
        yaws = np.clip(yaws + action, lo, hi)
        power = float(row_power(row, yaws[None, :], fmodel)[0])
        trajectory.append(yaws.copy())
    out = {"final_power": power, "zero_yaw_power": zero, "gain": power / zero - 1.0,
           "yaws": np.array(trajectory)}
    if compare:
        limit = float(max(np.max(np.abs(lo)), np.max(np.abs(hi))))
        best_yaws, best = optimum(row, limit)
        out.update(optimum_yaws=best_yaws, optimum_gain=best / zero - 1.0,
                   fraction_of_optimum=(power - zero) / (best - zero) if best > zero else float("nan"))
    return out

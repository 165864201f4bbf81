"""fwpi: fleet-wide policy iteration from Python.

A fleet of similar machines shares its data; one member, the *target*, learns a Gaussian-process
model of its own dynamics that borrows from the others exactly as much as they are correlated
with it (a sparse fleet coregionalization kernel), then finds a policy by GP policy iteration.
The numbers are those of the Rust crates: this package is a thin layer over them.

>>> import numpy as np, fwpi
>>> rng = np.random.default_rng(0)
>>> xs = [rng.uniform(0, 5, (n, 1)) for n in (6, 40)]
>>> ys = [np.sin(x[:, 0]) for x in xs[:1]] + [1.1 * np.sin(xs[1][:, 0])]
>>> gp = fwpi.FleetGP.fit(xs, ys, target=0, model="fleet", restarts=3)
>>> bool(gp.correlation[0, 1] > 0.9)   # the target learned to trust its source
True
>>> mean, variance = gp.predict([[1.0]])
>>> bool(abs(mean[0] - np.sin(1.0)) < 0.01)
True

Problem specs and learning (the same specs, data files and agent files as the ``fwpi`` command
line): ``fwpi.spec(name)``, ``fwpi.learn(data, spec, target)``, ``Agent.act``, ``Agent.save``,
``fwpi.Agent.load``. ``fwpi.gym`` collects fleet data from gymnasium's classic-control
environments (gymnasium is an optional dependency).
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._fwpi import (
    Agent,
    DataError,
    FileError,
    FilePermissionError,
    FleetGP,
    FwpiError,
    MissingFileError,
    SpecError,
    TooLargeError,
    __version__,
)
from . import _fwpi

__all__ = [
    "Agent",
    "DataError",
    "FileError",
    "FilePermissionError",
    "FleetGP",
    "FwpiError",
    "MissingFileError",
    "SpecError",
    "TooLargeError",
    "__version__",
    "learn",
    "learn_fleet",
    "simulate",
    "spec",
]


#: A problem spec: a dict (as :func:`spec` returns it) or a spec file's path.
Spec = Union[Mapping[str, Any], str, "os.PathLike[str]"]
#: One member's transitions: (states, actions, next_states), one row per transition.
Transitions = Tuple[ArrayLike, ArrayLike, ArrayLike]
#: A fleet's data: each member's transitions by name, or a CSV file's path.
Data = Union[str, "os.PathLike[str]", Mapping[str, Transitions]]
#: A fit's progress hook: called with ``{"start", "starts", "evaluation", "value", "best",
#: "output"}``.
Progress = Callable[[Dict[str, Any]], object]
#: Learning every member's agent: called with ``{"member", "done", "members", "ok"}``.
MemberProgress = Callable[[Dict[str, Any]], object]


def spec(name: str, planner: str = "stable") -> Dict[str, Any]:
    """The built-in problem spec ``name`` (``mountain-car``, ``cart-pole``, ``wind-farm``) as a
    dict: the template to edit for your own system (docs/own-fleet.md)."""
    result: Dict[str, Any] = json.loads(_fwpi.spec_json(name, planner))
    return result


def _non_finite(value: Any, path: str, field: str) -> Optional[Tuple[str, str]]:
    """The path (``spec['state'][0]['low']``) and the field (``state[0].low``) of the first NaN
    or infinity in ``value``."""
    if isinstance(value, float) and not np.isfinite(value):
        return path, field
    items: List[Tuple[Any, Any, str]]
    if isinstance(value, Mapping):
        items = [(key, item, f"{field}.{key}" if field else str(key)) for key, item in value.items()]
    elif isinstance(value, (list, tuple)):
        items = [(key, item, f"{field}[{key}]") for key, item in enumerate(value)]
    else:
        return None
    for key, item, name in items:
        found = _non_finite(item, f"{path}[{key!r}]", name)
        if found is not None:
            return found
    return None


def _spec_text(spec_: Spec) -> Tuple[str, Optional[str]]:
    """The spec's JSON text, and the file it was read from (None for a dict)."""
    if isinstance(spec_, Mapping):
        where = _non_finite(spec_, "spec", "")
        if where is not None:
            raise SpecError(f"{where[0]} is not a finite number: every number of a spec must be",
                            field=where[1])
        try:
            return json.dumps(spec_, allow_nan=False), None
        except (TypeError, ValueError) as e:
            raise SpecError(f"spec: not a JSON spec ({e})") from None
    if isinstance(spec_, (str, os.PathLike)):
        with open(spec_, encoding="utf-8") as f:
            return f.read(), os.fspath(spec_)
    raise TypeError("spec must be a dict (as fwpi.spec returns) or the path of a spec file")


def _float_matrix(what: str, a: ArrayLike) -> NDArray[np.float64]:
    try:
        m = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise FwpiError(f"{what}: not an array of numbers ({e})") from None
    if m.ndim == 1:
        m = m.reshape(-1, 1)
    if m.ndim != 2:
        raise FwpiError(f"{what}: expected a 2-d array (one row per transition), got shape {m.shape}")
    return m


def learn(data: Data, spec: Spec, target: str, target_type: str = "fleet",
          seed: int = 0, *, progress: Optional[Progress] = None) -> Agent:
    """Algorithm 1: fit the target's transition GPs from the fleet's data and find a policy.

    ``data`` maps each member's name to ``(states, actions, next_states)`` arrays (one row per
    transition, in the spec's data units), or is the path of a CSV file in the command line's
    format. ``spec`` is a dict (``fwpi.spec(...)``, edited) or a spec file's path. Random draws
    come from ``seed`` as in ``fwpi learn``, so both give the same agent on the same data.

    ``progress``, for long logs, is called after every evaluation of a fit's objective with a
    dict ``{"start", "starts", "evaluation", "value", "best", "output"}`` (the output dimensions
    are fitted one after another, each from evaluation 1, ``output`` its index); it does not
    change the agent, and an exception it raises is raised when the learning ends.

    >>> import fwpi
    >>> steps = []
    >>> agent = fwpi.learn(fwpi.simulate("mountain-car", samples=[10, 20, 20]),
    ...                    fwpi.spec("mountain-car"), "target", progress=steps.append)
    >>> steps[0]["evaluation"], sorted(steps[0])
    (1, ['best', 'evaluation', 'output', 'start', 'starts', 'value'])
    """
    if not isinstance(target, str):
        raise TypeError("target: expected a member's name (a str)")
    return _learn(data, spec, target, target_type, seed, progress=progress)[0][1]


def learn_fleet(data: Data, spec: Spec, target_type: str = "fleet", seed: int = 0,
                sources: str = "all", *, progress: Optional[MemberProgress] = None) -> Dict[str, Agent]:
    """Every member its own target: ``{member: Agent}``, one agent per member of ``data``, in
    parallel over the members (as ``fwpi learn --target all``). With ``sources="all"`` each agent
    is the one ``learn(data, spec, member, target_type, seed)`` learns; with
    ``sources="nearest-K"`` each member borrows only from the K members whose own GPs predict
    its transitions best (for large fleets of similar members, docs/python.md). ``progress``, a
    callable, is called after each member's agent with ``{"member", "done", "members", "ok"}``
    (the member's name, agents finished so far, members, whether its learning succeeded), from
    the order in which the members finish; the first exception it raises is raised when the
    work ends.

    >>> import fwpi
    >>> data = fwpi.simulate("mountain-car", samples=[10, 10, 10])
    >>> agents = fwpi.learn_fleet(data, fwpi.spec("mountain-car"))
    >>> sorted(agents) == sorted(data)
    True
    """
    return dict(_learn(data, spec, None, target_type, seed, sources, progress=progress))


def _learn(data: Data, spec: Spec, target: Optional[str], target_type: str, seed: int,
           sources: str = "all",
           progress: Optional[Callable[[Dict[str, Any]], object]] = None) -> List[Tuple[str, Agent]]:
    text, spec_file = _spec_text(spec)
    if isinstance(data, (str, os.PathLike)):
        return _fwpi.learn_csv(os.fspath(data), text, target, target_type, seed, sources,
                               spec_file, progress)
    if not isinstance(data, Mapping):
        raise TypeError("data must map member names to (states, actions, next_states), or be a CSV path")
    names: List[str] = []
    states: List[NDArray[np.float64]] = []
    actions: List[NDArray[np.float64]] = []
    nexts: List[NDArray[np.float64]] = []
    for name, triple in data.items():
        try:
            s, a, n = triple
        except (TypeError, ValueError):
            raise ValueError(f"member {name!r}: expected (states, actions, next_states)") from None
        names.append(str(name))
        states.append(_float_matrix(f"{name}: states", s))
        actions.append(_float_matrix(f"{name}: actions", a))
        nexts.append(_float_matrix(f"{name}: next states", n))
    return _fwpi.learn_arrays(names, states, actions, nexts, text, target, target_type, seed,
                              sources, spec_file, progress)


def simulate(name: str, samples: Optional[Sequence[int]] = None,
             seed: int = 0) -> Dict[str, Tuple[NDArray[np.float64], NDArray[np.float64],
                                               NDArray[np.float64]]]:
    """Transitions of a built-in fleet's simulators (fwpi's own, as ``fwpi simulate``), in
    data units: ``{member: (states, actions, next_states)}``, target first."""
    members = _fwpi.simulate(name, samples, seed)
    return {m: (s, a, n) for m, s, a, n in members}

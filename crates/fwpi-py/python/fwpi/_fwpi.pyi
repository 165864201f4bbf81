# Types of the compiled extension fwpi._fwpi (crates/fwpi-py/src). Checked against the
# extension by `python -m mypy.stubtest fwpi._fwpi` in scripts/python-tests.sh.

import os
from typing import Any, Callable, Optional, Sequence, Tuple, Union, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "__version__",
    "FwpiError",
    "DataError",
    "SpecError",
    "FileError",
    "MissingFileError",
    "FilePermissionError",
    "TooLargeError",
    "FleetGP",
    "Agent",
    "_fleet_gp_from_json",
    "_agent_from_json",
    "spec_json",
    "learn_csv",
    "learn_arrays",
    "simulate",
]

__version__: str

_Path = Union[str, "os.PathLike[str]"]
_Floats = NDArray[np.float64]

class FwpiError(ValueError):
    """The root of fwpi's errors (a ValueError)."""

class DataError(FwpiError):
    file: Optional[str]
    line: Optional[int]
    column: Union[str, int, None]
    def __init__(
        self,
        message: str,
        file: Optional[str] = None,
        line: Optional[int] = None,
        column: Union[str, int, None] = None,
    ) -> None: ...

class SpecError(FwpiError):
    field: Optional[str]
    file: Optional[str]
    line: Optional[int]
    column: Optional[int]
    def __init__(
        self,
        message: str,
        field: Optional[str] = None,
        file: Optional[str] = None,
        line: Optional[int] = None,
        column: Optional[int] = None,
    ) -> None: ...

class FileError(OSError, FwpiError):
    def __init__(
        self,
        message: str,
        errno: Optional[int] = None,
        strerror: Optional[str] = None,
        filename: Optional[str] = None,
    ) -> None: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, Optional[int], Optional[str], Any]]: ...

class MissingFileError(FileError, FileNotFoundError): ...
class FilePermissionError(FileError, PermissionError): ...

class TooLargeError(FwpiError, MemoryError):
    bytes: Optional[float]
    def __init__(self, message: str, bytes: Optional[float] = None) -> None: ...

@final
class FleetGP:
    @staticmethod
    def fit(
        xs: Sequence[ArrayLike],
        ys: Sequence[ArrayLike],
        target: Optional[int] = None,
        model: str = "fleet",
        noise_variance: Optional[float] = None,
        restarts: Optional[int] = None,
        seed: Optional[int] = None,
        solver: str = "block",
        inducing: Optional[int] = None,
        sparse_method: str = "vfe",
        optimise_inducing: bool = False,
        *,
        noise: Optional[float] = None,
        exact: bool = False,
        progress: Optional[Callable[[dict[str, Any]], object]] = None,
    ) -> FleetGP: ...
    @staticmethod
    def evaluate(
        xs: Sequence[ArrayLike],
        ys: Sequence[ArrayLike],
        params: dict[str, Any],
        noise_variance: float,
        target: Optional[int] = None,
        model: str = "fleet",
        solver: str = "block",
    ) -> FleetGP: ...
    def predict(
        self,
        x: ArrayLike,
        noisy: bool = False,
        *,
        return_std: bool = False,
        full_cov: bool = False,
        member: Optional[int] = None,
    ) -> Tuple[_Floats, _Floats]: ...
    @property
    def params(self) -> Optional[dict[str, Any]]: ...
    @property
    def correlation(self) -> Optional[_Floats]: ...
    @property
    def coregionalization(self) -> Optional[_Floats]: ...
    @property
    def lengthscales(self) -> _Floats: ...
    @property
    def noise_variance(self) -> float: ...
    @property
    def log_marginal_likelihood(self) -> float: ...
    @property
    def jitter(self) -> float: ...
    @property
    def inducing(self) -> Optional[int]: ...
    @property
    def model(self) -> str: ...
    @property
    def target(self) -> int: ...
    @property
    def members(self) -> int: ...
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def load(path: _Path) -> FleetGP: ...
    def __reduce__(self) -> Tuple[Callable[[str], FleetGP], Tuple[str]]: ...

@final
class Agent:
    def act(self, state: ArrayLike) -> NDArray[np.floating[Any]]: ...
    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> Tuple[NDArray[np.floating[Any]], None]: ...
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def load(path: _Path) -> Agent: ...
    @property
    def target_type(self) -> str: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def diverged(self) -> bool: ...
    @property
    def contraction_violated(self) -> bool: ...
    @property
    def derived_settings(self) -> Optional[dict[str, Any]]: ...
    @property
    def correlations(self) -> Optional[list[_Floats]]: ...
    def __reduce__(self) -> Tuple[Callable[[str], Agent], Tuple[str]]: ...

def spec_json(name: str, planner: str = "stable") -> str: ...
def learn_csv(
    path: _Path,
    spec: str,
    target: Optional[str],
    target_type: str = "fleet",
    seed: Optional[int] = None,
    sources: str = "all",
    spec_file: Optional[str] = None,
    progress: Optional[Callable[[dict[str, Any]], object]] = None,
) -> list[Tuple[str, Agent]]: ...
def learn_arrays(
    names: Sequence[str],
    states: Sequence[_Floats],
    actions: Sequence[_Floats],
    next_states: Sequence[_Floats],
    spec: str,
    target: Optional[str],
    target_type: str = "fleet",
    seed: Optional[int] = None,
    sources: str = "all",
    spec_file: Optional[str] = None,
    progress: Optional[Callable[[dict[str, Any]], object]] = None,
) -> list[Tuple[str, Agent]]: ...
def simulate(
    name: str,
    samples: Optional[Sequence[int]] = None,
    seed: Optional[int] = None,
) -> list[Tuple[str, _Floats, _Floats, _Floats]]: ...
def _fleet_gp_from_json(text: str) -> FleetGP: ...
def _agent_from_json(text: str) -> Agent: ...

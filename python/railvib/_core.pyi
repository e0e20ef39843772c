"""Type stubs of the native module railvib._core (private: use the public modules)."""

from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "GRAVITY",
    "RailvibError",
    "SingularMatrixError",
    "ConvergenceError",
    "fe_track_receptance",
    "fe_track_layout",
    "TimeDomainSimulation",
    "bem25d_solve",
    "bem25d_lu_benchmark",
    "febe25d_solve",
    "interpolated_rank1_sum",
    "lagrange_interpolate_rows",
    "Fe25dModel",
    "febe25d_system_matrix",
]

__version__: str
GRAVITY: float

class RailvibError(Exception): ...
class SingularMatrixError(RailvibError): ...
class ConvergenceError(RailvibError): ...

def fe_track_receptance(
    params: dict[str, float],
    frequencies: npt.NDArray[np.float64],
    force_x: float,
    response_x: npt.NDArray[np.float64],
    damping: str = "hysteretic",
    reference_frequency: float | None = None,
) -> npt.NDArray[np.complex128]: ...
def fe_track_layout(params: dict[str, float]) -> tuple[list[float], list[float]]: ...

@final
class TimeDomainSimulation:
    """Time-domain pass-by (built in static equilibrium); see railvib.timedomain."""

    def __new__(
        cls,
        track: dict[str, float],
        cars: list[dict[str, float]],
        contact_table: dict[str, npt.NDArray[np.float64]],
        rail_profile: dict[str, object],
        wheel_profiles: list[dict[str, object]],
        options: dict[str, object],
        joint: dict[str, float] | None = None,
    ) -> TimeDomainSimulation: ...
    def reserve(self, n_records: int) -> None: ...
    def advance(self, n_steps: int) -> None: ...
    @property
    def step(self) -> int: ...
    @property
    def n_dofs(self) -> tuple[int, int]: ...
    def results(self) -> dict[str, Any]: ...

def bem25d_solve(
    mesh: dict[str, Any],
    loads: list[tuple[int, int]],
    outputs: list[tuple[int, float]],
    frequencies: npt.NDArray[np.float64],
    wavenumbers: list[list[float]],
    edge_wavenumbers: npt.NDArray[np.complex128] | None = None,
) -> tuple[list[npt.NDArray[np.complex128]], dict]: ...
def bem25d_lu_benchmark(n: int, repeats: int) -> float: ...
def interpolated_rank1_sum(
    alpha: npt.NDArray[np.complex128],
    interval: npt.NDArray[np.int64],
    fraction: npt.NDArray[np.float64],
    forces: npt.NDArray[np.complex128],
) -> npt.NDArray[np.complex128]: ...
def lagrange_interpolate_rows(
    table: npt.NDArray[np.complex128],
    stencil: npt.NDArray[np.int64],
    weights: npt.NDArray[np.float64],
) -> npt.NDArray[np.complex128]: ...
def febe25d_solve(
    fe: Fe25dModel,
    mesh: dict[str, Any],
    interface: list[tuple[int, int]],
    loads: list[tuple[str, int, int]],
    outputs: list[tuple[str, int, float, float]],
    frequencies: npt.NDArray[np.float64],
    wavenumbers: list[list[float]],
    edge_wavenumbers: npt.NDArray[np.complex128] | None = None,
    mirror_symmetry: bool = True,
) -> tuple[list[npt.NDArray[np.complex128]], dict]: ...

@final
class Fe25dModel:
    """An assembled 2.5D finite-element section; see railvib.ground.febe25d."""

    def __new__(
        cls,
        nodes: npt.NDArray[np.float64],
        elements: list[list[int]],
        element_materials: list[int],
        materials: list[tuple[float, float, float, float]],
        beams: list[tuple[int, float, float, float, float, float]],
        springs: list[tuple[int, int, float, float, float, float]],
        masses: list[tuple[int, float]],
        fixed: list[tuple[int, int]],
    ) -> Fe25dModel: ...
    @property
    def n_dof(self) -> int: ...
    def solve(
        self,
        frequencies: npt.NDArray[np.float64],
        wavenumbers: list[list[float]],
        loads: list[tuple[int, int]],
        outputs: list[tuple[int, int]],
    ) -> tuple[list[npt.NDArray[np.complex128]], dict[str, float]]: ...
    def omega_squared(self, wavenumbers: list[float]) -> list[npt.NDArray[np.complex128]]: ...
    def wavenumbers(self, frequencies: list[float]) -> list[npt.NDArray[np.complex128]]: ...

def febe25d_system_matrix(
    fe: Fe25dModel,
    mesh: dict[str, Any],
    interface: list[tuple[int, int]],
    loads: list[tuple[int, int]],
    frequency: float,
    wavenumber: float,
    edge_wavenumber: tuple[float, float] | None = None,
    repeats: int = 3,
    parity: int = 0,
) -> tuple[npt.NDArray[np.complex128], npt.NDArray[np.complex128], float, float]: ...

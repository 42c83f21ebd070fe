"""Shared pieces of the schedules and the linear drivers: errors, the schedule protocol, checks."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray


class ScheduleError(ValueError):
    """An invalid internal-force schedule, actuator spec or command."""


class ActuatorRangeError(ScheduleError):
    """A commanded internal force outside its linear driver's range.

    Attributes:
        module: module number, 1-based (1 = nearest the head).
        leg: leg number, 1 or 2.
        value: the commanded force, N.
        force_min, force_max: the driver's allowed range, N.
        time: the time of the command, s, where known (None otherwise).
        batch_index: the index along a leading batch axis, where the command had one.
    """

    def __init__(
        self,
        module: int,
        leg: int,
        value: float,
        force_min: float,
        force_max: float,
        time: float | None = None,
        batch_index: tuple[int, ...] | None = None,
    ) -> None:
        self.module = module
        self.leg = leg
        self.value = value
        self.force_min = force_min
        self.force_max = force_max
        self.time = time
        self.batch_index = batch_index
        where = f"module {module} leg {leg}"
        if batch_index:
            where += f" (batch index {batch_index})"
        when = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(
            f"commanded internal force {value:.6g} N for {where}{when} is outside the linear "
            f"driver range [{force_min:.6g}, {force_max:.6g}] N; change the schedule or the "
            "LinearDriverSpec, or build ActuatorBank(..., out_of_range='clip') to saturate"
        )


@runtime_checkable
class ForceSchedule(Protocol):
    """Anything that commands the internal forces of N modules x 2 legs."""

    def command(self, t: float, drive_frequency: float) -> NDArray[np.float64]:
        """(N, 2) commanded internal forces, N, at time t (s) and drive frequency (Hz)."""
        ...


def _check_n_modules(n_modules: object) -> int:
    if isinstance(n_modules, bool) or not isinstance(n_modules, (int, np.integer)) or n_modules < 1:
        raise ScheduleError(f"n_modules must be an integer >= 1, got {n_modules!r}")
    return int(n_modules)


def holds_bool(values: object) -> bool:
    """True if ``values`` is or contains a boolean (a Python bool, np.bool_ or a bool array).

    numpy reads True as 1: a force of ``True`` would silently become 1 N.
    """
    if isinstance(values, (bool, np.bool_)):
        return True
    if isinstance(values, np.ndarray):
        return values.dtype == bool or (values.dtype == object and any(holds_bool(v) for v in values.flat))
    if isinstance(values, (list, tuple)):
        return any(holds_bool(v) for v in values)
    return False


def _first_bad(mask: NDArray[np.bool_]) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _check_series(values: ArrayLike, what: str, unit: str) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1:
        raise ScheduleError(f"{what} must be 1-D (T,) in {unit}, got shape {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        k = int(np.argmin(finite))
        raise ScheduleError(f"{what} must be finite, got {what}[{k}] = {arr[k]} {unit}")
    return arr

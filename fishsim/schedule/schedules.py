"""Internal-force schedules: what the controller commands, ``command(t, drive_frequency) -> (N, 2)`` N."""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fishsim.schedule.base import (
    ScheduleError,
    _check_n_modules,
    _check_series,
    _first_bad,
    holds_bool,
)


def _module_leg_forces(
    values: ArrayLike, n_modules: int, n_knots: int | None, what: str
) -> NDArray[np.float64]:
    """Broadcast forces to (N, 2) (n_knots None) or (K, N, 2); validate shape and finiteness.

    Accepted shapes, K = n_knots: (), (N,), (N, 2) without knots; (K,), (K, N), (K, N, 2)
    with knots. A force per module applies to both of its legs.
    """
    if holds_bool(values):
        raise ScheduleError(f"{what} must be numbers (N), not booleans, got {values!r}")
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ScheduleError(f"{what} must be numbers (N), got {values!r}") from None
    lead: tuple[int, ...] = () if n_knots is None else (n_knots,)
    allowed = [lead, lead + (n_modules,), lead + (n_modules, 2)]
    if arr.shape not in allowed:
        if n_knots is None:
            shapes, sizes = "(), (N,) or (N, 2)", ""
        else:
            shapes, sizes = "(K,), (K, N) or (K, N, 2)", f"K = {n_knots} knots and "
        raise ScheduleError(
            f"{what} must have shape {shapes} with {sizes}N = {n_modules} modules "
            f"(a scalar applies to every module and leg, a per-module value to both legs); "
            f"got shape {arr.shape}"
        )
    finite = np.isfinite(arr)
    if not finite.all():
        idx = _first_bad(~finite)
        raise ScheduleError(f"{what} must be finite, got {arr[idx]} at index {idx}")
    if arr.ndim == len(lead):
        arr = arr[..., None, None]
    elif arr.ndim == len(lead) + 1:
        arr = arr[..., None]
    out = np.ascontiguousarray(np.broadcast_to(arr, lead + (n_modules, 2)), dtype=float)
    out.setflags(write=False)
    return out


def _knot_axis(values: ArrayLike, what: str, unit: str, positive: bool) -> NDArray[np.float64]:
    if holds_bool(values):
        raise ScheduleError(f"{what} must be numbers ({unit}), not booleans, got {values!r}")
    try:
        axis = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ScheduleError(f"{what} must be numbers ({unit}), got {values!r}") from None
    if axis.ndim != 1 or axis.size < 2:
        raise ScheduleError(
            f"{what} must be a 1-D sequence of at least 2 values ({unit}), got shape "
            f"{axis.shape}; for a force that does not vary use ConstantForce"
        )
    finite = np.isfinite(axis)
    if not finite.all():
        k = int(np.argmin(finite))
        raise ScheduleError(f"{what} must be finite, got {what}[{k}] = {axis[k]} {unit}")
    if positive and axis[0] <= 0.0:
        raise ScheduleError(f"{what} must be > 0 {unit}, got {what}[0] = {axis[0]} {unit}")
    steps = np.diff(axis)
    if not (steps > 0.0).all():
        k = int(np.argmin(steps > 0.0)) + 1
        raise ScheduleError(
            f"{what} must be strictly increasing, got {what}[{k}] = {axis[k]} {unit} "
            f"<= {what}[{k - 1}] = {axis[k - 1]} {unit}"
        )
    axis.setflags(write=False)
    return axis


def _interpolate(
    x: NDArray[np.float64] | float, axis: NDArray[np.float64], knots: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Linear interpolation of (K, N, 2) knots at x (scalar or (T,)), held outside the axis.

    Uses (1 - w) a + w b so the result is exact at every knot (w = 0 or 1).
    """
    idx = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
    w = np.clip((x - axis[idx]) / (axis[idx + 1] - axis[idx]), 0.0, 1.0)
    w = np.asarray(w)[..., None, None]
    return (1.0 - w) * knots[idx] + w * knots[idx + 1]


def _interpolate_scalar(
    x: float, axis: Sequence[float], knots: NDArray[np.float64]
) -> NDArray[np.float64]:
    """:func:`_interpolate` for one float x with ``axis`` as a Python list (a few us per call)."""
    k = min(max(bisect.bisect_right(axis, x) - 1, 0), len(axis) - 2)
    w = min(max((x - axis[k]) / (axis[k + 1] - axis[k]), 0.0), 1.0)
    return (1.0 - w) * knots[k] + w * knots[k + 1]


def _check_scalar(value: float, what: str, unit: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ScheduleError(f"{what} must be finite, got {value} {unit}")
    return value


class ConstantForce:
    """The same internal forces at all times and drive frequencies.

    Args:
        force: N; a scalar (every module and leg), (N,) per module (both legs) or (N, 2).
        n_modules: N >= 1.

    Raises:
        ScheduleError: a shape that does not match N, or a non-finite force.
    """

    def __init__(self, force: ArrayLike, n_modules: int) -> None:
        self.n_modules = _check_n_modules(n_modules)
        self.force = _module_leg_forces(force, self.n_modules, None, "ConstantForce force")

    def command(self, t: float, drive_frequency: float) -> NDArray[np.float64]:
        """(N, 2) commanded forces, N (a read-only array, the same object every call)."""
        return self.force

    def commands(self, times: ArrayLike, drive_frequencies: ArrayLike) -> NDArray[np.float64]:
        """(T, N, 2) commands at the times (T,) s; drive_frequencies (scalar or (T,)) unused."""
        times = _check_series(times, "times", "s")
        return np.broadcast_to(self.force, (times.size, self.n_modules, 2))

    def __repr__(self) -> str:
        return f"ConstantForce(force={self.force.tolist()}, n_modules={self.n_modules})"


class PiecewiseLinearForce:
    """Forces interpolated linearly in time between knots, held constant outside them.

    Args:
        times: (K,) knot times, s, K >= 2, finite and strictly increasing.
        forces: N; (K,) the same for every module and leg, (K, N) per module, or (K, N, 2).
        n_modules: N >= 1.

    Before ``times[0]`` the command is ``forces[0]``, after ``times[-1]`` it is ``forces[-1]``.

    Raises:
        ScheduleError: times not 1-D, too short, non-finite or not strictly increasing;
            forces of the wrong shape or non-finite.
    """

    def __init__(self, times: ArrayLike, forces: ArrayLike, n_modules: int) -> None:
        self.n_modules = _check_n_modules(n_modules)
        self.times = _knot_axis(times, "PiecewiseLinearForce times", "s", positive=False)
        self.forces = _module_leg_forces(
            forces, self.n_modules, self.times.size, "PiecewiseLinearForce forces"
        )
        self._time_list = self.times.tolist()

    def command(self, t: float, drive_frequency: float) -> NDArray[np.float64]:
        """(N, 2) commanded forces at time t (s), N; the drive frequency is not used."""
        return _interpolate_scalar(_check_scalar(t, "time t", "s"), self._time_list, self.forces)

    def commands(self, times: ArrayLike, drive_frequencies: ArrayLike) -> NDArray[np.float64]:
        """(T, N, 2) commands at the times (T,) s in one vectorised evaluation."""
        return _interpolate(_check_series(times, "times", "s"), self.times, self.forces)

    def __repr__(self) -> str:
        return f"PiecewiseLinearForce(times={self.times.tolist()}, n_modules={self.n_modules})"


OutsideRule = Literal["raise", "hold"]


class FrequencyForce:
    """Forces tabulated over the drive frequency and interpolated linearly between entries.

    This is the form an off-line planner (e.g. frequency matching in ``fishsim.modes``) fills:
    for each drive frequency in the table, the internal forces that tune the body to it.

    Args:
        frequencies: (K,) drive frequencies, Hz, K >= 2, > 0 and strictly increasing.
        forces: N; (K,) the same for every module and leg, (K, N) per module, or (K, N, 2).
        n_modules: N >= 1.
        outside: what a drive frequency outside [frequencies[0], frequencies[-1]] does:
            ``"raise"`` (default; a :class:`ScheduleError` naming the table's range) or
            ``"hold"`` (the nearest end entry).

    The last evaluated frequency and its forces are cached: the drive frequency is piecewise
    constant in time, so a run usually interpolates once per frequency change.
    """

    def __init__(
        self,
        frequencies: ArrayLike,
        forces: ArrayLike,
        n_modules: int,
        outside: OutsideRule = "raise",
    ) -> None:
        self.n_modules = _check_n_modules(n_modules)
        if outside not in ("raise", "hold"):
            raise ScheduleError(f"outside must be 'raise' or 'hold', got {outside!r}")
        self.outside: OutsideRule = outside
        self.frequencies = _knot_axis(
            frequencies, "FrequencyForce frequencies", "Hz", positive=True
        )
        self.forces = _module_leg_forces(
            forces, self.n_modules, self.frequencies.size, "FrequencyForce forces"
        )
        self._cached_frequency = math.nan
        self._cached_forces = self.forces[0]

    @classmethod
    def from_function(
        cls,
        function: Callable[[float], ArrayLike],
        frequencies: ArrayLike,
        n_modules: int,
        outside: OutsideRule = "raise",
    ) -> FrequencyForce:
        """Tabulate ``function(frequency_Hz) -> forces`` (scalar, (N,) or (N, 2), N)."""
        axis = _knot_axis(frequencies, "FrequencyForce frequencies", "Hz", positive=True)
        n = _check_n_modules(n_modules)
        table = np.stack(
            [_module_leg_forces(function(float(f)), n, None, f"forces at {f} Hz") for f in axis]
        )
        return cls(axis, table, n, outside)

    def _check_inside(self, frequencies: NDArray[np.float64]) -> None:
        if self.outside == "hold":
            return
        lo, hi = self.frequencies[0], self.frequencies[-1]
        bad = (frequencies < lo) | (frequencies > hi)
        if bad.any():
            value = float(np.atleast_1d(frequencies)[np.argmax(np.atleast_1d(bad))])
            raise ScheduleError(
                f"drive frequency {value:.6g} Hz is outside the FrequencyForce table "
                f"[{lo:.6g}, {hi:.6g}] Hz; extend the table or pass outside='hold'"
            )

    def command(self, t: float, drive_frequency: float) -> NDArray[np.float64]:
        """(N, 2) commanded forces at the drive frequency (Hz), N (read-only); t is unused."""
        if drive_frequency == self._cached_frequency:
            return self._cached_forces
        f = _check_scalar(drive_frequency, "drive frequency", "Hz")
        self._check_inside(np.float64(f))
        out = _interpolate_scalar(f, self.frequencies.tolist(), self.forces)
        out.setflags(write=False)
        self._cached_frequency, self._cached_forces = f, out
        return out

    def commands(self, times: ArrayLike, drive_frequencies: ArrayLike) -> NDArray[np.float64]:
        """(T, N, 2) commands for times (T,) s and drive frequencies (scalar or (T,)) Hz."""
        times = _check_series(times, "times", "s")
        freqs = np.broadcast_to(np.asarray(drive_frequencies, dtype=float), times.shape)
        freqs = _check_series(freqs, "drive frequencies", "Hz")
        self._check_inside(freqs)
        return _interpolate(freqs, self.frequencies, self.forces)

    def __repr__(self) -> str:
        return (
            f"FrequencyForce(frequencies={self.frequencies.tolist()}, "
            f"n_modules={self.n_modules}, outside={self.outside!r})"
        )


class FrequencyFunctionForce:
    """Forces given by any callable of the drive frequency.

    Args:
        function: ``function(drive_frequency_Hz) -> forces`` in N, a scalar, (N,) or (N, 2).
            Its result is validated (shape, finiteness) at every new frequency.
        n_modules: N >= 1.

    The last frequency's result is cached, so the function runs once per frequency change.
    """

    def __init__(self, function: Callable[[float], ArrayLike], n_modules: int) -> None:
        if not callable(function):
            raise ScheduleError(
                f"function must be callable f(frequency_Hz) -> forces, got {function!r}"
            )
        self.function = function
        self.n_modules = _check_n_modules(n_modules)
        self._cached_frequency = math.nan
        self._cached_forces: NDArray[np.float64] | None = None

    def command(self, t: float, drive_frequency: float) -> NDArray[np.float64]:
        """(N, 2) commanded forces at the drive frequency (Hz), N (read-only); t is unused."""
        if drive_frequency == self._cached_frequency and self._cached_forces is not None:
            return self._cached_forces
        f = _check_scalar(drive_frequency, "drive frequency", "Hz")
        out = _module_leg_forces(
            self.function(f), self.n_modules, None, f"FrequencyFunctionForce forces at {f:.6g} Hz"
        )
        self._cached_frequency, self._cached_forces = f, out
        return out

    def __repr__(self) -> str:
        return f"FrequencyFunctionForce({self.function!r}, n_modules={self.n_modules})"

"""The resonance ridge of a (drive frequency x uniform internal force) sweep, and the
optimal-stiffness exponent n of K_opt ∝ f^n.

For each drive frequency f_i of the sweep:

* best force F*_i: the grid force of highest mean forward speed, refined by the vertex of the
  parabola through it and its two grid neighbours (clipped to that bracket). A best force at
  the end of the force grid is not refined and is flagged ``interior = False``: the true
  optimum may lie outside the grid, so it is left out of the fits;
* K*_i: the module stiffness at q = 0 with every leg at F*_i (``fishsim.modes``; exact model,
  linear in the force), N m/rad;
* the linear modal match F_match,i (first wet mode of the straight pose = f_i) and the
  detuning r_i = f_i / f_1(F*_i): the drive frequency over the first wet mode at the best force
  (r = 1 is the exact undamped match; fluid damping puts the speed optimum below 1).

Fits over the interior frequencies: the exponent n of K* = c f^n (least squares of log K* on
log f), the slope dF*/df (N/Hz, least squares) beside the slope of the modal match curve over
the same frequencies, and the mean detuning r̄. The linear modal model gives n = 2 exactly
(uniform stiffness k scales every eigenvalue: omega^2 ∝ k); Zhong et al. (Sci. Robot. 2021)
report n ≈ 2 for tuna-like swimmers.

Units: Hz, N, N m/rad, m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["RidgePoint", "RidgeResult", "parabola_argmax", "ridge_analysis"]


@dataclass(frozen=True)
class RidgePoint:
    """The speed optimum over the force grid at one drive frequency (see the module docstring)."""

    frequency_hz: float
    best_force_n: float
    best_speed_m_s: float
    interior: bool
    best_stiffness_n_m_rad: float
    first_mode_at_best_hz: float
    detuning: float
    modal_match_force_n: float
    detuned_match_force_n: float


@dataclass(frozen=True)
class RidgeResult:
    """The ridge and its fits.

    Attributes:
        points: one :class:`RidgePoint` per swept frequency (ascending).
        exponent_n: n of K* ∝ f^n over the interior points (NaN with fewer than 2).
        best_force_slope_n_per_hz: least-squares dF*/df over the interior points, N/Hz.
        modal_slope_n_per_hz: the same slope of the exact modal match curve, N/Hz.
        mean_detuning: mean of f / f_1(F*) over the interior points.
        published_exponent_n: 2 (Zhong et al., Sci. Robot. 2021), for comparison.
    """

    points: tuple[RidgePoint, ...]
    exponent_n: float
    best_force_slope_n_per_hz: float
    modal_slope_n_per_hz: float
    mean_detuning: float
    published_exponent_n: float = 2.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (SI units; NaN becomes None)."""
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {
            "points": [{k: clean(v) for k, v in p.__dict__.items()} for p in self.points],
            "exponent_n": clean(self.exponent_n),
            "published_exponent_n": self.published_exponent_n,
            "best_force_slope_n_per_hz": clean(self.best_force_slope_n_per_hz),
            "modal_slope_n_per_hz": clean(self.modal_slope_n_per_hz),
            "mean_detuning": clean(self.mean_detuning),
            "units": {"frequency": "Hz", "force": "N", "stiffness": "N*m/rad", "speed": "m/s"},
            "definitions": "best force: parabola-refined argmax of mean speed over the force grid; "
                           "detuning = drive frequency / first wet mode at the best force; "
                           "K_opt = module stiffness at q = 0 at the best force; n from K_opt = c f^n",
        }

    def summary_lines(self) -> list[str]:
        """Human-readable lines (what ``fishsim run`` prints)."""
        lines = ["ridge (best uniform force per drive frequency, parabola-refined):",
                 f"  {'f (Hz)':>7} {'best F (N)':>10} {'speed (m/s)':>11} {'K_opt (N m/rad)':>15} "
                 f"{'modal F (N)':>11} {'detuning':>8}"]
        for p in self.points:
            flag = "" if p.interior else "  (grid edge: not fitted)"
            lines.append(f"  {p.frequency_hz:7.3f} {p.best_force_n:10.2f} {p.best_speed_m_s:11.4f} "
                         f"{p.best_stiffness_n_m_rad:15.3f} {p.modal_match_force_n:11.2f} {p.detuning:8.3f}{flag}")
        lines.append(f"  K_opt ∝ f^n: n = {self.exponent_n:.2f} (published n ≈ {self.published_exponent_n:g}, "
                     "Zhong et al. 2021; linear modal model: 2)")
        lines.append(f"  dF*/df = {self.best_force_slope_n_per_hz:.1f} N/Hz vs modal match "
                     f"{self.modal_slope_n_per_hz:.1f} N/Hz; mean detuning {self.mean_detuning:.3f}")
        return lines


def parabola_argmax(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float, bool]:
    """(x*, y*, interior) of the maximum of samples y(x) (x ascending, (G,)), refined by the
    vertex of the parabola through the best sample and its neighbours (clipped to them).

    NaN samples are ignored; ``interior`` is False when the best sample is at an end."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if not np.any(ok):
        return math.nan, math.nan, False
    xs, ys = x[ok], y[ok]
    j = int(np.argmax(ys))
    if j == 0 or j == xs.size - 1:
        return float(xs[j]), float(ys[j]), False
    a, b, c = np.polyfit(xs[j - 1:j + 2], ys[j - 1:j + 2], 2)
    if a >= 0:  # not concave (cannot happen with a strict interior max; guard round-off)
        return float(xs[j]), float(ys[j]), True
    vertex = float(np.clip(-b / (2 * a), xs[j - 1], xs[j + 1]))
    return vertex, float(np.polyval([a, b, c], vertex)), True


def ridge_analysis(frequencies_hz: NDArray[np.float64], forces_n: NDArray[np.float64],
                   speed_m_s: NDArray[np.float64], spec, fluid=None, head: str = "free",
                   drive: str = "held", detuning_reference: float | None = None) -> RidgeResult:
    """The ridge of a speed grid (see the module docstring).

    Args:
        frequencies_hz: (F,) ascending drive frequencies.
        forces_n: (G,) ascending uniform leg forces (G >= 3).
        speed_m_s: (F, G) mean forward speed (NaN where a run failed).
        spec, fluid, head, drive: the fish and the modal boundary condition
            (``fishsim.modes.ModalAnalysis``).
        detuning_reference: r for ``detuned_match_force_n`` (default: the measured mean
            detuning).

    Raises:
        ValueError: shapes that do not match, or fewer than 3 forces.
    """
    from fishsim.modes import FrequencyOutOfBandError, ModalAnalysis

    freqs = np.asarray(frequencies_hz, dtype=float)
    forces = np.asarray(forces_n, dtype=float)
    speed = np.asarray(speed_m_s, dtype=float)
    if speed.shape != (freqs.size, forces.size):
        raise ValueError(f"speed grid must have shape (F, G) = ({freqs.size}, {forces.size}), got {speed.shape}")
    if forces.size < 3:
        raise ValueError(f"the ridge needs at least 3 forces in the grid, got {forces.size}")
    analysis = ModalAnalysis(spec, head, drive, fluid)
    n = analysis.n_modules

    def match(f: float, r: float) -> float:
        try:
            return float(analysis.match(f, detuning=r).parameter)
        except FrequencyOutOfBandError:
            return math.nan

    raw = []
    for i, f in enumerate(freqs):
        best, best_speed, interior = parabola_argmax(forces, speed[i])
        if math.isfinite(best):
            k = float(analysis.module_stiffness(np.full((n, 2), best))[0])
            f1 = analysis.first_frequency(np.full((n, 2), best))
        else:
            k = f1 = math.nan
        raw.append((float(f), best, best_speed, interior, k, f1, float(f) / f1 if f1 > 0 else math.nan))
    inner = [p for p in raw if p[3]]
    mean_r = float(np.mean([p[6] for p in inner])) if inner else math.nan
    r_ref = detuning_reference if detuning_reference is not None else mean_r
    points = tuple(RidgePoint(f, best, sp, interior, k, f1, r, match(f, 1.0),
                              match(f, r_ref) if math.isfinite(r_ref) else math.nan)
                   for f, best, sp, interior, k, f1, r in raw)
    if len(inner) >= 2:
        fi = np.array([p[0] for p in inner])
        n_exp = float(np.polyfit(np.log(fi), np.log([p[4] for p in inner]), 1)[0])
        slope = float(np.polyfit(fi, [p[1] for p in inner], 1)[0])
        modal = np.array([p.modal_match_force_n for p in points if p.interior])
        ok = np.isfinite(modal)
        modal_slope = float(np.polyfit(fi[ok], modal[ok], 1)[0]) if ok.sum() >= 2 else math.nan
    else:
        n_exp = slope = modal_slope = math.nan
    return RidgeResult(points, n_exp, slope, modal_slope, mean_r)

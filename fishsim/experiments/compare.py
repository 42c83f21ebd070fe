"""Matched schedule versus the best single fixed internal force over a stepped drive-frequency
profile, from the rows of a ``[compare]`` scenario (run 0: matched, runs 1..: one fixed
uniform force each; one row per constant-frequency step, see ``fishsim.experiments.sweep``).

Band means weight every step of the profile equally (the shipped profiles hold every
frequency equally long). The best fixed force is the one of highest band-mean speed. The
margin is matched band-mean speed / best fixed band-mean speed - 1. Cost of transport per step
is the metric of each row (mean drive power / (mass x mean speed), J/(kg m)); its band mean is
the mean over steps.

Also :func:`period_mean_series`: a time series averaged over one local drive period (for the
speed and power over time figures).

Units: Hz, N, m/s, W, J/(kg m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["MatchedVsFixed", "compare_matched_fixed", "period_mean_series"]


@dataclass(frozen=True)
class MatchedVsFixed:
    """Per-step and band-mean metrics of the matched schedule and the fixed forces.

    Shapes: S steps, K fixed forces.

    Attributes:
        frequencies_hz: (S,) drive frequency of each step.
        matched_force_n: (S,) mean commanded force of the matched run in each step.
        matched_speed_m_s, matched_power_w, matched_cot: (S,) the matched run per step.
        fixed_forces_n: (K,) the fixed forces.
        fixed_speed_m_s, fixed_power_w, fixed_cot: (K, S) each fixed run per step.
        best_fixed_force_n: the fixed force of highest band-mean speed.
        matched_mean_speed_m_s, best_fixed_mean_speed_m_s: band means.
        speed_margin: matched / best fixed band-mean speed - 1.
        matched_mean_cot, best_fixed_mean_cot: band-mean cost of transport.
    """

    frequencies_hz: NDArray[np.float64]
    matched_force_n: NDArray[np.float64]
    matched_speed_m_s: NDArray[np.float64]
    matched_power_w: NDArray[np.float64]
    matched_cot: NDArray[np.float64]
    fixed_forces_n: NDArray[np.float64]
    fixed_speed_m_s: NDArray[np.float64]
    fixed_power_w: NDArray[np.float64]
    fixed_cot: NDArray[np.float64]
    best_fixed_force_n: float
    matched_mean_speed_m_s: float
    best_fixed_mean_speed_m_s: float
    speed_margin: float
    matched_mean_cot: float
    best_fixed_mean_cot: float

    @property
    def best_fixed_index(self) -> int:
        """Index of the best fixed force in ``fixed_forces_n``."""
        return int(np.flatnonzero(self.fixed_forces_n == self.best_fixed_force_n)[0])

    def table(self) -> list[dict[str, Any]]:
        """Rows: one per step, then a band-mean row (step = "band mean")."""
        k = self.best_fixed_index
        rows = []
        for s, f in enumerate(self.frequencies_hz):
            rows.append({"step": s, "frequency_hz": f, "matched_force_n": self.matched_force_n[s],
                         "matched_speed_m_s": self.matched_speed_m_s[s],
                         "best_fixed_speed_m_s": self.fixed_speed_m_s[k, s],
                         "matched_power_w": self.matched_power_w[s], "best_fixed_power_w": self.fixed_power_w[k, s],
                         "matched_cot_j_kg_m": self.matched_cot[s], "best_fixed_cot_j_kg_m": self.fixed_cot[k, s],
                         "best_fixed_force_n": self.best_fixed_force_n})
        rows.append({"step": "band mean", "frequency_hz": math.nan, "matched_force_n": float(np.mean(self.matched_force_n)),
                     "matched_speed_m_s": self.matched_mean_speed_m_s,
                     "best_fixed_speed_m_s": self.best_fixed_mean_speed_m_s,
                     "matched_power_w": float(np.mean(self.matched_power_w)),
                     "best_fixed_power_w": float(np.mean(self.fixed_power_w[k])),
                     "matched_cot_j_kg_m": self.matched_mean_cot, "best_fixed_cot_j_kg_m": self.best_fixed_mean_cot,
                     "best_fixed_force_n": self.best_fixed_force_n})
        return rows

    def summary_lines(self) -> list[str]:
        """Human-readable lines (what ``fishsim run`` prints)."""
        lines = ["matched vs best fixed force (per step of the drive profile):",
                 f"  {'f (Hz)':>7} {'matched F (N)':>13} {'matched U':>9} {'fixed U':>9} {'matched P':>9} {'fixed P':>9}"]
        k = self.best_fixed_index
        for s, f in enumerate(self.frequencies_hz):
            lines.append(f"  {f:7.3f} {self.matched_force_n[s]:13.2f} {self.matched_speed_m_s[s]:9.4f} "
                         f"{self.fixed_speed_m_s[k, s]:9.4f} {self.matched_power_w[s]:9.4f} {self.fixed_power_w[k, s]:9.4f}")
        lines.append(f"  band-mean speed: matched {self.matched_mean_speed_m_s:.4f} m/s, best fixed "
                     f"({self.best_fixed_force_n:g} N) {self.best_fixed_mean_speed_m_s:.4f} m/s, "
                     f"margin {100 * self.speed_margin:+.2f} %")
        lines.append(f"  band-mean cost of transport: matched {self.matched_mean_cot:.4f}, best fixed "
                     f"{self.best_fixed_mean_cot:.4f} J/(kg m)")
        return lines


def _f(row: dict[str, Any], key: str) -> float:
    value = row.get(key)
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def compare_matched_fixed(rows: list[dict[str, Any]]) -> MatchedVsFixed:
    """Compare the matched run (force_n NaN) with the fixed-force runs, step by step.

    Raises:
        ValueError: no matched run, no fixed run, or runs with different steps.
    """
    by_run: dict[int, list[dict[str, Any]]] = {}
    for r in rows:
        by_run.setdefault(int(r["run"]), []).append(r)
    matched = [rs for rs in by_run.values() if not math.isfinite(_f(rs[0], "force_n"))]
    fixed = sorted((rs for rs in by_run.values() if math.isfinite(_f(rs[0], "force_n"))),
                   key=lambda rs: _f(rs[0], "force_n"))
    if len(matched) != 1 or not fixed:
        raise ValueError(f"need one matched run and at least one fixed-force run, got {len(matched)} and {len(fixed)}")

    def per_step(rs, key):
        return np.array([_f(r, key) for r in sorted(rs, key=lambda r: int(r["segment"]))])

    m = matched[0]
    freqs = per_step(m, "drive_frequency_hz")
    for rs in fixed:
        if not np.allclose(per_step(rs, "drive_frequency_hz"), freqs, equal_nan=True):
            raise ValueError("every run must have the same drive-frequency steps")
    fixed_forces = np.array([_f(rs[0], "force_n") for rs in fixed])
    fs = np.array([per_step(rs, "mean_speed_m_s") for rs in fixed])
    fp = np.array([per_step(rs, "mean_drive_power_w") for rs in fixed])
    fc = np.array([per_step(rs, "cost_of_transport_j_kg_m") for rs in fixed])
    band = np.mean(fs, axis=1)  # NaN (a failed run) never wins
    k = int(np.nanargmax(np.where(np.isfinite(band), band, -np.inf)))
    ms = per_step(m, "mean_speed_m_s")
    mc = per_step(m, "cost_of_transport_j_kg_m")
    return MatchedVsFixed(freqs, per_step(m, "mean_force_command_n"), ms, per_step(m, "mean_drive_power_w"), mc,
                          fixed_forces, fs, fp, fc, float(fixed_forces[k]), float(np.mean(ms)), float(band[k]),
                          float(np.mean(ms) / band[k] - 1.0), float(np.mean(mc)), float(np.mean(fc[k])))


def period_mean_series(t: NDArray[np.float64], y: NDArray[np.float64],
                       frequency_hz: NDArray[np.float64]) -> NDArray[np.float64]:
    """(T,) y (T,) averaged over the one local drive period 1/f(t) centred on each sample
    (trapezoid on the samples; NaN where the window leaves the record). t uniform, s."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    dt = float(t[1] - t[0])
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * dt)])
    half = 0.5 / np.asarray(frequency_hz, dtype=float)
    lo, hi = t - half, t + half
    ok = (lo >= t[0]) & (hi <= t[-1])
    out = np.full(t.shape, np.nan)
    out[ok] = (np.interp(hi[ok], t, cum) - np.interp(lo[ok], t, cum)) / (hi[ok] - lo[ok])
    return out

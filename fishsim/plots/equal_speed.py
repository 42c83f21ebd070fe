"""Figures of equal-speed / equal-thrust sweeps (a ``[target]`` scenario), written atomically.

* ``equal_speed_cost_and_power.png``: cost of transport and mean drive power at the target
  against internal force, one line per drive frequency, each frequency's linear modal match
  force (first wet mode = drive frequency, :mod:`fishsim.modes`) as a dashed line of its colour;
* ``tuning_gain.png``: the lowest CoT at each frequency (tuned) against the best single force
  for the whole band (fixed), and their ratio (:func:`fishsim.experiments.trends.tuning_gain`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from fishsim.plots.canvas import new_figure, save_png

__all__ = ["write_equal_speed_figures"]


def write_equal_speed_figures(rows: list[dict[str, Any]], out_dir: str | Path, spec, fluid, head: str,
                              drive: str, target_label: str) -> list[Path]:
    """Write the figures of the module docstring into ``out_dir``; returns their paths (the gain
    figure only when :func:`~fishsim.experiments.trends.tuning_gain` has enough finished runs)."""
    from fishsim.experiments.trends import grid, tuning_gain
    from fishsim.modes import FrequencyOutOfBandError, ModalAnalysis

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    freqs, forces, cot = grid(rows, "cost_of_transport_j_kg_m")
    _, _, power = grid(rows, "mean_drive_power_w")
    analysis = ModalAnalysis(spec, head, drive, fluid)
    fig = new_figure((7.2, 7.0))
    ax_c, ax_p = fig.subplots(2, 1, sharex=True)
    colours = [f"C{i % 10}" for i in range(freqs.size)]
    for i, f in enumerate(freqs):
        ax_c.plot(forces, cot[i], "o-", color=colours[i], label=f"{f:g} Hz")
        ax_p.plot(forces, power[i], "o-", color=colours[i])
        try:
            match = analysis.match(float(f)).parameter
        except FrequencyOutOfBandError:
            match = math.nan
        if math.isfinite(match):
            for ax in (ax_c, ax_p):
                ax.axvline(match, color=colours[i], ls="--", lw=1.0)
    ax_c.set_ylabel("cost of transport (J/(kg m))")
    ax_c.set_title(f"At equal {target_label}: dashed = modal match force (first wet mode = drive)", fontsize=10)
    ax_c.legend(fontsize=8, title="drive frequency")
    ax_p.set_ylabel("mean drive power (W)")
    ax_p.set_xlabel("uniform internal force (N)")
    for ax in (ax_c, ax_p):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    paths = [out / "equal_speed_cost_and_power.png"]
    save_png(fig, paths[0], dpi=110)
    try:
        gain = tuning_gain(rows)
    except ValueError:
        return paths
    fig = new_figure((7.2, 6.0))
    ax, ax_g = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    ax.plot(gain.frequencies_hz, gain.tuned_cot, "o-", label="tuned: best force at each frequency")
    for f, c, force in zip(gain.frequencies_hz, gain.tuned_cot, gain.tuned_force_n):
        ax.annotate(f"{force:g} N", (f, c), textcoords="offset points", xytext=(0, 6), fontsize=7, ha="center")
    ax.plot(gain.frequencies_hz, gain.fixed_cot, "s--", label=f"fixed: best single force ({gain.fixed_force_n:g} N)")
    ax.set_ylabel("cost of transport (J/(kg m))")
    ax.set_title(f"Tuned vs fixed stiffness at equal {target_label}")
    ax.legend(fontsize=8)
    ax_g.plot(gain.frequencies_hz, gain.gain, "k^-")
    ax_g.axhline(1.0, color="0.6", lw=0.8)
    ax_g.set_ylabel("gain CoT_fixed / CoT_tuned")
    ax_g.set_xlabel("drive frequency (Hz)")
    for a in (ax, ax_g):
        a.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out / "tuning_gain.png")
    save_png(fig, paths[1], dpi=110)
    return paths

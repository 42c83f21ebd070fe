"""Tethered response against the damped-mode prediction (written atomically, :mod:`fishsim.plots.canvas`).

``damped_response.png``: for each internal force, module 1's amplitude per drive angle and the
trailing edge's peak-to-peak excursion against drive frequency, measured (markers, the sweep's
``module_amplitude_rad_1`` and ``tail_amplitude_m``) and predicted by
:class:`fishsim.damped_modes.DampedModalAnalysis` (lines), the undamped first mode dotted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from fishsim.plots.canvas import new_figure, save_png

__all__ = ["write_damped_response_figure"]


def write_damped_response_figure(rows: list[dict[str, Any]], out_dir: str | Path, spec, fluid,
                                 flow_speed_m_s: float, drive_amplitude_rad: float) -> Path:
    """Write ``damped_response.png`` into ``out_dir`` (module docstring) and return its path."""
    from fishsim.damped_modes import DampedModalAnalysis
    from fishsim.experiments.trends import grid

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    freqs, forces, module = grid(rows, "module_amplitude_rad_1")
    _, _, tail = grid(rows, "tail_amplitude_m")
    an = DampedModalAnalysis(spec, "clamped", flow_speed_m_s, fluid)
    dense = np.linspace(freqs.min(), freqs.max(), 80)
    fig = new_figure((7.2, 7.0))
    ax_m, ax_t = fig.subplots(2, 1, sharex=True)
    for j, force in enumerate(forces):
        c = f"C{j % 10}"
        fr = an.frequency_response(float(force), dense, drive_amplitude_rad, module=0)
        ax_m.plot(dense, fr.module_amplitude[:, 0], "-", color=c, label=f"{force:g} N predicted")
        ax_m.plot(freqs, module[:, j] / drive_amplitude_rad, "o", color=c, label=f"{force:g} N simulated")
        ax_t.plot(dense, fr.tail_amplitude_m, "-", color=c)
        ax_t.plot(freqs, tail[:, j], "o", color=c)
        for ax in (ax_m, ax_t):
            ax.axvline(fr.undamped_first_hz, color=c, ls=":", lw=1.0)
    ax_m.set_ylabel("module 1 amplitude / drive amplitude")
    ax_m.set_title(f"Tethered in {flow_speed_m_s:g} m/s, drive {drive_amplitude_rad:g} rad: damped model (lines) "
                   "vs simulation\n(dotted: undamped first mode)", fontsize=9)
    ax_m.legend(fontsize=7, ncol=2)
    ax_t.set_ylabel("tail excursion, peak to peak (m)")
    ax_t.set_xlabel("drive frequency (Hz)")
    for ax in (ax_m, ax_t):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "damped_response.png"
    save_png(fig, path, dpi=110)
    return path

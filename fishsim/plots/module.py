"""The paper's theory curves for one module (Li et al., figs. 6-9) as PNG files.

Each figure is a :class:`Curve` (the data, axis labels with units, title) so that tests can
check the data behind a picture. Drawing uses matplotlib's object API on the Agg canvas
(``matplotlib.figure.Figure``), never ``pyplot``, so no global figure state is left behind.

Parameters are the paper's: l_0 = 288 mm, k' = 4.1 N/mm, f_10 = 60 N; figs. 6-7 use
r_a = r_b = 50 mm; figs. 8-9 take L_c from eq. 20 and hold the other radius at
:data:`OTHER_RADIUS` = 50 mm (the paper's test-rig radius; it does not say which value
it used).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fishsim.design import DEFAULT_READING, DesignProblem, Reading
from fishsim.plots.canvas import new_figure, save_png
from fishsim.raprpm import MM, N_PER_MM, ModuleGeometry

__all__ = ["Curve", "OTHER_RADIUS", "module_curves", "write_module_figures"]

L_0 = 288 * MM
LEG_STIFFNESS = 4.1 * N_PER_MM
FORCE = 60.0
RADIUS = 50 * MM
OTHER_RADIUS = 50 * MM
"""Radius held fixed in figs. 8-9 while the other one is swept, m."""


@dataclass(frozen=True)
class Curve:
    """One theory curve: y (n,) against x (n,), in the units of the axis labels."""

    filename: str
    title: str
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    xlabel: str
    ylabel: str
    mark_x: float | None = None  # a vertical marker (e.g. eq. 20's L_c)


def _fig6(L_c: float, tag: str) -> Curve:
    g = ModuleGeometry(RADIUS, RADIUS, L_0, L_c, LEG_STIFFNESS)
    force = np.linspace(0.0, 120.0, 121)
    total = g.stiffness(0.0, force).total
    return Curve(
        filename=f"fig6{tag}_total_stiffness_vs_force_Lc{round(L_c / MM)}mm.png",
        title=f"Fig. 6({tag}): K vs f, r_a = r_b = 50 mm, L_c = {L_c / MM:g} mm (no tuning)",
        x=force, y=np.asarray(total, float),
        xlabel="internal force f_10 (N)", ylabel="total stiffness K at q = 0 (N·m/rad)",
    )


def _fig7() -> Curve:
    L_c = np.linspace(0.0, L_0, 289)
    k_a = np.array([ModuleGeometry(RADIUS, RADIUS, L_0, lc, LEG_STIFFNESS).stiffness(0.0, FORCE).active
                    for lc in L_c])
    return Curve(
        filename="fig7_active_stiffness_vs_Lc.png",
        title="Fig. 7: K_a vs L_c, r_a = r_b = 50 mm, f = 60 N",
        x=L_c / MM, y=k_a, xlabel="L_c (mm)", ylabel="active stiffness K_a at q = 0 (N·m/rad)",
        mark_x=L_0 / 2 / MM,
    )


def _sweeps(reading: Reading) -> list[Curve]:
    # mu is irrelevant to the curves; the problem object only supplies the evaluations.
    problem = DesignProblem(mu=1.0, l_0=L_0, leg_stiffness=LEG_STIFFNESS, force=FORCE, reading=reading)
    r_a = np.linspace(10 * MM, 100 * MM, 91)
    r_b = np.linspace(10 * MM, 130 * MM, 121)
    other = f"{OTHER_RADIUS / MM:g} mm"
    curves = []
    for fig, what, fn, label in (
        ("8", "ratio", problem.objective, "K_a/K_p at q = 0 (–)"),
        ("9", "robustness", problem.robustness, "ΔK_a/K_a0 over q ∈ [0, 0.1] rad (–)"),
    ):
        curves.append(Curve(
            filename=f"fig{fig}a_{what}_vs_ra.png",
            title=f"Fig. {fig}(a): vs r_a, r_b = {other}, L_c by eq. 20, f = 60 N"
            + (f", reading {reading}" if fig == "9" else ""),
            x=r_a / MM, y=np.asarray(fn(r_a, OTHER_RADIUS), float), xlabel="r_a (mm)", ylabel=label,
        ))
        curves.append(Curve(
            filename=f"fig{fig}b_{what}_vs_rb.png",
            title=f"Fig. {fig}(b): vs r_b, r_a = {other}, L_c by eq. 20, f = 60 N"
            + (f", reading {reading}" if fig == "9" else ""),
            x=r_b / MM, y=np.asarray(fn(OTHER_RADIUS, r_b), float), xlabel="r_b (mm)", ylabel=label,
        ))
    # order: 8a, 8b, 9a, 9b
    return curves


def module_curves(reading: Reading = DEFAULT_READING) -> list[Curve]:
    """The seven curves: fig. 6(a) L_c = 0, 6(b) L_c = l_0, 7, 8(a), 8(b), 9(a), 9(b)."""
    return [_fig6(0.0, "a"), _fig6(L_0, "b"), _fig7(), *_sweeps(reading)]


def _draw(curve: Curve, path: Path) -> None:
    fig = new_figure((6.4, 4.4))
    ax = fig.add_subplot()
    ax.plot(curve.x, curve.y, lw=2, color="C0", label="theory (exact model)")
    if curve.mark_x is not None:
        ax.axvline(curve.mark_x, color="C3", ls="--", lw=1, label=f"eq. 20: {curve.mark_x:g}")
    ax.set_xlabel(curve.xlabel)
    ax.set_ylabel(curve.ylabel)
    ax.set_title(curve.title, fontsize=9)
    lo, hi = float(np.min(curve.y)), float(np.max(curve.y))
    if hi - lo < 1e-6 * max(abs(hi), 1.0):  # a flat curve: show it flat, not as noise
        ax.set_ylim(0.0, 1.5 * hi if hi > 0 else 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, path)


def write_module_figures(out_dir: str | Path, reading: Reading = DEFAULT_READING) -> list[Path]:
    """Write the seven PNGs into ``out_dir`` (created if missing); returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for curve in module_curves(reading):
        path = out / curve.filename
        _draw(curve, path)
        paths.append(path)
    return paths

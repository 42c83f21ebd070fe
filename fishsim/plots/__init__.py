"""Figures as PNG files (matplotlib's object API on the Agg canvas, never ``pyplot``).

:mod:`~fishsim.plots.module`: the paper's theory curves for one module (figs. 6-9);
:mod:`~fishsim.plots.sweep`: the figures of a sweep (heat maps over drive frequency and
internal force, resonance curves, tethered thrust, matched vs fixed);
:mod:`~fishsim.plots.equal_speed`: equal-speed sweeps (cost and power against force, tuning
gain); :mod:`~fishsim.plots.damped`: a tethered response against the damped-mode
prediction. Every figure is written atomically (:mod:`fishsim.atomic`).
"""

from fishsim.plots.module import OTHER_RADIUS, Curve, module_curves, write_module_figures
from fishsim.plots.sweep import (EFFICIENCY_MAPS, SHIPPED_EFFICIENCY_MAPS, EfficiencyMap, best_force_per_frequency,
                                 first_mode_curve, grid_from_rows, write_efficiency_figures,
                                 write_matched_vs_fixed_figures, write_sweep_figures, write_thrust_figure)

__all__ = ["Curve", "OTHER_RADIUS", "module_curves", "write_module_figures", "grid_from_rows", "first_mode_curve",
           "write_sweep_figures", "write_thrust_figure", "write_matched_vs_fixed_figures", "best_force_per_frequency",
           "EfficiencyMap", "EFFICIENCY_MAPS", "SHIPPED_EFFICIENCY_MAPS", "write_efficiency_figures"]

"""Compile (or load from numba's cache) the kernels ahead of the first real run.

Kept apart from :mod:`fishsim.sim.kernels` because it builds a fish through
:class:`fishsim.sim.dynamics.FishDynamics`, which itself imports the kernel module: the two stay
free of each other's imports.
"""

from __future__ import annotations

import time

__all__ = ["compile_kernels"]


def compile_kernels() -> float:
    """Compile (or load from numba's cache) the derivative and the fused RK4 step on a tiny fish;
    returns the wall time, s."""
    from fishsim.body import default_fish
    from fishsim.hydro import FluidSpec
    from fishsim.sim.dynamics import FishDynamics

    t0 = time.perf_counter()
    dyn = FishDynamics(default_fish(1), fluid=FluidSpec(), backend="numba")
    x = dyn.initial_state()
    dyn.derivative(0.0, x)
    dyn.rk4_step(0.0, x, 1e-3)  # the fused step Simulator.run takes
    return time.perf_counter() - t0

"""Compile (or load from numba's cache) the kernels ahead of the first real run.

Kept apart from :mod:`fishsim.sim.kernels` because it builds a fish through
:class:`fishsim.sim.dynamics.FishDynamics`, which itself imports the kernel module: the two stay
free of each other's imports.
"""

from __future__ import annotations

import time

__all__ = ["compile_kernels", "kernels_cached"]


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


def kernels_cached() -> bool | None:
    """Whether numba's cache holds machine code for this source of the kernel, the fused RK4
    step and the batch engine's serial entry points that ``Simulator.run`` and the sweeps call
    (so a run starts in well under a second); False when the first run will compile (up to
    a minute or two), None when it cannot tell (a numba whose cache layout differs).

    Reads numba's on-disk index (``Dispatcher._cache``; numba drops entries whose source
    changed), compiles nothing.
    """
    try:
        from fishsim.sim.compiled import batch
        from fishsim.sim.compiled.physics import fish_physics_packed
        from fishsim.sim.kernels import rk4_packed

        entry_points = (fish_physics_packed, rk4_packed, batch.advance_batch_serial, batch.initial_state)
        return all(bool(d._cache._cache_file._load_index()) for d in entry_points)
    except Exception:  # private numba API: unknown rather than wrong
        return None

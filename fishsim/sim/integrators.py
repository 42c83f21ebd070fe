"""Fixed-step integrators over the flat state x = [q (nq), v (nv), actuator forces (2N)].

Each takes ``derivative(t, x) -> xdot`` and an optional ``k1`` (the derivative at (t, x),
already computed by the caller for its checks), and returns the state after one step h (s).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["Derivative", "rk4_step", "semi_implicit_euler_step", "INTEGRATORS", "IntegratorName"]

Derivative = Callable[[float, NDArray[np.float64]], NDArray[np.float64]]
IntegratorName = Literal["rk4", "semi_implicit_euler"]


def rk4_step(f: Derivative, t: float, x: NDArray[np.float64], h: float, nq: int,
             k1: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Classical 4th-order Runge-Kutta step (global error O(h^4)); ``nq`` is unused."""
    if k1 is None:
        k1 = f(t, x)
    half = 0.5 * h
    k2 = f(t + half, x + half * k1)
    k3 = f(t + half, x + half * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def semi_implicit_euler_step(f: Derivative, t: float, x: NDArray[np.float64], h: float, nq: int,
                             k1: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Symplectic (semi-implicit) Euler: v+ = v + h vdot(q, v); q+ = q + h v+; forces explicit.

    One derivative evaluation per step, first order. In (q, v) with a configuration-dependent
    mass matrix it is not a symplectic map, so energy is not bounded; it is the cheap option
    for smooth, damped (wet) runs. Requires nq = nv (true for the fish: planar joints only).
    """
    if k1 is None:
        k1 = f(t, x)
    out = x + h * k1
    out[:nq] = x[:nq] + h * out[nq:2 * nq]
    return out


INTEGRATORS: dict[str, Callable[..., NDArray[np.float64]]] = {
    "rk4": rk4_step,
    "semi_implicit_euler": semi_implicit_euler_step,
}
"""Integrator name -> step function."""

"""Resistive (Morison) drag integrated along each segment with Gauss-Legendre points.

Model (cross-flow principle, velocities relative to the current). At the point xi in
[-L/2, L/2] along a segment's local x axis from its centre the relative velocity is
(v_t, v_n) = (u, v + r xi) for the relative twist (u, v, r). Per unit length the fluid applies

    normal:      f_n = -1/2 rho C_D d |v_n| v_n      (d = depth, the frontal height)
    tangential:  f_t = -1/2 rho C_f P |v_t| v_t      (P = wetted perimeter of the elliptic
                                                     depth x width section, SegmentShape)

and the wrench about the centre is (F_x, F_y, M_z) = (int f_t, int f_n, int xi f_n). The
tangential part is exact (v_t is uniform along a rigid planar segment); the normal integrals
use ``gauss_points`` Gauss-Legendre nodes.

Quadrature error. |v_n| v_n has a kink in its second derivative where v_n changes sign inside
the segment, so Gauss-Legendre converges only algebraically there (it is exact, up to rounding,
for a segment whose v_n keeps one sign: the integrand is then a polynomial of degree 3).
Worst case, a segment spinning about its centre (v_n = r xi, moment -rho C_D d r|r| L^4/64):
the relative error of the moment is +0.41 % with the default 5 points, -0.90 % with 4,
-0.058 % with 8, -1.6e-3 % with 20 and -2.8e-6 % with 100; it falls like n^-4
(``tests/test_hydro_drag.py`` checks these numbers).

Power. Every strip's force opposes its relative velocity, so the drag power
int (f_t v_t + f_n v_n) dxi = nu_r . w is never positive.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.base import RelativeFlow, TermOutput
from fishsim.hydro.spec import FluidSpec, SegmentShape

__all__ = ["MorisonDrag"]


class MorisonDrag:
    """Normal cross-flow drag and tangential skin friction of every segment.

    Args:
        fluid: density, ``normal_drag_coefficient`` C_D, ``skin_friction_coefficient`` C_f and
            ``gauss_points``.
        shape: segment ``length``, ``depth`` and wetted perimeter (from depth and width).
    """

    name = "drag"

    def __init__(self, fluid: FluidSpec, shape: SegmentShape) -> None:
        nodes, weights = np.polynomial.legendre.leggauss(fluid.gauss_points)
        half = 0.5 * shape.length[:, None]
        self._nodes = half * nodes[None, :]  # (S, n) xi, m
        self._weights = half * weights[None, :]  # (S, n) dxi weights, m
        self._moment_weights = self._weights * self._nodes  # (S, n) xi dxi, m^2
        # coefficient of |v| v per unit length, kg/m^2
        self._normal = 0.5 * fluid.density * fluid.normal_drag_coefficient * shape.depth
        # tangential force per (|u| u), integrated over the length: kg/m
        self._tangential = 0.5 * fluid.density * fluid.skin_friction_coefficient * shape.wetted_perimeter * shape.length

    def mass_diagonal(self) -> None:
        """Drag has no added mass."""
        return None

    def evaluate(self, flow: RelativeFlow) -> TermOutput:
        """Drag wrench at each segment centre from the relative twist."""
        u, v, r = flow.twist[:, 0], flow.twist[:, 1], flow.twist[:, 2]
        normal_velocity = v[:, None] + r[:, None] * self._nodes  # (S, n)
        load = np.abs(normal_velocity) * normal_velocity  # (S, n)
        wrench = np.empty_like(flow.twist)
        wrench[:, 0] = -self._tangential * np.abs(u) * u
        wrench[:, 1] = -self._normal * np.einsum("sk,sk->s", self._weights, load)
        wrench[:, 2] = -self._normal * np.einsum("sk,sk->s", self._moment_weights, load)
        return TermOutput(wrench, None)

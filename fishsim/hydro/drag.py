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
        half = 0.5 * shape.length[:, None]  # (S, 1), m
        self._nodes = half * nodes[None, :]  # (S, n) xi of the Gauss points, m
        # int g dxi = (L/2) sum_k w_k g(xi_k) and int xi g dxi = (L/2)^2 sum_k w_k x_k g(xi_k):
        # one (S, n) @ (n, 2) product, then per-segment factors
        self._weights = np.stack([weights, weights * nodes], axis=1)  # (n, 2)
        normal = 0.5 * fluid.density * fluid.normal_drag_coefficient * shape.depth  # kg/m^2
        self._normal_factors = -normal[:, None] * np.concatenate([half, half**2], axis=1)  # (S, 2)
        # tangential force per (|u| u), integrated over the length, kg/m
        self._tangential = -0.5 * fluid.density * fluid.skin_friction_coefficient * shape.wetted_perimeter * shape.length

    def local_mass(self) -> None:
        """Drag has no added mass."""
        return None

    def evaluate(self, flow: RelativeFlow) -> TermOutput:
        """Drag wrench at each segment centre from the relative twist."""
        twist = flow.twist
        normal_velocity = twist[:, 1:2] + twist[:, 2:3] * self._nodes  # (S, n), m/s
        load = np.abs(normal_velocity)
        load *= normal_velocity
        wrench = np.empty_like(twist)
        u = twist[:, 0]
        wrench[:, 0] = self._tangential * np.abs(u) * u
        np.multiply(load @ self._weights, self._normal_factors, out=wrench[:, 1:])
        return TermOutput(wrench, None)

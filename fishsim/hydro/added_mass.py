"""Strip-theory added mass of each segment with its Munk and Coriolis terms (Fossen form).

Model. A segment of length L and depth d carries, per unit length, the lateral added mass of
its elliptic section, C_a rho pi d^2 / 4 (potential flow: Newman 1977, sec. 4.13), and none
along its axis (slender body). Integrated over the segment about its centre (a symmetric
strip, so no translation-rotation coupling), the local 3x3 added-mass matrix is

    M_A = diag(m11, m22, m66),   m11 = 0,   m22 = m_a = C_a rho pi d^2 L / 4,   m66 = m_a L^2 / 12.

Kirchhoff's equations for a body in an ideal fluid at rest at infinity give the fluid wrench
(body frame, planar twist nu = (u, v, r), reference point the centre)

    w = -(M_A nudot + C_A(nu) nu),   C_A(nu) nu = (-m22 v r,  m11 u r,  (m22 - m11) u v),

with C_A(nu) = [[0, 0, -m22 v], [0, 0, m11 u], [m22 v, -m11 u, 0]] skew-symmetric (Fossen,
*Handbook of Marine Craft Hydrodynamics*, 2011, sec. 6.3), so nu^T C_A nu = 0: the Coriolis
and Munk parts do no work and the added-mass kinetic energy 1/2 nu^T M_A nu is exchanged with
the body exactly. The third component is the Munk moment: the fluid moment on the body is
-(m22 - m11) u v, which turns a slender body broadside to its motion.

Uniform steady current c (world). In the inertial frame translating with the current the fluid
is at rest at infinity, so Kirchhoff holds with the body's twist relative to that frame,
nu_r = nu - (R^T c, 0). Its body-frame derivative is not nudot: the constant world vector c has
rotating body components, d/dt(R^T c) = -omega x (R^T c) = r (c_y, -c_x) with (c_x, c_y) = R^T c,
so nudot_r = nudot - (r c_y, -r c_x, 0). (No Froude-Krylov force: a uniform steady current has
no pressure gradient.) In generalised coordinates nu = J v and nudot = J vdot + Jdot v, hence

    w = -M_A J vdot - [M_A (Jdot v - (r c_y, -r c_x, 0)) + C_A(nu_r) nu_r],

and summing J_j^T w_j over segments the first part is the implicit mass sum_j J_j^T M_A,j J_j
and the bracket is the bias this term returns (as the wrench without the -M_A nudot part).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.base import RelativeFlow, TermOutput
from fishsim.hydro.spec import FluidSpec, SegmentShape

__all__ = ["StripAddedMass"]


class StripAddedMass:
    """Strip-theory added mass (see the module docstring for the model and its derivation).

    Args:
        fluid: density and ``added_mass_coefficient`` C_a.
        shape: segment ``length`` and ``depth``.
    """

    name = "added_mass"

    def __init__(self, fluid: FluidSpec, shape: SegmentShape) -> None:
        lateral = fluid.added_mass_coefficient * fluid.density * np.pi * shape.depth**2 / 4.0 * shape.length
        self._mass = np.stack([np.zeros_like(lateral), lateral, lateral * shape.length**2 / 12.0], axis=1)
        self._mass.setflags(write=False)
        self._lateral = self._mass[:, 1].copy()  # m22 per segment, kg

    def mass_diagonal(self) -> NDArray[np.float64]:
        """(S, 3) diagonal (0, m_a, m_a L^2/12) of each segment's local M_A, kg, kg, kg m^2."""
        return self._mass

    def evaluate(self, flow: RelativeFlow) -> TermOutput:
        """Bias wrench -[M_A (Jdot v - d/dt (R^T c, 0)) + C_A(nu_r) nu_r] at each centre."""
        twist = flow.twist
        r = twist[:, 2]
        if flow.current_local is None:
            acceleration = flow.drift
        else:
            # nudot_r = nudot - d/dt (R^T c, 0) with d/dt R^T c = r (c_y, -c_x)
            acceleration = flow.drift.copy()
            acceleration[:, 0] -= r * flow.current_local[:, 1]
            acceleration[:, 1] += r * flow.current_local[:, 0]
        wrench = self._mass * acceleration
        np.negative(wrench, out=wrench)
        # -C_A(nu) nu = (m22 v r, -m11 u r, -(m22 - m11) u v), with m11 = 0 for a slender strip
        lateral_momentum = self._lateral * twist[:, 1]
        wrench[:, 0] += lateral_momentum * r
        wrench[:, 2] -= lateral_momentum * twist[:, 0]
        return TermOutput(wrench, None)

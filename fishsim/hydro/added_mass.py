"""Strip-theory added mass of each segment and of the caudal fin, with Munk and Coriolis terms.

Model. A segment of length L and depth d carries, per unit length, the lateral added mass of
its elliptic section, C_a rho pi d^2 / 4 (potential flow: Newman 1977, sec. 4.13), and none
along its axis (slender body). Integrated over the segment about its centre (a symmetric
strip, so no translation-rotation coupling), the segment's local 3x3 added-mass matrix is

    M_A = diag(m11, m22, m66),   m11 = 0,   m22 = m_a = C_a rho pi d^2 L / 4,   m66 = m_a L^2 / 12.

With ``FluidSpec.fin_added_mass`` (on by default, see there), the caudal fin (span s, chord c)
is a strip of the same kind, of length c and depth s,
m_f = C_a rho pi s^2 c / 4, rigidly fixed behind the last segment with its centre at the offset
e = -(L_N/2 + c/2) along the last segment's local x from that segment's centre. The lateral
velocity there is v + r e, so the fin's kinetic energy 1/2 m_f (v + r e)^2 + 1/2 m_f c^2/12 r^2
adds to the last segment's M_A (parallel-axis shift to its centre)

    m22 += m_f,   m26 = m62 = m_f e,   m66 += m_f (c^2/12 + e^2).

(The fin's lateral added mass at the trailing edge per unit length, rho pi s^2 / 4, is also
Lighthill's m(L): the reactive end force in ``fishsim.hydro.lighthill`` is the momentum shed
into the wake, this is the fin's own inertia in the fluid.)

Kirchhoff's equations for a body in an ideal fluid at rest at infinity give the fluid wrench
(body frame, planar twist nu = (u, v, r), reference point the centre), with the fluid momentum
p = M_A nu = (p_x, p_y, h) for any symmetric M_A,

    w = -(M_A nudot + C_A(nu) nu),   C_A(nu) nu = (-r p_y,  r p_x,  u p_y - v p_x),

i.e. force -(pdot_lin + omega x p_lin), moment -(hdot + v x p_lin) (Fossen, *Handbook of
Marine Craft Hydrodynamics*, 2011, sec. 6.3). nu^T C_A(nu) nu = -u r p_y + v r p_x + r (u p_y
- v p_x) = 0: the Coriolis and Munk parts do no work and the added-mass kinetic energy
1/2 nu^T M_A nu is exchanged with the body exactly. For a plain segment (p_x = 0, p_y = m22 v)
the third component is the Munk moment -(m22 - m11) u v, which turns a slender body broadside
to its motion. The Kirchhoff form is invariant under moving the reference point, so the fin
evaluated at its own centre and moved to the segment's centre gives the same wrench.

Uniform steady current c (world). In the inertial frame translating with the current the fluid
is at rest at infinity, so Kirchhoff holds with the body's twist relative to that frame,
nu_r = nu - (R^T c, 0). Its body-frame derivative is not nudot: the constant world vector c has
rotating body components, d/dt(R^T c) = -omega x (R^T c) = r (c_y, -c_x) with (c_x, c_y) = R^T c,
so nudot_r = nudot - (r c_y, -r c_x, 0). (No Froude-Krylov force: a uniform steady current has
no pressure gradient.) In generalised coordinates nu = J v and nudot = J vdot + Jdot v, hence

    w = -M_A J vdot - [M_A (Jdot v - (r c_y, -r c_x, 0)) + C_A(nu_r) nu_r],

and summing J_j^T w_j over segments the first part is the implicit mass sum_j J_j^T M_A,j J_j
and the bracket is the bias this term returns (as the wrench without the -M_A nudot part).
No drag is put on the fin: it is a thin plate edge-on to the along-body flow and its
cross-flow drag is left to a later, separately validated term.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.base import RelativeFlow, TermOutput
from fishsim.hydro.spec import FluidSpec, SegmentShape

__all__ = ["StripAddedMass"]


class StripAddedMass:
    """Strip-theory added mass of the segments and the caudal fin (see the module docstring).

    Args:
        fluid: density and ``added_mass_coefficient`` C_a.
        shape: segment ``length`` and ``depth``; ``fin_span`` and ``fin_chord`` of the fin
            behind the last segment.
    """

    name = "added_mass"

    def __init__(self, fluid: FluidSpec, shape: SegmentShape) -> None:
        strip = fluid.added_mass_coefficient * fluid.density * np.pi / 4.0
        lateral = strip * shape.depth**2 * shape.length
        mass = np.zeros((shape.n_segments, 3, 3))
        mass[:, 1, 1] = lateral
        mass[:, 2, 2] = lateral * shape.length**2 / 12.0
        chord = shape.fin_chord
        fin = strip * shape.fin_span**2 * chord if fluid.fin_added_mass else 0.0  # m_f, kg
        offset = -(shape.length[-1] + chord) / 2.0  # e: fin centre from the last segment's centre, m
        if fin:
            mass[-1, 1, 1] += fin
            mass[-1, 1, 2] += fin * offset
            mass[-1, 2, 1] += fin * offset
            mass[-1, 2, 2] += fin * (chord**2 / 12.0 + offset**2)
        mass.setflags(write=False)
        self._mass = mass
        self.fin_mass = float(fin)
        """m_f = C_a rho pi s^2 c / 4, the fin strip's lateral added mass, kg (0 when switched off)."""
        self.fin_offset = float(offset)
        """e, the fin centre's local x from the last segment's centre, m (negative: behind)."""

    def local_mass(self) -> NDArray[np.float64]:
        """(S, 3, 3) symmetric local M_A of each segment about its centre (fin in the last one);
        rows/columns (v_x, v_y, omega_z), units kg, kg m, kg m^2 accordingly. Read-only."""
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
        wrench = np.einsum("sij,sj->si", self._mass, acceleration)
        np.negative(wrench, out=wrench)
        # -C_A(nu) nu = (r p_y, -r p_x, -(u p_y - v p_x)) with p = M_A nu
        momentum = np.einsum("sij,sj->si", self._mass, twist)
        wrench[:, 0] += r * momentum[:, 1]
        wrench[:, 1] -= r * momentum[:, 0]
        wrench[:, 2] -= twist[:, 0] * momentum[:, 1] - twist[:, 1] * momentum[:, 0]
        return TermOutput(wrench, None)

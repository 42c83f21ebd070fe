"""Lighthill's large-amplitude reactive force at the trailing edge.

Theory. In Lighthill's elongated-body theory (Lighthill 1971, Proc. R. Soc. B 179:125; used for
multibody swimming robots by Porez, Boyer & Ijspeert, IJRR 2014) the reactive force on the fish
is minus the rate of change of the lateral fluid momentum m w n along the body plus the momentum
and pressure fluxes at the trailing edge. The distributed part is the strip added mass
(:mod:`fishsim.hydro.added_mass`); this term is the trailing-edge flux only.

Tail kinematics (tail frame: t = local x, forward towards the head; n = local y). With the
tail's velocity relative to the current split into u = v_rel . t (positive when the flow passes
the tail from head to tail, i.e. the body moves forward through the water) and w = v_rel . n,
and m(L) = beta rho pi s^2 / 4 the virtual mass per unit length at a trailing edge of span s,

    F_tail = m(L) sigma(u) [ 1/2 w^2 t - u w n ].

Signs. In Lighthill's own convention (t pointing to the tail, u measured backwards) this is his
m [u w n - 1/2 w^2 t]. They are fixed by the small-amplitude limit: a body held in a stream U
(flowing head to tail) with lateral displacement h has u = U + O(h^2) and w = h_t - U h_x here
(x forward), n_x = -h_x, so the mean forward force is
<1/2 m w^2 + m U w h_x> = 1/2 m [<h_t^2> - U^2 <h_x^2>], Lighthill's 1960 thrust (JFM 9:305),
positive (thrust towards the head) when the wave is faster than the stream.

Energy and the shedding condition. The power of the force on the tail relative to the fluid is
F . v_rel = m sigma [1/2 w^2 u - u w^2] = -1/2 m sigma u w^2, which is <= 0 for u >= 0. The
theory holds only while the wake sheds from the trailing edge (u > 0). For u <= 0 (flow passing
the tail from tail to head) the model applies no force: sigma(u) = 0. sigma = 1 for u > 0 by
default; with ``lighthill_switch_speed`` u_s > 0 it ramps linearly, sigma = clip(u / u_s, 0, 1),
which makes the force continuous in u. Either way the term never adds energy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.base import RelativeFlow, TermOutput
from fishsim.hydro.spec import FluidSpec, SegmentShape

__all__ = ["LighthillTail", "lighthill_force"]


def lighthill_force(
    virtual_mass: float, relative_velocity: NDArray[np.float64], switch_speed: float = 0.0
) -> NDArray[np.float64]:
    """Trailing-edge force in the tail frame (see the module docstring).

    Args:
        virtual_mass: m(L), kg/m.
        relative_velocity: (2,) tail velocity relative to the current in the tail frame
            (u forward along the body, w to the left), m/s.
        switch_speed: u_s >= 0 of the shedding switch, m/s (0 = step at u = 0).

    Returns:
        (2,) force (along t, along n) on the tail, N.
    """
    u, w = relative_velocity[0], relative_velocity[1]
    if u <= 0.0:
        return np.zeros(2)
    gain = virtual_mass if (switch_speed <= 0.0 or u >= switch_speed) else virtual_mass * u / switch_speed
    return np.array([0.5 * gain * w * w, -gain * u * w])


class LighthillTail:
    """The trailing-edge term of Lighthill's large-amplitude elongated-body theory.

    Args:
        fluid: density, ``lighthill_beta`` and ``lighthill_switch_speed``.
        shape: ``fin_span`` s of the trailing edge.
    """

    name = "lighthill"

    def __init__(self, fluid: FluidSpec, shape: SegmentShape) -> None:
        self.virtual_mass = fluid.lighthill_beta * fluid.density * np.pi * shape.fin_span**2 / 4.0
        """m(L) = beta rho pi s^2 / 4, kg/m."""
        self.switch_speed = fluid.lighthill_switch_speed

    def mass_diagonal(self) -> None:
        """The trailing-edge flux adds no mass (the distributed part is the strip added mass)."""
        return None

    def evaluate(self, flow: RelativeFlow) -> TermOutput:
        """Local tail force from the tail's relative twist (None while the tail does not shed)."""
        if flow.tail_twist[0] <= 0.0:
            return TermOutput(None, None)
        return TermOutput(None, lighthill_force(self.virtual_mass, flow.tail_twist[:2], self.switch_speed))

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

    F_tail = m(L) [ 1/2 w^2 t - u w n ]   (u > 0, the wake shedding from the trailing edge).

Signs. In Lighthill's own convention (t pointing to the tail, u measured backwards) this is his
m [u w n - 1/2 w^2 t]. They are fixed by the small-amplitude limit: a body held in a stream U
(flowing head to tail) with lateral displacement h has u = U + O(h^2) and w = h_t - U h_x here
(x forward), n_x = -h_x, so the mean forward force is
<1/2 m w^2 + m U w h_x> = 1/2 m [<h_t^2> - U^2 <h_x^2>], Lighthill's 1960 thrust (JFM 9:305),
positive (thrust towards the head) when the wave is faster than the stream.

Energy and the shedding condition. With u+ = max(u, 0) the model applies

    F_tail = m(L) [ 1/2 w^2 t - u+ w n ].

While the wake sheds from the trailing edge (u > 0) this is Lighthill's force, whose power
relative to the fluid is F . v_rel = m [1/2 w^2 u - u w^2] = -1/2 m u w^2 <= 0. For u <= 0 (flow
passing the tail from tail to head: no wake is convected off the trailing edge) the convective
flux m u w n is dropped and the lateral-momentum pressure term 1/2 m w^2 t is kept; its power is
1/2 m w^2 u <= 0, so the term never adds energy, and the force is continuous at u = 0.
Why not switch the whole force off for u <= 0: a fish starting from rest (u ~ 0) then loses its
main thrust whenever the tail's tangential velocity dips below zero, and the default fish was
seen trapped swimming backwards (-0.1 m/s at 1 Hz, -0.16 m/s at 3.5 Hz, exact angle drive
0.3 rad, 55 N) where with this model it swims forward at every frequency with St ~ 0.25.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.base import RelativeFlow, TermOutput
from fishsim.hydro.spec import FluidSpec, SegmentShape

__all__ = ["LighthillTail", "lighthill_force"]


def lighthill_force(virtual_mass: float, relative_velocity: NDArray[np.float64]) -> NDArray[np.float64]:
    """Trailing-edge force in the tail frame (see the module docstring).

    Args:
        virtual_mass: m(L), kg/m.
        relative_velocity: (2,) tail velocity relative to the current in the tail frame
            (u forward along the body, w to the left), m/s.

    Returns:
        (2,) force (along t, along n) on the tail, N.
    """
    u, w = float(relative_velocity[0]), float(relative_velocity[1])
    return np.array([0.5 * virtual_mass * w * w, -virtual_mass * max(u, 0.0) * w])


class LighthillTail:
    """The trailing-edge term of Lighthill's large-amplitude elongated-body theory.

    Args:
        fluid: density and ``lighthill_beta``.
        shape: ``fin_span`` s of the trailing edge.
    """

    name = "lighthill"

    def __init__(self, fluid: FluidSpec, shape: SegmentShape) -> None:
        self.virtual_mass = fluid.lighthill_beta * fluid.density * np.pi * shape.fin_span**2 / 4.0
        """m(L) = beta rho pi s^2 / 4, kg/m."""

    def local_mass(self) -> None:
        """The trailing-edge flux adds no mass (the distributed part is the strip added mass)."""
        return None

    def evaluate(self, flow: RelativeFlow) -> TermOutput:
        """Local tail force (along t, along n) from the tail's relative twist."""
        return TermOutput(None, lighthill_force(self.virtual_mass, flow.tail_twist[:2]))

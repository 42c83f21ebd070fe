"""Hydrodynamics of the fish: strip added mass, Morison drag, Lighthill's tail force, current.

One module per term, each behind the :class:`~fishsim.hydro.base.HydroTerm` interface and
switchable through :class:`FluidSpec`:

* :mod:`fishsim.hydro.added_mass`: strip-theory added mass with Munk and Coriolis terms,
  implicit in the generalised mass matrix; the uniform-current derivation is there.
* :mod:`fishsim.hydro.drag`: normal cross-flow drag and tangential skin friction, Gauss-Legendre
  quadrature along each segment.
* :mod:`fishsim.hydro.lighthill`: Lighthill's (1971) large-amplitude reactive force at the
  trailing edge; its convective part acts only while the wake sheds from the trailing edge.
* :mod:`fishsim.hydro.model`: :class:`Hydrodynamics`, the aggregator the simulator calls each
  step: ``Hydrodynamics(fluid, shape).evaluate(seg_state, t) -> HydroResult``.

Frames: local x forward along the body (towards the head), local y to the fish's left, z out
of the plane; twists are local (body-frame components). SI units throughout.
"""

from fishsim.hydro.added_mass import StripAddedMass
from fishsim.hydro.base import HydroTerm, RelativeFlow, TermOutput, relative_flow
from fishsim.hydro.drag import MorisonDrag
from fishsim.hydro.lighthill import LighthillTail, lighthill_force
from fishsim.hydro.model import TERM_NAMES, Hydrodynamics
from fishsim.hydro.spec import (
    FluidSpec,
    FluidSpecError,
    HydroInputError,
    HydroResult,
    SegmentShape,
    SegmentShapeError,
    SegmentState,
    SegmentStateError,
)

__all__ = [
    "FluidSpec",
    "FluidSpecError",
    "HydroInputError",
    "HydroResult",
    "HydroTerm",
    "Hydrodynamics",
    "LighthillTail",
    "MorisonDrag",
    "RelativeFlow",
    "SegmentShape",
    "SegmentShapeError",
    "SegmentState",
    "SegmentStateError",
    "StripAddedMass",
    "TERM_NAMES",
    "TermOutput",
    "lighthill_force",
    "relative_flow",
]

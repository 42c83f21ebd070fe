"""The small interface every hydrodynamic term implements, and the flow it reads.

A term is built once from (FluidSpec, SegmentShape), precomputing its per-segment constants,
and then evaluated each step on a :class:`RelativeFlow` (the kinematics relative to the
current, computed once per step by :class:`fishsim.hydro.Hydrodynamics`). It returns local
wrenches at the segment centres and/or a local force at the trailing edge; the aggregator maps
them to generalised forces with the Jacobians (sum_j J_j^T w_j), so a term never sees nv.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.spec import SegmentState

__all__ = ["RelativeFlow", "TermOutput", "HydroTerm", "relative_flow"]


class RelativeFlow(NamedTuple):
    """Segment kinematics relative to the uniform steady current (local frames).

    Attributes (shapes):
        twist: (S, 3) relative twist nu_r = nu - (R^T c, 0) at each centre, m/s, m/s, rad/s.
        current_local: (S, 2) the current c in each segment's frame, R^T c, m/s; None in still
            water (so terms can skip the current's work).
        drift: (S, 3) Jdot v at each centre (body-frame components), as in SegmentState.
        tail_twist: (3,) relative twist at the trailing edge in the tail frame.
    """

    twist: NDArray[np.float64]
    current_local: NDArray[np.float64] | None
    drift: NDArray[np.float64]
    tail_twist: NDArray[np.float64]


class TermOutput(NamedTuple):
    """What one term contributes (None where it has no such part): fresh arrays, owned by the
    caller, which may modify them.

    Attributes:
        segment_wrench: (S, 3) local (F_x, F_y, M_z) on each segment about its centre, N, N m.
        tail_force: (2,) local force at the trailing edge in the tail frame, N.
    """

    segment_wrench: NDArray[np.float64] | None
    tail_force: NDArray[np.float64] | None


@runtime_checkable
class HydroTerm(Protocol):
    """One switchable hydrodynamic term."""

    name: str

    def local_mass(self) -> NDArray[np.float64] | None:
        """(S, 3, 3) each segment's symmetric local added-mass matrix about its centre, or None
        (no added mass)."""
        ...

    def evaluate(self, flow: RelativeFlow) -> TermOutput:
        """The term's wrenches for this flow state."""
        ...


def relative_flow(state: SegmentState, current: NDArray[np.float64] | None) -> RelativeFlow:
    """Kinematics relative to a uniform current ``current`` ((2,) m/s world, None = still)."""
    if current is None:
        return RelativeFlow(state.twist, None, state.drift, state.tail_twist)
    # R^T c for every segment: (c @ R)[s, i] = sum_j c_j R[s, j, i]
    current_local = current @ state.rotation
    twist = state.twist.copy()
    twist[:, :2] -= current_local
    tail_twist = state.tail_twist.copy()
    tail_twist[:2] -= current @ state.tail_rotation
    return RelativeFlow(twist, current_local, state.drift, tail_twist)

"""The aggregator: all switched-on terms for all segments, mapped to generalised coordinates."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fishsim.hydro.added_mass import StripAddedMass
from fishsim.hydro.base import HydroTerm, relative_flow
from fishsim.hydro.drag import MorisonDrag
from fishsim.hydro.lighthill import LighthillTail
from fishsim.hydro.spec import FluidSpec, HydroResult, SegmentShape, SegmentState

__all__ = ["Hydrodynamics", "TERM_NAMES"]

TERM_NAMES = ("added_mass", "drag", "lighthill")
"""Names of the terms, in the order of FluidSpec's switches and of HydroResult.terms."""


class Hydrodynamics:
    """Fluid forcing of the whole chain for ``(M + H.mass_matrix) vdot = ... + H.force``.

    Every term works on all S segments in single numpy expressions; the generalised forces are
    one matrix product with the stacked Jacobians (sum_j J_j^T w_j), so the cost per call does not
    grow with a Python loop over segments.

    Args:
        fluid: density, current, switches and coefficients (:class:`FluidSpec`).
        shape: the geometry the fluid sees (:class:`SegmentShape`), S segments.
    """

    def __init__(self, fluid: FluidSpec, shape: SegmentShape) -> None:
        if not isinstance(fluid, FluidSpec):
            raise TypeError(f"fluid must be a FluidSpec, got {type(fluid).__name__}")
        if not isinstance(shape, SegmentShape):
            raise TypeError(f"shape must be a SegmentShape, got {type(shape).__name__}")
        self.fluid = fluid
        self.shape = shape
        builders = {"added_mass": StripAddedMass, "drag": MorisonDrag, "lighthill": LighthillTail}
        self.terms: tuple[HydroTerm, ...] = tuple(
            builders[name](fluid, shape) for name in TERM_NAMES if getattr(fluid, name)
        )
        current = fluid.current_vector
        self._current = current if np.any(current != 0.0) else None
        masses = [m for term in self.terms if (m := term.local_mass()) is not None]
        self._local_mass: NDArray[np.float64] | None = np.sum(masses, axis=0) if masses else None

    @property
    def n_segments(self) -> int:
        """S, the number of segments this model expects."""
        return self.shape.n_segments

    def evaluate(self, seg: SegmentState, t: float, check: bool = True) -> HydroResult:
        """Fluid forcing at time ``t`` (s) for the kinematic state ``seg``.

        The present terms and the steady current do not depend on t explicitly; t is part of the
        interface so that time-dependent forcing can be added without changing the simulator.
        ``check=False`` skips the shape check (about a sixth of this call): for a caller that
        builds ``seg`` itself with shapes it has checked once, like the simulator.

        Raises:
            SegmentStateError: array shapes that do not fit S (see :meth:`SegmentState.check`).
        """
        n_seg = self.shape.n_segments
        nv = seg.check(n_seg) if check else seg.jacobian.shape[2]
        jac_flat = seg.jacobian.reshape(3 * n_seg, nv)
        if self._local_mass is None:
            mass_matrix = np.zeros((nv, nv))
        else:  # sum_j J_j^T M_A,j J_j as one product over the stacked (3 S, nv) Jacobians
            mass_matrix = jac_flat.T @ np.matmul(self._local_mass, seg.jacobian).reshape(3 * n_seg, nv)
        terms: dict[str, NDArray[np.float64]] = {}
        tail_world = None
        wrench = None
        if self.terms:
            flow = relative_flow(seg, self._current)
            for term in self.terms:  # at most three terms; each is vectorised over segments
                out = term.evaluate(flow)
                if out.segment_wrench is not None:
                    terms[term.name] = out.segment_wrench.reshape(-1) @ jac_flat
                    wrench = out.segment_wrench if wrench is None else wrench + out.segment_wrench
                if out.tail_force is not None:
                    generalised = out.tail_force @ seg.tail_jacobian[:2]
                    terms[term.name] = terms[term.name] + generalised if term.name in terms else generalised
                    tail_world = seg.tail_rotation @ out.tail_force
        if wrench is None:
            wrench = np.zeros((n_seg, 3))
        if tail_world is not None:
            wrench = self._add_tail_wrench(wrench, seg, tail_world)
        else:
            tail_world = np.zeros(2)
        force = np.zeros(nv)
        for name in TERM_NAMES:
            if name in terms:
                force += terms[name]
            else:
                terms[name] = np.zeros(nv)
        return HydroResult(mass_matrix, force, wrench, tail_world, terms)

    @staticmethod
    def _add_tail_wrench(
        wrench: NDArray[np.float64], seg: SegmentState, tail_world: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Add the trailing-edge force, moved to the last segment's centre, to ``wrench`` (in place:
        term outputs are fresh arrays owned by this call)."""
        # plain floats: 2-vectors are far cheaper in Python arithmetic than as numpy calls
        (r00, r01), (r10, r11) = seg.rotation[-1].tolist()
        fx, fy = tail_world.tolist()
        dx, dy = (seg.tail_position - seg.position[-1]).tolist()
        force_x, force_y = r00 * fx + r10 * fy, r01 * fx + r11 * fy  # R^T f
        arm_x, arm_y = r00 * dx + r10 * dy, r01 * dx + r11 * dy  # R^T d
        wrench[-1, 0] += force_x
        wrench[-1, 1] += force_y
        wrench[-1, 2] += arm_x * force_y - arm_y * force_x
        return wrench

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
        diagonals = [d for term in self.terms if (d := term.mass_diagonal()) is not None]
        self._mass_flat: NDArray[np.float64] | None = np.sum(diagonals, axis=0).ravel() if diagonals else None

    @property
    def n_segments(self) -> int:
        """S, the number of segments this model expects."""
        return self.shape.n_segments

    def evaluate(self, seg: SegmentState, t: float) -> HydroResult:
        """Fluid forcing at time ``t`` (s) for the kinematic state ``seg``.

        The present terms and the steady current do not depend on t explicitly; t is part of the
        interface so that time-dependent forcing can be added without changing the simulator.

        Raises:
            SegmentStateError: array shapes that do not fit S (see :meth:`SegmentState.check`).
        """
        n_seg = self.shape.n_segments
        nv = seg.check(n_seg)
        jac_flat = seg.jacobian.reshape(3 * n_seg, nv)
        terms = {name: np.zeros(nv) for name in TERM_NAMES}
        wrench = np.zeros((n_seg, 3))
        tail_world = np.zeros(2)
        if self._mass_flat is None:
            mass_matrix = np.zeros((nv, nv))
        else:
            mass_matrix = jac_flat.T @ (self._mass_flat[:, None] * jac_flat)
        if not self.terms:
            return HydroResult(mass_matrix, np.zeros(nv), wrench, tail_world, terms)

        flow = relative_flow(seg, self._current)
        names: list[str] = []
        wrenches: list[NDArray[np.float64]] = []
        for term in self.terms:  # at most three terms; each is vectorised over segments
            out = term.evaluate(flow)
            if out.segment_wrench is not None:
                names.append(term.name)
                wrenches.append(out.segment_wrench)
            if out.tail_force is not None:
                tail_local = out.tail_force
                terms[term.name] = terms[term.name] + seg.tail_jacobian[:2].T @ tail_local
                tail_world = seg.tail_rotation @ tail_local
                # the same force as a wrench about the last segment's centre (for recording)
                last_rot = seg.rotation[-1]
                force_last = last_rot.T @ tail_world
                arm = last_rot.T @ (seg.tail_position - seg.position[-1])
                wrench[-1, :2] += force_last
                wrench[-1, 2] += arm[0] * force_last[1] - arm[1] * force_last[0]
        if wrenches:
            stacked = np.stack(wrenches)  # (k, S, 3)
            wrench += stacked.sum(axis=0)
            generalised = stacked.reshape(len(wrenches), 3 * n_seg) @ jac_flat  # (k, nv)
            for name, row in zip(names, generalised):
                terms[name] = terms[name] + row
        force = terms["added_mass"] + terms["drag"] + terms["lighthill"]
        return HydroResult(mass_matrix, force, wrench, tail_world, terms)

"""Lighthill's large-amplitude trailing-edge force (mirrors
:func:`fishsim.hydro.lighthill.lighthill_force` and, for the recorded wrench,
``Hydrodynamics._add_tail_wrench``)."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def lighthill_force(virtual_mass, u, w):
    """Tail force (along t, along n) in the tail frame for the tail's relative velocity (u, w):
    m(L) [1/2 w^2, -u+ w], N."""
    return 0.5 * virtual_mass * w * w, -virtual_mass * max(u, 0.0) * w


@njit(cache=True)
def add_tail_to_segment(tail_x, tail_y, tail_px, tail_py, last, pos, rot, seg_wrench):
    """seg_wrench[last] += the world tail force (tail_x, tail_y) at the trailing edge, moved to the
    last segment's centre in its local frame (for the recorded wrench only)."""
    c, s = rot[last, 0, 0], rot[last, 1, 0]
    force_x = c * tail_x + s * tail_y
    force_y = -s * tail_x + c * tail_y
    dx = tail_px - pos[last, 0]
    dy = tail_py - pos[last, 1]
    arm_x = c * dx + s * dy
    arm_y = -s * dx + c * dy
    seg_wrench[last, 0] += force_x
    seg_wrench[last, 1] += force_y
    seg_wrench[last, 2] += arm_x * force_y - arm_y * force_x

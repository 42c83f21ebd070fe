"""Morison drag on the Gauss points of each segment (mirrors
:class:`fishsim.hydro.drag.MorisonDrag`: ``evaluate``, with its precomputed nodes, weights and
factors)."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def drag_wrench(u, w, r, nodes, weights, normal_force, normal_moment, tangential):
    """Local drag wrench (f_x, f_y, m_z) at a segment centre for its relative twist (u, w, r).

    nodes (n,): xi of the Gauss points, m; weights (n, 2): (w_k, w_k x_k); normal_force,
    normal_moment: MorisonDrag's per-segment factors; tangential: its |u| u factor, kg/m."""
    s0 = 0.0
    s1 = 0.0
    for g in range(nodes.shape[0]):
        vn = w + r * nodes[g]
        load = abs(vn) * vn
        s0 += load * weights[g, 0]
        s1 += load * weights[g, 1]
    return tangential * abs(u) * u, s0 * normal_force, s1 * normal_moment

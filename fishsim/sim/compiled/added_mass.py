"""Strip added mass of the segments and the caudal fin (mirrors
:class:`fishsim.hydro.added_mass.StripAddedMass`: ``evaluate`` for the bias wrench, ``local_mass``
through ``Hydrodynamics.evaluate``'s mass matrix sum_j J_j^T M_A,j J_j).

A segment's local M_A = [[m11, 0, 0], [0, m22, m26], [0, m26, m66]] (m26: the fin on the last
segment) at its centre p with rotation R becomes the planar inertia X^T M_A X at the reference
point P, where X maps (omega, v_P) to the local twist: rows (alpha, c, s), (beta, -s, c),
(1, 0, 0) with (beta, -alpha) = R^T (p - P). Added to the body's rigid inertia, the
composite-rigid-body pass then gives M + H in one sweep (no Jacobians).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def added_mass_wrench(m11, m22, m66, m26, u, w, r, a0, a1):
    """Bias wrench -[M_A (a, 0) + C_A(nu_r) nu_r] (local, at the centre) for the relative twist
    (u, w, r) and the relative drift (a0, a1, 0) (Jdot v with the current's rotation, see
    StripAddedMass.evaluate); returns (f_x, f_y, m_z), N, N m."""
    p_x = m11 * u  # fluid momentum p = M_A nu_r
    p_y = m22 * w + m26 * r
    fx = -(m11 * a0) + r * p_y
    fy = -(m22 * a1) - r * p_x
    mz = -(m26 * a1) - (u * p_y - w * p_x)
    return fx, fy, mz


@njit(cache=True)
def added_mass_energy(m11, m22, m66, m26, u, w, r):
    """1/2 nu^T M_A nu for the (absolute) local twist nu = (u, w, r), J."""
    return 0.5 * (m11 * u * u + m22 * w * w + m66 * r * r) + m26 * w * r


@njit(cache=True)
def add_added_mass_inertia(m11, m22, m66, m26, c, s, rx, ry, inertia, j):
    """inertia[j] += X^T M_A X: the segment's added mass (rotation (c, s), centre at r = p - P from
    the reference point) as a planar inertia at P (six entries)."""
    alpha = s * rx - c * ry
    beta = c * rx + s * ry
    g = m22 * beta + m26
    inertia[j, 0] += m11 * alpha * alpha + beta * g + m26 * beta + m66
    inertia[j, 1] += m11 * alpha * c - s * g
    inertia[j, 2] += m11 * alpha * s + c * g
    inertia[j, 3] += m11 * c * c + m22 * s * s
    inertia[j, 4] += (m11 - m22) * c * s
    inertia[j, 5] += m11 * s * s + m22 * c * c

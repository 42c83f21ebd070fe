"""Rigid-body mass matrix and bias of the planar chain (mirrors Pinocchio ``crba`` and
``nonLinearEffects``; zero gravity, as ``build_model``'s fish).

* ``rigid_bodies``: each joint's body as a planar inertia at the reference point P (six entries,
  see :mod:`fishsim.sim.compiled`) and its Newton-Euler bias wrench. With COM c, rho = c - P,
  mass m and I_c about the COM: I = [[I_c + m rho.rho, -m rho_y, m rho_x], [., m, 0], [., ., m]];
  the bias is the COM's acceleration at vdot = 0 times m as a wrench (rho x m cddot, m cddot)
  (planar: no gyroscopic moment). Also the kinetic energy 1/2 (m |cdot|^2 + I_c omega^2).
* ``composite_mass_matrix``: the composite-rigid-body algorithm: one backward pass sums every
  subtree's inertia into its root joint (world axes at one point: the inertias just add), then
  M_ij = S_i . (I^c_j S_j) for each ancestor i of j. O(nv) inertia work plus one 3-term dot per
  mass-matrix entry. The inertia passed in may already hold the segments' added mass
  (:func:`fishsim.sim.compiled.added_mass.add_added_mass_inertia`), which then gives M + H.
* ``generalized_forces``: the backward pass of Newton-Euler: Q_j = S_j . (sum of the wrenches
  on j's subtree), for the bias and for the fluid wrenches alike (= sum_b J_b^T w_b).
"""

from __future__ import annotations

from numba import njit

from fishsim.sim.compiled.kinematics import AX, AY, COS, OM, OX, OY, SIN, VX, VY


@njit(cache=True)
def rigid_bodies(joint_float, state, ref_x, ref_y, inertia, wrench):
    """inertia[j] += joint j's rigid planar inertia at P; wrench[j] += its bias wrench
    (m cddot|vdot=0 with its moment about P); returns the kinetic energy, J.

    joint_float (nj, 6): (t_x, t_y, mass, COM x, COM y, I_zz about the COM) per joint, SI."""
    kinetic = 0.0
    for j in range(1, joint_float.shape[0]):
        m = joint_float[j, 2]
        i_c = joint_float[j, 5]
        if m == 0.0 and i_c == 0.0:
            continue
        c, s, om = state[j, COS], state[j, SIN], state[j, OM]
        lx, ly = joint_float[j, 3], joint_float[j, 4]
        dx = c * lx - s * ly
        dy = s * lx + c * ly
        rx = state[j, OX] + dx - ref_x
        ry = state[j, OY] + dy - ref_y
        vx = state[j, VX] - om * dy
        vy = state[j, VY] + om * dx
        fx = m * (state[j, AX] - om * om * dx)
        fy = m * (state[j, AY] - om * om * dy)
        inertia[j, 0] += i_c + m * (rx * rx + ry * ry)
        inertia[j, 1] -= m * ry
        inertia[j, 2] += m * rx
        inertia[j, 3] += m
        inertia[j, 5] += m
        wrench[j, 0] += rx * fy - ry * fx
        wrench[j, 1] += fx
        wrench[j, 2] += fy
        kinetic += m * (vx * vx + vy * vy) + i_c * om * om
    return 0.5 * kinetic


@njit(cache=True)
def composite_mass_matrix(joint_int, motion, inertia, out):
    """out (nv, nv) = sum over bodies of J^T I J by the composite-rigid-body algorithm.

    inertia (nj, 6) holds each joint's own planar inertia at P on entry and the composite
    (subtree) inertia on return; motion (nj, 3) the joints' S_j at P."""
    out[:, :] = 0.0  # entries of joints on different branches stay zero
    for j in range(joint_int.shape[0] - 1, 0, -1):
        a0, a1, a2, a3, a4, a5 = (inertia[j, 0], inertia[j, 1], inertia[j, 2], inertia[j, 3],
                                  inertia[j, 4], inertia[j, 5])
        parent = joint_int[j, 1]
        if parent > 0:
            inertia[parent, 0] += a0
            inertia[parent, 1] += a1
            inertia[parent, 2] += a2
            inertia[parent, 3] += a3
            inertia[parent, 4] += a4
            inertia[parent, 5] += a5
        s0, s1, s2 = motion[j, 0], motion[j, 1], motion[j, 2]
        f0 = a0 * s0 + a1 * s1 + a2 * s2  # F = I^c_j S_j
        f1 = a1 * s0 + a3 * s1 + a4 * s2
        f2 = a2 * s0 + a4 * s1 + a5 * s2
        iv = joint_int[j, 2]
        out[iv, iv] = s0 * f0 + s1 * f1 + s2 * f2
        i = parent
        while i > 0:
            iu = joint_int[i, 2]
            value = motion[i, 0] * f0 + motion[i, 1] * f1 + motion[i, 2] * f2
            out[iu, iv] = value
            out[iv, iu] = value
            i = joint_int[i, 1]


@njit(cache=True)
def generalized_forces(joint_int, motion, wrench, out):
    """out[v index of j] = S_j . (sum of wrench over j's subtree), (nv,); wrench (nj, 3) is
    replaced by the subtree sums."""
    for j in range(joint_int.shape[0] - 1, 0, -1):
        n, fx, fy = wrench[j, 0], wrench[j, 1], wrench[j, 2]
        parent = joint_int[j, 1]
        if parent > 0:
            wrench[parent, 0] += n
            wrench[parent, 1] += fx
            wrench[parent, 2] += fy
        out[joint_int[j, 2]] = motion[j, 0] * n + motion[j, 1] * fx + motion[j, 2] * fy

"""Forward kinematics of the planar chain (mirrors Pinocchio ``forwardKinematics`` with the
zero-acceleration drift of ``computeJointJacobiansTimeVariation``, and the frame quantities of
``FishDynamics._segment_kinematics``: position, rotation, LOCAL twist J v and drift Jdot v).

Per joint, in one forward pass (parents before children): its world angle theta (with cos and
sin), origin o, origin velocity odot, origin acceleration at vdot = 0 oddot, and angular rate
omega. A point at fixed offset t on a joint has d = R t, p = o + d, pdot = odot + omega z x d,
pddot|vdot=0 = oddot - omega^2 d. No Jacobians are formed on the hot path: a frame's LOCAL
twist is (R^T pdot, omega) and its drift R^T (pddot - omega z x pdot), 0. The dense frame
Jacobians (``frame_jacobians``) are for diagnostics and tests only.
"""

from __future__ import annotations

import math

from numba import njit

JOINT_UNIVERSE, JOINT_PX, JOINT_PY, JOINT_RZ = -1, 0, 1, 2
# joint_state columns: theta, origin, origin velocity, origin acceleration (vdot = 0), omega, cos, sin
TH, OX, OY, VX, VY, AX, AY, OM, COS, SIN = range(10)
JOINT_STATE_COLUMNS = 10


@njit(cache=True)
def joint_kinematics(q, v, joint_int, joint_float, state, trig):
    """state (nj, 10) per joint (see TH..SIN) from q, v (nv,); joint_int (nj, 3) = (kind, parent,
    v index), joint_float[:, 0:2] the joint placement in its parent's frame, m. Row 0 the universe.
    trig (2, nv): cos q, sin q at every revolute joint's v index (the legs reuse them); a joint's
    world rotation is its parent's composed with them (one sincos per revolute joint)."""
    n = joint_int.shape[0]
    for c in range(JOINT_STATE_COLUMNS):
        state[0, c] = 0.0
    state[0, COS] = 1.0
    for j in range(1, n):
        kind = joint_int[j, 0]
        parent = joint_int[j, 1]
        iv = joint_int[j, 2]
        om = state[parent, OM]
        cp = state[parent, COS]
        sp = state[parent, SIN]
        tx, ty = joint_float[j, 0], joint_float[j, 1]
        ux = 0.0  # joint-axis velocity (prismatic), world
        uy = 0.0
        if kind == JOINT_PX:
            tx += q[iv]
            ux, uy = cp * v[iv], sp * v[iv]
        elif kind == JOINT_PY:
            ty += q[iv]
            ux, uy = -sp * v[iv], cp * v[iv]
        dx = cp * tx - sp * ty
        dy = sp * tx + cp * ty
        ddx = -om * dy + ux  # d(d)/dt = omega z x d + prismatic slide
        ddy = om * dx + uy
        state[j, OX] = state[parent, OX] + dx
        state[j, OY] = state[parent, OY] + dy
        state[j, VX] = state[parent, VX] + ddx
        state[j, VY] = state[parent, VY] + ddy
        # d2(d)/dt2 at vdot = 0 = omega z x (ddot + slide): the slide's direction turns too
        state[j, AX] = state[parent, AX] - om * (ddy + uy)
        state[j, AY] = state[parent, AY] + om * (ddx + ux)
        if kind == JOINT_RZ:
            cq, sq = math.cos(q[iv]), math.sin(q[iv])
            trig[0, iv] = cq
            trig[1, iv] = sq
            state[j, TH] = state[parent, TH] + q[iv]
            state[j, OM] = om + v[iv]
            state[j, COS] = cp * cq - sp * sq
            state[j, SIN] = sp * cq + cp * sq
        else:
            state[j, TH] = state[parent, TH]
            state[j, OM] = om
            state[j, COS] = cp
            state[j, SIN] = sp


@njit(cache=True)
def reference_point(ref_joint, state):
    """The evaluation's reference point P (world, m): the origin of ``ref_joint`` (0: the world origin)."""
    return state[ref_joint, OX], state[ref_joint, OY]


@njit(cache=True)
def joint_motion(joint_int, state, ref_x, ref_y, motion):
    """motion (nj, 3): each joint's motion subspace S_j = (omega, v_x, v_y) at the reference point."""
    for j in range(1, joint_int.shape[0]):
        kind = joint_int[j, 0]
        if kind == JOINT_RZ:
            motion[j, 0] = 1.0
            motion[j, 1] = state[j, OY] - ref_y
            motion[j, 2] = -(state[j, OX] - ref_x)
        else:
            parent = joint_int[j, 1]  # a prismatic axis turns with its parent
            cp, sp = state[parent, COS], state[parent, SIN]
            motion[j, 0] = 0.0
            if kind == JOINT_PX:
                motion[j, 1] = cp
                motion[j, 2] = sp
            else:
                motion[j, 1] = -sp
                motion[j, 2] = cp


@njit(cache=True)
def frame_kinematics(frame_joint, frame_offset, state, pos, rot, twist, drift):
    """For every frame: pos (F, 2) world, rot (F, 2, 2), LOCAL twist (F, 3) = (R^T pdot, omega) and
    LOCAL drift (F, 3) = (R^T (pddot|vdot=0 - omega z x pdot), 0), as SegmentState."""
    for f in range(frame_joint.shape[0]):
        j = frame_joint[f]
        c, s, om = state[j, COS], state[j, SIN], state[j, OM]
        tx, ty = frame_offset[f, 0], frame_offset[f, 1]
        dx = c * tx - s * ty
        dy = s * tx + c * ty
        pos[f, 0] = state[j, OX] + dx
        pos[f, 1] = state[j, OY] + dy
        rot[f, 0, 0] = c
        rot[f, 0, 1] = -s
        rot[f, 1, 0] = s
        rot[f, 1, 1] = c
        vx = state[j, VX] - om * dy
        vy = state[j, VY] + om * dx
        ax = state[j, AX] - om * om * dx + om * vy  # pddot - omega z x pdot
        ay = state[j, AY] - om * om * dy - om * vx
        twist[f, 0] = c * vx + s * vy
        twist[f, 1] = -s * vx + c * vy
        twist[f, 2] = om
        drift[f, 0] = c * ax + s * ay
        drift[f, 1] = -s * ax + c * ay
        drift[f, 2] = 0.0


@njit(cache=True)
def add_local_wrench(c, s, px, py, fx, fy, mz, ref_x, ref_y, wrench, j):
    """wrench[j] += the local wrench (fx, fy, mz) at the point p of a frame with rotation (c, s),
    as a world wrench (n about the reference point, f_x, f_y)."""
    wx = c * fx - s * fy
    wy = s * fx + c * fy
    wrench[j, 0] += mz + (px - ref_x) * wy - (py - ref_y) * wx
    wrench[j, 1] += wx
    wrench[j, 2] += wy


@njit(cache=True)
def frame_jacobians(frame_joint, joint_int, state, pos, rot, jac):
    """jac (F, 3, nv): dense LOCAL frame Jacobians (Pinocchio ``getFrameJacobian(..., LOCAL)``):
    column i of an ancestor revolute joint R^T (z x (p - o_i)), 1; of a prismatic one R^T axis_i, 0.
    For diagnostics and tests; the hot path uses the recursions instead."""
    jac[:, :, :] = 0.0
    for f in range(frame_joint.shape[0]):
        c, s = rot[f, 0, 0], rot[f, 1, 0]
        px, py = pos[f, 0], pos[f, 1]
        j = frame_joint[f]
        while j > 0:
            kind = joint_int[j, 0]
            iv = joint_int[j, 2]
            if kind == JOINT_RZ:
                wx, wy, wz = -(py - state[j, OY]), px - state[j, OX], 1.0
            else:
                parent = joint_int[j, 1]
                cp, sp = state[parent, COS], state[parent, SIN]
                wz = 0.0
                if kind == JOINT_PX:
                    wx, wy = cp, sp
                else:
                    wx, wy = -sp, cp
            jac[f, 0, iv] = c * wx + s * wy
            jac[f, 1, iv] = -s * wx + c * wy
            jac[f, 2, iv] = wz
            j = joint_int[j, 1]

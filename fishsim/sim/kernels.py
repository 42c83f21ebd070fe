"""Compiled (numba) kernel of :meth:`fishsim.sim.dynamics.FishDynamics.derivative`.

The numpy path in :mod:`fishsim.sim.dynamics` (Pinocchio + the documented hydro classes in
:mod:`fishsim.hydro` + :class:`fishsim.raprpm.ModuleStack`) is the reference implementation;
this module evaluates the same equations in one compiled call, because at N = 4-8 the numpy
path is all call overhead on arrays of a few dozen numbers. ``tests/test_fastpath.py`` checks
that both give the same derivative (1e-10 relative) and the same runs (1e-9).

What the kernel computes, all for a planar chain whose joints are prismatic-x, prismatic-y or
revolute-z with unrotated placements (``build_model``'s fish; :class:`PlanarChain` checks it):

* Forward kinematics with velocities and the zero-acceleration drift, joint by joint: a joint's
  origin o, angle theta, angular rate omega, world velocity and world acceleration at vdot = 0.
  A point at fixed offset t on a joint has d = R t, p = o + d, pdot = odot + omega z x d and
  pddot|vdot=0 = oddot - omega^2 d.
* Frame Jacobians (LOCAL, as Pinocchio's ``getFrameJacobian(..., LOCAL)``): column i of an
  ancestor revolute joint is R^T (z x (p - o_i)), 1; of a prismatic one R^T (axis_i), 0.
  The drift (Pinocchio's LOCAL *spatial* acceleration at vdot = 0, as ``SegmentState.drift``)
  is R^T (pddot - omega z x pdot), 0.
* The rigid-body mass matrix and bias (instead of Pinocchio's crba and nle; checked against
  them in the tests): with every body's world COM Jacobian J_b (x, y, omega rows),
  M = sum_b J_b^T diag(m_b, m_b, I_b) J_b and nle = sum_b m_b J_lin,b^T cddot_b|vdot=0 (planar
  Newton-Euler: no gyroscopic term, and the fish model has zero gravity).
* The fluid terms of :mod:`fishsim.hydro` with their constants taken from the term objects
  (strip added mass of the segments and the caudal fin, with Munk/Coriolis and the current terms, Morison drag on the Gauss
  points, Lighthill's trailing-edge force with the u+ rule), the RAPRPM torques with the lean
  law-of-cosines form of ``ModuleStack.torque_and_leg_force`` (plus stiffness and spring
  energy for recording), and the drive (exact constraint or a torque on the drive row).
* The linear solve by Cholesky on the (reduced) total mass matrix; the kernel reports when the
  matrix is not positive definite and the caller solves by LU instead (as ``_solve_spd``).

Compiled with ``cache=True``: the first call on a machine compiles (about 10 s, the fused RK4
step included, on the 2-core development machine, :func:`compile_kernels`); later processes load
the cached machine code (about 0.2 s, including building a fish). numba is optional: ``FishDynamics(backend="auto")``,
the default, falls back to the numpy path when this module cannot be imported.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["PlanarChain", "FishKernel", "compile_kernels", "kernels_cached", "fish_kernel"]

JOINT_UNIVERSE, JOINT_PX, JOINT_PY, JOINT_RZ = -1, 0, 1, 2

# layout[] entries (int64)
_NQ, _NV, _NMOD, _DRIVE, _NFRAME, _NSEG, _ADDED, _DRAG, _LIGHTHILL, _CURRENT, _NJOINT = range(11)
# scalars[] entries (float64, outputs)
_S_DRIVE_TORQUE, _S_KINETIC, _S_ADDED, _S_SPRING, _S_SOLVE_OK = range(5)
# drive[] entries (float64, inputs)
_D_CONSTRAINED, _D_ANGLE, _D_RATE, _D_ACCELERATION, _D_TORQUE = range(5)


@njit(cache=True)
def _joint_kinematics(q, v, joint_int, joint_float, state):
    """state[j] = (theta, o_x, o_y, odot_x, odot_y, oddot_x, oddot_y, omega) for every joint (vdot = 0)."""
    n = joint_int.shape[0]
    for c in range(8):
        state[0, c] = 0.0
    for j in range(1, n):
        kind = joint_int[j, 0]
        parent = joint_int[j, 1]
        iv = joint_int[j, 2]
        th = state[parent, 0]
        om = state[parent, 7]
        cp, sp = math.cos(th), math.sin(th)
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
        state[j, 1] = state[parent, 1] + dx
        state[j, 2] = state[parent, 2] + dy
        state[j, 3] = state[parent, 3] + ddx
        state[j, 4] = state[parent, 4] + ddy
        # d2(d)/dt2 at vdot = 0 = omega z x (ddot + slide): the slide's direction turns too
        state[j, 5] = state[parent, 5] - om * (ddy + uy)
        state[j, 6] = state[parent, 6] + om * (ddx + ux)
        if kind == JOINT_RZ:
            state[j, 0] = th + q[iv]
            state[j, 7] = om + v[iv]
        else:
            state[j, 0] = th
            state[j, 7] = om


@njit(cache=True)
def _point(joint, tx, ty, state, out):
    """out = (p_x, p_y, pdot_x, pdot_y, pddot_x, pddot_y) world, of the point at offset t on joint (vdot = 0)."""
    th, om = state[joint, 0], state[joint, 7]
    c, s = math.cos(th), math.sin(th)
    dx = c * tx - s * ty
    dy = s * tx + c * ty
    out[0] = state[joint, 1] + dx
    out[1] = state[joint, 2] + dy
    out[2] = state[joint, 3] - om * dy
    out[3] = state[joint, 4] + om * dx
    out[4] = state[joint, 5] - om * om * dx
    out[5] = state[joint, 6] - om * om * dy


@njit(cache=True)
def _world_jacobian(joint, px, py, joint_int, state, jac):
    """jac (3, nv) = world (x, y, omega) Jacobian of the point p fixed on ``joint``."""
    jac[:, :] = 0.0
    j = joint
    while j > 0:
        kind = joint_int[j, 0]
        iv = joint_int[j, 2]
        if kind == JOINT_RZ:
            jac[0, iv] = -(py - state[j, 2])
            jac[1, iv] = px - state[j, 1]
            jac[2, iv] = 1.0
        else:
            th = state[joint_int[j, 1], 0]  # a prismatic axis turns with its parent
            if kind == JOINT_PX:
                jac[0, iv] = math.cos(th)
                jac[1, iv] = math.sin(th)
            else:
                jac[0, iv] = -math.sin(th)
                jac[1, iv] = math.cos(th)
        j = joint_int[j, 1]


@njit(cache=True)
def _cholesky_solve(a, b, index, n, work, x):
    """Solve a[index][:, index] x = b for the first n entries of index; False if not SPD."""
    for i in range(n):
        for k in range(i + 1):
            acc = a[index[i], index[k]]
            for m in range(k):
                acc -= work[i, m] * work[k, m]
            if i == k:
                if not acc > 0.0:
                    return False
                work[i, i] = math.sqrt(acc)
            else:
                work[i, k] = acc / work[k, k]
    for i in range(n):  # L y = b
        acc = b[i]
        for m in range(i):
            acc -= work[i, m] * x[m]
        x[i] = acc / work[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        acc = x[i]
        for m in range(i + 1, n):
            acc -= work[m, i] * x[m]
        x[i] = acc / work[i, i]
    return True


@njit(cache=True)
def fish_physics(x, forces, drive, layout, joint_int, joint_float, frame_joint, frame_offset,
                 module_index, module_const, hydro_seg, gauss_nodes, gauss_weights, hydro_scalar,
                 xdot, joint_state, kin_pos, kin_rot, kin_jac, kin_drift, kin_twist,
                 mats, vecs, seg_wrench, tail_world, module_out, scalars):
    """The whole derivative of FishDynamics in one call (see the module docstring).

    Inputs: x (n_state,) state; forces (N, 2) actual leg forces, N; drive (5,) [constrained
    flag, prescribed angle, rate, acceleration, drive torque for the unconstrained row];
    layout and the constant arrays built by :class:`PlanarChain` / :class:`FishKernel`.
    Outputs (written in place): xdot[:nq + nv] (the force rates are the caller's), the frame
    kinematics, mats = (M, H, M + H), vecs = (rhs, nle, fluid force), the fluid wrench and tail
    force, module_out (N, 6) = (tau, K_a, K_p, F_1, F_2, 0) and scalars (drive torque, kinetic
    energy, added-mass energy, spring energy, 1.0 if the Cholesky solve succeeded else 0.0).
    """
    nq = layout[_NQ]
    nv = layout[_NV]
    n_mod = layout[_NMOD]
    d = layout[_DRIVE]
    n_frames = layout[_NFRAME]
    n_seg = layout[_NSEG]
    constrained = drive[_D_CONSTRAINED] != 0.0
    q = np.empty(nq)  # q and v with the prescribed drive entries
    v = np.empty(nv)
    for i in range(nq):
        q[i] = x[i]
        v[i] = x[nq + i]
    if constrained:
        q[d] = drive[_D_ANGLE]
        v[d] = drive[_D_RATE]

    # ---- rigid-body kinematics, mass matrix and bias
    _joint_kinematics(q, v, joint_int, joint_float, joint_state)
    mass = mats[0]
    added = mats[1]
    total = mats[2]
    rhs = vecs[0]
    nle = vecs[1]
    fluid = vecs[2]
    mass[:, :] = 0.0
    added[:, :] = 0.0
    nle[:] = 0.0
    fluid[:] = 0.0
    point = np.empty(6)
    jac = np.empty((3, nv))
    for b in range(1, joint_int.shape[0]):
        m_b = joint_float[b, 2]
        i_b = joint_float[b, 5]
        if m_b == 0.0 and i_b == 0.0:
            continue
        _point(b, joint_float[b, 3], joint_float[b, 4], joint_state, point)
        _world_jacobian(b, point[0], point[1], joint_int, joint_state, jac)
        for i in range(nv):
            nle[i] += m_b * (jac[0, i] * point[4] + jac[1, i] * point[5])
            for k in range(nv):
                mass[i, k] += m_b * (jac[0, i] * jac[0, k] + jac[1, i] * jac[1, k]) + i_b * jac[2, i] * jac[2, k]

    # ---- frame kinematics for the fluid (LOCAL Jacobians, drift, twist)
    has_fluid = layout[_ADDED] != 0 or layout[_DRAG] != 0 or layout[_LIGHTHILL] != 0
    for f in range(n_frames):
        joint = frame_joint[f]
        _point(joint, frame_offset[f, 0], frame_offset[f, 1], joint_state, point)
        th, om = joint_state[joint, 0], joint_state[joint, 7]
        c, s = math.cos(th), math.sin(th)
        kin_pos[f, 0] = point[0]
        kin_pos[f, 1] = point[1]
        kin_rot[f, 0, 0] = c
        kin_rot[f, 0, 1] = -s
        kin_rot[f, 1, 0] = s
        kin_rot[f, 1, 1] = c
        if not has_fluid:
            continue
        _world_jacobian(joint, point[0], point[1], joint_int, joint_state, jac)
        for i in range(nv):  # R^T on the linear rows
            kin_jac[f, 0, i] = c * jac[0, i] + s * jac[1, i]
            kin_jac[f, 1, i] = -s * jac[0, i] + c * jac[1, i]
            kin_jac[f, 2, i] = jac[2, i]
        ax = point[4] + om * point[3]  # pddot - omega z x pdot
        ay = point[5] - om * point[2]
        kin_drift[f, 0] = c * ax + s * ay
        kin_drift[f, 1] = -s * ax + c * ay
        kin_drift[f, 2] = 0.0
        for r in range(3):
            acc = 0.0
            for i in range(nv):
                acc += kin_jac[f, r, i] * v[i]
            kin_twist[f, r] = acc

    # ---- fluid
    seg_wrench[:, :] = 0.0
    tail_world[:] = 0.0
    if has_fluid:
        current = layout[_CURRENT] != 0
        cur_x, cur_y = hydro_scalar[1], hydro_scalar[2]
        n_gauss = gauss_nodes.shape[1]
        for sgm in range(n_seg):
            c, s = kin_rot[sgm, 0, 0], kin_rot[sgm, 1, 0]
            u = kin_twist[sgm, 0]
            w = kin_twist[sgm, 1]
            r = kin_twist[sgm, 2]
            cl_x = 0.0
            cl_y = 0.0
            if current:  # R^T c
                cl_x = c * cur_x + s * cur_y
                cl_y = -s * cur_x + c * cur_y
                u -= cl_x
                w -= cl_y
            fx = 0.0
            fy = 0.0
            mz = 0.0
            if layout[_ADDED] != 0:
                a0 = kin_drift[sgm, 0] - r * cl_y
                a1 = kin_drift[sgm, 1] + r * cl_x
                a2 = kin_drift[sgm, 2]
                m11, m22, m66, m26 = hydro_seg[sgm, 0], hydro_seg[sgm, 1], hydro_seg[sgm, 2], hydro_seg[sgm, 3]
                p_x = m11 * u  # fluid momentum p = M_A nu_r (m26: the fin on the last segment)
                p_y = m22 * w + m26 * r
                fx += -(m11 * a0) + r * p_y
                fy += -(m22 * a1 + m26 * a2) - r * p_x
                mz += -(m26 * a1 + m66 * a2) - (u * p_y - w * p_x)
                for i in range(nv):
                    j0, j1, j2 = kin_jac[sgm, 0, i], kin_jac[sgm, 1, i], kin_jac[sgm, 2, i]
                    for k in range(nv):
                        added[i, k] += (m11 * j0 * kin_jac[sgm, 0, k]
                                        + m22 * j1 * kin_jac[sgm, 1, k]
                                        + m66 * j2 * kin_jac[sgm, 2, k]
                                        + m26 * (j1 * kin_jac[sgm, 2, k] + j2 * kin_jac[sgm, 1, k]))
            if layout[_DRAG] != 0:
                s0 = 0.0
                s1 = 0.0
                for g in range(n_gauss):
                    vn = w + r * gauss_nodes[sgm, g]
                    load = abs(vn) * vn
                    s0 += load * gauss_weights[g, 0]
                    s1 += load * gauss_weights[g, 1]
                fx += hydro_seg[sgm, 6] * abs(u) * u
                fy += s0 * hydro_seg[sgm, 4]
                mz += s1 * hydro_seg[sgm, 5]
            seg_wrench[sgm, 0] = fx
            seg_wrench[sgm, 1] = fy
            seg_wrench[sgm, 2] = mz
            for i in range(nv):
                fluid[i] += fx * kin_jac[sgm, 0, i] + fy * kin_jac[sgm, 1, i] + mz * kin_jac[sgm, 2, i]
        if layout[_LIGHTHILL] != 0:
            tf = n_frames - 1
            c, s = kin_rot[tf, 0, 0], kin_rot[tf, 1, 0]
            u = kin_twist[tf, 0]
            w = kin_twist[tf, 1]
            if current:
                u -= c * cur_x + s * cur_y
                w -= -s * cur_x + c * cur_y
            vm = hydro_scalar[0]
            ft = 0.5 * vm * w * w
            fn = -vm * max(u, 0.0) * w
            for i in range(nv):
                fluid[i] += ft * kin_jac[tf, 0, i] + fn * kin_jac[tf, 1, i]
            tail_world[0] = c * ft - s * fn
            tail_world[1] = s * ft + c * fn
            # the tail force moved to the last segment's centre (for the recorded wrench only)
            last = n_seg - 1
            c, s = kin_rot[last, 0, 0], kin_rot[last, 1, 0]
            force_x = c * tail_world[0] + s * tail_world[1]
            force_y = -s * tail_world[0] + c * tail_world[1]
            dx = kin_pos[tf, 0] - kin_pos[last, 0]
            dy = kin_pos[tf, 1] - kin_pos[last, 1]
            arm_x = c * dx + s * dy
            arm_y = -s * dx + c * dy
            seg_wrench[last, 0] += force_x
            seg_wrench[last, 1] += force_y
            seg_wrench[last, 2] += arm_x * force_y - arm_y * force_x

    # ---- RAPRPM module torques (lean form), stiffness and spring energy
    spring = 0.0
    for i in range(nv):
        rhs[i] = -nle[i]
    for j in range(n_mod):
        iv = module_index[j]
        c, s = math.cos(q[iv]), math.sin(q[iv])
        tau = 0.0
        k_act = 0.0
        k_pas = 0.0
        for leg in range(2):
            p = module_const[j, leg, 0]
            qc = module_const[j, leg, 1]
            k = module_const[j, leg, 3]
            length = math.sqrt(module_const[j, leg, 2] - 2.0 * (c * p - s * qc))
            force = forces[j, leg] + module_const[j, leg, 4] - k * length
            n_arm = s * p + c * qc  # (b x r)_z
            n_rate = c * p - s * qc  # b . r
            tau += force * n_arm / length
            arm = n_arm / length
            k_act -= force * (n_rate / length - n_arm * n_arm / (length * length * length))
            k_pas += arm * arm
            stretch = length - module_const[j, leg, 5]
            spring += 0.5 * k * stretch * stretch - forces[j, leg] * stretch
            module_out[j, 3 + leg] = force
        module_out[j, 0] = tau
        module_out[j, 1] = k_act
        module_out[j, 2] = module_const[j, 0, 3] * k_pas
        module_out[j, 5] = 0.0
        rhs[iv] += tau - module_const[j, 0, 6] * v[iv]

    # ---- solve (M + H) vdot = rhs
    for i in range(nv):
        rhs[i] += fluid[i]
        for k in range(nv):
            total[i, k] = mass[i, k] + added[i, k]
    vdot = xdot[nq:nq + nv]
    index = np.empty(nv, dtype=np.int64)
    sub = np.empty(nv)
    work = np.empty((nv, nv))
    solution = np.empty(nv)
    drive_torque = 0.0
    if constrained:
        acc_d = drive[_D_ACCELERATION]
        n = 0
        for i in range(nv):
            if i != d:
                index[n] = i
                sub[n] = rhs[i] - total[i, d] * acc_d
                n += 1
        ok = _cholesky_solve(total, sub, index, n, work, solution)
        for m in range(n):
            vdot[index[m]] = solution[m]
        vdot[d] = acc_d
    else:
        drive_torque = drive[_D_TORQUE]
        rhs[d] += drive_torque
        for i in range(nv):
            index[i] = i
        ok = _cholesky_solve(total, rhs, index, nv, work, solution)
        for i in range(nv):
            vdot[i] = solution[i]
    if ok and constrained:
        acc = 0.0
        for k in range(nv):
            acc += total[d, k] * vdot[k]
        drive_torque = acc - rhs[d]
    for i in range(nq):
        xdot[i] = v[i]
    kinetic = 0.0
    added_energy = 0.0
    for i in range(nv):
        for k in range(nv):
            kinetic += v[i] * mass[i, k] * v[k]
            added_energy += v[i] * added[i, k] * v[k]
    scalars[_S_DRIVE_TORQUE] = drive_torque
    scalars[_S_KINETIC] = 0.5 * kinetic
    scalars[_S_ADDED] = 0.5 * added_energy
    scalars[_S_SPRING] = spring
    scalars[_S_SOLVE_OK] = 1.0 if ok else 0.0


# Pieces of the three packed arrays (one int, one float constant, one float buffer), so that a
# call passes five arrays: numba's dispatcher costs ~0.08 µs per array argument.
INT_PIECES = ("joint_int", "frame_joint", "module_index")
FLOAT_PIECES = ("joint_float", "frame_offset", "module_const", "hydro_seg", "gauss_nodes", "gauss_weights",
                "hydro_scalar")
BUFFER_PIECES = ("forces", "drive", "joint_state", "pos", "rot", "jac", "drift", "twist", "mats", "vecs",
                 "seg_wrench", "tail_world", "module_out", "scalars")
_N_GAUSS = 11  # layout entry after _NJOINT
_OFFSETS = 16  # piece offsets start here in the int array, in the order INT, FLOAT, BUFFER pieces


@njit(cache=True)
def fish_physics_packed(x, ints, floats, buffer, xdot):
    """:func:`fish_physics` on the packed arrays built by :class:`FishKernel`."""
    nv = ints[_NV]
    n_mod = ints[_NMOD]
    n_frames = ints[_NFRAME]
    n_seg = ints[_NSEG]
    nj = ints[_NJOINT]
    ng = ints[_N_GAUSS]
    o = _OFFSETS
    joint_int = ints[ints[o]:ints[o] + 3 * nj].reshape((nj, 3))
    frame_joint = ints[ints[o + 1]:ints[o + 1] + n_frames]
    module_index = ints[ints[o + 2]:ints[o + 2] + n_mod]
    o += 3
    joint_float = floats[ints[o]:ints[o] + 6 * nj].reshape((nj, 6))
    frame_offset = floats[ints[o + 1]:ints[o + 1] + 2 * n_frames].reshape((n_frames, 2))
    module_const = floats[ints[o + 2]:ints[o + 2] + 14 * n_mod].reshape((n_mod, 2, 7))
    hydro_seg = floats[ints[o + 3]:ints[o + 3] + 7 * n_seg].reshape((n_seg, 7))
    gauss_nodes = floats[ints[o + 4]:ints[o + 4] + ng * n_seg].reshape((n_seg, ng))
    gauss_weights = floats[ints[o + 5]:ints[o + 5] + 2 * ng].reshape((ng, 2))
    hydro_scalar = floats[ints[o + 6]:ints[o + 6] + 3]
    o += 7
    b = buffer
    forces = b[ints[o]:ints[o] + 2 * n_mod].reshape((n_mod, 2))
    drive = b[ints[o + 1]:ints[o + 1] + 5]
    joint_state = b[ints[o + 2]:ints[o + 2] + 8 * nj].reshape((nj, 8))
    pos = b[ints[o + 3]:ints[o + 3] + 2 * n_frames].reshape((n_frames, 2))
    rot = b[ints[o + 4]:ints[o + 4] + 4 * n_frames].reshape((n_frames, 2, 2))
    jac = b[ints[o + 5]:ints[o + 5] + 3 * nv * n_frames].reshape((n_frames, 3, nv))
    drift = b[ints[o + 6]:ints[o + 6] + 3 * n_frames].reshape((n_frames, 3))
    twist = b[ints[o + 7]:ints[o + 7] + 3 * n_frames].reshape((n_frames, 3))
    mats = b[ints[o + 8]:ints[o + 8] + 3 * nv * nv].reshape((3, nv, nv))
    vecs = b[ints[o + 9]:ints[o + 9] + 3 * nv].reshape((3, nv))
    seg_wrench = b[ints[o + 10]:ints[o + 10] + 3 * n_seg].reshape((n_seg, 3))
    tail_world = b[ints[o + 11]:ints[o + 11] + 2]
    module_out = b[ints[o + 12]:ints[o + 12] + 6 * n_mod].reshape((n_mod, 6))
    scalars = b[ints[o + 13]:ints[o + 13] + 5]
    fish_physics(x, forces, drive, ints[:_N_GAUSS], joint_int, joint_float, frame_joint, frame_offset,
                 module_index, module_const, hydro_seg, gauss_nodes, gauss_weights, hydro_scalar,
                 xdot, joint_state, pos, rot, jac, drift, twist, mats, vecs, seg_wrench, tail_world,
                 module_out, scalars)
    return scalars[_S_SOLVE_OK] != 0.0


@njit(cache=True)
def _rk4_stage(xs, row, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, xdot):
    """One derivative of :func:`rk4_packed`: set the drive inputs and forces of stage ``row``, run the
    kernel at xs into xdot (ideal drivers: zero force rates); False if the Cholesky solve failed."""
    nq = ints[_NQ]
    nv = ints[_NV]
    d = ints[_DRIVE]
    for c in range(4):
        drive[c] = stage_drive[row, c]
    if servo[0] != 0.0:
        # PDServo.torque with the same operations in the same order (bitwise equal results)
        tau = servo[1] * (stage_drive[row, _D_ANGLE] - xs[d]) + servo[2] * (stage_drive[row, _D_RATE] - xs[nq + d])
        drive[_D_TORQUE] = min(max(tau, -servo[3]), servo[3])
    else:
        drive[_D_TORQUE] = stage_drive[row, _D_TORQUE]
    frow = min(row, stage_forces.shape[0] - 1)
    for j in range(forces.shape[0]):
        forces[j, 0] = stage_forces[frow, j, 0]
        forces[j, 1] = stage_forces[frow, j, 1]
    ok = fish_physics_packed(xs, ints, floats, buffer, xdot)
    for i in range(nq + nv, xdot.shape[0]):
        xdot[i] = 0.0
    return ok


@njit(cache=True)
def rk4_packed(x, h, k1, have_k1, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces,
               module_out, work, out, leg_force_1):
    """One classical RK4 step of the ideal-driver derivative, all four stages in one call.

    The same arithmetic, in the same order, as :func:`fishsim.sim.integrators.rk4_step` around
    ``FishDynamics.derivative`` (so the result is bitwise the same): stages at t, t + h/2 (twice)
    and t + h use rows 0, 1, 2 of ``stage_drive`` (3, 5) (the kernel's drive inputs at that time;
    for a servo, servo = (1, stiffness, damping, torque limit) and the torque is computed from
    the stage state) and of ``stage_forces`` (1 or 3, N, 2) (the commanded forces, N). ``k1``
    (n,) is the derivative at x if ``have_k1``, else it is computed here (and its leg forces
    copied to ``leg_force_1`` (N, 2)). ``work`` (4, n) is scratch. Writes out (n,) = x(t + h);
    False if any stage's Cholesky solve failed (the caller then takes the general path).
    """
    n = x.shape[0]
    k2 = work[0]
    k3 = work[1]
    k4 = work[2]
    xs = work[3]
    if not have_k1:
        if not _rk4_stage(x, 0, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k1):
            return False
        for j in range(module_out.shape[0]):
            leg_force_1[j, 0] = module_out[j, 3]
            leg_force_1[j, 1] = module_out[j, 4]
    half = 0.5 * h
    for i in range(n):
        xs[i] = x[i] + half * k1[i]
    if not _rk4_stage(xs, 1, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k2):
        return False
    for i in range(n):
        xs[i] = x[i] + half * k2[i]
    if not _rk4_stage(xs, 1, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k3):
        return False
    for i in range(n):
        xs[i] = x[i] + h * k3[i]
    if not _rk4_stage(xs, 2, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k4):
        return False
    sixth = h / 6.0
    for i in range(n):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return True


def _pack(pieces: dict[str, NDArray[Any]], dtype: Any) -> tuple[NDArray[Any], list[int], dict[str, NDArray[Any]]]:
    """One flat array holding the pieces (C order); their offsets; views of it with the pieces' shapes."""
    offsets, total = [], 0
    for array in pieces.values():
        offsets.append(total)
        total += array.size
    flat = np.zeros(max(total, 1), dtype=dtype)
    views = {}
    for (name, array), start in zip(pieces.items(), offsets):
        flat[start:start + array.size] = array.ravel()
        views[name] = flat[start:start + array.size].reshape(array.shape)
    return flat, offsets, views


class PlanarChain:
    """The Pinocchio model of a planar fish as the kernel's constant arrays.

    Args:
        model: a ``pinocchio.Model`` whose joints are all PX, PY or RZ with unrotated, in-plane
            placements and zero gravity (what :func:`fishsim.body.build_model` builds).
        frames: Pinocchio frame ids whose kinematics the kernel returns (each an unrotated,
            in-plane offset of its joint).

    Attributes:
        joint_int: (nj + 1, 3) int64 (kind, parent, v index) per joint, row 0 the universe.
        joint_float: (nj + 1, 6) (t_x, t_y, mass, COM x, COM y, I_zz about the COM), SI.
        frame_joint: (F,) int64 parent joint of every frame; frame_offset: (F, 2) m.

    Raises:
        ValueError: a joint or frame the planar kernel cannot represent (names it).
    """

    def __init__(self, model: Any, frames: list[int]) -> None:
        kinds = {"JointModelPX": JOINT_PX, "JointModelPY": JOINT_PY, "JointModelRZ": JOINT_RZ}
        if np.any(np.asarray(model.gravity.linear) != 0.0) or np.any(np.asarray(model.gravity.angular) != 0.0):
            raise ValueError("the planar kernel needs a model with zero gravity (the fish's plane is horizontal)")
        n = model.njoints
        self.joint_int = np.zeros((n, 3), dtype=np.int64)
        self.joint_float = np.zeros((n, 6))
        self.joint_int[0] = (JOINT_UNIVERSE, 0, 0)
        for j in range(1, n):
            joint = model.joints[j]
            kind = kinds.get(joint.shortname())
            if kind is None:
                raise ValueError(f"joint {model.names[j]} is a {joint.shortname()}; the planar kernel allows PX, PY, RZ")
            placement = model.jointPlacements[j]
            _check_planar(placement, f"joint {model.names[j]}")
            inertia = model.inertias[j]
            self.joint_int[j] = (kind, model.parents[j], joint.idx_v)
            self.joint_float[j] = (placement.translation[0], placement.translation[1], inertia.mass,
                                   inertia.lever[0], inertia.lever[1], inertia.inertia[2, 2])
        self.frame_joint = np.zeros(len(frames), dtype=np.int64)
        self.frame_offset = np.zeros((len(frames), 2))
        for k, fid in enumerate(frames):
            frame = model.frames[fid]
            _check_planar(frame.placement, f"frame {frame.name}")
            self.frame_joint[k] = frame.parentJoint
            self.frame_offset[k] = frame.placement.translation[:2]
        self.nv = int(model.nv)


def _check_planar(placement: Any, what: str) -> None:
    if not np.array_equal(placement.rotation, np.eye(3)) or placement.translation[2] != 0.0:
        raise ValueError(f"{what} must be a planar, unrotated offset for the planar kernel")


class FishKernel:
    """Everything the compiled kernel needs for one FishDynamics, and its output buffers.

    Args:
        dynamics: the :class:`~fishsim.sim.dynamics.FishDynamics` (its model, frames, module
            stack, damping and ``hydro``; the hydro terms must be fishsim's own three classes).

    Raises:
        ValueError: a model or fluid term the kernel does not implement.
    """

    def __init__(self, dynamics: Any) -> None:
        from fishsim.hydro.added_mass import StripAddedMass
        from fishsim.hydro.drag import MorisonDrag
        from fishsim.hydro.lighthill import LighthillTail

        dyn = dynamics
        self.chain = PlanarChain(dyn.model, dyn._all_frames)
        nq, nv, n_mod = dyn.nq, dyn.nv, dyn.n_modules
        if nq != nv:
            raise ValueError(f"the planar kernel needs nq = nv, got nq = {nq}, nv = {nv}")
        n_frames = len(dyn._all_frames)
        n_seg = dyn.n_bodies
        hydro = dyn.hydro
        flags = {"added_mass": 0, "drag": 0, "lighthill": 0}
        self.hydro_seg = np.zeros((n_seg, 7))
        self.gauss_nodes = np.zeros((n_seg, 1))
        self.gauss_weights = np.zeros((1, 2))
        self.hydro_scalar = np.zeros(3)
        has_current = 0
        if hydro is not None:
            for term in hydro.terms:
                if isinstance(term, StripAddedMass):
                    local = term.local_mass()
                    self.hydro_seg[:, 0:3] = np.diagonal(local, axis1=1, axis2=2)
                    if np.any(local[:, 0, 1:] != 0.0):
                        raise ValueError("the compiled kernel implements added mass with m12 = m16 = 0 only")
                    self.hydro_seg[:, 3] = local[:, 1, 2]  # m26 = m62: nonzero where the fin is
                elif isinstance(term, MorisonDrag):
                    self.hydro_seg[:, 4:6] = term._normal_factors
                    self.hydro_seg[:, 6] = term._tangential
                    self.gauss_nodes = np.ascontiguousarray(term._nodes, dtype=float)
                    self.gauss_weights = np.ascontiguousarray(term._weights, dtype=float)
                elif isinstance(term, LighthillTail):
                    self.hydro_scalar[0] = term.virtual_mass
                else:
                    raise ValueError(f"the compiled kernel does not implement the fluid term {type(term).__name__}")
                flags[term.name] = 1
            if hydro._current is not None:
                has_current = 1
                self.hydro_scalar[1:3] = hydro._current
            if hydro.n_segments != n_seg:
                raise ValueError(f"fluid model has {hydro.n_segments} segments, the fish {n_seg}")
        self.layout = np.array([nq, nv, n_mod, dyn.drive_index, n_frames, n_seg, flags["added_mass"],
                                flags["drag"], flags["lighthill"], has_current, dyn.model.njoints], dtype=np.int64)
        self.module_index = np.ascontiguousarray(dyn.module_indices, dtype=np.int64)
        stack = dyn.stack
        p, q_coef, radius2, k, k_rest = stack._lean
        const = np.zeros((n_mod, 2, 7))
        const[:, :, 0], const[:, :, 1], const[:, :, 2] = p, q_coef, radius2
        const[:, :, 3], const[:, :, 4] = k, k_rest
        const[:, :, 5] = np.asarray(stack.rest_leg_length)[:, None]
        const[:, :, 6] = np.broadcast_to(np.asarray(dyn.damping, dtype=float), (n_mod,))[:, None]
        self.module_const = const
        nj, n_gauss = dyn.model.njoints, self.gauss_nodes.shape[1]
        ints, int_offsets, _ = _pack({"joint_int": self.chain.joint_int, "frame_joint": self.chain.frame_joint,
                                      "module_index": self.module_index}, np.int64)
        floats, float_offsets, _ = _pack({
            "joint_float": self.chain.joint_float, "frame_offset": self.chain.frame_offset,
            "module_const": const, "hydro_seg": self.hydro_seg, "gauss_nodes": self.gauss_nodes,
            "gauss_weights": self.gauss_weights, "hydro_scalar": self.hydro_scalar}, np.float64)
        shapes = {"forces": (n_mod, 2), "drive": (5,), "joint_state": (nj, 8), "pos": (n_frames, 2),
                  "rot": (n_frames, 2, 2), "jac": (n_frames, 3, nv), "drift": (n_frames, 3),
                  "twist": (n_frames, 3), "mats": (3, nv, nv), "vecs": (3, nv), "seg_wrench": (n_seg, 3),
                  "tail_world": (2,), "module_out": (n_mod, 6), "scalars": (5,)}
        assert tuple(shapes) == BUFFER_PIECES
        buffer, buffer_offsets, views = _pack({k: np.zeros(v) for k, v in shapes.items()}, np.float64)
        header = np.zeros(_OFFSETS, dtype=np.int64)
        header[:self.layout.size] = self.layout
        header[_N_GAUSS] = n_gauss
        self._ints = np.concatenate([header, np.array(int_offsets + float_offsets + buffer_offsets, dtype=np.int64)])
        self._ints = np.concatenate([self._ints, ints])
        # int pieces' offsets are relative to the int data: shift them past the header
        self._ints[_OFFSETS:_OFFSETS + len(INT_PIECES)] += _OFFSETS + len(int_offsets + float_offsets + buffer_offsets)
        self._floats = floats
        self._buffer = buffer
        # named views of the buffer (inputs: forces, drive; outputs: the rest; see fish_physics)
        self.forces = views["forces"]
        self.drive = views["drive"]
        self.joint_state = views["joint_state"]
        self.pos, self.rot, self.jac = views["pos"], views["rot"], views["jac"]
        self.drift, self.twist = views["drift"], views["twist"]
        self.mats, self.vecs = views["mats"], views["vecs"]
        self.seg_wrench, self.tail_world = views["seg_wrench"], views["tail_world"]
        self.module_out, self.scalars = views["module_out"], views["scalars"]

    def run(self, x: NDArray[np.float64], xdot: NDArray[np.float64]) -> bool:
        """Fill xdot[:nq + nv] and the output buffers at state x (float64, C-contiguous), with
        ``self.forces`` and ``self.drive`` set by the caller; False if the total mass matrix was
        not positive definite (then ``mats[2]`` and ``vecs[0]`` hold the system for an LU solve)."""
        return fish_physics_packed(x, self._ints, self._floats, self._buffer, xdot)

    def rk4(self, x: NDArray[np.float64], h: float, k1: NDArray[np.float64], have_k1: bool,
            stage_drive: NDArray[np.float64], stage_forces: NDArray[np.float64], servo: NDArray[np.float64],
            work: NDArray[np.float64], out: NDArray[np.float64], leg_force_1: NDArray[np.float64]) -> bool:
        """One fused RK4 step (:func:`rk4_packed`; arrays float64, C-contiguous); False if a
        stage's Cholesky solve failed."""
        return rk4_packed(x, h, k1, have_k1, stage_drive, stage_forces, servo, self._ints, self._floats,
                          self._buffer, self.drive, self.forces, self.module_out, work, out, leg_force_1)


def fish_kernel(dynamics: Any) -> FishKernel:
    """The :class:`FishKernel` of a FishDynamics (see there)."""
    return FishKernel(dynamics)


def compile_kernels() -> float:
    """Compile (or load from numba's cache) the kernel and the fused RK4 step on a tiny fish; the wall time, s."""
    import time

    from fishsim.body import default_fish
    from fishsim.hydro import FluidSpec
    from fishsim.sim.dynamics import FishDynamics

    t0 = time.perf_counter()
    dyn = FishDynamics(default_fish(1), fluid=FluidSpec(), backend="numba")
    x = dyn.initial_state()
    dyn.derivative(0.0, x)
    dyn.rk4_step(0.0, x, 1e-3)  # the fused step Simulator.run takes
    return time.perf_counter() - t0


def kernels_cached() -> bool | None:
    """Whether numba's cache holds machine code for this source of the kernel, the fused RK4
    step and the batch engine's serial entry points that ``Simulator.run`` and the sweeps call
    (so a run starts in well under a second); False when the first run will compile (up to
    a minute or two), None when it cannot tell (a numba whose cache layout differs).

    Reads numba's on-disk index (``Dispatcher._cache``; numba drops entries whose source
    changed), compiles nothing.
    """
    try:
        from fishsim.sim.compiled import batch

        entry_points = (fish_physics_packed, rk4_packed, batch.advance_batch_serial, batch.initial_state)
        return all(bool(d._cache._cache_file._load_index()) for d in entry_points)
    except Exception:  # private numba API: unknown rather than wrong
        return None

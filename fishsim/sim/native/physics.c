/* The whole derivative (mirrors fish_physics of fishsim/sim/compiled/physics.py on the packed
 * arrays of fishsim.sim.kernels.FishKernel, the hot path: M + H only). */
#include "common.h"

/* the head of the packed int array */
enum { L_NQ, L_NV, L_NMOD, L_DRIVE, L_NFRAME, L_NSEG, L_ADDED, L_DRAG, L_LIGHTHILL, L_CURRENT, L_NJOINT,
       L_N_GAUSS, L_REF_JOINT };
#define L_OFFSETS 16
/* scalars[] and drive[] entries of the buffer */
enum { S_DRIVE_TORQUE, S_KINETIC, S_ADDED, S_SPRING, S_SOLVE_OK };
enum { D_CONSTRAINED, D_ANGLE, D_RATE, D_ACCELERATION, D_TORQUE, D_ARMATURE };

/* xdot[:nq + nv] = the derivative at x; the buffer holds the evaluation's outputs. Returns 0 if
 * the Cholesky solve failed (then mats[2], vecs[0] hold the system for the LU fallback). */
static int fish_physics_packed(const double *x, const i64 *ints, const double *floats, double *b, double *xdot) {
    const i64 nq = ints[L_NQ], nv = ints[L_NV], n_mod = ints[L_NMOD], d = ints[L_DRIVE];
    const i64 n_frames = ints[L_NFRAME], n_seg = ints[L_NSEG], nj = ints[L_NJOINT], ng = ints[L_N_GAUSS];
    const i64 *o = ints + L_OFFSETS;
    const i64 *joint_int = ints + o[0];
    const i64 *frame_joint = ints + o[1];
    const i64 *module_index = ints + o[2];
    const double *joint_float = floats + o[3];
    const double *frame_offset = floats + o[4];
    const double *module_const = floats + o[5];
    const double *hydro_seg = floats + o[6];
    const double *gauss_nodes = floats + o[7];
    const double *gauss_weights = floats + o[8];
    const double *hydro_scalar = floats + o[9];
    const double *forces = b + o[10];
    const double *drive = b + o[11];
    double *state = b + o[12];
    double *pos = b + o[13];
    double *rot = b + o[14];
    double *drift = b + o[16];
    double *twist = b + o[17];
    double *mats = b + o[18];
    double *vecs = b + o[19];
    double *seg_wrench = b + o[20];
    double *tail_world = b + o[21];
    double *module_out = b + o[22];
    double *scalars = b + o[23];
    double *inertia = b + o[24];
    double *joint_wrench = b + o[25];
    double *motion = b + o[26];
    double *solve_work = b + o[27];
    double *joint_trig = b + o[28];

    const int constrained = drive[D_CONSTRAINED] != 0.0;
    double *q = solve_work + (nv + 2) * nv;
    double *v = solve_work + (nv + 3) * nv;
    for (i64 i = 0; i < nq; i++) {
        q[i] = x[i];
        v[i] = x[nq + i];
    }
    if (constrained) {
        q[d] = drive[D_ANGLE];
        v[d] = drive[D_RATE];
    }

    /* 1. kinematics */
    joint_kinematics(q, v, nj, nv, joint_int, joint_float, state, joint_trig);
    const i64 ref = ints[L_REF_JOINT];
    const double ref_x = JS(ref, OX), ref_y = JS(ref, OY);
    joint_motion(nj, joint_int, state, ref_x, ref_y, motion);
    frame_kinematics(n_frames, frame_joint, frame_offset, state, pos, rot, twist, drift);

    /* 2. bodies: rigid inertia and bias, fluid wrenches and added mass (into the same inertia) */
    for (i64 k = 0; k < 6 * nj; k++) inertia[k] = 0.0;
    double *bias = joint_wrench;
    double *fluid_wrench = joint_wrench + 3 * nj;
    for (i64 k = 0; k < 3 * nj; k++) {
        bias[k] = 0.0;
        fluid_wrench[k] = 0.0;
    }
    const double kinetic = rigid_bodies(nj, joint_float, state, ref_x, ref_y, inertia, bias);
    for (i64 k = 0; k < 3 * n_seg; k++) seg_wrench[k] = 0.0;
    tail_world[0] = 0.0;
    tail_world[1] = 0.0;
    double added_energy = 0.0;
    const int has_added = ints[L_ADDED] != 0, has_drag = ints[L_DRAG] != 0;
    const int has_fluid = has_added || has_drag || ints[L_LIGHTHILL] != 0;
    const int current = ints[L_CURRENT] != 0;
    const double cur_x = hydro_scalar[1], cur_y = hydro_scalar[2];
    if (has_added || has_drag) {
        for (i64 sgm = 0; sgm < n_seg; sgm++) {
            i64 j = frame_joint[sgm];
            double c = rot[4 * sgm], s = rot[4 * sgm + 2];
            double u = twist[3 * sgm], w = twist[3 * sgm + 1], r = twist[3 * sgm + 2];
            double cl_x = 0.0, cl_y = 0.0;
            if (current) { /* R^T c: the relative twist */
                cl_x = c * cur_x + s * cur_y;
                cl_y = -s * cur_x + c * cur_y;
            }
            double ur = u - cl_x, wr = w - cl_y;
            double fx = 0.0, fy = 0.0, mz = 0.0;
            const double *hs = hydro_seg + 7 * sgm;
            if (has_added) {
                double m11 = hs[0], m22 = hs[1], m66 = hs[2], m26 = hs[3];
                add_added_mass_inertia(m11, m22, m66, m26, c, s, pos[2 * sgm] - ref_x, pos[2 * sgm + 1] - ref_y,
                                       inertia, j);
                added_energy += added_mass_energy(m11, m22, m66, m26, u, w, r);
                double a0 = drift[3 * sgm] - r * cl_y;
                double a1 = drift[3 * sgm + 1] + r * cl_x;
                added_mass_wrench(m11, m22, m66, m26, ur, wr, r, a0, a1, &fx, &fy, &mz);
            }
            if (has_drag) {
                double dx, dy, dm;
                drag_wrench(ur, wr, r, ng, gauss_nodes + ng * sgm, gauss_weights, hs[4], hs[5], hs[6], &dx, &dy, &dm);
                fx += dx;
                fy += dy;
                mz += dm;
            }
            seg_wrench[3 * sgm] = fx;
            seg_wrench[3 * sgm + 1] = fy;
            seg_wrench[3 * sgm + 2] = mz;
            add_local_wrench(c, s, pos[2 * sgm], pos[2 * sgm + 1], fx, fy, mz, ref_x, ref_y, fluid_wrench, j);
        }
    }
    if (ints[L_LIGHTHILL] != 0) {
        i64 tf = n_frames - 1;
        double c = rot[4 * tf], s = rot[4 * tf + 2];
        double u = twist[3 * tf], w = twist[3 * tf + 1];
        if (current) {
            u -= c * cur_x + s * cur_y;
            w -= -s * cur_x + c * cur_y;
        }
        double ft, fn;
        lighthill_force(hydro_scalar[0], u, w, &ft, &fn);
        tail_world[0] = c * ft - s * fn;
        tail_world[1] = s * ft + c * fn;
        add_local_wrench(c, s, pos[2 * tf], pos[2 * tf + 1], ft, fn, 0.0, ref_x, ref_y, fluid_wrench, frame_joint[tf]);
        add_tail_to_segment(tail_world[0], tail_world[1], pos[2 * tf], pos[2 * tf + 1], n_seg - 1, pos, rot,
                            seg_wrench);
    }

    /* 3. backward passes: generalised forces, M + H */
    double *rhs = vecs, *nle = vecs + nv, *fluid = vecs + 2 * nv;
    generalized_forces(nj, joint_int, motion, bias, nle);
    if (has_fluid)
        generalized_forces(nj, joint_int, motion, fluid_wrench, fluid);
    else
        for (i64 i = 0; i < nv; i++) fluid[i] = 0.0;
    double *total = mats + 2 * nv * nv;
    composite_mass_matrix(nj, nv, joint_int, motion, inertia, total);

    /* 4. module torques, drive, solve (M + H) vdot = rhs */
    for (i64 i = 0; i < nv; i++) rhs[i] = -nle[i];
    const double spring = module_torques(joint_trig, joint_trig + nv, v, n_mod, module_index, module_const, forces,
                                         module_out, rhs);
    for (i64 i = 0; i < nv; i++) rhs[i] += fluid[i];
    double *vdot = xdot + nq;
    double *work = solve_work;
    double *y = solve_work + (nv + 1) * nv;
    double torque = 0.0;
    int ok;
    if (constrained) {
        double acc_d = drive[D_ACCELERATION];
        i64 n = 0;
        for (i64 i = 0; i < nv; i++)
            if (i != d) y[n++] = rhs[i] - total[i * nv + d] * acc_d;
        ok = cholesky_solve(total, nv, d, work, y);
        n = 0;
        for (i64 i = 0; i < nv; i++)
            if (i != d) vdot[i] = y[n++];
        vdot[d] = acc_d;
    } else {
        torque = drive[D_TORQUE];
        rhs[d] += torque;
        total[d * nv + d] += drive[D_ARMATURE];
        for (i64 i = 0; i < nv; i++) y[i] = rhs[i];
        ok = cholesky_solve(total, nv, -1, work, y);
        for (i64 i = 0; i < nv; i++) vdot[i] = y[i];
    }
    if (ok && constrained) {
        double acc = 0.0;
        for (i64 k = 0; k < nv; k++) acc += total[d * nv + k] * vdot[k];
        torque = acc - rhs[d];
    }
    for (i64 i = 0; i < nq; i++) xdot[i] = v[i];
    scalars[S_DRIVE_TORQUE] = torque;
    scalars[S_KINETIC] = kinetic;
    scalars[S_ADDED] = added_energy;
    scalars[S_SPRING] = spring;
    scalars[S_SOLVE_OK] = ok ? 1.0 : 0.0;
    return ok;
}

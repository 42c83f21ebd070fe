/* The single fish's compiled calls (mirrors fishsim/sim/kernels.py): the derivative on the packed
 * arrays of FishKernel (physics.c) and the fused RK4 step of the ideal-driver derivative,
 * FishDynamics.rk4_step's four stages in one call. */
#include "common.h"

/* One stage of rk4_packed: the drive inputs and forces of stage row, the derivative at xs into
 * xdot (zero force rates); 0 if the Cholesky solve failed. stage_drive (3, 5), stage_forces
 * (n_rows, N, 2), servo (4,) = (on, stiffness, damping, torque limit); drive (6,) and forces
 * (N, 2) are the kernel buffer's inputs. */
static int rk4_stage(const double *xs, i64 row, const double *stage_drive, const double *stage_forces, i64 n_rows,
                     const double *servo, const i64 *ints, const double *floats, double *buffer, double *drive,
                     double *forces, double *xdot) {
    const i64 nq = ints[L_NQ], nv = ints[L_NV], n_mod = ints[L_NMOD], d = ints[L_DRIVE];
    for (int c = 0; c < 4; c++) drive[c] = stage_drive[5 * row + c];
    if (servo[0] != 0.0) {
        double tau = servo[1] * (stage_drive[5 * row + D_ANGLE] - xs[d]) + servo[2] * (stage_drive[5 * row + D_RATE] -
                                                                                       xs[nq + d]);
        drive[D_TORQUE] = py_min(py_max(tau, -servo[3]), servo[3]);
    } else {
        drive[D_TORQUE] = stage_drive[5 * row + D_TORQUE];
    }
    i64 frow = py_min_i(row, n_rows - 1);
    for (i64 j = 0; j < n_mod; j++) {
        forces[2 * j] = stage_forces[(frow * n_mod + j) * 2];
        forces[2 * j + 1] = stage_forces[(frow * n_mod + j) * 2 + 1];
    }
    int ok = fish_physics_packed(xs, ints, floats, buffer, xdot);
    for (i64 i = nq + nv; i < nq + nv + 2 * n_mod; i++) xdot[i] = 0.0;
    return ok;
}

/* One classical RK4 step of the ideal-driver derivative (rk4_packed): out (n,) = x(t + h); k1 the
 * derivative at x if have_k1, else computed here (its leg forces into leg_force_1 (N, 2)); work
 * (4, n) scratch; module_out (N, 6) the buffer's module outputs. 0 if a stage's solve failed. */
static int rk4_packed(const double *x, double h, double *k1, int have_k1, const double *stage_drive,
                      const double *stage_forces, i64 n_rows, const double *servo, const i64 *ints,
                      const double *floats, double *buffer, double *drive, double *forces, const double *module_out,
                      double *work, double *out, double *leg_force_1) {
    const i64 n_mod = ints[L_NMOD];
    const i64 n = ints[L_NQ] + ints[L_NV] + 2 * n_mod;
    double *k2 = work, *k3 = work + n, *k4 = work + 2 * n, *xs = work + 3 * n;
    if (!have_k1) {
        if (!rk4_stage(x, 0, stage_drive, stage_forces, n_rows, servo, ints, floats, buffer, drive, forces, k1))
            return 0;
        for (i64 j = 0; j < n_mod; j++) {
            leg_force_1[2 * j] = module_out[6 * j + 3];
            leg_force_1[2 * j + 1] = module_out[6 * j + 4];
        }
    }
    double half = 0.5 * h;
    for (i64 i = 0; i < n; i++) xs[i] = x[i] + half * k1[i];
    if (!rk4_stage(xs, 1, stage_drive, stage_forces, n_rows, servo, ints, floats, buffer, drive, forces, k2)) return 0;
    for (i64 i = 0; i < n; i++) xs[i] = x[i] + half * k2[i];
    if (!rk4_stage(xs, 1, stage_drive, stage_forces, n_rows, servo, ints, floats, buffer, drive, forces, k3)) return 0;
    for (i64 i = 0; i < n; i++) xs[i] = x[i] + h * k3[i];
    if (!rk4_stage(xs, 2, stage_drive, stage_forces, n_rows, servo, ints, floats, buffer, drive, forces, k4)) return 0;
    double sixth = h / 6.0;
    for (i64 i = 0; i < n; i++) out[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    return 1;
}

/* fishsim's C engine: the batch loop of fishsim.sim.batch.BatchSimulator and the single fish's
 * derivative and fused RK4 step (fishsim.sim.kernels.FishKernel) in C, one file per
 * pipeline stage as in fishsim/sim/compiled/ (each mirrors the numba module of its name, which
 * stays the fallback where no C compiler is found). Built as one translation unit, so that the
 * stages inline into the loop as the numba modules do, by fishsim.sim.native on first use
 * (about a second; cached per build beside the numba kernels).
 *
 * The exported functions take the arrays of BatchSimulator as flat pointers, C-contiguous; dims
 * (fs_advance_batch) = (nb, P, Q, R, W): the buffer length per fish, the profile and knot
 * capacities, the record rows and width. */
#include "common.h"
#include "drive.c"
#include "schedule.c"
#include "actuators.c"
#include "kinematics.c"
#include "rigid.c"
#include "added_mass.c"
#include "drag.c"
#include "lighthill.c"
#include "raprpm.c"
#include "linalg.c"
#include "physics.c"
#include "kernels.c"
#include "integrator.c"
#include "batch.c"

#define FS_EXPORT __attribute__((visibility("default")))

/* The version of this interface: fishsim.sim.native refuses a library that reports another. */
FS_EXPORT i64 fs_abi_version(void) { return 3; }

static Fish make_fish(const i64 *meta, const i64 *ints, const double *floats, double *buf, const i64 *boff, i64 dkind,
                      const double *drive_f, const double *profile, i64 P, i64 n_prof, i64 skind,
                      const double *knot_t, const double *knot_f, i64 n_knots, const double *bank, double *scratch,
                      double *bad) {
    Fish F = {meta, ints, floats, buf, boff, dkind, drive_f, profile, P, n_prof, skind, knot_t, knot_f, n_knots, bank,
              scratch, bad};
    return F;
}

/* advance_fish for every fish k in [k_begin, k_end) with active[k] (advance_batch_serial). */
FS_EXPORT void fs_advance_batch(i64 k_begin, i64 k_end, i64 n_steps, double dt, const i64 *end_step, i64 final_record,
                                i64 record_every, const uint8_t *active, double *x, const i64 *meta, const i64 *ints,
                                const double *floats, double *buf, const i64 *boff, const i64 *module_index,
                                const double *angle_limit, const i64 *dkind, const double *drive_f,
                                const double *profile, const i64 *n_prof, const i64 *skind, const double *knot_t,
                                const double *knot_f, const i64 *n_knots, const double *bank, i64 *state_i,
                                double *state_f, double *first_loss, double *acc, double *records, double *work,
                                double *scratch, const i64 *dims) {
    const i64 nb = dims[0], P = dims[1], Q = dims[2], R = dims[3], W = dims[4];
    const i64 n = meta[M_NSTATE], n_mod = meta[M_NMOD];
    double bad[2] = {0.0, 0.0};
    for (i64 k = k_begin; k < k_end; k++) {
        if (!active[k]) continue;
        Fish F = make_fish(meta, ints, floats, buf + k * nb, boff, dkind[k], drive_f + k * 17, profile + k * 3 * P,
                           P, n_prof[k], skind[k], knot_t + k * Q, knot_f + k * Q * n_mod * 2, n_knots[k], bank,
                           scratch + k * 4 * n_mod, bad);
        advance_fish(&F, n_steps, dt, end_step[k], final_record != 0, record_every, x + k * n, module_index,
                     angle_limit, state_i + k * N_STATE_I, state_f + k * N_STATE_F, first_loss + k * n_mod * 2,
                     acc + k * 4, records + k * R * W, R, W, work + k * N_WORK * n);
    }
}

/* apply_start (start == 0) or initial_state (start == 1) of one fish, on its own rows. Returns
 * the refused-command code (0 if fine). */
FS_EXPORT i64 fs_start(i64 settle_forces, double *x, double *xdot_scratch, const i64 *meta, const i64 *ints,
                       const double *floats, double *buf, const i64 *boff, i64 dkind, const double *drive_f,
                       const double *profile, i64 P, i64 n_prof, i64 skind, const double *knot_t,
                       const double *knot_f, i64 n_knots, const double *bank, double *scratch, double *bad) {
    Fish F = make_fish(meta, ints, floats, buf, boff, dkind, drive_f, profile, P, n_prof, skind, knot_t, knot_f,
                       n_knots, bank, scratch, bad);
    return settle_forces ? initial_state(&F, x, xdot_scratch) : apply_start(&F, x, xdot_scratch);
}

FS_EXPORT i64 fs_check_state(double t, const double *x, i64 n, const i64 *module_index, const double *angle_limit,
                             i64 n_mod, i64 *state_i, double *state_f) {
    return check_state(t, x, n, module_index, angle_limit, n_mod, state_i, state_f);
}

/* FishKernel.run: the derivative at x into xdot[:nq + nv] (1), or 0 if the Cholesky solve failed.
 * table (8,) = the addresses of ints, floats, buffer, drive, forces, module_out, x, xdot (one
 * argument: a call from Python costs per argument). */
FS_EXPORT i64 fs_physics_table(const i64 *table) {
    const void *const *a = (const void *const *)table;
    return fish_physics_packed((const double *)a[6], (const i64 *)a[0], (const double *)a[1], (double *)a[2],
                               (double *)a[7]);
}

/* FishKernel.rk4: one fused RK4 step (rk4_packed in kernels.c). table (14,) = the addresses of
 * ints, floats, buffer, drive, forces, module_out, x, out, k1, stage_drive, stage_forces (n_rows
 * rows), servo, work, leg_force_1. */
FS_EXPORT i64 fs_rk4_table(const i64 *table, double h, i64 have_k1, i64 n_rows) {
    void *const *a = (void *const *)table;
    return rk4_packed((const double *)a[6], h, (double *)a[8], have_k1 != 0, (const double *)a[9],
                      (const double *)a[10], n_rows, (const double *)a[11], (const i64 *)a[0], (const double *)a[1],
                      (double *)a[2], (double *)a[3], (double *)a[4], (const double *)a[5], (double *)a[12],
                      (double *)a[7], (double *)a[13]);
}

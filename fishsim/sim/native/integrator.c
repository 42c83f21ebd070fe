/* RK4 over the fish's derivative with the drive, the schedule and the drivers (mirrors
 * fishsim/sim/compiled/integrator.py): one stage, one step, the constraints, the impulses of a
 * frequency switch and of an abrupt start. */
#include "common.h"

/* The kernel's Cholesky failed: solve its system by LU as FishDynamics._solve_lu does. */
static void solve_lu(const Fish *F, double *vdot) {
    const i64 nv = F->meta[M_NV], d = F->meta[M_DRIVE];
    double *buf = F->buf;
    const double *total = buf + F->boff[B_MATS] + 2 * nv * nv;
    const double *rhs = buf + F->boff[B_VECS];
    const double *drive = buf + F->boff[B_DRIVE];
    i64 index[nv];
    double sol[nv];
    if (drive[0] != 0.0) {
        double acc_d = drive[3];
        double sub[nv];
        i64 n = 0;
        for (i64 i = 0; i < nv; i++) {
            if (i != d) {
                index[n] = i;
                sub[n] = rhs[i] - total[i * nv + d] * acc_d;
                n++;
            }
        }
        dense_solve(total, nv, sub, index, n, sol);
        for (i64 m = 0; m < n; m++) vdot[index[m]] = sol[m];
        vdot[d] = acc_d;
        double acc = 0.0;
        for (i64 k = 0; k < nv; k++) acc += total[d * nv + k] * vdot[k];
        buf[F->boff[B_SCALARS]] = acc - rhs[d];
    } else {
        for (i64 i = 0; i < nv; i++) index[i] = i;
        dense_solve(total, nv, rhs, index, nv, sol);
        for (i64 i = 0; i < nv; i++) vdot[i] = sol[i];
    }
}

/* xdot = the derivative at (t, xs) with the drive inputs, commanded forces and driver rates at t.
 * Returns 0, or 1 + (2 j + i) when the drivers refuse module j's leg i command (value in bad[0]). */
static i64 stage(const Fish *F, double t, const double *xs, double *xdot) {
    const i64 *meta = F->meta;
    const i64 nq = meta[M_NQ], nv = meta[M_NV], n_mod = meta[M_NMOD], d = meta[M_DRIVE];
    double *buf = F->buf;
    const i64 db = F->boff[B_DRIVE];
    const double *df = F->drive_f;
    if (F->dkind == DRIVE_EXACT) {
        double a, r, acc;
        drive_reference(F, t, &a, &r, &acc);
        buf[db] = 1.0;
        buf[db + 1] = a;
        buf[db + 2] = r;
        buf[db + 3] = acc;
    } else if (F->dkind == DRIVE_SERVO) {
        double a, r, acc;
        drive_reference(F, t, &a, &r, &acc);
        buf[db + 1] = a;
        buf[db + 2] = r;
        buf[db + 3] = acc;
        buf[db + 4] = servo_torque(df, a, r, xs[d], xs[nq + d]);
    } else if (F->dkind == DRIVE_TORQUE) {
        buf[db + 4] = drive_torque(F, t);
    }
    if (df[MOTOR] != 0.0) buf[db + 4] = motor_torque(df, buf[db + 4], xs[nq + d]);
    buf[db + 5] = df[MOTOR_ARMATURE];
    double *raw = F->scratch, *admitted = F->scratch + 2 * n_mod;
    schedule_command(F, t, raw);
    const i64 fb = F->boff[B_FORCES];
    const i64 mode = meta[M_ACTUATORS];
    const i64 base = nq + nv;
    if (mode == ACTUATORS_IDEAL) {
        for (i64 j = 0; j < n_mod; j++) {
            buf[fb + 2 * j] = raw[2 * j];
            buf[fb + 2 * j + 1] = raw[2 * j + 1];
        }
    } else {
        for (i64 j = 0; j < n_mod; j++) {
            admitted[2 * j] = raw[2 * j];
            admitted[2 * j + 1] = raw[2 * j + 1];
            buf[fb + 2 * j] = xs[base + 2 * j];
            buf[fb + 2 * j + 1] = xs[base + 2 * j + 1];
        }
        i64 refused = admit(mode, F->bank, n_mod, admitted, F->bad);
        if (refused >= 0) return 1 + refused;
    }
    if (!fish_physics_packed(xs, F->ints, F->floats, buf, xdot)) solve_lu(F, xdot + nq);
    if (mode == ACTUATORS_IDEAL) {
        for (i64 i = base; i < meta[M_NSTATE]; i++) xdot[i] = 0.0;
    } else {
        force_rate(F->bank, n_mod, admitted, xs, xdot, base);
    }
    return 0;
}

/* One classical RK4 step from (t, x) over h into out; k1 the derivative at (t, x) if have_k1.
 * work (4, n) scratch. Returns stage's code of the first refused stage, its time in fail_time. */
static i64 rk4(const Fish *F, double t, const double *x, double h, double *k1, int have_k1, double *out,
               double *work, double *fail_time) {
    const i64 n = F->meta[M_NSTATE];
    double *k2 = work, *k3 = work + n, *k4 = work + 2 * n, *xs = work + 3 * n;
    i64 code;
    if (!have_k1) {
        code = stage(F, t, x, k1);
        if (code) {
            *fail_time = t;
            return code;
        }
    }
    double half = 0.5 * h;
    for (i64 i = 0; i < n; i++) xs[i] = x[i] + half * k1[i];
    code = stage(F, t + half, xs, k2);
    if (code) {
        *fail_time = t + half;
        return code;
    }
    for (i64 i = 0; i < n; i++) xs[i] = x[i] + half * k2[i];
    code = stage(F, t + half, xs, k3);
    if (code) {
        *fail_time = t + half;
        return code;
    }
    for (i64 i = 0; i < n; i++) xs[i] = x[i] + h * k3[i];
    code = stage(F, t + h, xs, k4);
    if (code) {
        *fail_time = t + h;
        return code;
    }
    double sixth = h / 6.0;
    for (i64 i = 0; i < n; i++) out[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    return 0;
}

/* Overwrite what is prescribed at t: an exact drive's angle and rate, ideal drivers' forces. */
static void apply_constraints(const Fish *F, double t, double *x) {
    const i64 *meta = F->meta;
    const i64 nq = meta[M_NQ], d = meta[M_DRIVE];
    if (F->dkind == DRIVE_EXACT) {
        double a, r, acc;
        drive_reference(F, t, &a, &r, &acc);
        x[d] = a;
        x[nq + d] = r;
    }
    if (meta[M_ACTUATORS] == ACTUATORS_IDEAL) {
        double *raw = F->scratch;
        schedule_command(F, t, raw);
        const i64 base = nq + meta[M_NV];
        for (i64 j = 0; j < meta[M_NMOD]; j++) {
            x[base + 2 * j] = raw[2 * j];
            x[base + 2 * j + 1] = raw[2 * j + 1];
        }
    }
}

/* The other rows' velocity change (in place) when the exact drive's rate jumps by jump at t:
 * M_oo dv_o = -M_od jump. Returns stage's code. */
static i64 drive_impulse(const Fish *F, double t, double *x, double jump, double *xdot_scratch) {
    const i64 nq = F->meta[M_NQ], nv = F->meta[M_NV], d = F->meta[M_DRIVE];
    i64 code = stage(F, t, x, xdot_scratch);
    if (code) return code;
    const double *total = F->buf + F->boff[B_MATS] + 2 * nv * nv;
    i64 index[nv];
    double rhs[nv], sol[nv];
    i64 n = 0;
    for (i64 i = 0; i < nv; i++) {
        if (i != d) {
            index[n] = i;
            rhs[n] = total[i * nv + d] * jump;
            n++;
        }
    }
    dense_solve(total, nv, rhs, index, n, sol);
    for (i64 m = 0; m < n; m++) x[nq + index[m]] -= sol[m];
    return 0;
}

/* The impulse of an exact drive's frequency switch at t. Returns stage's code. */
static i64 apply_rate_jump(const Fish *F, double t, double *x, double *xdot_scratch) {
    if (F->dkind != DRIVE_EXACT) return 0;
    double jump = rate_jump(F, t);
    if (jump == 0.0) return 0;
    i64 code = drive_impulse(F, t, x, jump, xdot_scratch);
    if (code) return code;
    x[F->meta[M_NQ] + F->meta[M_DRIVE]] += jump;
    return 0;
}

/* Start from x just before t = 0: impose what is prescribed at 0 and, for an abrupt start of an
 * exact drive, apply the constraint's impulse. Returns stage's code. */
static i64 apply_start(const Fish *F, double *x, double *xdot_scratch) {
    double jump = 0.0;
    if (F->dkind == DRIVE_EXACT) {
        double a, r, acc;
        drive_reference(F, 0.0, &a, &r, &acc);
        jump = r - x[F->meta[M_NQ] + F->meta[M_DRIVE]];
    }
    apply_constraints(F, 0.0, x);
    if (jump == 0.0) return 0;
    return drive_impulse(F, 0.0, x, jump, xdot_scratch);
}

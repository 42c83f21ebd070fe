/* The batch loop (mirrors fishsim/sim/compiled/batch.py): fish advanced step by step with the
 * Simulator's checks and records. Each fish works only on its own rows, so a range of fish can
 * run on any thread and the results do not depend on the split. */
#include "common.h"

enum { S_STEP, S_SWITCH, S_STATUS, S_CULPRIT, S_LEG, S_RECORDS, N_STATE_I };
enum { F_TIME, F_VALUE, N_STATE_F };
enum { STATUS_RUNNING, STATUS_DONE, STATUS_NONFINITE, STATUS_ANGLE, STATUS_PRELOAD_FATAL, STATUS_PRELOAD_STOP,
       STATUS_ACTUATOR };
enum { PRELOAD_RECORD, PRELOAD_FATAL, PRELOAD_STOP };
enum { W_K1, W_NEXT, W_CUR, W_SCRATCH, W_RK4, N_WORK = 8 };

/* One record row at (t, x) from the evaluation in the buffer (see record_width in batch.py). */
static void record_row(const Fish *F, double *row, double t, const double *x) {
    const i64 *meta = F->meta;
    const i64 nq = meta[M_NQ], nv = meta[M_NV], n_mod = meta[M_NMOD], d = meta[M_DRIVE];
    const i64 n = meta[M_NSTATE];
    const double *buf = F->buf;
    const double *raw = F->scratch;
    i64 c = 0;
    row[c] = t;
    c += 1;
    for (i64 i = 0; i < n; i++) row[c + i] = x[i];
    c += n;
    const double *drive = buf + F->boff[B_DRIVE];
    const double *scalars = buf + F->boff[B_SCALARS];
    if (F->dkind == DRIVE_EXACT) {
        row[c] = drive[1];
        row[c + 1] = drive[2];
    } else {
        row[c] = x[d];
        row[c + 1] = x[nq + d];
    }
    row[c + 2] = scalars[0];
    row[c + 3] = drive_frequency(F, t);
    row[c + 4] = scalars[1];
    row[c + 5] = scalars[2];
    row[c + 6] = scalars[3];
    c += 7;
    for (i64 j = 0; j < n_mod; j++) {
        row[c + 2 * j] = raw[2 * j];
        row[c + 2 * j + 1] = raw[2 * j + 1];
    }
    c += 2 * n_mod;
    const int ideal = meta[M_ACTUATORS] == 0;
    for (i64 j = 0; j < n_mod; j++)
        for (int i = 0; i < 2; i++) row[c + 2 * j + i] = ideal ? raw[2 * j + i] : x[nq + nv + 2 * j + i];
    c += 2 * n_mod;
    const i64 mo = F->boff[B_MODULE_OUT];
    for (i64 j = 0; j < n_mod; j++)
        for (int k = 0; k < 5; k++) row[c + 5 * j + k] = buf[mo + 6 * j + k];
    c += 5 * n_mod;
    const i64 n_seg = meta[M_NSEG];
    for (i64 k = 0; k < 3 * n_seg; k++) row[c + k] = buf[F->boff[B_SEG_WRENCH] + k];
    c += 3 * n_seg;
    row[c] = buf[F->boff[B_TAIL]];
    row[c + 1] = buf[F->boff[B_TAIL] + 1];
    c += 2;
    for (i64 k = 0; k < 2 * meta[M_NFRAME]; k++) row[c + k] = buf[F->boff[B_POS] + k];
}

/* Simulator.check_state: 0 (and the status set) for a non-finite entry or a module outside its
 * valid angle range. x (n,), module_index and angle_limit (N,), state_i (6,), state_f (2,). */
static int check_state(double t, const double *x, i64 n, const i64 *module_index, const double *angle_limit,
                       i64 n_mod, i64 *state_i, double *state_f) {
    for (i64 i = 0; i < n; i++) {
        if (!isfinite(x[i])) {
            state_i[S_STATUS] = STATUS_NONFINITE;
            state_i[S_CULPRIT] = i;
            state_f[F_TIME] = t;
            state_f[F_VALUE] = x[i];
            return 0;
        }
    }
    for (i64 j = 0; j < n_mod; j++) {
        double a = x[module_index[j]];
        if (!(fabs(a) < angle_limit[j])) {
            state_i[S_STATUS] = STATUS_ANGLE;
            state_i[S_CULPRIT] = j;
            state_f[F_TIME] = t;
            state_f[F_VALUE] = a;
            return 0;
        }
    }
    return 1;
}

static void refused(i64 code, double t, i64 *state_i, double *state_f, const double *bad) {
    state_i[S_STATUS] = STATUS_ACTUATOR;
    state_i[S_CULPRIT] = (code - 1) / 2;
    state_i[S_LEG] = (code - 1) % 2;
    state_f[F_TIME] = t;
    state_f[F_VALUE] = bad[0];
}

/* The preload check on the evaluation in the buffer at t; 0 if it stops the fish. */
static int observe(const Fish *F, double t, i64 *state_i, double *state_f, double *first_loss) {
    const i64 n_mod = F->meta[M_NMOD], mo = F->boff[B_MODULE_OUT], mode = F->meta[M_PRELOAD];
    for (i64 j = 0; j < n_mod; j++) {
        for (int i = 0; i < 2; i++) {
            double force = F->buf[mo + 6 * j + 3 + i];
            if (force <= 0.0) {
                if (mode != PRELOAD_RECORD) {
                    state_i[S_STATUS] = mode == PRELOAD_FATAL ? STATUS_PRELOAD_FATAL : STATUS_PRELOAD_STOP;
                    state_i[S_CULPRIT] = j;
                    state_i[S_LEG] = i;
                    state_f[F_TIME] = t;
                    state_f[F_VALUE] = force;
                    return 0;
                }
                if (isnan(first_loss[2 * j + i])) first_loss[2 * j + i] = t;
            }
        }
    }
    return 1;
}

/* Advance one fish up to n_steps steps (stopping at end_step, then the final evaluation and
 * record if final_record). records (R, W) rows are written at state_i[S_RECORDS]; a fish whose
 * record is due on a full buffer stops before that step. */
static void advance_fish(const Fish *F, i64 n_steps, double dt, i64 end_step, int final_record, i64 record_every,
                         double *x, const i64 *module_index, const double *angle_limit, i64 *state_i, double *state_f,
                         double *first_loss, double *acc, double *records, i64 capacity, i64 width, double *work) {
    double bad_local[2] = {0.0, 0.0};
    Fish fish = *F;
    fish.bad = bad_local;
    const Fish *G = &fish;
    double fail_time = 0.0;
    const double tol = 1e-9 * dt;
    const i64 *meta = F->meta;
    const i64 nq = meta[M_NQ], d = meta[M_DRIVE], n = meta[M_NSTATE], n_mod = meta[M_NMOD];
    double *k1 = work + W_K1 * n, *x_next = work + W_NEXT * n, *x_cur = work + W_CUR * n;
    double *scratch_xdot = work + W_SCRATCH * n, *rk4_work = work + W_RK4 * n;
    for (i64 it = 0; it < n_steps + 1; it++) {
        if (state_i[S_STATUS] != STATUS_RUNNING) return;
        i64 step = state_i[S_STEP];
        double t = step * dt;
        int at_end = step >= end_step;
        if ((at_end && !final_record) || (!at_end && it == n_steps)) return;
        i64 code = stage(G, t, x, k1);
        if (code) {
            refused(code, t, state_i, state_f, bad_local);
            return;
        }
        if (!observe(G, t, state_i, state_f, first_loss)) return;
        if (capacity > 0 && (at_end || step % record_every == 0)) {
            i64 r = state_i[S_RECORDS];
            if (r >= capacity) return; /* the caller empties the record buffer and calls again from here */
            record_row(G, records + r * width, t, x);
            state_i[S_RECORDS] = r + 1;
        }
        if (at_end) {
            state_i[S_STATUS] = STATUS_DONE;
            return;
        }
        /* the env's period means: head surge and drive power at each step's start */
        const i64 ryaw = meta[M_ROOT_YAW];
        if (ryaw >= 0) {
            double yaw = x[ryaw];
            acc[1] += cos(yaw) * x[nq + meta[M_ROOT_X]] + sin(yaw) * x[nq + meta[M_ROOT_Y]];
        }
        double rate = F->dkind == DRIVE_EXACT ? F->buf[F->boff[B_DRIVE] + 2] : x[nq + d];
        double power = F->buf[F->boff[B_SCALARS]] * rate;
        acc[2] += py_max(power, 0.0);
        acc[3] += power;
        acc[0] += 1.0;
        double t_next = (step + 1) * dt;
        i64 sw = state_i[S_SWITCH];
        if (F->dkind != DRIVE_NONE && sw < F->n_prof && PROFILE(F, 0, sw) <= t_next) {
            /* a frequency switch inside the step or at its end: integrate to just before it,
             * re-impose the drive, apply the impulse, go on to t_next */
            for (i64 i = 0; i < n; i++) x_cur[i] = x[i];
            double t_cur = t;
            int have_k1 = 1;
            while (sw < F->n_prof && PROFILE(F, 0, sw) <= t_next) {
                double t_s = PROFILE(F, 0, sw);
                sw += 1;
                if (t_s > t_cur + tol) {
                    double h = nextafter(t_s, -INFINITY) - t_cur;
                    code = rk4(G, t_cur, x_cur, h, k1, have_k1, x_next, rk4_work, &fail_time);
                    if (code) {
                        refused(code, fail_time, state_i, state_f, bad_local);
                        return;
                    }
                    for (i64 i = 0; i < n; i++) x_cur[i] = x_next[i];
                    apply_constraints(G, t_s, x_cur);
                }
                t_cur = t_s;
                code = apply_rate_jump(G, t_cur, x_cur, scratch_xdot);
                if (code) {
                    refused(code, t_cur, state_i, state_f, bad_local);
                    return;
                }
                have_k1 = 0;
            }
            if (t_next > t_cur) {
                code = rk4(G, t_cur, x_cur, t_next - t_cur, k1, have_k1, x_next, rk4_work, &fail_time);
                if (code) {
                    refused(code, fail_time, state_i, state_f, bad_local);
                    return;
                }
            } else {
                for (i64 i = 0; i < n; i++) x_next[i] = x_cur[i];
            }
        } else {
            code = rk4(G, t, x, dt, k1, 1, x_next, rk4_work, &fail_time);
            if (code) {
                refused(code, fail_time, state_i, state_f, bad_local);
                return;
            }
        }
        apply_constraints(G, t_next, x_next);
        if (!check_state(t_next, x_next, n, module_index, angle_limit, n_mod, state_i, state_f)) return;
        for (i64 i = 0; i < n; i++) x[i] = x_next[i];
        state_i[S_SWITCH] = sw;
        state_i[S_STEP] = step + 1;
    }
}

/* FishDynamics.initial_state in place on x (q0, v0 already in it): the forces settled on the
 * command at 0 (admitted by the drivers), then apply_start. Returns the refused-command code. */
static i64 initial_state(const Fish *F, double *x, double *xdot_scratch) {
    const i64 *meta = F->meta;
    const i64 base = meta[M_NQ] + meta[M_NV], n_mod = meta[M_NMOD];
    double *raw = F->scratch, *admitted = F->scratch + 2 * n_mod;
    schedule_command(F, 0.0, raw);
    for (i64 j = 0; j < n_mod; j++) {
        admitted[2 * j] = raw[2 * j];
        admitted[2 * j + 1] = raw[2 * j + 1];
    }
    if (meta[M_ACTUATORS] != 0) {
        i64 refused_at = admit(meta[M_ACTUATORS], F->bank, n_mod, admitted, F->bad);
        if (refused_at >= 0) return 1 + refused_at;
    }
    for (i64 j = 0; j < n_mod; j++) {
        x[base + 2 * j] = admitted[2 * j];
        x[base + 2 * j + 1] = admitted[2 * j + 1];
    }
    return apply_start(F, x, xdot_scratch);
}

/* The commanded internal forces at a time (mirrors fishsim/sim/compiled/schedule.py): constant,
 * piecewise linear in time (held outside the knots), or one set per drive-frequency segment. */
#include "common.h"

enum { SCHEDULE_CONSTANT, SCHEDULE_TIME, SCHEDULE_SEGMENT };

/* out (N, 2) = the command at t (s), N. */
static void schedule_command(const Fish *F, double t, double *out) {
    i64 n_mod = F->meta[M_NMOD];
    const double *kf = F->knot_f;
    if (F->skind == SCHEDULE_CONSTANT) {
        for (i64 j = 0; j < n_mod; j++) {
            out[2 * j] = kf[2 * j];
            out[2 * j + 1] = kf[2 * j + 1];
        }
        return;
    }
    if (F->skind == SCHEDULE_SEGMENT) {
        i64 k = profile_segment(F, t);
        for (i64 j = 0; j < n_mod; j++) {
            out[2 * j] = kf[(k * n_mod + j) * 2];
            out[2 * j + 1] = kf[(k * n_mod + j) * 2 + 1];
        }
        return;
    }
    i64 lo = 0, hi = F->n_knots;
    while (lo < hi) {
        i64 mid = (lo + hi) / 2;
        if (t < F->knot_t[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    i64 k = py_min_i(py_max_i(lo - 1, 0), F->n_knots - 2);
    double w = py_min(py_max((t - F->knot_t[k]) / (F->knot_t[k + 1] - F->knot_t[k]), 0.0), 1.0);
    for (i64 j = 0; j < n_mod; j++)
        for (int i = 0; i < 2; i++)
            out[2 * j + i] = (1.0 - w) * kf[(k * n_mod + j) * 2 + i] + w * kf[((k + 1) * n_mod + j) * 2 + i];
}

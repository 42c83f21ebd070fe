/* The linear drivers (mirrors fishsim/sim/compiled/actuators.py): what they admit of a command
 * and the rate of the forces they hold. bank (5, N, 2) = (force_min, force_max, rate_limit,
 * 1 / time_constant, hold_band). */
#include "common.h"

enum { ACTUATORS_IDEAL, ACTUATORS_RAISE, ACTUATORS_CLIP };

#define BANK(bank, n_mod, row, j, i) ((bank)[((row) * (n_mod) + (j)) * 2 + (i)])

/* Admit cmd (N, 2) in place (clip mode saturates it); the flat index 2 j + i of the first
 * command refused (outside the range in raise mode, or non-finite), else -1; its value in bad[0]. */
static i64 admit(i64 mode, const double *bank, i64 n_mod, double *cmd, double *bad) {
    for (i64 j = 0; j < n_mod; j++) {
        for (int i = 0; i < 2; i++) {
            double c = cmd[2 * j + i];
            if (!isfinite(c)) {
                bad[0] = c;
                return 2 * j + i;
            }
            if (mode == ACTUATORS_CLIP)
                cmd[2 * j + i] = py_min(py_max(c, BANK(bank, n_mod, 0, j, i)), BANK(bank, n_mod, 1, j, i));
            else if (!(c >= BANK(bank, n_mod, 0, j, i) && c <= BANK(bank, n_mod, 1, j, i))) {
                bad[0] = c;
                return 2 * j + i;
            }
        }
    }
    return -1;
}

/* rate[base + 2 j + i] = clip((admitted - actual) / T, -limit, limit), N/s; 0 within the hold band. */
static void force_rate(const double *bank, i64 n_mod, const double *admitted, const double *actual, double *rate,
                       i64 base) {
    for (i64 j = 0; j < n_mod; j++) {
        for (int i = 0; i < 2; i++) {
            double error = admitted[2 * j + i] - actual[base + 2 * j + i];
            if (fabs(error) <= BANK(bank, n_mod, 4, j, i)) {
                rate[base + 2 * j + i] = 0.0;
                continue;
            }
            double limit = BANK(bank, n_mod, 2, j, i);
            rate[base + 2 * j + i] = py_min(py_max(error * BANK(bank, n_mod, 3, j, i), -limit), limit);
        }
    }
}

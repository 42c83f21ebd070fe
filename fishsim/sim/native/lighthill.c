/* Lighthill's large-amplitude trailing-edge force (mirrors fishsim/sim/compiled/lighthill.py). */
#include "common.h"

/* Tail force (along t, along n) in the tail frame for the tail's relative velocity (u, w), N. */
static void lighthill_force(double virtual_mass, double u, double w, double *ft, double *fn) {
    *ft = 0.5 * virtual_mass * w * w;
    *fn = -virtual_mass * py_max(u, 0.0) * w;
}

/* seg_wrench[last] += the world tail force at the trailing edge, moved to the last segment's
 * centre in its local frame (for the recorded wrench only). */
static void add_tail_to_segment(double tail_x, double tail_y, double tail_px, double tail_py, i64 last,
                                const double *pos, const double *rot, double *seg_wrench) {
    double c = rot[4 * last], s = rot[4 * last + 2];
    double force_x = c * tail_x + s * tail_y;
    double force_y = -s * tail_x + c * tail_y;
    double dx = tail_px - pos[2 * last];
    double dy = tail_py - pos[2 * last + 1];
    double arm_x = c * dx + s * dy;
    double arm_y = -s * dx + c * dy;
    seg_wrench[3 * last] += force_x;
    seg_wrench[3 * last + 1] += force_y;
    seg_wrench[3 * last + 2] += arm_x * force_y - arm_y * force_x;
}

/* Morison drag on the Gauss points of each segment (mirrors fishsim/sim/compiled/drag.py). */
#include "common.h"

/* Local drag wrench (f_x, f_y, m_z) at a segment centre for its relative twist (u, w, r).
 * nodes (ng,): xi of the Gauss points, m; weights (ng, 2): (w_k, w_k x_k). */
static void drag_wrench(double u, double w, double r, i64 ng, const double *nodes, const double *weights,
                        double normal_force, double normal_moment, double tangential, double *fx, double *fy,
                        double *mz) {
    double s0 = 0.0, s1 = 0.0;
    for (i64 g = 0; g < ng; g++) {
        double vn = w + r * nodes[g];
        double load = fabs(vn) * vn;
        s0 += load * weights[2 * g];
        s1 += load * weights[2 * g + 1];
    }
    *fx = tangential * fabs(u) * u;
    *fy = s0 * normal_force;
    *mz = s1 * normal_moment;
}

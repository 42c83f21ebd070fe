/* The RAPRPM legs of every module (mirrors fishsim/sim/compiled/raprpm.py). */
#include "common.h"

/* rhs[module joint] += tau - c qdot for every module; module_out (N, 6) = (tau, K_a, K_p, F_1, F_2,
 * 0); returns the legs' spring energy, J. module_const (N, 2, 7) per leg: (p, q, r^2, k',
 * k' |l_0|-term, rest length, damping); forces (N, 2) the actual internal forces, N. */
static double module_torques(const double *cos_q, const double *sin_q, const double *v, i64 n_mod,
                             const i64 *module_index, const double *module_const, const double *forces,
                             double *module_out, double *rhs) {
    double spring = 0.0;
    for (i64 j = 0; j < n_mod; j++) {
        i64 iv = module_index[j];
        double c = cos_q[iv], s = sin_q[iv];
        double tau = 0.0, k_act = 0.0, k_pas = 0.0;
        for (int leg = 0; leg < 2; leg++) {
            const double *mc = module_const + (2 * j + leg) * 7;
            double p = mc[0], qc = mc[1], k = mc[3];
            double length = sqrt(mc[2] - 2.0 * (c * p - s * qc));
            double force = forces[2 * j + leg] + mc[4] - k * length;
            double n_arm = s * p + c * qc;
            double n_rate = c * p - s * qc;
            tau += force * n_arm / length;
            double arm = n_arm / length;
            k_act -= force * (n_rate / length - n_arm * n_arm / (length * length * length));
            k_pas += arm * arm;
            double stretch = length - mc[5];
            spring += 0.5 * k * stretch * stretch - forces[2 * j + leg] * stretch;
            module_out[6 * j + 3 + leg] = force;
        }
        module_out[6 * j] = tau;
        module_out[6 * j + 1] = k_act;
        module_out[6 * j + 2] = module_const[(2 * j) * 7 + 3] * k_pas;
        module_out[6 * j + 5] = 0.0;
        rhs[iv] += tau - module_const[(2 * j) * 7 + 6] * v[iv];
    }
    return spring;
}

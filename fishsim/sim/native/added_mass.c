/* Strip added mass of the segments and the caudal fin (mirrors fishsim/sim/compiled/added_mass.py).
 * A segment's local M_A = [[m11, 0, 0], [0, m22, m26], [0, m26, m66]]. */
#include "common.h"

/* Bias wrench -[M_A (a, 0) + C_A(nu_r) nu_r] (local, at the centre) for the relative twist
 * (u, w, r) and relative drift (a0, a1, 0): (f_x, f_y, m_z), N, N m. */
static void added_mass_wrench(double m11, double m22, double m66, double m26, double u, double w, double r, double a0,
                              double a1, double *fx, double *fy, double *mz) {
    (void)m66;
    double p_x = m11 * u;
    double p_y = m22 * w + m26 * r;
    *fx = -(m11 * a0) + r * p_y;
    *fy = -(m22 * a1) - r * p_x;
    *mz = -(m26 * a1) - (u * p_y - w * p_x);
}

/* 1/2 nu^T M_A nu for the (absolute) local twist (u, w, r), J. */
static double added_mass_energy(double m11, double m22, double m66, double m26, double u, double w, double r) {
    return 0.5 * (m11 * u * u + m22 * w * w + m66 * r * r) + m26 * w * r;
}

/* inertia[j] += X^T M_A X: the segment's added mass (rotation (c, s), centre at r = p - P) as a
 * planar inertia at P. */
static void add_added_mass_inertia(double m11, double m22, double m66, double m26, double c, double s, double rx,
                                   double ry, double *inertia, i64 j) {
    double alpha = s * rx - c * ry;
    double beta = c * rx + s * ry;
    double g = m22 * beta + m26;
    double *in = inertia + 6 * j;
    in[0] += m11 * alpha * alpha + beta * g + m26 * beta + m66;
    in[1] += m11 * alpha * c - s * g;
    in[2] += m11 * alpha * s + c * g;
    in[3] += m11 * c * c + m22 * s * s;
    in[4] += (m11 - m22) * c * s;
    in[5] += m11 * s * s + m22 * c * c;
}

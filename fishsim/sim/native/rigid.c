/* Rigid-body mass matrix and bias of the planar chain (mirrors fishsim/sim/compiled/rigid.py:
 * Pinocchio crba and nonLinearEffects by the composite-rigid-body algorithm and Newton-Euler).
 * A planar inertia is stored as its six entries (I00, I01, I02, I11, I12, I22). */
#include "common.h"

/* inertia[j] += joint j's rigid inertia at P; wrench[j] += its bias wrench; returns the kinetic
 * energy, J. joint_float (nj, 6) = (t_x, t_y, mass, COM x, COM y, I_zz about the COM). */
static double rigid_bodies(i64 nj, const double *joint_float, const double *state, double ref_x, double ref_y,
                           double *inertia, double *wrench) {
    double kinetic = 0.0;
    for (i64 j = 1; j < nj; j++) {
        double m = joint_float[6 * j + 2];
        double i_c = joint_float[6 * j + 5];
        if (m == 0.0 && i_c == 0.0) continue;
        double c = JS(j, COS), s = JS(j, SIN), om = JS(j, OM);
        double lx = joint_float[6 * j + 3], ly = joint_float[6 * j + 4];
        double dx = c * lx - s * ly;
        double dy = s * lx + c * ly;
        double rx = JS(j, OX) + dx - ref_x;
        double ry = JS(j, OY) + dy - ref_y;
        double vx = JS(j, VX) - om * dy;
        double vy = JS(j, VY) + om * dx;
        double fx = m * (JS(j, AX) - om * om * dx);
        double fy = m * (JS(j, AY) - om * om * dy);
        double *in = inertia + 6 * j;
        in[0] += i_c + m * (rx * rx + ry * ry);
        in[1] -= m * ry;
        in[2] += m * rx;
        in[3] += m;
        in[5] += m;
        wrench[3 * j] += rx * fy - ry * fx;
        wrench[3 * j + 1] += fx;
        wrench[3 * j + 2] += fy;
        kinetic += m * (vx * vx + vy * vy) + i_c * om * om;
    }
    return 0.5 * kinetic;
}

/* out (nv, nv) = the chain's mass matrix for the per-joint inertias (nj, 6) at P (replaced by the
 * subtree sums); motion (nj, 3) the joints' S_j. */
static void composite_mass_matrix(i64 nj, i64 nv, const i64 *joint_int, const double *motion, double *inertia,
                                  double *out) {
    for (i64 k = 0; k < nv * nv; k++) out[k] = 0.0;
    for (i64 j = nj - 1; j > 0; j--) {
        const double *in = inertia + 6 * j;
        double a0 = in[0], a1 = in[1], a2 = in[2], a3 = in[3], a4 = in[4], a5 = in[5];
        i64 parent = joint_int[3 * j + 1];
        if (parent > 0) {
            double *p = inertia + 6 * parent;
            p[0] += a0;
            p[1] += a1;
            p[2] += a2;
            p[3] += a3;
            p[4] += a4;
            p[5] += a5;
        }
        double s0 = motion[3 * j], s1 = motion[3 * j + 1], s2 = motion[3 * j + 2];
        double f0 = a0 * s0 + a1 * s1 + a2 * s2;
        double f1 = a1 * s0 + a3 * s1 + a4 * s2;
        double f2 = a2 * s0 + a4 * s1 + a5 * s2;
        i64 iv = joint_int[3 * j + 2];
        out[iv * nv + iv] = s0 * f0 + s1 * f1 + s2 * f2;
        i64 i = parent;
        while (i > 0) {
            i64 iu = joint_int[3 * i + 2];
            double value = motion[3 * i] * f0 + motion[3 * i + 1] * f1 + motion[3 * i + 2] * f2;
            out[iu * nv + iv] = value;
            out[iv * nv + iu] = value;
            i = joint_int[3 * i + 1];
        }
    }
}

/* out[v index of j] = S_j . (sum of wrench over j's subtree), (nv,); wrench (nj, 3) becomes the sums. */
static void generalized_forces(i64 nj, const i64 *joint_int, const double *motion, double *wrench, double *out) {
    for (i64 j = nj - 1; j > 0; j--) {
        double n = wrench[3 * j], fx = wrench[3 * j + 1], fy = wrench[3 * j + 2];
        i64 parent = joint_int[3 * j + 1];
        if (parent > 0) {
            wrench[3 * parent] += n;
            wrench[3 * parent + 1] += fx;
            wrench[3 * parent + 2] += fy;
        }
        out[joint_int[3 * j + 2]] = motion[3 * j] * n + motion[3 * j + 1] * fx + motion[3 * j + 2] * fy;
    }
}

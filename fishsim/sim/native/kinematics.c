/* Forward kinematics of the planar chain (mirrors fishsim/sim/compiled/kinematics.py): per joint
 * its world angle, origin, origin velocity and acceleration at vdot = 0, rate, cos and sin; per
 * frame its position, rotation, LOCAL twist and drift. */
#include "common.h"

enum { JOINT_PX = 0, JOINT_PY = 1, JOINT_RZ = 2 };
/* joint_state columns */
enum { TH, OX, OY, VX, VY, AX, AY, OM, COS, SIN, JOINT_STATE_COLUMNS };

#define JS(j, c) state[(j) * JOINT_STATE_COLUMNS + (c)]

/* state (nj, 10) from q, v (nv,); joint_int (nj, 3) = (kind, parent, v index); joint_float (nj, 6)
 * starts with the joint placement in its parent's frame, m; trig (2, nv): cos q, sin q. */
static void joint_kinematics(const double *q, const double *v, i64 nj, i64 nv, const i64 *joint_int,
                             const double *joint_float, double *state, double *trig) {
    for (int c = 0; c < JOINT_STATE_COLUMNS; c++) JS(0, c) = 0.0;
    JS(0, COS) = 1.0;
    for (i64 j = 1; j < nj; j++) {
        i64 kind = joint_int[3 * j], parent = joint_int[3 * j + 1], iv = joint_int[3 * j + 2];
        double om = JS(parent, OM), cp = JS(parent, COS), sp = JS(parent, SIN);
        double tx = joint_float[6 * j], ty = joint_float[6 * j + 1];
        double ux = 0.0, uy = 0.0; /* joint-axis velocity (prismatic), world */
        if (kind == JOINT_PX) {
            tx += q[iv];
            ux = cp * v[iv];
            uy = sp * v[iv];
        } else if (kind == JOINT_PY) {
            ty += q[iv];
            ux = -sp * v[iv];
            uy = cp * v[iv];
        }
        double dx = cp * tx - sp * ty;
        double dy = sp * tx + cp * ty;
        double ddx = -om * dy + ux;
        double ddy = om * dx + uy;
        JS(j, OX) = JS(parent, OX) + dx;
        JS(j, OY) = JS(parent, OY) + dy;
        JS(j, VX) = JS(parent, VX) + ddx;
        JS(j, VY) = JS(parent, VY) + ddy;
        JS(j, AX) = JS(parent, AX) - om * (ddy + uy);
        JS(j, AY) = JS(parent, AY) + om * (ddx + ux);
        if (kind == JOINT_RZ) {
            double cq = cos(q[iv]), sq = sin(q[iv]);
            trig[iv] = cq;
            trig[nv + iv] = sq;
            JS(j, TH) = JS(parent, TH) + q[iv];
            JS(j, OM) = om + v[iv];
            JS(j, COS) = cp * cq - sp * sq;
            JS(j, SIN) = sp * cq + cp * sq;
        } else {
            JS(j, TH) = JS(parent, TH);
            JS(j, OM) = om;
            JS(j, COS) = cp;
            JS(j, SIN) = sp;
        }
    }
}

/* motion (nj, 3): each joint's motion subspace (omega, v_x, v_y) at the reference point. */
static void joint_motion(i64 nj, const i64 *joint_int, const double *state, double ref_x, double ref_y,
                         double *motion) {
    for (i64 j = 1; j < nj; j++) {
        i64 kind = joint_int[3 * j];
        if (kind == JOINT_RZ) {
            motion[3 * j] = 1.0;
            motion[3 * j + 1] = JS(j, OY) - ref_y;
            motion[3 * j + 2] = -(JS(j, OX) - ref_x);
        } else {
            i64 parent = joint_int[3 * j + 1];
            double cp = JS(parent, COS), sp = JS(parent, SIN);
            motion[3 * j] = 0.0;
            if (kind == JOINT_PX) {
                motion[3 * j + 1] = cp;
                motion[3 * j + 2] = sp;
            } else {
                motion[3 * j + 1] = -sp;
                motion[3 * j + 2] = cp;
            }
        }
    }
}

/* pos (F, 2), rot (F, 2, 2), LOCAL twist (F, 3) and drift (F, 3) of every frame. */
static void frame_kinematics(i64 n_frames, const i64 *frame_joint, const double *frame_offset, const double *state,
                             double *pos, double *rot, double *twist, double *drift) {
    for (i64 f = 0; f < n_frames; f++) {
        i64 j = frame_joint[f];
        double c = JS(j, COS), s = JS(j, SIN), om = JS(j, OM);
        double tx = frame_offset[2 * f], ty = frame_offset[2 * f + 1];
        double dx = c * tx - s * ty;
        double dy = s * tx + c * ty;
        pos[2 * f] = JS(j, OX) + dx;
        pos[2 * f + 1] = JS(j, OY) + dy;
        rot[4 * f] = c;
        rot[4 * f + 1] = -s;
        rot[4 * f + 2] = s;
        rot[4 * f + 3] = c;
        double vx = JS(j, VX) - om * dy;
        double vy = JS(j, VY) + om * dx;
        double ax = JS(j, AX) - om * om * dx + om * vy;
        double ay = JS(j, AY) - om * om * dy - om * vx;
        twist[3 * f] = c * vx + s * vy;
        twist[3 * f + 1] = -s * vx + c * vy;
        twist[3 * f + 2] = om;
        drift[3 * f] = c * ax + s * ay;
        drift[3 * f + 1] = -s * ax + c * ay;
        drift[3 * f + 2] = 0.0;
    }
}

/* wrench[j] += the local wrench (fx, fy, mz) at point p of a frame with rotation (c, s), as a
 * world wrench (n about the reference point, f_x, f_y). */
static void add_local_wrench(double c, double s, double px, double py, double fx, double fy, double mz, double ref_x,
                             double ref_y, double *wrench, i64 j) {
    double wx = c * fx - s * fy;
    double wy = s * fx + c * fy;
    wrench[3 * j] += mz + (px - ref_x) * wy - (py - ref_y) * wx;
    wrench[3 * j + 1] += wx;
    wrench[3 * j + 2] += wy;
}

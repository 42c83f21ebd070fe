/* The head drive (mirrors fishsim/sim/compiled/drive.py, itself fishsim.drive): reference angle,
 * rate and acceleration, torque drive, servo, rate jump at a frequency switch, drive motor.
 * drive_f (17,) = (amplitude, phase, ramp time, servo stiffness, damping, torque limit, motor:
 * present, gear ratio, gear efficiency, k_t, R, b, tau_c, supply voltage, current limit,
 * n^2 J_m, unused). */
#include "common.h"

enum { DRIVE_NONE, DRIVE_TORQUE, DRIVE_EXACT, DRIVE_SERVO };
enum { D_AMP, D_PHASE, D_RAMP, D_SERVO_K, D_SERVO_C, D_SERVO_LIMIT, MOTOR, MOTOR_N, MOTOR_ETA, MOTOR_KT,
       MOTOR_R, MOTOR_B, MOTOR_TC, MOTOR_V, MOTOR_I, MOTOR_ARMATURE };

#define TWO_PI (2.0 * 3.141592653589793)

/* Index of the frequency segment holding t: bisect_right - 1, at least 0. */
static i64 profile_segment(const Fish *F, double t) {
    i64 lo = 0, hi = F->n_prof;
    while (lo < hi) {
        i64 mid = (lo + hi) / 2;
        if (t < PROFILE(F, 0, mid))
            hi = mid;
        else
            lo = mid + 1;
    }
    return py_max_i(lo - 1, 0);
}

/* r(t), r'(t), r''(t) of the quintic start ramp (1, 1/s, 1/s^2). */
static void ramp_envelope(double t, double ramp_time, double *r, double *dr, double *ddr) {
    if (ramp_time <= 0.0 || t >= ramp_time) {
        *r = 1.0; *dr = 0.0; *ddr = 0.0;
        return;
    }
    if (t <= 0.0) {
        *r = 0.0; *dr = 0.0; *ddr = 0.0;
        return;
    }
    double x = t / ramp_time;
    *r = x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
    *dr = 30.0 * x * x * ((1.0 - x) * (1.0 - x)) / ramp_time;
    *ddr = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (ramp_time * ramp_time);
}

/* The drive frequency at t, Hz (0 without a drive). */
static double drive_frequency(const Fish *F, double t) {
    if (F->dkind == DRIVE_NONE) return 0.0;
    return PROFILE(F, 1, profile_segment(F, t));
}

/* phi(t) = 2 pi int_0^t f, rad. */
static double drive_phase(const Fish *F, double t) {
    i64 k = profile_segment(F, t);
    return PROFILE(F, 2, k) + TWO_PI * PROFILE(F, 1, k) * (t - PROFILE(F, 0, k));
}

/* theta, theta', theta'' of an angle drive at t: rad, rad/s, rad/s^2. */
static void drive_reference(const Fish *F, double t, double *angle, double *rate, double *acceleration) {
    const double *df = F->drive_f;
    i64 k = profile_segment(F, t);
    double omega = TWO_PI * PROFILE(F, 1, k);
    double phi = PROFILE(F, 2, k) + omega * (t - PROFILE(F, 0, k)) + df[D_PHASE];
    double s = sin(phi);
    double c = cos(phi);
    double r, dr, ddr;
    ramp_envelope(t, df[D_RAMP], &r, &dr, &ddr);
    double a = df[D_AMP];
    *angle = a * r * s;
    *rate = a * (dr * s + r * omega * c);
    *acceleration = a * (ddr * s + 2.0 * dr * omega * c - r * omega * omega * s);
}

/* Torque of a torque drive at t, N m. */
static double drive_torque(const Fish *F, double t) {
    double r, dr, ddr;
    ramp_envelope(t, F->drive_f[D_RAMP], &r, &dr, &ddr);
    return F->drive_f[D_AMP] * r * sin(drive_phase(F, t) + F->drive_f[D_PHASE]);
}

/* Saturated PD torque of a servo angle drive, N m. */
static double servo_torque(const double *df, double angle_ref, double rate_ref, double angle, double rate) {
    double tau = df[D_SERVO_K] * (angle_ref - angle) + df[D_SERVO_C] * (rate_ref - rate);
    double limit = df[D_SERVO_LIMIT];
    return py_min(py_max(tau, -limit), limit);
}

/* theta'(t+) - theta'(t-) of an exact angle drive at a switch time, rad/s. */
static double rate_jump(const Fish *F, double t_switch) {
    i64 k = profile_segment(F, t_switch);
    if (k == 0 || PROFILE(F, 0, k) != t_switch) return 0.0;
    double phi = PROFILE(F, 2, k) + F->drive_f[D_PHASE];
    double d_omega = TWO_PI * (PROFILE(F, 1, k) - PROFILE(F, 1, k - 1));
    double r, dr, ddr;
    ramp_envelope(t_switch, F->drive_f[D_RAMP], &r, &dr, &ddr);
    return F->drive_f[D_AMP] * r * d_omega * cos(phi);
}

/* The joint torque a drive motor delivers for a commanded one at the joint's rate, N m
 * (fishsim.energetics.DriveMotorSpec.joint_torque). */
static double motor_torque(const double *df, double command, double rate) {
    double n = df[MOTOR_N];
    double eta = df[MOTOR_ETA];
    double kt = df[MOTOR_KT];
    double omega_m = n * rate;
    double tau_in;
    if (command * rate >= 0.0)
        tau_in = command / (n * eta);
    else
        tau_in = command * eta / n;
    double current = tau_in / kt;
    double back_emf = kt * omega_m;
    double high = py_min(df[MOTOR_I], (df[MOTOR_V] - back_emf) / df[MOTOR_R]);
    double low = py_max(-df[MOTOR_I], (-df[MOTOR_V] - back_emf) / df[MOTOR_R]);
    current = py_min(py_max(current, low), high);
    double sign = omega_m > 0.0 ? 1.0 : (omega_m < 0.0 ? -1.0 : 0.0);
    double winding = kt * current - df[MOTOR_B] * omega_m - df[MOTOR_TC] * sign;
    if (winding * rate >= 0.0) return winding * n * eta;
    return winding * n / eta;
}

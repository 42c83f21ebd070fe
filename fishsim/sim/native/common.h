/* Shared definitions of fishsim's C engine (see engine.c).
 *
 * Every stage file mirrors the numba module of the same name in fishsim/sim/compiled/ operation
 * for operation (the same arithmetic in the same order, no contraction into fused multiply-adds),
 * so that the two engines agree bit for bit (tests/test_native_engine.py). Arrays are the numpy
 * arrays of fishsim.sim.batch.BatchSimulator, C-contiguous, passed as flat pointers; a comment
 * at each function gives their shapes. Units are SI (m, s, rad, N, N m).
 */
#ifndef FISHSIM_NATIVE_COMMON_H
#define FISHSIM_NATIVE_COMMON_H

#include <math.h>
#include <stdint.h>
#include <string.h>

typedef int64_t i64;

/* Python's max(a, b) and min(a, b) (numba reproduces them): the first argument unless the second
 * compares greater (smaller); the same result as Python's for NaN too. */
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline i64 py_max_i(i64 a, i64 b) { return b > a ? b : a; }
static inline i64 py_min_i(i64 a, i64 b) { return b < a ? b : a; }

/* One fish's drive, schedule, drivers and kernel arrays, as the numba functions receive them
 * one by one (fishsim/sim/compiled/integrator.py lists them). */
typedef struct {
    const i64 *meta;       /* (N_META,) layout, M_* below */
    const i64 *ints;       /* the derivative kernel's packed int constants */
    const double *floats;  /* its packed float constants */
    double *buf;           /* (nb,) its buffer: inputs, outputs, scratch */
    const i64 *boff;       /* (N_BOFF,) offsets in buf, B_* below */
    i64 dkind;             /* DRIVE_* */
    const double *drive_f; /* (N_DRIVE_F,) */
    const double *profile; /* (3, P): switch times s, frequencies Hz, phases rad */
    i64 P;                 /* the profile's row length */
    i64 n_prof;            /* its valid columns */
    i64 skind;             /* SCHEDULE_* */
    const double *knot_t;  /* (Q,) s */
    const double *knot_f;  /* (Q, N, 2) N */
    i64 n_knots;
    const double *bank;    /* (5, N, 2): force_min, force_max, rate_limit, 1 / T, hold_band */
    double *scratch;       /* (2, N, 2): the raw command, the admitted one */
    double *bad;           /* (2,): a refused command's value */
} Fish;

/* meta[] (fishsim.sim.compiled.integrator M_*) */
enum { M_NQ, M_NV, M_NMOD, M_DRIVE, M_NSTATE, M_ACTUATORS, M_PRELOAD, M_ROOT_X, M_ROOT_Y, M_ROOT_YAW,
       M_NSEG, M_NFRAME, M_REC_WIDTH, N_META };
/* boff[] (B_*) */
enum { B_FORCES, B_DRIVE, B_MODULE_OUT, B_SCALARS, B_POS, B_SEG_WRENCH, B_TAIL, B_MATS, B_VECS, N_BOFF };

#define PROFILE(F, row, k) ((F)->profile[(row) * (F)->P + (k)])

#endif

/* Linear solves (mirrors fishsim/sim/compiled/linalg.py and the dense fallback of
 * fishsim/sim/compiled/integrator.py). */
#include "common.h"

/* Solve a x = y in place for a (full, full) with row and column skip removed (skip < 0: the whole
 * system); y holds the reduced right-hand side and becomes the reduced solution. work
 * (full + 1, full): the factor, then 1 / L_ii in the last row. Returns 0 if the reduced matrix
 * is not positive definite. */
static int cholesky_solve(const double *a, i64 full, i64 skip, double *work, double *y) {
    i64 n = skip < 0 ? full : full - 1;
    double *inverse = work + full * full;
#define W(i, k) work[(i) * full + (k)]
#define A(i, k) a[(i) * full + (k)]
    for (i64 i = 0; i < n; i++) {
        i64 fi = (0 <= skip && skip <= i) ? i + 1 : i;
        i64 end = skip >= 0 ? py_min_i(i + 1, skip) : i + 1;
        for (i64 k = 0; k < end; k++) W(i, k) = A(fi, k);
        i64 start = skip >= 0 ? py_max_i(skip, 0) : i + 1;
        for (i64 k = start; k < i + 1; k++) W(i, k) = A(fi, k + 1);
    }
    for (i64 i = 0; i < n; i++) {
        for (i64 k = 0; k < i; k++) {
            double acc = W(i, k);
            for (i64 m = 0; m < k; m++) acc -= W(i, m) * W(k, m);
            W(i, k) = acc * inverse[k];
        }
        double acc = W(i, i);
        for (i64 m = 0; m < i; m++) acc -= W(i, m) * W(i, m);
        if (!(acc > 0.0)) return 0;
        double diagonal = sqrt(acc);
        W(i, i) = diagonal;
        inverse[i] = 1.0 / diagonal;
    }
    for (i64 i = 0; i < n; i++) {
        double acc = y[i];
        for (i64 m = 0; m < i; m++) acc -= W(i, m) * y[m];
        y[i] = acc * inverse[i];
    }
    for (i64 i = n - 1; i >= 0; i--) {
        double acc = y[i];
        for (i64 m = i + 1; m < n; m++) acc -= W(m, i) * y[m];
        y[i] = acc * inverse[i];
    }
#undef W
#undef A
    return 1;
}

/* Solve a[index][:, index] out = b (the first n of index; a (lda, lda)) by Gaussian elimination
 * with partial pivoting: where the total mass matrix is not positive definite. */
static void dense_solve(const double *a, i64 lda, const double *b, const i64 *index, i64 n, double *out) {
    double m[n * (n + 1) + 1];
#define MM(i, k) m[(i) * (n + 1) + (k)]
    for (i64 i = 0; i < n; i++) {
        for (i64 k = 0; k < n; k++) MM(i, k) = a[index[i] * lda + index[k]];
        MM(i, n) = b[i];
    }
    for (i64 c = 0; c < n; c++) {
        i64 p = c;
        for (i64 r = c + 1; r < n; r++)
            if (fabs(MM(r, c)) > fabs(MM(p, c))) p = r;
        if (p != c) {
            for (i64 k = 0; k < n + 1; k++) {
                double tmp = MM(c, k);
                MM(c, k) = MM(p, k);
                MM(p, k) = tmp;
            }
        }
        for (i64 r = c + 1; r < n; r++) {
            double f = MM(r, c) / MM(c, c);
            for (i64 k = c; k < n + 1; k++) MM(r, k) -= f * MM(c, k);
        }
    }
    for (i64 i = n - 1; i >= 0; i--) {
        double acc = MM(i, n);
        for (i64 k = i + 1; k < n; k++) acc -= MM(i, k) * out[k];
        out[i] = acc / MM(i, i);
    }
#undef MM
}

"""The linear solve (M + H) vdot = rhs by Cholesky (mirrors ``fishsim.sim.dynamics._solve_spd``,
LAPACK ``dposv``; the caller falls back to LU where this reports failure, as ``_solve_spd``)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def cholesky_solve(a, skip, work, y):
    """Solve a x = y in place for the system a (n, n) with row and column ``skip`` removed (skip < 0:
    the whole system); y holds the reduced right-hand side (its first n - 1 or n entries, in
    index order without ``skip``) and is overwritten by the reduced solution. work (n + 1, n)
    scratch: the factor L in rows 0..n-1 (lower triangle), 1 / L_ii in the last row. Returns False
    if the reduced matrix is not positive definite."""
    full = a.shape[0]
    n = full if skip < 0 else full - 1
    inverse = work[full]
    for i in range(n):  # the reduced lower triangle into work
        fi = i + 1 if 0 <= skip <= i else i
        for k in range(min(i + 1, skip) if skip >= 0 else i + 1):
            work[i, k] = a[fi, k]
        for k in range(max(skip, 0) if skip >= 0 else i + 1, i + 1):
            work[i, k] = a[fi, k + 1]
    for i in range(n):  # factor row by row, divisions replaced by the stored 1 / L_kk
        for k in range(i):
            acc = work[i, k]
            for m in range(k):
                acc -= work[i, m] * work[k, m]
            work[i, k] = acc * inverse[k]
        acc = work[i, i]
        for m in range(i):
            acc -= work[i, m] * work[i, m]
        if not acc > 0.0:
            return False
        diagonal = math.sqrt(acc)
        work[i, i] = diagonal
        inverse[i] = 1.0 / diagonal
    for i in range(n):  # L z = y
        acc = y[i]
        for m in range(i):
            acc -= work[i, m] * y[m]
        y[i] = acc * inverse[i]
    for i in range(n - 1, -1, -1):  # L^T x = z
        acc = y[i]
        for m in range(i + 1, n):
            acc -= work[m, i] * y[m]
        y[i] = acc * inverse[i]
    return True

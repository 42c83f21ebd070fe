"""Compiled internal-force commands: what :mod:`fishsim.schedule.schedules` commands at a time.

A fish's schedule is packed as ``knot_t`` (Q,) and ``knot_f`` (Q, N, 2) with ``n_knots`` valid
rows and one of the ``SCHEDULE_*`` kinds:

* ``SCHEDULE_CONSTANT``: ``knot_f[0]`` at every time (a constant array, ``ConstantForce``);
* ``SCHEDULE_TIME``: linear in time between the knots, held outside them
  (``PiecewiseLinearForce``: the same ``(1 - w) a + w b`` so knots are exact);
* ``SCHEDULE_SEGMENT``: ``knot_f[k]`` while the drive is in frequency segment k (a schedule of
  the drive frequency alone, ``FrequencyForce`` / ``FrequencyFunctionForce``, evaluated once
  per segment before the run: the drive frequency is piecewise constant).
"""

from __future__ import annotations

from numba import njit

from fishsim.sim.compiled.drive import profile_segment

SCHEDULE_CONSTANT, SCHEDULE_TIME, SCHEDULE_SEGMENT = 0, 1, 2


@njit(cache=True)
def command(kind, knot_t, knot_f, n_knots, profile, n_profile, t, out):
    """Write the (N, 2) commanded forces at t (s) into ``out``, N."""
    n_mod = out.shape[0]
    if kind == SCHEDULE_CONSTANT:
        for j in range(n_mod):
            out[j, 0] = knot_f[0, j, 0]
            out[j, 1] = knot_f[0, j, 1]
        return
    if kind == SCHEDULE_SEGMENT:
        k = profile_segment(profile, n_profile, t)
        for j in range(n_mod):
            out[j, 0] = knot_f[k, j, 0]
            out[j, 1] = knot_f[k, j, 1]
        return
    lo = 0
    hi = n_knots
    while lo < hi:  # bisect_right on knot_t[:n_knots]
        mid = (lo + hi) // 2
        if t < knot_t[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = min(max(lo - 1, 0), n_knots - 2)
    w = min(max((t - knot_t[k]) / (knot_t[k + 1] - knot_t[k]), 0.0), 1.0)
    for j in range(n_mod):
        for i in range(2):
            out[j, i] = (1.0 - w) * knot_f[k, j, i] + w * knot_f[k + 1, j, i]

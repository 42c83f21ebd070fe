"""The compiled derivative against its floor: the floating-point work the model needs, per stage.

    python benchmarks/bench_kernel.py            # N = 4 and 8, ~1 min on 2 cores
    python benchmarks/bench_kernel.py --quick    # fewer repeats
    python benchmarks/bench_kernel.py --n 4 16   # other fish sizes

For ``default_fish(N)`` (free root, ``FluidSpec()``: added mass, drag with 5 Gauss points,
Lighthill; exact ``AngleDrive``) it prints, per stage of :mod:`fishsim.sim.compiled`:

* the floating-point operations the stage needs (counted from the formulas, an add, multiply or
  FMA half counting 1; sincos, sqrt and divisions listed apart), from the fish's sizes;
* its cost when run alone in a compiled loop (median of repeats, ns per call), and
* the whole derivative (``fish_physics_packed`` in a compiled loop), one ``FishKernel.run`` and
  one fused RK4 step (``FishKernel.rk4``) called from Python, as the Simulator does.

The floor in time is the flop count at a sustained 2 flops per cycle (scalar FMA code with
short dependency chains) plus ~20 ns per sincos and ~7 ns per sqrt or division, at the clock
rate given by ``--ghz`` (default 3.0): a yardstick, not a measurement. Times are the process's
CPU time (single-threaded), so that a shared machine's other jobs do not count; they still slow
the caches, so compare numbers from one run only.
"""

from __future__ import annotations

import argparse
import statistics
import time
import timeit

import numpy as np
from numba import njit

from fishsim.body import default_fish
from fishsim.drive import AngleDrive
from fishsim.hydro import FluidSpec
from fishsim.sim.compiled import (
    added_mass,
    drag,
    kinematics,
    linalg,
    physics,
    raprpm,
    rigid,
)
from fishsim.sim.dynamics import FishDynamics


def flop_count(n_modules: int, gauss_points: int = 5) -> dict[str, tuple[int, int, int]]:
    """(flops, sincos, sqrt + divisions) per stage for default_fish(N), free root, all fluid terms."""
    s = n_modules + 2            # segments (head, segment 0..N)
    nv = n_modules + 4           # x, y, yaw, drive, N modules
    revolute = n_modules + 2     # yaw, drive, modules
    frames = s + 1               # segment centres + trailing edge
    n = nv - 1                   # the exact drive removes one unknown
    entries = nv * (nv + 1) // 2
    return {
        # per revolute joint: rotation composed (6), R t (6), origin, velocity, drift (14);
        # prismatic ones ~15; per frame: R t, p, pdot, pddot, R^T pdot, R^T drift (32)
        "kinematics": (26 * revolute + 15 * 2 + 32 * frames, revolute, 0),
        # per body: COM (6), velocity (4), acceleration (6), inertia at P (10), bias wrench (8), energy (6)
        "rigid bodies": (40 * s, 0, 0),
        # per segment: current in the frame (8), X^T M_A X (25), bias (14), energy (8)
        "added mass": (55 * s, 0, 0),
        # per segment: 5 per Gauss point, tangential 3, factors 3
        "drag": ((5 * gauss_points + 6) * s, 0, 0),
        "lighthill": (25, 0, 0),
        # per segment: the local wrench to the reference point (10)
        "fluid wrench to P": (10 * s, 0, 0),
        # composite (6 adds per joint), F = I S (15 per joint), M entries (5 each),
        # two generalised-force passes (8 per joint each)
        "backward passes": (6 * revolute + 15 * nv + 5 * entries + 16 * nv, 0, 0),
        # per leg: law of cosines, force, arm, K_a, K_p, energy (~30), sqrt + 2 divisions
        "RAPRPM legs": (30 * 2 * n_modules + 4 * n_modules, 0, 3 * 2 * n_modules),
        # n^3/3 factor + 2 n^2 solves + the reduced rhs and drive torque (4 nv)
        "Cholesky + solve": (n**3 // 3 + 2 * n * n + 4 * nv, 0, 2 * n),
    }


def _median_ns(fn, number: int, repeats: int) -> float:
    """Median CPU time of fn (which makes ``number`` calls) per call, ns: the process's CPU time
    (time.process_time), so that time the shared machine gives to other jobs is not counted."""
    fn()
    return statistics.median(timeit.repeat(fn, number=1, repeat=repeats, timer=time.process_time)) / number * 1e9


@njit
def _loop_kinematics(count, q, v, joint_int, joint_float, state, trig, frame_joint, frame_offset, pos, rot, twist,
                     drift, motion):
    for _ in range(count):
        kinematics.joint_kinematics(q, v, joint_int, joint_float, state, trig)
        kinematics.joint_motion(joint_int, state, 0.0, 0.0, motion)
        kinematics.frame_kinematics(frame_joint, frame_offset, state, pos, rot, twist, drift)


@njit
def _loop_rigid(count, joint_float, state, inertia, wrench):
    for _ in range(count):
        rigid.rigid_bodies(joint_float, state, 0.0, 0.0, inertia, wrench)


@njit
def _loop_fluid(count, hydro_seg, rot, pos, twist, drift, nodes, weights, inertia, wrench, frame_joint):
    acc = 0.0
    for _ in range(count):
        for s in range(hydro_seg.shape[0]):
            c, sn = rot[s, 0, 0], rot[s, 1, 0]
            u, w, r = twist[s, 0], twist[s, 1], twist[s, 2]
            added_mass.add_added_mass_inertia(hydro_seg[s, 0], hydro_seg[s, 1], hydro_seg[s, 2], hydro_seg[s, 3],
                                              c, sn, pos[s, 0], pos[s, 1], inertia, frame_joint[s])
            acc += added_mass.added_mass_energy(hydro_seg[s, 0], hydro_seg[s, 1], hydro_seg[s, 2], hydro_seg[s, 3],
                                                u, w, r)
            fx, fy, mz = added_mass.added_mass_wrench(hydro_seg[s, 0], hydro_seg[s, 1], hydro_seg[s, 2],
                                                      hydro_seg[s, 3], u, w, r, drift[s, 0], drift[s, 1])
            dx, dy, dm = drag.drag_wrench(u, w, r, nodes[s], weights, hydro_seg[s, 4], hydro_seg[s, 5],
                                          hydro_seg[s, 6])
            kinematics.add_local_wrench(c, sn, pos[s, 0], pos[s, 1], fx + dx, fy + dy, mz + dm, 0.0, 0.0, wrench,
                                        frame_joint[s])
    return acc


@njit
def _loop_backward(count, joint_int, motion, inertia, wrench, mass, out, scratch_inertia, scratch_wrench):
    for _ in range(count):
        scratch_inertia[:, :] = inertia
        scratch_wrench[:, :] = wrench
        rigid.composite_mass_matrix(joint_int, motion, scratch_inertia, mass)
        rigid.generalized_forces(joint_int, motion, scratch_wrench, out)
        scratch_wrench[:, :] = wrench
        rigid.generalized_forces(joint_int, motion, scratch_wrench, out)


@njit
def _loop_legs(count, cos_q, sin_q, v, module_index, module_const, forces, module_out, rhs):
    for _ in range(count):
        raprpm.module_torques(cos_q, sin_q, v, module_index, module_const, forces, module_out, rhs)


@njit
def _loop_solve(count, total, skip, work, rhs, y):
    for _ in range(count):
        for i in range(y.shape[0]):
            y[i] = rhs[i]
        linalg.cholesky_solve(total, skip, work, y)


@njit
def _loop_physics(count, x, ints, floats, buffer, xdot):
    for _ in range(count):
        physics.fish_physics_packed(x, ints, floats, buffer, xdot)


def bench(n_modules: int, number: int, repeats: int, ghz: float) -> None:
    dyn = FishDynamics(default_fish(n_modules), fluid=FluidSpec(), drive=AngleDrive(0.2, 2.0), forces=55.0,
                       backend="numba")
    kernel, chain = dyn._kernel, dyn._kernel.chain
    rng = np.random.default_rng(0)
    x = dyn.initial_state()
    x[dyn.q_slice] += rng.uniform(-0.2, 0.2, dyn.nq)
    x[dyn.v_slice] = rng.uniform(-1.0, 1.0, dyn.nv)
    ref = dyn.drive.reference(0.1)
    kernel.drive[:4] = (1.0, ref.angle, ref.rate, ref.acceleration)
    kernel.forces[:] = 55.0
    xdot = np.zeros(dyn.n_state)
    assert kernel.terms(x, xdot)
    nj, nv = chain.joint_int.shape[0], dyn.nv
    q, v = x[:nv].copy(), x[nv:2 * nv].copy()
    state, trig, motion = np.zeros((nj, 10)), np.zeros((2, nv)), np.zeros((nj, 3))
    pos, rot, twist, drift = kernel.pos.copy(), kernel.rot.copy(), kernel.twist.copy(), kernel.drift.copy()
    inertia, wrench = np.zeros((nj, 6)), np.zeros((nj, 3))
    mass, out = np.zeros((nv, nv)), np.zeros(nv)
    total = kernel.mats[2].copy()
    work, y = np.zeros((nv + 1, nv)), np.zeros(nv)
    module_out, rhs = np.zeros((dyn.n_modules, 6)), np.zeros(nv)
    c, s = np.cos(q), np.sin(q)
    stages = {
        "kinematics": lambda k: _loop_kinematics(k, q, v, chain.joint_int, chain.joint_float, state, trig,
                                                 chain.frame_joint, chain.frame_offset, pos, rot, twist, drift, motion),
        "rigid bodies": lambda k: _loop_rigid(k, chain.joint_float, state, inertia, wrench),
        "fluid (added mass, drag, to P)": lambda k: _loop_fluid(
            k, kernel.hydro_seg, rot, pos, twist, drift, kernel.gauss_nodes, kernel.gauss_weights, inertia, wrench,
            chain.frame_joint),
        "backward passes": lambda k: _loop_backward(k, chain.joint_int, motion, inertia, wrench, mass, out,
                                                    inertia.copy(), wrench.copy()),
        "RAPRPM legs": lambda k: _loop_legs(k, c, s, v, kernel.module_index, kernel.module_const, kernel.forces,
                                            module_out, rhs),
        "Cholesky + solve": lambda k: _loop_solve(k, total, dyn.drive_index, work, rng.uniform(size=nv), y),
    }
    counts = flop_count(n_modules)
    flops = sum(f for f, _, _ in counts.values())
    sincos = sum(t for _, t, _ in counts.values())
    slow = sum(d for _, _, d in counts.values())
    floor_ns = flops / (2.0 * ghz) + 20.0 * sincos + 7.0 * slow
    print(f"\ndefault_fish({n_modules}): nv = {nv}, {dyn.n_bodies} segments, FluidSpec(), exact AngleDrive")
    print(f"{'stage':34s} {'flops':>6s} {'sincos':>6s} {'sqrt/div':>8s}")
    for name, (f, t, d) in counts.items():
        print(f"  {name:32s} {f:6d} {t:6d} {d:8d}")
    print(f"  {'total (the floor)':32s} {flops:6d} {sincos:6d} {slow:8d}   ~{floor_ns:.0f} ns at {ghz:g} GHz")
    print(f"{'stage alone, compiled loop':34s} {'ns/call':>8s}")
    stage_sum = 0.0
    for name, fn in stages.items():
        ns = _median_ns(lambda fn=fn: fn(number), number, repeats)
        stage_sum += ns
        print(f"  {name:32s} {ns:8.0f}")
    print(f"  {'sum of the stages':32s} {stage_sum:8.0f}")
    args = (x, kernel._ints, kernel._floats, kernel._buffer, xdot)
    whole = _median_ns(lambda: _loop_physics(number, *args), number, repeats)
    print(f"  {'fish_physics_packed':32s} {whole:8.0f}   ({whole / floor_ns:.1f}x the floor)")
    run = _median_ns(lambda: [kernel.run(x, xdot) for _ in range(number)], number, repeats)
    sd = np.zeros((3, 5))
    sd[:, :4] = (1.0, ref.angle, ref.rate, ref.acceleration)
    sf = np.full((1, dyn.n_modules, 2), 55.0)
    servo, rk_work, rk_out = np.zeros(4), np.zeros((4, dyn.n_state)), np.zeros(dyn.n_state)
    k1, legs = np.zeros(dyn.n_state), np.zeros((dyn.n_modules, 2))
    rk4 = _median_ns(lambda: [kernel.rk4(x, 1e-3, k1, False, sd, sf, servo, rk_work, rk_out, legs)
                              for _ in range(number // 4)], number // 4, repeats)
    print(f"  {'FishKernel.run (from Python)':32s} {run:8.0f}")
    print(f"  {'FishKernel.rk4 (fused RK4 step)':32s} {rk4:8.0f}   ({rk4 / (4 * floor_ns):.1f}x four floors)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, nargs="+", default=[4, 8], help="fish sizes N (default 4 8)")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--ghz", type=float, default=3.0, help="clock rate for the floor in time (default 3.0)")
    args = parser.parse_args(argv)
    number, repeats = (2000, 5) if args.quick else (20000, 9)
    for n in args.n:
        bench(n, number, repeats, args.ghz)


if __name__ == "__main__":
    main()

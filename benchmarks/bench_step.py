"""Speed of the fishsim step against MuJoCo (the same fish) and Gymnasium's Swimmer-v5, in one run.

    python benchmarks/bench_step.py            # ~1-2 min on 2 cores
    python benchmarks/bench_step.py --quick    # ~15 s

Cases (simulated seconds per wall-clock second, median and min-max over repeats):

1. fishsim: ``default_fish(N)`` (free root) in still water with every hydrodynamic term on
   (``FluidSpec()``: added mass, drag, Lighthill), an exact ``AngleDrive`` at the first wet mode
   (head free, drive held) for the mid-range internal forces, RK4 at ``--dt`` (default: the
   Simulator's own default). ``Simulator.run`` recording every step (the default) and every 10th,
   for each ``FishDynamics`` backend: "numpy" (the reference path) and "numba" (the compiled
   kernel of ``fishsim.sim.kernels``; its compile or cache load happens in the untimed warm-up).
2. MuJoCo, the same fish from :func:`fishsim.mjcf.fish_mjcf` with MuJoCo's ellipsoid fluid model,
   RK4, same dt, the drive as a position servo whose ctrl Python sets to the reference each step:
   (a) RAPRPM torques from ``ModuleStack`` in ``mjcb_passive`` (at every RK4 stage);
   (b) linear joint springs K(0) instead (no callback; Python still sets ctrl each step);
   (c) as (b) through ``mujoco.rollout`` (no Python per step at all: MuJoCo's own speed).
3. Gymnasium Swimmer-v5 (dt = 0.04 s per env step), fixed random actions.
4. Batches (``--batch``, default 64): ``fishsim.sim.BatchSimulator`` advancing that many copies of
   the N = 4 fish (forces spread over the range, the same drive) in one compiled call, parallel
   over the cores, recording every 10th step, aggregate simulated seconds per wall second;
   against ``mujoco.rollout`` of as many copies of the MuJoCo fish (linear springs) on as many
   threads (one MjData per core).

The headline ratios (the targets of the batch-engine work): fishsim single fish (compiled,
every 10th step recorded) / MuJoCo fish through ``mujoco.rollout``, and batch / rollout batch.
``--json FILE`` writes every median and ratio for scripts.

Step costs: one ``FishDynamics.derivative``, one ``evaluate`` (the record path), one ``rk4_step`` around
``derivative`` and (numba) the fused compiled ``FishDynamics.rk4_step`` that ``Simulator.run`` takes, in µs
per backend, as multiples of Pinocchio's
bare ``crba`` + ``np.linalg.solve`` on the same model (also shown: crba + LAPACK dposv, and aba).

Needs the optional packages ``mujoco`` and ``gymnasium[mujoco]`` (imageio for Swimmer-v5).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
import timeit
from collections.abc import Callable

import numpy as np

from fishsim.body import build_model, default_fish
from fishsim.drive import AngleDrive
from fishsim.hydro import FluidSpec
from fishsim.modes import ModalAnalysis
from fishsim.sim import FishDynamics, Simulator
from fishsim.sim.integrators import rk4_step

DRIVE_AMPLITUDE = 0.2  # rad, drive-joint angle amplitude
SERVO_GAINS = (20.0, 0.2)  # MuJoCo drive servo (kp N m/rad, kv N m s/rad), stiff enough to track


def _repeat(fn: Callable[[], float], repeats: int, warmup: int = 1) -> list[float]:
    """Run fn (which returns a rate) warmup + repeats times; the repeats' rates."""
    for _ in range(warmup):
        fn()
    return [fn() for _ in range(repeats)]


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _micro(fn: Callable[[], object], number: int, repeats: int) -> list[float]:
    """µs per call of fn, one value per repeat."""
    fn()
    return [t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeats)]


def _fmt(values: list[float], unit: str = "") -> str:
    med = statistics.median(values)
    return f"{med:10.3g}{unit} [{min(values):.3g}..{max(values):.3g}]"


class FishCase:
    """One default fish: its spec, forces, drive frequency, Simulator."""

    def __init__(self, n_modules: int, dt: float | None, backends: tuple[str, ...] | list[str] = ("numpy",)) -> None:
        self.spec = default_fish(n_modules)
        lo, hi = self.spec.force_range
        self.forces = np.full((n_modules, 2), 0.5 * (lo + hi))
        self.frequency = ModalAnalysis(self.spec, head="free", drive="held").first_frequency(self.forces)
        self.drive = AngleDrive(DRIVE_AMPLITUDE, self.frequency)
        kwargs = {} if dt is None else {"dt": dt}
        self.sims = {
            backend: Simulator(dynamics=FishDynamics(self.spec, fluid=FluidSpec(), drive=self.drive,
                                                     forces=self.forces, backend=backend), **kwargs)
            for backend in backends
        }
        self.sim = next(iter(self.sims.values()))
        self.dt = self.sim.dt
        self.fm = self.sim.dynamics.fish


def bench_fishsim(sim: Simulator, duration: float, repeats: int, record_every: int) -> list[float]:
    return _repeat(lambda: duration / _timed(lambda: sim.run(duration, record_every=record_every)), repeats)


def bench_step_costs(case: FishCase, number: int, repeats: int) -> dict[str, list[float]]:
    """µs per derivative, evaluate and RK4 step (per backend) and Pinocchio's bare calls, at a
    state from a short run."""
    import pinocchio as pin
    from scipy.linalg.lapack import dposv

    tr = case.sim.run(0.2, record_every=1000)
    x = np.concatenate([tr.q[-1], tr.v[-1], np.ravel(case.forces)])
    t = float(tr.t[-1])
    dt, nq = case.dt, case.sim.dynamics.nq
    model, data = case.fm.model, case.fm.model.createData()
    q, v = x[:nq], x[nq:2 * nq]
    zero = np.zeros(model.nv)
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    rhs = np.ones(model.nv)

    def crba_solve() -> np.ndarray:
        pin.crba(model, data, q)
        return np.linalg.solve(mass, rhs)  # the full matrix (crba fills the upper triangle only)

    def crba_dposv() -> np.ndarray:
        pin.crba(model, data, q)
        return dposv(mass, rhs)[1]

    costs: dict[str, list[float]] = {}
    for backend, sim in case.sims.items():
        dyn = sim.dynamics
        f = dyn.derivative
        scale = 10 if backend == "numba" else 1  # the kernel is ~10x cheaper: more calls per repeat
        costs[f"derivative ({backend})"] = _micro(lambda: f(t, x), scale * number, repeats)
        costs[f"evaluate ({backend})"] = _micro(lambda: dyn.evaluate(t, x), scale * number // 2, repeats)
        costs[f"rk4_step ({backend})"] = _micro(lambda: rk4_step(f, t, x, dt, nq), scale * max(number // 4, 1), repeats)
        fused = getattr(dyn, "rk4_step", None)
        if fused is not None and fused(t, x, dt) is not None:  # the compiled RK4 step Simulator.run takes
            costs[f"fused FishDynamics.rk4_step ({backend})"] = _micro(lambda: fused(t, x, dt), scale * max(number // 4, 1),
                                                                        repeats)
    return costs | {
        "crba+np.linalg.solve": _micro(crba_solve, 10 * number, repeats),
        "crba+dposv": _micro(crba_dposv, 10 * number, repeats),
        "aba": _micro(lambda: pin.aba(model, data, q, v, zero), 10 * number, repeats),
    }


def bench_mujoco(case: FishCase, duration: float, repeats: int) -> dict[str, list[float]]:
    import mujoco
    import mujoco.rollout

    from fishsim.mjcf import fish_mjcf, module_passive_callback

    fm, dt = case.fm, case.dt
    n_steps = max(int(round(duration / dt)), 1)
    times = np.arange(1, n_steps + 1) * dt
    reference = np.array([case.drive.reference(t).angle for t in times])
    stack = case.spec.module_stack
    _, k_a, k_p, _ = stack.torque_and_stiffness(np.zeros(case.spec.n_modules), case.forces)
    results: dict[str, list[float]] = {}

    def loop(model: mujoco.MjModel, callback) -> float:
        data = mujoco.MjData(model)
        drive_ctrl = data.ctrl
        step = mujoco.mj_step
        mujoco.set_mjcb_passive(callback)
        try:
            t0 = time.perf_counter()
            for k in range(n_steps):
                drive_ctrl[0] = reference[k]
                step(model, data)
            wall = time.perf_counter() - t0
        finally:
            mujoco.set_mjcb_passive(None)
        if not np.all(np.isfinite(data.qpos)):
            raise RuntimeError("MuJoCo fish diverged")
        return n_steps * dt / wall

    exact = mujoco.MjModel.from_xml_string(fish_mjcf(fm, dt, fluid=True, drive_servo=SERVO_GAINS))
    callback = module_passive_callback(fm, case.forces)
    results["mujoco fish, RAPRPM torques in mjcb_passive"] = _repeat(lambda: loop(exact, callback), repeats)
    linear = mujoco.MjModel.from_xml_string(
        fish_mjcf(fm, dt, fluid=True, drive_servo=SERVO_GAINS, linear_stiffness=k_a + k_p))
    results["mujoco fish, linear springs, Python loop"] = _repeat(lambda: loop(linear, None), repeats)

    data = mujoco.MjData(linear)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(linear, spec))
    mujoco.mj_getState(linear, data, state0, spec)
    control = reference[:, None].copy()

    def rollout() -> float:
        wall = _timed(lambda: mujoco.rollout.rollout(linear, data, state0, control))
        return n_steps * dt / wall

    results["mujoco fish, linear springs, mujoco.rollout"] = _repeat(rollout, repeats)
    return results


def bench_batch(n_fish: int, duration: float, dt: float, repeats: int, threads: int) -> list[float]:
    """Aggregate sim s / wall s of a BatchSimulator of n_fish default N = 4 fish."""
    from fishsim.sim import BatchSimulator

    case = FishCase(4, dt, ("numba",))
    lo, hi = case.spec.force_range
    forces = [float(f) for f in np.linspace(0.3 * (lo + hi), 0.7 * (lo + hi), n_fish)]
    batch = BatchSimulator(case.fm, fluid=FluidSpec(), drives=[case.drive] * n_fish, forces=forces,
                           dt=case.dt, threads=threads)
    batch.run(0.02, record_every=10)  # compile or load the cached parallel loop
    return _repeat(lambda: n_fish * duration / _timed(lambda: batch.run(duration, record_every=10)), repeats)


def bench_mujoco_rollout_batch(n_fish: int, duration: float, dt: float, repeats: int, threads: int) -> list[float]:
    """Aggregate sim s / wall s of mujoco.rollout of n_fish MuJoCo fish (linear springs) on threads."""
    import mujoco
    import mujoco.rollout

    from fishsim.mjcf import fish_mjcf

    case = FishCase(4, dt, ("numba",))
    n_steps = max(int(round(duration / case.dt)), 1)
    times = np.arange(1, n_steps + 1) * case.dt
    reference = np.array([case.drive.reference(t).angle for t in times])
    _, k_a, k_p, _ = case.spec.module_stack.torque_and_stiffness(np.zeros(4), case.forces)
    model = mujoco.MjModel.from_xml_string(
        fish_mjcf(case.fm, case.dt, fluid=True, drive_servo=SERVO_GAINS, linear_stiffness=k_a + k_p))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, datas[0], state0, spec)
    initial = np.tile(state0, (n_fish, 1))
    control = np.tile(reference[None, :, None], (n_fish, 1, 1))

    def rollout() -> float:
        wall = _timed(lambda: mujoco.rollout.rollout(model, datas, initial, control))
        return n_fish * n_steps * case.dt / wall

    return _repeat(rollout, repeats)


def bench_swimmer(n_steps: int, repeats: int) -> tuple[list[float], float]:
    """(env steps per wall s per repeat, env dt s)."""
    import gymnasium

    env = gymnasium.make("Swimmer-v5")
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (n_steps, *env.action_space.shape))

    def run() -> float:
        env.reset(seed=0)
        step = env.step
        t0 = time.perf_counter()
        for a in actions:
            step(a)
        return n_steps / (time.perf_counter() - t0)

    rates = _repeat(run, repeats)
    dt = float(env.unwrapped.dt)
    env.close()
    return rates, dt


def _engine() -> str:
    from fishsim.sim import native

    return native.engine_choice()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short run (~15 s)")
    parser.add_argument("--modules", type=int, nargs="+", default=[4, 8], help="N values (default 4 8)")
    parser.add_argument("--dt", type=float, default=None, help="time step, s (default: Simulator's)")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats per case (default 5, quick 3)")
    parser.add_argument("--skip-peers", action="store_true", help="fishsim only (no MuJoCo / Gymnasium)")
    parser.add_argument("--backends", nargs="+", default=["numpy", "numba"], choices=["numpy", "numba"],
                        help="FishDynamics backends to time (default both)")
    parser.add_argument("--batch", type=int, default=64, help="fish in the batch rows (default 64; 0 skips them)")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                        help="threads for the batch rows, both engines (default: all cores)")
    parser.add_argument("--json", metavar="FILE", default=None, help="write the medians and ratios to FILE")
    args = parser.parse_args(argv)
    summary: dict[str, float] = {}
    repeats = args.repeats or (3 if args.quick else 5)
    duration = 0.25 if args.quick else 1.0  # simulated s per fishsim repeat
    mj_duration = 1.0 if args.quick else 4.0
    micro_number = 100 if args.quick else 400
    swimmer_steps = 500 if args.quick else 2000

    import pinocchio

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"python {sys.version.split()[0]}, numpy {np.__version__}, pinocchio {pinocchio.__version__}; "
          f"engine {_engine()} (FISHSIM_ENGINE; the compiled fish's, see fishsim.sim.native)")
    print(f"median [min..max] over {repeats} repeats after a warm-up; {'quick' if args.quick else 'full'} run\n")
    started = time.perf_counter()
    swimmer_rate = None
    if not args.skip_peers:
        rates, swimmer_dt = bench_swimmer(swimmer_steps, repeats)
        swimmer_rate = [r * swimmer_dt for r in rates]
        print(f"Swimmer-v5 (dt {swimmer_dt} s): env steps/s {_fmt(rates)}, sim s / wall s {_fmt(swimmer_rate)}\n")

    for n in args.modules:
        case = FishCase(n, args.dt, args.backends)
        print(f"N = {n}: nv = {case.fm.model.nv}, dt = {case.dt} s, RK4, drive {DRIVE_AMPLITUDE} rad at "
              f"{case.frequency:.3f} Hz (first wet mode, head free), forces {case.forces[0, 0]:g} N")
        rows: dict[str, list[float]] = {}
        for backend, sim in case.sims.items():
            rows[f"fishsim {backend}, record every step"] = bench_fishsim(sim, duration, repeats, 1)
            rows[f"fishsim {backend}, record every 10th"] = bench_fishsim(sim, duration, repeats, 10)
        if not args.skip_peers:
            rows.update(bench_mujoco(case, mj_duration, repeats))
        print(f"  {'sim s / wall s':48s} {'median':>10s} [min..max]")
        for name, values in rows.items():
            print(f"  {name:48s} {_fmt(values)}")
            summary[f"N={n}: {name} (sim s / wall s)"] = statistics.median(values)
        if not args.skip_peers and "numba" in case.sims:
            ratio = (statistics.median(rows["fishsim numba, record every 10th"])
                     / statistics.median(rows["mujoco fish, linear springs, mujoco.rollout"]))
            summary[f"N={n}: ratio fishsim single / mujoco.rollout"] = ratio
            print(f"  ratio fishsim numba (every 10th) / MuJoCo fish through mujoco.rollout: {ratio:.3g}  (target >= 1)")
        for backend in case.sims:
            fish = statistics.median(rows[f"fishsim {backend}, record every 10th"])
            if not args.skip_peers:
                mj = statistics.median(rows["mujoco fish, RAPRPM torques in mjcb_passive"])
                print(f"  ratio fishsim {backend} (every 10th) / MuJoCo fish (callback): {fish / mj:.3g}")
                print(f"  ratio fishsim {backend} (every 10th) / Swimmer-v5: "
                      f"{fish / statistics.median(swimmer_rate):.3g}")
        costs = bench_step_costs(case, micro_number, repeats)
        bare = statistics.median(costs["crba+np.linalg.solve"])
        print(f"  {'cost per call, µs':48s} {'median':>10s} [min..max]   x bare crba+solve")
        for name, values in costs.items():
            print(f"  {name:48s} {_fmt(values)}   {statistics.median(values) / bare:8.2f}")
            summary[f"N={n}: {name} (us)"] = statistics.median(values)
        for backend in case.sims:
            for label in ("every step", "every 10th"):
                steps_per_s = statistics.median(rows[f"fishsim {backend}, record {label}"]) / case.dt
                print(f"  Simulator.run per step ({backend}, record {label}): {1e6 / steps_per_s:.1f} µs")
        print()
    if args.batch > 0 and "numba" in args.backends:
        batch_duration = 0.25 if args.quick else 1.0
        print(f"batch of {args.batch} fish (N = 4), {args.threads} threads, recording every 10th step:")
        fish = bench_batch(args.batch, batch_duration, args.dt or 1e-3, repeats, args.threads)
        print(f"  {'fishsim BatchSimulator, aggregate sim s / wall s':48s} {_fmt(fish)}")
        summary[f"batch x{args.batch}: fishsim (aggregate sim s / wall s)"] = statistics.median(fish)
        if not args.skip_peers:
            mj = bench_mujoco_rollout_batch(args.batch, batch_duration, args.dt or 1e-3, repeats, args.threads)
            print(f"  {'mujoco.rollout, aggregate sim s / wall s':48s} {_fmt(mj)}")
            ratio = statistics.median(fish) / statistics.median(mj)
            summary[f"batch x{args.batch}: mujoco.rollout (aggregate sim s / wall s)"] = statistics.median(mj)
            summary[f"batch x{args.batch}: ratio fishsim / mujoco.rollout"] = ratio
            print(f"  ratio fishsim batch / mujoco.rollout batch: {ratio:.3g}  (target >= 2)")
        print()
    print(f"total benchmark time {time.perf_counter() - started:.1f} s")
    if args.json:
        import json

        from fishsim.atomic import write_text

        write_text(args.json, json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()

"""Speed of ``fishsim/StiffnessScheduling-v2`` (at v0's 0.3 rad drive): single env, sync/async and the native vector env,
next to Swimmer-v5 and ``mujoco.rollout`` of the benchmark's MuJoCo fish, in one run.

    python benchmarks/bench_env.py            # ~4-5 min on 2 cores
    python benchmarks/bench_env.py --quick    # ~1-2 min (no async x64 row, fewer repeats)
    python benchmarks/bench_env.py --json bench_env.json   # also write medians and ratios

Rows (median [min..max] over repeats after a warm-up; ``time.perf_counter``):

* the env alone (``StiffnessSchedulingEnv``, default arguments: 0.1 s control period = 25 RK4
  steps of 4 ms), and through ``gymnasium.make`` (its checker and order wrappers);
* ``gymnasium.make_vec`` with ``vectorization_mode="sync"`` and ``"async"`` (one process per
  sub-env) at 8 and 64 envs;
* the native vector env (``vectorization_mode="vector_entry_point"``,
  ``envs.stiffness_scheduling_vector``: all fish in one compiled ``BatchSimulator`` call per
  step, ``--threads`` numba threads) at 16 and 64 envs; env steps/s counts every sub-env's step;
  beside it the same compiled call alone (``BatchSimulator.advance`` of as many fish, one
  control period per call): the difference is the env's Python (actions, observations, infos);
* Swimmer-v5 (env dt 0.04 s), fixed random actions, single and ``make_vec(..., "sync")`` x8;
* ``mujoco.rollout`` of the same fish (``fishsim.mjcf.fish_mjcf``, ``fluid=True``, linear joint
  springs K(0), drive as a position servo; RK4 at dt 1 ms, the issue's reference for the
  target), one fish and 64 fish on ``--threads`` threads (one MjData each; bench_step.py's
  code), counted in steps of 0.1 s (the env's control period) so that it reads as env steps/s;
  and 64 fish at the env's own 4 ms for reference (MuJoCo stays finite there for this fish:
  4 s at 0.2 rad, checked once, not by this script).

Printed ratios: the native vector env x64 / ``mujoco.rollout`` x64 (the issue's target: >= 5),
the native env against Swimmer-v5 (single, sync x8) and against fishsim's own sync x8 and single env.

BLAS threads: the script sets ``OPENBLAS_NUM_THREADS=1`` and ``OMP_NUM_THREADS=1`` unless they are
set already (``OPENBLAS_NUM_THREADS=2 python benchmarks/bench_env.py`` to compare). One env gains
nothing from BLAS threads (its matrices are ~10 x 10: 66 steps/s either way on 2 cores), but
every async worker process otherwise starts its own pool: async x8 then ran at 50 env steps/s
against 91 with one thread each (2 cores, 3-5 repeats).

Simulated seconds per wall second = env steps/s x the env's dt (0.1 s for the fishsim env).
Actions are held constant (the mid-range force), so the drivers do as much work as with a policy.
Needs ``mujoco``, ``gymnasium[mujoco]`` and ``imageio`` for the peer rows (``--skip-peers`` omits them).
"""

from __future__ import annotations

import os

# before numpy is imported (here and, inherited, in the async workers); see the docstring
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_step import (  # noqa: E402
    _fmt,
    _repeat,
    _timed,
    bench_mujoco_rollout_batch,
    bench_swimmer,
)

import envs  # noqa: E402,F401  (registers the ids)
from envs.stiffness_scheduling import StiffnessSchedulingEnv  # noqa: E402

ENV_DT = 0.1  # s per env step (the env's default control period)
ENV_KWARGS = {"episode_duration": 1000.0, "drive_amplitude": 0.3}  # no resets inside a timed run; v0's drive
MUJOCO_DT = 1e-3  # s: the MuJoCo step of the target (the env steps its RK4 at 4 ms)


def bench_single(make, n_steps: int, repeats: int) -> list[float]:
    """Env steps per wall second of one env from ``make()``."""
    env = make()
    action = np.zeros(env.action_space.shape, dtype=np.float32)

    def run() -> float:
        env.reset(seed=0)
        step = env.step
        return n_steps / _timed(lambda: [step(action) for _ in range(n_steps)])

    rates = _repeat(run, repeats)
    env.close()
    return rates


def bench_vector(num_envs: int, mode: str, n_steps: int, repeats: int,
                 threads: int | None = None) -> tuple[list[float], float]:
    """(env steps per wall second per repeat, construction + first reset time in s) of make_vec
    in ``mode`` ("sync", "async" or "vector_entry_point", the native env on ``threads``)."""
    extra = {"threads": threads} if mode == "vector_entry_point" else {}
    t0 = time.perf_counter()
    vec = gym.make_vec(envs.STIFFNESS_SCHEDULING_ID, num_envs=num_envs, vectorization_mode=mode, **ENV_KWARGS,
                       **extra)
    vec.reset(seed=0)
    startup = time.perf_counter() - t0
    actions = np.zeros(vec.action_space.shape, dtype=np.float32)

    def run() -> float:
        vec.reset(seed=0)
        step = vec.step
        return num_envs * n_steps / _timed(lambda: [step(actions) for _ in range(n_steps)])

    rates = _repeat(run, repeats)
    vec.close()
    return rates, startup


def bench_batch_advance(num_envs: int, n_steps: int, repeats: int, threads: int) -> list[float]:
    """Env steps per wall second of the compiled call alone: a ``BatchSimulator`` of the env's
    fish, fluid, drivers and dt advanced one control period (25 RK4 steps) per call with held
    mid-range commands, what the native vector env does per step without the Python around it."""
    from fishsim.body import default_fish
    from fishsim.drive import AngleDrive
    from fishsim.hydro import FluidSpec
    from fishsim.schedule import ActuatorBank, LinearDriverSpec
    from fishsim.sim import BatchSimulator

    spec = default_fish(4, "free")
    lo, hi = spec.force_range
    env = StiffnessSchedulingEnv(spec, **ENV_KWARGS)
    drive = AngleDrive(env.drive_amplitude, sum(env.frequency_band) / 2)
    batch = BatchSimulator(spec, fluid=FluidSpec(), drives=[drive] * num_envs, forces=[0.5 * (lo + hi)] * num_envs,
                           dt=env.dt, actuators=ActuatorBank(LinearDriverSpec(force_min=lo, force_max=hi), 4),
                           preload="stop", threads=threads)
    forces = np.full((num_envs, 4, 2), 0.5 * (lo + hi))

    def run() -> float:
        batch.reset()
        return num_envs * n_steps / _timed(lambda: [batch.advance(env.substeps, forces=forces)
                                                    for _ in range(n_steps)])

    return _repeat(run, repeats)


def bench_swimmer_sync(num_envs: int, n_steps: int, repeats: int) -> list[float]:
    """Env steps per wall second of Swimmer-v5 through make_vec(..., "sync"), fixed random actions."""
    vec = gym.make_vec("Swimmer-v5", num_envs=num_envs, vectorization_mode="sync")
    vec.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (n_steps, *vec.action_space.shape))

    def run() -> float:
        vec.reset(seed=0)
        step = vec.step
        return num_envs * n_steps / _timed(lambda: [step(a) for a in actions])

    rates = _repeat(run, repeats)
    vec.close()
    return rates


def _write_json(path: str, summary: dict[str, float]) -> None:
    """Write ``summary`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    import json
    import tempfile

    target = Path(path)
    with tempfile.NamedTemporaryFile("w", dir=target.parent or ".", prefix=f".{target.name}.", suffix=".tmp",
                                     delete=False) as fh:
        json.dump(summary, fh, indent=2)
    os.replace(fh.name, target)


def _engine() -> str:
    from fishsim.sim import native

    return native.engine_choice()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short run: fewer repeats, no async x64 row")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats (default 5, quick 3)")
    parser.add_argument("--max-envs", type=int, default=64, help="largest vector size (default 64)")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                        help="threads of the native vector env and of mujoco.rollout (default: all cores)")
    parser.add_argument("--skip-peers", action="store_true", help="no Swimmer-v5 / MuJoCo rows")
    parser.add_argument("--json", metavar="FILE", default=None, help="write the medians and ratios to FILE")
    args = parser.parse_args(argv)
    if args.threads < 1 or args.max_envs < 1:
        parser.error("--threads and --max-envs must be >= 1")
    if args.json is not None and not Path(args.json).resolve().parent.is_dir():
        parser.error(f"--json {args.json}: its folder does not exist")
    repeats = args.repeats or (3 if args.quick else 5)
    single_steps = 10 if args.quick else 30

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"python {sys.version.split()[0]}, numpy {np.__version__}, gymnasium {gym.__version__}; "
          f"engine {_engine()} (FISHSIM_ENGINE; the compiled fish's, see fishsim.sim.native)")
    print(f"median [min..max] over {repeats} repeats after a warm-up; {'quick' if args.quick else 'full'} run; "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; {args.threads} threads for the native "
          f"vector env and mujoco.rollout\n")
    started = time.perf_counter()
    rows: dict[str, tuple[list[float], float]] = {}  # name -> (env steps/s per repeat, env dt s)

    rows["StiffnessScheduling, 1 env (class)"] = (
        bench_single(lambda: StiffnessSchedulingEnv(**ENV_KWARGS), single_steps, repeats), ENV_DT)
    rows["StiffnessScheduling, 1 env (gym.make)"] = (
        bench_single(lambda: gym.make(envs.STIFFNESS_SCHEDULING_ID, **ENV_KWARGS), single_steps, repeats), ENV_DT)
    startups = {}
    for n in [n for n in (8, 64) if n <= args.max_envs]:
        # every vec step costs n env steps: fewer vec steps for the larger sizes
        vec_steps = max(2, (single_steps * 2) // n) if n <= 8 else 2
        for mode in ("sync", "async"):
            if args.quick and n > 8 and mode == "async":
                continue  # 64 processes: the slowest row by far
            rates, startups[f"{mode} x{n}"] = bench_vector(n, mode, vec_steps, repeats if n <= 8 else min(repeats, 3))
            rows[f"make_vec {mode} x{n} ({vec_steps} vec steps/repeat)"] = (rates, ENV_DT)
    native: dict[int, str] = {}
    for n in [n for n in (16, 64) if n <= args.max_envs]:
        vec_steps = 5 if args.quick else 10
        rates, startups[f"native x{n}"] = bench_vector(n, "vector_entry_point", vec_steps, repeats, args.threads)
        native[n] = f"native vector env x{n} ({vec_steps} vec steps/repeat)"
        rows[native[n]] = (rates, ENV_DT)
        rows[f"  its compiled call alone (BatchSimulator.advance x{n})"] = (
            bench_batch_advance(n, vec_steps, repeats, args.threads), ENV_DT)
    if not args.skip_peers:
        swimmer_steps = 500 if args.quick else 2000
        rates, swimmer_dt = bench_swimmer(swimmer_steps, repeats)
        rows["Swimmer-v5, 1 env"] = (rates, swimmer_dt)
        rows["Swimmer-v5, make_vec sync x8"] = (bench_swimmer_sync(8, swimmer_steps // 8, repeats), swimmer_dt)
        mj_duration = 1.0 if args.quick else 2.0  # simulated s per fish and repeat
        for n, dt in ((1, MUJOCO_DT), (64, MUJOCO_DT), (64, 4e-3)):
            # aggregate sim s / wall s; as "env steps" count steps of 0.1 s, to compare like for like
            mj = bench_mujoco_rollout_batch(n, mj_duration, dt, repeats, 1 if n == 1 else args.threads)
            rows[f"mujoco.rollout fish x{n} (dt {dt * 1e3:g} ms), per 0.1 s"] = ([r / ENV_DT for r in mj], ENV_DT)

    print(f"{'case':58s} {'env steps/s':>26s} {'sim s / wall s':>26s}")
    summary: dict[str, float] = {}
    for name, (rates, dt) in rows.items():
        print(f"{name:58s} {_fmt(rates):>26s} {_fmt([r * dt for r in rates]):>26s}")
        summary[f"{name}: env steps/s"] = statistics.median(rates)
    print("\nvector startup (make_vec + first reset), s: " + ", ".join(f"{k}: {t:.1f}" for k, t in startups.items()))
    for key, t in startups.items():
        summary[f"startup {key}: s"] = t

    def median(name: str) -> float:
        return statistics.median(rows[name][0])

    def ratio(label: str, num: str, den: str, target: str = "") -> None:
        if num in rows and den in rows:
            value = median(num) / median(den)
            summary[f"ratio {label}"] = value
            print(f"  {label:66s} {value:8.3g}{target}")

    print("\nratios of medians (env steps/s):")
    single = "StiffnessScheduling, 1 env (class)"
    for name in rows:
        if name != single and name.startswith(("make_vec", "native")):
            ratio(f"{name.split(' (')[0]} / single env", name, single)
    for n, name in native.items():
        ratio(f"native x{n} / its compiled call alone", name, f"  its compiled call alone (BatchSimulator.advance x{n})")
        ratio(f"native x{n} / Swimmer-v5 single", name, "Swimmer-v5, 1 env")
        ratio(f"native x{n} / Swimmer-v5 sync x8", name, "Swimmer-v5, make_vec sync x8")
        ratio(f"native x{n} / mujoco.rollout x64 per 0.1 s", name, "mujoco.rollout fish x64 (dt 1 ms), per 0.1 s",
              "  (target >= 5 at x64)" if n == 64 else "")
        ratio(f"native x{n} / mujoco.rollout x64 at dt 4 ms per 0.1 s", name,
              "mujoco.rollout fish x64 (dt 4 ms), per 0.1 s")
    print(f"\ntotal benchmark time {time.perf_counter() - started:.1f} s")
    if args.json:
        _write_json(args.json, summary)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

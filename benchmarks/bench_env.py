"""Speed of ``fishsim/StiffnessScheduling-v0``: single env and vectorised, next to Swimmer-v5 and
``mujoco.rollout`` of the benchmark's MuJoCo fish, in one run.

    python benchmarks/bench_env.py            # ~3-4 min on 2 cores
    python benchmarks/bench_env.py --quick    # ~1 min (no 64-env rows)

Rows (median [min..max] over repeats after a warm-up; ``time.perf_counter``):

* the env alone (``StiffnessSchedulingEnv``, default arguments: 0.1 s control period = 25 RK4
  steps of 4 ms), and through ``gymnasium.make`` (its checker and order wrappers);
* ``gymnasium.make_vec`` with ``vectorization_mode="sync"`` and ``"async"`` (one process per
  sub-env) at 8 and 64 envs; env steps/s counts every sub-env's step;
* Swimmer-v5 (env dt 0.04 s), fixed random actions;
* ``mujoco.rollout`` of the same fish (``fishsim.mjcf.fish_mjcf``, ``fluid=True``, linear joint
  springs K(0), drive as a position servo) at the env's dt, from benchmarks/bench_step.py.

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
from bench_step import FishCase, _fmt, _repeat, _timed, bench_mujoco, bench_swimmer  # noqa: E402

import envs  # noqa: E402,F401  (registers the ids)
from envs.stiffness_scheduling import StiffnessSchedulingEnv  # noqa: E402

ENV_DT = 0.1  # s per env step (the env's default control period)
ENV_KWARGS = {"episode_duration": 1000.0}  # no resets inside a timed run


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


def bench_vector(num_envs: int, mode: str, n_steps: int, repeats: int) -> tuple[list[float], float]:
    """(env steps per wall second per repeat, construction + first reset time in s) of make_vec."""
    t0 = time.perf_counter()
    vec = gym.make_vec(envs.STIFFNESS_SCHEDULING_ID, num_envs=num_envs, vectorization_mode=mode, **ENV_KWARGS)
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short run without the 64-env rows")
    parser.add_argument("--repeats", type=int, default=None, help="timed repeats (default 5, quick 3)")
    parser.add_argument("--max-envs", type=int, default=64, help="largest vector size (default 64)")
    parser.add_argument("--skip-peers", action="store_true", help="no Swimmer-v5 / MuJoCo rows")
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    single_steps = 10 if args.quick else 30
    sizes = [n for n in (8, 64) if n <= args.max_envs and not (args.quick and n > 8)]

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"python {sys.version.split()[0]}, numpy {np.__version__}, gymnasium {gym.__version__}")
    print(f"median [min..max] over {repeats} repeats after a warm-up; {'quick' if args.quick else 'full'} run; "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}\n")
    started = time.perf_counter()
    rows: list[tuple[str, list[float], float]] = []  # name, env steps/s, env dt (s)

    rows.append(("StiffnessScheduling-v0, 1 env (class)",
                 bench_single(lambda: StiffnessSchedulingEnv(**ENV_KWARGS), single_steps, repeats), ENV_DT))
    rows.append(("StiffnessScheduling-v0, 1 env (gym.make)",
                 bench_single(lambda: gym.make(envs.STIFFNESS_SCHEDULING_ID, **ENV_KWARGS), single_steps, repeats),
                 ENV_DT))
    startups = {}
    for n in sizes:
        # every vec step costs n env steps: fewer vec steps for the larger sizes
        vec_steps = max(2, (single_steps * 2) // n) if n <= 8 else 2
        for mode in ("sync", "async"):
            rates, startups[(n, mode)] = bench_vector(n, mode, vec_steps, repeats if n <= 8 else min(repeats, 3))
            rows.append((f"make_vec {mode:5s} x{n:<3d} ({vec_steps} vec steps/repeat)", rates, ENV_DT))
    if not args.skip_peers:
        rates, swimmer_dt = bench_swimmer(500 if args.quick else 2000, repeats)
        rows.append(("Swimmer-v5", rates, swimmer_dt))
        case = FishCase(4, 4e-3)
        mj = bench_mujoco(case, 1.0 if args.quick else 4.0, repeats)["mujoco fish, linear springs, mujoco.rollout"]
        # bench_mujoco gives sim s / wall s; as "env steps" count dt-steps of 0.1 s to compare like for like
        rows.append(("mujoco.rollout fish (linear springs), per 0.1 s", [r / ENV_DT for r in mj], ENV_DT))

    print(f"{'case':52s} {'env steps/s':>26s} {'sim s / wall s':>26s}")
    for name, rates, dt in rows:
        print(f"{name:52s} {_fmt(rates):>26s} {_fmt([r * dt for r in rates]):>26s}")
    print("\nvector startup (make_vec + first reset), s: "
          + ", ".join(f"{mode} x{n}: {t:.1f}" for (n, mode), t in startups.items()))
    single = statistics.median(rows[0][1])
    for name, rates, _ in rows[2:]:
        print(f"  {name:52s} {statistics.median(rates) / single:6.2f} x the single env")
    print(f"\ntotal benchmark time {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()

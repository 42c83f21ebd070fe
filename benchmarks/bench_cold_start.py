"""Cold start: the README's first command on a fresh cache, timed, against the 20 s target.

    python benchmarks/bench_cold_start.py                 # ~1.5-3 min on 2 cores
    python benchmarks/bench_cold_start.py --kernels       # also each kernel's compile alone
    python benchmarks/bench_cold_start.py --source DIR    # another checkout's fishsim (A/B)
    python benchmarks/bench_cold_start.py --engine numba  # the numba engine instead of the C one

Every phase runs in its own subprocess with an empty kernel cache (``FISHSIM_CACHE_DIR`` and
``NUMBA_CACHE_DIR`` set to a new temporary folder, so nothing compiled before is found), and
prints wall time and CPU time (user + sys of the process and every process it waited for:
the sweep's pool workers included):

1. import: ``import fishsim.cli`` (what any command pays first);
2. the first command: ``fishsim run SCENARIO --out TMP --overwrite`` (the README's quick start
   after ``pip install``), with the compile its CLI reports ("compiled in X s");
3. the same command again on the now warm cache: the run alone;
4. with ``--kernels``: each kernel of ``fishsim.sim.warmup.KERNELS`` compiled alone
   (``compile_kernels``), each in a fresh cache: what a Python-API user pays on first use.

The headline is phase 2's wall time against the 20 s target on 2 cores. On a shared machine
the wall time is an upper bound (other processes take cores): the CPU time says how much work
it was, and the load average before and after is printed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 20.0
CLI = "import sys; from fishsim.cli import main; sys.exit(main())"


def _cpu_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _timed(args: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall s, CPU s, the finished process) of one subprocess."""
    cpu0, t0 = _cpu_children(), time.perf_counter()
    done = subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu_children() - cpu0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args[:3])} ... failed ({done.returncode}):\n{done.stderr[-3000:]}")
    return wall, cpu, done


def _env(cache: Path, source: Path | None, engine: str) -> dict[str, str]:
    env = dict(os.environ, FISHSIM_CACHE_DIR=str(cache / "fishsim"), NUMBA_CACHE_DIR=str(cache / "numba"),
               FISHSIM_ENGINE=engine)
    if source is not None:
        env["PYTHONPATH"] = str(source) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "resonance_sweep.toml",
                        help="the first command's scenario (default: the README's resonance_sweep.toml)")
    parser.add_argument("--kernels", action="store_true", help="also compile each kernel alone (~1 min more each)")
    parser.add_argument("--source", type=Path, default=None,
                        help="run another checkout's fishsim (put first on PYTHONPATH), e.g. for a before/after")
    parser.add_argument("--engine", choices=("auto", "native", "numba"), default="auto",
                        help="the batch engine (FISHSIM_ENGINE; auto: the C engine where a C compiler is found)")
    parser.add_argument("--json", type=Path, default=None, help="write every figure to this file")
    args = parser.parse_args()
    scenario = args.scenario.resolve()
    if not scenario.is_file():
        raise SystemExit(f"--scenario {args.scenario}: no such file")
    source = args.source.resolve() if args.source is not None else None
    if source is not None and not (source / "fishsim" / "__init__.py").is_file():
        raise SystemExit(f"--source {args.source}: not a fishsim checkout (no fishsim/__init__.py in it)")
    cwd = source or ROOT
    load0 = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average {load0[0]:.2f} (1 min) at the start; python "
          f"{sys.version.split()[0]}; fishsim from {cwd}; FISHSIM_ENGINE={args.engine}")
    figures: dict[str, object] = {"cores": os.cpu_count(), "load_start": load0[0], "target_s": TARGET_S,
                                  "engine": args.engine}
    work = Path(tempfile.mkdtemp(prefix="fishsim-cold-"))
    try:
        env = _env(work / "cache", source, args.engine)
        wall, cpu, _ = _timed([sys.executable, "-c", "import fishsim.cli"], env, cwd)
        figures["import"] = {"wall_s": wall, "cpu_s": cpu}
        command = [sys.executable, "-c", CLI, "run", str(scenario), "--out", str(work / "out"), "--overwrite"]
        wall, cpu, done = _timed(command, env, cwd)
        said = re.search(r"compiled in ([0-9.]+) s", done.stderr)
        figures["first_command"] = {"wall_s": wall, "cpu_s": cpu, "compile_s": float(said.group(1)) if said else None}
        wall, cpu, _ = _timed(command, env, cwd)
        figures["warm_command"] = {"wall_s": wall, "cpu_s": cpu}
        if args.kernels:
            from_list = "from fishsim.sim.warmup import KERNELS; print(' '.join(KERNELS))"
            names = subprocess.run([sys.executable, "-c", from_list], env=env, cwd=cwd, capture_output=True,
                                   text=True, check=True).stdout.split()
            figures["kernels"] = {}
            for name in names:
                code = ("import json; from fishsim.sim.warmup import compile_kernels; "
                        f"print(json.dumps(compile_kernels([{name!r}])))")
                wall, cpu, done = _timed([sys.executable, "-c", code], _env(work / f"cache-{name}", source, args.engine), cwd)
                figures["kernels"][name] = {"wall_s": wall, "cpu_s": cpu,
                                            "compile_s": json.loads(done.stdout.strip().splitlines()[-1])[name]}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    figures["load_end"] = os.getloadavg()[0]

    first, warm, imp = figures["first_command"], figures["warm_command"], figures["import"]
    print(f"\n{'phase':58s} {'wall s':>8s} {'CPU s':>8s}")
    print(f"{'1. import fishsim.cli':58s} {imp['wall_s']:8.1f} {imp['cpu_s']:8.1f}")
    print(f"{'2. first command, fresh cache: fishsim run ' + scenario.name:58s} {first['wall_s']:8.1f} "
          f"{first['cpu_s']:8.1f}")
    if first["compile_s"] is not None:
        print(f"{'   of which the compile it reports (batch loop)':58s} {first['compile_s']:8.1f}")
    else:
        print("   (it reported no compile: the cache was not cold)")
    print(f"{'3. the same command again, warm cache (the run alone)':58s} {warm['wall_s']:8.1f} {warm['cpu_s']:8.1f}")
    for name, k in figures.get("kernels", {}).items():
        print(f"{'4. compile_kernels([' + repr(name) + ']) alone, fresh cache':58s} {k['wall_s']:8.1f} "
              f"{k['cpu_s']:8.1f}   (compile {k['compile_s']:.1f} s)")
    verdict = "meets" if first["wall_s"] <= TARGET_S else "misses"
    print(f"\nfirst command: {first['wall_s']:.1f} s wall, {first['cpu_s']:.1f} s CPU; target {TARGET_S:.0f} s on 2 "
          f"cores: {verdict} it (wall / target {first['wall_s'] / TARGET_S:.2f}, CPU / target "
          f"{first['cpu_s'] / TARGET_S:.2f})")
    print(f"load average {figures['load_start']:.2f} at the start, {figures['load_end']:.2f} at the end "
          f"(above {os.cpu_count()}: other processes took cores, the wall time is an upper bound)")
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()

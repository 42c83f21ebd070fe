"""Cost of Rerun recordings: .rrd size per simulated second and the slowdown logging adds to a run.

Run: python benchmarks/bench_viz.py [--duration 4] [--repeats 5]

The run is the `fishsim record` default: default fish (N = 4, free head), exact angle drive
0.3 rad at 2.1 Hz, 55 N on every leg, RK4 dt = 2 ms, records every 10 steps (the 50 Hz logging
rate), fluid arrows on. Each repeat times the simulation and `viz.log_trajectory` (which
includes Pinocchio forward kinematics for the drawing, encoding, and writing the file)
separately; medians are printed. A second row logs a run recorded at every step (500 Hz)
at the default 50 Hz rate (decimation cost) and a third logs every record (no decimation).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from fishsim import viz
from fishsim.body import build_model, default_fish
from fishsim.drive import AngleDrive
from fishsim.hydro import FluidSpec
from fishsim.sim import Simulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    fm = build_model(default_fish(4, "free"))
    dt = 2e-3
    cases = [("record every 10 steps, log 50 Hz", 10, viz.DEFAULT_RATE_HZ),
             ("record every step,     log 50 Hz", 1, viz.DEFAULT_RATE_HZ),
             ("record every step,     log every record (500 Hz)", 1, None)]
    with tempfile.TemporaryDirectory() as tmp:
        warm = Simulator(fm, fluid=FluidSpec(), drive=AngleDrive(0.3, 2.1), forces=55.0, dt=dt).run(0.1)
        viz.log_trajectory(warm, fm, Path(tmp) / "warm.rrd")
        print(f"default fish, {args.duration:g} s simulated, dt = {dt:g} s, medians of {args.repeats} repeats")
        print(f"{'case':50s} {'sim s':>7s} {'log s':>7s} {'slowdown':>9s} {'samples':>8s} {'kB/sim s':>9s}")
        for name, record_every, rate in cases:
            sim_times, log_times, sizes, samples = [], [], [], 0
            for r in range(args.repeats):
                start = time.perf_counter()
                tr = Simulator(fm, fluid=FluidSpec(), drive=AngleDrive(0.3, 2.1), forces=55.0, dt=dt).run(
                    args.duration, record_every=record_every)
                middle = time.perf_counter()
                path = Path(tmp) / f"run{r}.rrd"
                logged = viz.log_trajectory(tr, fm, path, rate_hz=rate)
                end = time.perf_counter()
                sim_times.append(middle - start)
                log_times.append(end - middle)
                sizes.append(os.path.getsize(path))
                samples = logged.indices.size
            sim, log = statistics.median(sim_times), statistics.median(log_times)
            size = statistics.median(sizes) / 1e3 / args.duration
            print(f"{name:50s} {sim:7.3f} {log:7.3f} {100 * log / sim:8.1f}% {samples:8d} {size:9.1f}")


if __name__ == "__main__":
    main()

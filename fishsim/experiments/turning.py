"""Steering with the legs: yaw rate and turning radius of the free-swimming fish under a constant
differential internal force (leg 1 = common + differential, leg 2 = common - differential).

    python -m fishsim.experiments.turning --out docs/steering_turning.png [--json FILE]

Each run: :class:`fishsim.sim.Simulator` with the default fish, full hydrodynamics, an exact
angle drive (0.3 rad, 1 s start-up ramp) and constant leg forces (no driver lag: the forces
are the steady state), ``duration`` s; the yaw rate is the slope of a straight-line fit of the
head yaw over the settled part (t >= ``settle``; the fit averages out the recoil at the drive
frequency), the speed the mean magnitude of the head velocity there, and the turning radius
speed / |yaw rate|. Sign: a positive differential (leg 1 above leg 2) bends each module
clockwise (q < 0) and turns the fish counter-clockwise (yaw rate > 0).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from fishsim.atomic import atomic_path, write_text
from fishsim.body import FishSpec, default_fish
from fishsim.drive import AngleDrive
from fishsim.hydro import FluidSpec
from fishsim.sim import Simulator

__all__ = ["TurningRun", "turning_response", "turning_figure", "main"]

DEFAULT_DIFFERENTIALS = (-20.0, -15.0, -10.0, -5.0, -2.5, 0.0, 2.5, 5.0, 10.0, 15.0, 20.0)
"""Differential forces of the figure, N."""


@dataclass(frozen=True)
class TurningRun:
    """One constant-differential run (SI): drive frequency Hz, common and differential force N,
    yaw rate rad/s (counter-clockwise positive), speed m/s, turning radius m (inf when the yaw
    rate is below 1e-6 rad/s), mean module angle rad over the settled part."""

    frequency: float
    common: float
    differential: float
    yaw_rate: float
    speed: float
    radius: float
    mean_module_angle: float


def turning_response(frequency: float, differentials: Sequence[float] = DEFAULT_DIFFERENTIALS,
                     common: float = 55.0, fish: FishSpec | None = None, amplitude: float = 0.3,
                     duration: float = 12.0, settle: float = 4.0, dt: float = 4e-3) -> list[TurningRun]:
    """Yaw rate and turning radius for each differential force (N) at one drive frequency (Hz).

    Raises:
        ValueError: a leg force outside the fish's force range, or ``settle`` >= ``duration``.
    """
    fish = default_fish(4, "free") if fish is None else fish
    lo, hi = fish.force_range
    if not 0.0 <= settle < duration:
        raise ValueError(f"settle ({settle} s) must lie in [0, duration = {duration} s)")
    runs = []
    for d in differentials:
        legs = (common + d, common - d)
        if min(legs) < lo or max(legs) > hi:
            raise ValueError(f"leg forces {legs[0]:g} / {legs[1]:g} N leave the force range {lo:g}-{hi:g} N")
        forces = np.tile(legs, (fish.n_modules, 1))
        sim = Simulator(fish, fluid=FluidSpec(), drive=AngleDrive(amplitude, frequency, ramp_time=1.0),
                        forces=forces, dt=dt)
        traj = sim.run(duration, record_every=5)
        late = traj.t >= settle
        rate = float(np.polyfit(traj.t[late], traj.base_pose[late, 2], 1)[0])
        speed = float(np.mean(np.linalg.norm(traj.base_velocity_world[late, :2], axis=1)))
        radius = speed / abs(rate) if abs(rate) > 1e-6 else math.inf
        runs.append(TurningRun(float(frequency), float(common), float(d), rate, speed, radius,
                               float(traj.joint_angle[late].mean())))
    return runs


def turning_figure(runs: Sequence[TurningRun]):
    """Yaw rate against the differential force, and the turning radius against |differential|
    (log scale), one line per drive frequency; a matplotlib ``Figure``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    ax_rate, ax_radius = fig.subplots(1, 2)
    for k, f in enumerate(sorted({r.frequency for r in runs})):
        rows = sorted((r for r in runs if r.frequency == f), key=lambda r: r.differential)
        d = np.array([r.differential for r in rows])
        rate = np.array([r.yaw_rate for r in rows])
        radius = np.array([r.radius for r in rows])
        colour = f"C{k}"
        ax_rate.plot(d, rate, "o-", color=colour, label=f"{f:g} Hz")
        for sign, marker in ((1, "o-"), (-1, "s--")):
            m = (np.sign(d) == sign) & np.isfinite(radius)
            ax_radius.plot(np.abs(d[m]), radius[m], marker, color=colour, mfc="none" if sign < 0 else colour,
                           label=f"{f:g} Hz, {'positive' if sign > 0 else 'negative'} differential")
    common = sorted({r.common for r in runs})
    ax_rate.axhline(0, color="0.6", lw=0.8)
    ax_rate.axvline(0, color="0.6", lw=0.8)
    ax_rate.set_xlabel("differential force D (N): leg 1 = C + D, leg 2 = C - D")
    ax_rate.set_ylabel("yaw rate (rad/s, counter-clockwise > 0)")
    ax_rate.set_title(f"yaw rate, common force C = {', '.join(f'{c:g}' for c in common)} N")
    ax_rate.grid(alpha=0.3)
    ax_rate.legend()
    ax_radius.set_yscale("log")
    ax_radius.set_xlabel("|D| (N)")
    ax_radius.set_ylabel("turning radius (m)")
    ax_radius.set_title("turning radius = speed / |yaw rate|")
    ax_radius.grid(alpha=0.3, which="both")
    ax_radius.legend(fontsize=8)
    return fig


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fishsim.experiments.turning", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="figure path (.png)")
    parser.add_argument("--json", default=None, help="also write the runs as JSON here")
    parser.add_argument("--frequencies", type=float, nargs="+", default=[1.6, 2.1], help="drive frequencies, Hz")
    parser.add_argument("--common", type=float, default=55.0, help="common force, N")
    args = parser.parse_args(argv)
    runs = [r for f in args.frequencies for r in turning_response(f, common=args.common)]
    for r in runs:
        print(f"{r.frequency:4.2f} Hz  D {r.differential:+6.1f} N  yaw rate {r.yaw_rate:+.4f} rad/s  speed "
              f"{r.speed:.3f} m/s  radius {r.radius:8.3f} m  mean q {r.mean_module_angle:+.4f} rad")
    fig = turning_figure(runs)
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, dpi=110)
    if args.json:
        write_text(args.json, json.dumps([{k: (None if isinstance(v, float) and math.isinf(v) else v)
                                           for k, v in asdict(r).items()} for r in runs], indent=2))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

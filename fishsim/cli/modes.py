"""``fishsim modes``: the wet natural frequencies and tunable bands of a fish."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from fishsim.cli import app

_CONDITIONS = [("clamped", "held"), ("clamped", "free"), ("free", "held"), ("free", "free")]


@app.command("modes", short_help="Wet natural frequencies and the tunable first-mode band.")
@click.argument("scenario_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--modules", "n_modules", type=click.IntRange(min=1, max=32), default=None,
              help="Number of RAPRPM modules N of the default fish (without SCENARIO_FILE) [4].")
@click.option("--force", "forces", type=float, multiple=True,
              help="Leg internal force (N) to list the modes at; repeatable [the range ends and middle].")
@click.option("--count", type=click.IntRange(min=1), default=3, show_default=True,
              help="Elastic modes listed per boundary condition.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (Hz, N).")
def modes_command(scenario_file: Path | None, n_modules: int | None, forces: tuple[float, ...],
                  count: int, as_json: bool) -> None:
    """Wet natural frequencies and the tunable first-mode band of a fish.

    The fish and fluid come from SCENARIO_FILE (kind = "swim") or are the default fish in still
    water. Listed for each boundary condition: head clamped or free x drive held (angle drive)
    or free (torque drive), at each --force, plus the band of the first elastic mode over the
    fish's actuator force range.
    """
    from fishsim.body import default_fish
    from fishsim.modes import ModalAnalysis
    from fishsim.scenario import ModuleScenario, ScenarioError, load_scenario

    if scenario_file is not None:
        if n_modules is not None:
            raise click.UsageError("give SCENARIO_FILE or --modules, not both")
        scenario = load_scenario(scenario_file)
        if isinstance(scenario, ModuleScenario):
            raise ScenarioError(f"{scenario_file}: kind = 'module' has no fish (use fishsim run)")
        fish, fluid = scenario.fish.spec(), scenario.fluid.spec()
    else:
        fish, fluid = default_fish(4 if n_modules is None else n_modules), None
    lo, hi = fish.force_range
    levels = list(forces) if forces else [lo, 0.5 * (lo + hi), hi]
    for f in levels:
        if not (np.isfinite(f) and lo <= f <= hi):
            raise click.BadParameter(f"{f:g} N is outside the fish's actuator range [{lo:g}, {hi:g}] N",
                                     param_hint="--force")
    out = {"n_modules": fish.n_modules, "force_range_n": [lo, hi], "conditions": []}
    for head, drive in _CONDITIONS:
        analysis = ModalAnalysis(fish, head, drive, fluid)
        band = analysis.band()
        entry = {"head": head, "drive": drive, "band_hz": [band.low, band.high], "modes": []}
        for f in levels:
            m = analysis.modes(f)
            entry["modes"].append({"force_n": f, "frequencies_hz": m.frequencies[:count].tolist(),
                                   "rigid_body_modes": m.n_rigid})
        out["conditions"].append(entry)
    if as_json:
        click.echo(json.dumps(out))
        return
    click.echo(f"fish: N = {fish.n_modules} modules, actuator force range {lo:g}-{hi:g} N")
    for entry in out["conditions"]:
        band = entry["band_hz"]
        click.echo(f"head {entry['head']:<7} drive {entry['drive']:<4}  first-mode band "
                   f"{band[0]:.4g}-{band[1]:.4g} Hz")
        for m in entry["modes"]:
            freqs = ", ".join(f"{v:.4g}" for v in m["frequencies_hz"])
            click.echo(f"    {m['force_n']:7.4g} N: {freqs} Hz ({m['rigid_body_modes']} rigid)")

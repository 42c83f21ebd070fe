"""Issue 10, item 2: inputs that would give untrustworthy numbers are refused with one clear
line, and undefined metrics are not reported "ok". Each test here fails on main (where these
inputs ran and reported "ok" or exit 0)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from fishsim.body import default_fish
from fishsim.cli import main
from fishsim.drive import AngleDrive
from fishsim.experiments.sweep import RunPoint, run_point
from fishsim.hydro import FluidSpec
from fishsim.schedule import ActuatorRangeError, ConstantForce, FrequencyFunctionForce, PiecewiseLinearForce, ScheduleError
from fishsim.scenario import ScenarioError, parse_scenario
from fishsim.sim import Simulator

GOOD = {"drive": {"kind": "angle", "amplitude_deg": 17.2, "frequency_hz": 1.9},
        "schedule": {"force_n": 55.0}, "run": {"duration_s": 3.0}}


def _with(**sections) -> dict:
    data = copy.deepcopy(GOOD)
    for key, value in sections.items():
        data.setdefault(key, {}).update(value)
    return data


@pytest.mark.parametrize("forces", [[5.0, 50.0], [50.0, 400.0]])
def test_table_schedule_out_of_range_is_refused_before_the_run(forces) -> None:
    data = _with(schedule={"kind": "table", "times_s": [0.0, 2.0], "forces_n": forces})
    data["schedule"].pop("force_n")
    with pytest.raises(ScenarioError, match=r"schedule.forces_n: .* N is outside the fish's actuator range \[10, 100\] N"):
        parse_scenario(data, "t.toml")


@pytest.mark.parametrize("schedule", [
    PiecewiseLinearForce([0.0, 1.0], [50.0, 400.0], 4),  # its 400 N knot: refused before the first step
    FrequencyFunctionForce(lambda f: -50.0, 4),              # a schedule object returning -50 N
])
def test_schedule_objects_are_range_checked_at_run_time(schedule) -> None:
    sim = Simulator(default_fish(4), fluid=FluidSpec(), drive=AngleDrive(0.3, 1.9), forces=schedule, dt=4e-3)
    with pytest.raises(ActuatorRangeError, match=r"module 1 leg 1 at t = .* outside .* \[10, 100\] N"):
        sim.run(1.0)


@pytest.mark.parametrize("where, value", [("fish.n_modules", True), ("run.record_every", True),
                                          ("schedule.force_n", True), ("sweep.forces_n", [50.0, True])])
def test_booleans_are_not_numbers_in_scenarios(where: str, value) -> None:
    section, key = where.split(".")
    data = _with(**{section: {key: value}})
    with pytest.raises(ScenarioError, match=rf"{where}.*boolean is not a number"):
        parse_scenario(data, "t.toml")
    assert parse_scenario(_with(fluid={"drag": True}), "t.toml").fluid.drag is True  # on/off keys still take them


def test_booleans_are_not_numbers_in_the_api() -> None:
    with pytest.raises(ScheduleError, match="not booleans"):
        ConstantForce(True, 4)
    with pytest.raises(ScheduleError, match="not booleans"):
        PiecewiseLinearForce([0.0, 1.0], [True, 50.0], 4)
    with pytest.raises(ValueError, match="not booleans"):
        Simulator(default_fish(4), forces=True)
    with pytest.raises(ValueError, match="dt must be"):
        Simulator(default_fish(4), dt=True)


def test_ramp_longer_than_the_run_is_refused() -> None:
    with pytest.raises(ScenarioError, match=r"drive.ramp_s \(1e\+09 s\) is longer than the run"):
        parse_scenario(_with(drive={"ramp_s": 1e9}), "t.toml")


def test_scenario_dt_outside_the_accuracy_region_is_refused_unless_allowed() -> None:
    data = _with(schedule={"force_n": 100.0}, run={"dt_s": 0.0095})
    with pytest.raises(ScenarioError, match=r"run.dt_s: dt = 0.0095 s is too large .* up to dt = 0.008714 s"):
        parse_scenario(data, "t.toml")
    data["run"]["allow_large_dt"] = True
    assert parse_scenario(data, "t.toml").run.allow_large_dt


def test_undefined_metrics_are_not_ok() -> None:
    """A drive of zero amplitude: the fish does not move, speed ~0, Strouhal NaN. On main the
    row said "ok"; now it says "undefined: ..." and names the metrics."""
    scenario = parse_scenario(_with(drive={"amplitude_deg": 0.0}), "t.toml")
    (row,) = run_point(scenario, RunPoint(0, None, None))
    assert row["status"].startswith("undefined: the fish did not swim")
    assert "strouhal" in row["status"] and np.isnan(row["strouhal"])
    (good,) = run_point(parse_scenario(GOOD, "t.toml"), RunPoint(0, None, None))
    assert good["status"] == "ok"


def test_record_refuses_a_large_dt_and_keeps_the_file(tmp_path: Path, capsys) -> None:
    keep = tmp_path / "keep.rrd"
    keep.write_bytes(b"precious")
    assert main(["record", str(keep), "--dt", "0.03", "--duration", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "dt = 0.03 s is too large" in err and "--allow-large-dt" in err and len(err.strip().splitlines()) == 1
    assert keep.read_bytes() == b"precious"


def test_run_summary_counts_undefined_rows(tmp_path: Path, capsys) -> None:
    f = tmp_path / "still.toml"
    f.write_text('name = "still"\n[drive]\namplitude_deg = 0.0\nfrequency_hz = 1.9\n[schedule]\nforce_n = 55.0\n'
                 '[run]\nduration_s = 2.0\n[outputs]\nfigures = false\nparquet = false\n')
    assert main(["run", str(f), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    assert "0 failed, 1 with undefined metrics" in capsys.readouterr().out

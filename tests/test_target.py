"""Equal-speed / equal-thrust root finds (fishsim.experiments.target) and the shipped
scenarios/equal_speed.toml, shortened.

The search is checked on a closed form first (monotone and failing functions), then on the
simulator: the solved run's own measured speed is within the stated 1 % of the target, and an
unreachable target is a failed row saying what was reached and what stopped it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fishsim.cli import main
from fishsim.experiments.sweep import SerialExecutor, run_sweep
from fishsim.experiments.target import TargetUnreachable, solve_amplitude
from fishsim.scenario import ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_root_find_on_a_closed_form_hits_the_target_within_tolerance() -> None:
    calls = []

    def speed(a: float):  # U = 1.2 a^2 (monotone), any start
        calls.append(a)
        return 1.2 * a * a, None

    for start in (0.05, 0.3, 0.7):
        calls.clear()
        res = solve_amplitude(speed, 0.35, start, 0.02, 0.8, rel_tolerance=1e-3)
        assert abs(res.value - 0.35) <= 0.35e-3 and res.runs == len(calls) <= 12
        assert res.amplitude_rad == pytest.approx(math.sqrt(0.35 / 1.2), rel=1e-3)


def test_root_find_stops_below_a_failing_amplitude() -> None:
    def speed(a: float):  # runs fail above 0.5 rad (a module's angle limit)
        if a > 0.5:
            raise RuntimeError("module 1 left its valid angle range")
        return a, None

    assert solve_amplitude(speed, 0.45, 0.3, 0.02, 0.8, 0.01).value == pytest.approx(0.45, rel=0.01)
    with pytest.raises(TargetUnreachable, match=r"within the modules' limits: .* fails \(module 1 left"):
        solve_amplitude(speed, 0.6, 0.3, 0.02, 0.8, 0.01)
    with pytest.raises(TargetUnreachable, match=r"amplitude_min_rad 0.02 rad already gives 0.02"):
        solve_amplitude(speed, 0.01, 0.3, 0.02, 0.8, 0.01)


SHORT = {
    "name": "eq_test", "fish": {"head": "free"}, "drive": {"kind": "angle", "amplitude_deg": 17.2, "ramp_s": 1.0},
    "schedule": {"kind": "constant"}, "run": {"duration_s": 6.0, "dt_s": 0.004, "record_every": 4},
    "target": {"speed_m_s": 0.3}, "sweep": {"frequencies_hz": [1.6], "forces_n": [25.0]},
    "outputs": {"figures": False, "parquet": False},
}


def test_simulated_root_find_reaches_the_speed_and_refuses_the_unreachable(tmp_path) -> None:
    """Measured: 0.30 m/s within 1 % at 1.6 Hz, 25 N (amplitude ~0.15 rad, 3-5 runs); 3 m/s is
    out of reach: the largest amplitude that runs gives about 0.9 m/s and the next fails."""
    rows = run_sweep(parse_scenario(SHORT), tmp_path / "ok", executor=SerialExecutor()).rows
    (row,) = rows
    assert row["status"] == "ok", row["status"]
    assert abs(row["mean_speed_m_s"] - 0.3) <= 0.01 * 0.3
    assert 0.05 < row["amplitude_rad"] < 0.3 and 2 <= row["target_runs"] <= 8
    far = {**SHORT, "target": {"speed_m_s": 3.0, "max_runs": 10}}
    (bad,) = run_sweep(parse_scenario(far), tmp_path / "far", executor=SerialExecutor()).rows
    assert bad["status"].startswith("failed: target speed 3 m/s unreachable"), bad["status"]
    assert math.isnan(bad["amplitude_rad"])


def test_equal_thrust_root_find_on_a_clamped_head(tmp_path) -> None:
    """Tethered in 0.3 m/s at 1.5 Hz, 55 N: 1 N of mean thrust within 1 % (measured: 0.286 rad,
    0.9994 N, 4 runs)."""
    sc = parse_scenario({**SHORT, "fish": {"head": "clamped"}, "fluid": {"current_m_s": [-0.3, 0.0]},
                         "target": {"thrust_n": 1.0}, "sweep": {"frequencies_hz": [1.5], "forces_n": [55.0]}})
    (row,) = run_sweep(sc, tmp_path / "thr", executor=SerialExecutor()).rows
    assert row["status"] == "ok" and abs(row["mean_thrust_n"] - 1.0) <= 0.01
    assert 0.1 < row["amplitude_rad"] < 0.5


def test_target_section_is_validated() -> None:
    with pytest.raises(ScenarioError, match="a clamped head takes target.thrust_n"):
        parse_scenario({**SHORT, "fish": {"head": "clamped"}})
    with pytest.raises(ScenarioError, match="exactly one of speed_m_s"):
        parse_scenario({**SHORT, "target": {"speed_m_s": 0.3, "thrust_n": 1.0}})
    with pytest.raises(ScenarioError, match="drive.kind = 'angle'"):
        parse_scenario({**SHORT, "drive": {"kind": "torque", "amplitude_n_m": 1.0}})


def test_shipped_equal_speed_scenario_shortened(tmp_path) -> None:
    """scenarios/equal_speed.toml with 2 frequencies x 3 forces and 6 s runs: every point
    reaches 0.35 m/s within 1 %, the solved amplitude is reported, the gain file and both
    figures are written; at 1.6 Hz the stiffest body costs most (measured in the full 10 s
    runs: 0.166 J/(kg m) at 10 N vs 0.359 at 100 N)."""
    scenario = load_scenario(ROOT / "scenarios" / "equal_speed.toml")
    assert scenario.target.speed_m_s == 0.35
    text = (ROOT / "scenarios" / "equal_speed.toml").read_text()
    short = tmp_path / "short.toml"
    short.write_text(text.replace("duration_s = 10.0", "duration_s = 6.0")
                     .replace("frequencies_hz = [1.5, 1.7, 1.9, 2.1]", "frequencies_hz = [1.6, 1.9]")
                     .replace("forces_n = { start = 10.0, stop = 100.0, num = 7 }", "forces_n = [10.0, 55.0, 100.0]"))
    out = tmp_path / "out"
    assert main(["run", str(short), "--out", str(out), "--no-rrd", "--workers", "2"]) == 0
    import csv

    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        assert abs(float(r["mean_speed_m_s"]) - 0.35) <= 0.0035
        assert 0.02 <= float(r["amplitude_rad"]) <= 0.8
    cot = {(float(r["frequency_hz"]), float(r["force_n"])): float(r["cost_of_transport_j_kg_m"]) for r in rows}
    assert cot[(1.6, 100.0)] > 1.5 * cot[(1.6, 10.0)]
    gain = json.loads((out / "tuning_gain.json").read_text())
    assert gain["max_gain"] >= 1.0 and len(gain["gain"]) == 2
    assert (out / "equal_speed_cost_and_power.png").stat().st_size > 0
    assert (out / "tuning_gain.png").stat().st_size > 0

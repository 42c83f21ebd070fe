"""Sweeps on the compiled batch engine: a worker task is a batch of grid points, and the
metrics are the ones the one-run-at-a-time path gives (floats to 1e-9; seen: identical)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fishsim.experiments.sweep import SerialExecutor, batch_size, plan_runs, run_point, run_sweep
from fishsim.scenario import load_scenario

pytest.importorskip("numba")

SCENARIO = """
name = "batched"
[drive]
kind = "angle"
amplitude_deg = 17.2
frequency_hz = 1.9
ramp_s = 0.3
[schedule]
kind = "{kind}"
{schedule}
[run]
duration_s = 2.0
dt_s = 0.004
record_every = 2
[sweep]
frequencies_hz = [1.6, 1.8, 2.05]
{forces}
[outputs]
figures = false
"""


@pytest.mark.parametrize("kind", ["constant", "matched"])
def test_batched_sweep_equals_single_runs(tmp_path: Path, kind: str) -> None:
    """run_sweep (batches of points per task) against run_point one by one: the same rows."""
    text = SCENARIO.format(kind=kind, schedule="detuning = 0.955" if kind == "matched" else "",
                           forces="forces_n = [20.0, 60.0, 100.0]" if kind == "constant" else "")
    path = tmp_path / "s.toml"
    path.write_text(text)
    scenario = load_scenario(path)
    result = run_sweep(scenario, tmp_path / "out", executor=SerialExecutor())
    expected = [row for point in plan_runs(scenario) for row in run_point(scenario, point)]
    assert len(result.rows) == len(expected) > 1
    for got, want in zip(result.rows, expected):
        assert got.keys() == want.keys()
        for key, value in want.items():
            if isinstance(value, float) and math.isfinite(value):
                assert math.isclose(got[key], value, rel_tol=1e-9, abs_tol=1e-12), key
            else:
                assert got[key] == value or (isinstance(value, float) and math.isnan(got[key])), key


def test_batch_size_from_runs_and_workers() -> None:
    """Several tasks per worker, at most 8 runs per task, at least 1."""
    assert batch_size(1, 2) == 1
    assert batch_size(25, 2) == 4
    assert batch_size(10_000, 2) == 8
    assert batch_size(3, 16) == 1

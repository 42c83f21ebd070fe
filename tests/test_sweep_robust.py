"""Issue 10 item 3: sweeps that always finish. A bad point is a failed row, corrupt run files are
named and moved aside on resume, a lock keeps a second sweep out, a cut-off CSV line is dropped,
file-system errors and dead workers are one line, and too much work is refused up front."""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import pytest

import fishsim.experiments.sweep as sweep
from fishsim.cli import main
from fishsim.experiments.budget import MAX_TOTAL_STEPS, estimate_work, record_bytes
from fishsim.experiments.runstore import SweepFolderError, folder_lock
from fishsim.experiments.sweep import ProcessExecutor, SerialExecutor, SweepWorkerError, run_sweep
from fishsim.scenario import load_scenario, parse_scenario

SCENARIO = {"name": "tiny", "drive": {"kind": "angle", "amplitude_rad": 0.3},
            "run": {"duration_s": 0.3, "dt_s": 0.004, "record_every": 5},
            "sweep": {"frequencies_hz": [1.7, 2.1], "forces_n": [40.0, 60.0]},
            "outputs": {"figures": False}}


def _scenario(**changes):
    data = json.loads(json.dumps(SCENARIO))
    for section, keys in changes.items():
        data.setdefault(section, {}).update(keys)
    return parse_scenario(data)


def _toml(path: Path) -> Path:
    path.write_text('name = "tiny"\n[drive]\nkind = "angle"\namplitude_rad = 0.3\n'
                    '[run]\nduration_s = 0.3\ndt_s = 0.004\nrecord_every = 5\n'
                    '[sweep]\nfrequencies_hz = [1.7, 2.1]\nforces_n = [40.0, 60.0]\n'
                    '[outputs]\nfigures = false\n')
    return path


def _one_line_error(capsys) -> str:
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if not line.startswith(("compiling the simulation kernel", "compiled in "))]  # a cold numba cache
    assert len(err) == 1 and err[0].startswith("fishsim: error: "), err
    return err[0]


def test_a_bad_point_is_a_failed_row_and_the_sweep_goes_on(tmp_path: Path, monkeypatch) -> None:
    """Run 1 raising a ValueError (as a grid value the fish refuses does) is a failed row with
    the reason; the other three finish (0.3 s runs: too short for metrics, a failed row of
    their own), and --resume then completes (on main the sweep aborted
    and every resume failed the same way)."""
    real = sweep.simulate_point

    def flaky(scenario, point):
        if point.index == 1:
            raise ValueError("internal force 1e+06 N is outside the fish's actuator range [10, 100] N")
        return real(scenario, point)

    monkeypatch.setattr(sweep, "simulate_point", flaky)
    scenario, out = _scenario(), tmp_path / "out"
    result = run_sweep(scenario, out, executor=SerialExecutor())
    status = {r["run"]: r["status"] for r in result.rows}
    assert sorted(status) == [0, 1, 2, 3] and all("actuator range" not in status[i] for i in (0, 2, 3))
    assert status[1] == "failed: internal force 1e+06 N is outside the fish's actuator range [10, 100] N"
    again = run_sweep(scenario, out, executor=SerialExecutor(), resume=True)
    assert (again.n_ran, again.n_skipped) == (0, 4) and again.rows == result.rows


def test_corrupt_run_files_are_named_moved_aside_and_run_again(tmp_path: Path) -> None:
    """A truncated run file, ``{}`` and a stray run_abc.json: each named, moved to runs/corrupt/
    (kept, not deleted), the two runs done again; the table equals the uninterrupted one."""
    scenario, out = _scenario(), tmp_path / "out"
    first = run_sweep(scenario, out, executor=SerialExecutor())
    table = (out / "metrics.csv").read_bytes()
    runs = out / "runs"
    text = (runs / "run_00000.json").read_text()
    (runs / "run_00000.json").write_text(text[: len(text) // 2])
    (runs / "run_00002.json").write_text("{}")
    (runs / "run_abc.json").write_text("[]")
    notes: list[str] = []
    result = run_sweep(scenario, out, executor=SerialExecutor(), resume=True, notify=notes.append)
    assert (result.n_ran, result.n_skipped) == (2, 2)
    assert len(notes) == 3 and list(result.moved_aside) == notes
    assert any("run_00000.json: not valid JSON" in n and "run again" in n for n in notes)
    assert any("run_00002.json: not a run record" in n for n in notes)
    assert any("run_abc.json: its name is not run_NNNNN.json" in n for n in notes)
    assert sorted(p.name for p in (runs / "corrupt").iterdir()) == ["run_00000.json", "run_00002.json", "run_abc.json"]
    assert (out / "metrics.csv").read_bytes() == table and result.rows == first.rows


def test_a_cut_off_partial_csv_line_is_dropped_on_resume(tmp_path: Path) -> None:
    """A kill in the middle of a row leaves a partial last line; on resume metrics_partial.csv
    is rebuilt from the run files: every row whole, none glued to the next (main glued them)."""
    scenario, out = _scenario(), tmp_path / "out"
    run_sweep(scenario, out, executor=SerialExecutor())
    partial = out / "metrics_partial.csv"
    lines = partial.read_text().splitlines(keepends=True)
    (out / "runs" / "run_00003.json").unlink()  # the run being written when the kill came
    partial.write_text("".join(lines[:-1]) + lines[-1][:25])
    run_sweep(scenario, out, executor=SerialExecutor(), resume=True)
    rows = list(csv.reader(partial.open()))
    assert len(rows) == 5 and len({len(r) for r in rows}) == 1
    assert sorted(int(r[0]) for r in rows[1:]) == [0, 1, 2, 3]


def test_a_second_sweep_on_a_locked_folder_is_refused(tmp_path: Path, capsys) -> None:
    """Two sweeps at once on one folder: the second is refused with one line naming the
    folder (on main two --resume duplicated rows)."""
    scenario, out = _scenario(), tmp_path / "out"
    with folder_lock(out):
        with pytest.raises(SweepFolderError, match="is being written by another sweep"):
            run_sweep(scenario, out, executor=SerialExecutor())
        assert main(["run", str(_toml(tmp_path / "s.toml")), "--out", str(out), "--workers", "1", "--no-rrd"]) == 1
        assert str(out) in _one_line_error(capsys)
    run_sweep(scenario, out, executor=SerialExecutor())  # released: the folder is usable again


def test_a_killed_worker_is_one_error_and_resume_completes(tmp_path: Path) -> None:
    """A worker that dies (os._exit in the pool: a real BrokenProcessPool) after one run ends the
    sweep with SweepWorkerError naming the folder; the finished run is kept and --resume does
    the rest."""

    class DiesAfterOne(ProcessExecutor):
        def map_unordered(self, function, items):
            items = list(items)
            yield from super().map_unordered(function, items[:1])
            for _ in super().map_unordered(os._exit, [1]):
                pass

    scenario, out = _scenario(), tmp_path / "out"
    with pytest.raises(SweepWorkerError, match=f"died .* in {out}.*the 1 of 4 runs .* --resume"):
        run_sweep(scenario, out, executor=DiesAfterOne(1))
    result = run_sweep(scenario, out, executor=SerialExecutor(), resume=True)
    assert (result.n_ran, result.n_skipped) == (3, 1)


def test_file_system_errors_are_one_line_naming_the_path(tmp_path: Path, capsys, monkeypatch) -> None:
    """--out FILE/sub (NotADirectoryError), a folder that cannot be created (/proc), and a full
    disk while writing a run file (OSError 28): exit 1, one line with the path."""
    scenario_file = _toml(tmp_path / "s.toml")
    a_file = tmp_path / "afile"
    a_file.write_text("x")
    assert main(["run", str(scenario_file), "--out", str(a_file / "sub"), "--no-rrd"]) == 1
    line = _one_line_error(capsys)
    assert str(a_file / "sub") in line and "Not a directory" in line
    assert main(["run", str(scenario_file), "--out", "/proc/fishsim_cannot_exist", "--no-rrd"]) == 1
    assert "/proc/fishsim_cannot_exist" in _one_line_error(capsys)

    import fishsim.atomic as atomic

    def full(tmp, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(atomic, "commit", full)
    out = tmp_path / "full"
    assert main(["run", str(scenario_file), "--out", str(out), "--workers", "1", "--no-rrd"]) == 1
    line = _one_line_error(capsys)
    assert "No space left on device" in line and str(out) in line


def test_too_much_work_is_refused_before_anything_runs(tmp_path: Path, capsys) -> None:
    """dt_s = 1e-300, duration_s = 1e5 and a 10^6-run grid: refused in well under a second with
    one line naming the limit and --yes, nothing written (on main they ran for hours)."""
    texts = {
        "dt": 'name = "w"\n[drive]\nkind = "angle"\namplitude_rad = 0.3\nfrequency_hz = 1.9\n[schedule]\nforce_n = 55.0\n[run]\nduration_s = 8.0\n'
              'dt_s = 1e-300\n',
        "duration": 'name = "w"\n[drive]\nkind = "angle"\namplitude_rad = 0.3\nfrequency_hz = 1.9\n[schedule]\nforce_n = 55.0\n[run]\n'
                    'duration_s = 1e5\ndt_s = 0.004\n',
        "grid": 'name = "w"\n[drive]\nkind = "angle"\namplitude_rad = 0.3\n[run]\nduration_s = 8.0\ndt_s = 0.004\n'
                '[sweep]\nfrequencies_hz = { start = 1.5, stop = 2.2, num = 1000 }\n'
                'forces_n = { start = 10.0, stop = 100.0, num = 1000 }\n',
    }
    for name, text in texts.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        out = tmp_path / f"out_{name}"
        started = time.perf_counter()
        code = main(["run", str(path), "--out", str(out)])
        elapsed = time.perf_counter() - started
        line = _one_line_error(capsys)
        assert code == 1 and "too much work" in line and "--yes" in line, (name, line)
        assert elapsed < 5.0 and not out.exists(), name


def test_work_estimate_counts_steps_and_the_bytes_a_run_records(tmp_path: Path) -> None:
    """The estimate of one record's bytes equals the nbytes of a real Trajectory's arrays, per
    record (independent: measured on a run); the shipped sweeps are within the limits."""
    import numpy as np

    from fishsim.body import build_model, default_fish
    from fishsim.sim import Simulator

    fm = build_model(default_fish(3))
    traj = Simulator(fm, forces=55.0, dt=4e-3).run(0.1, record_every=1)
    measured = sum(getattr(traj, name).nbytes for name in sweep.dataclasses.asdict(traj)
                   if isinstance(getattr(traj, name), np.ndarray) and name != "preload_first_loss")
    assert record_bytes(fm.model.nq, fm.model.nv, 3, fm.spec.n_bodies) * len(traj) == measured
    work = estimate_work(_scenario())
    assert (work.runs, work.steps_per_run, work.total_steps) == (4, 75, 300)
    assert work.problems() == []
    shipped = Path(__file__).resolve().parent.parent / "scenarios"
    for name in ("resonance_sweep.toml", "matched_vs_fixed.toml", "tethered_thrust.toml"):
        assert estimate_work(load_scenario(shipped / name)).total_steps < MAX_TOTAL_STEPS / 100

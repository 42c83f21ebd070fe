"""Issue 10 items 2 (names inside the results folder, lost preload counted) and 3 (scenario
files: regular files with a size limit; hostile content is one line, never a traceback)."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from fishsim.cli import main
from fishsim.scenario import MAX_SCENARIO_BYTES, ScenarioError, load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _one_line_error(capsys) -> str:
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if not line.startswith(("compiling the simulation kernel", "compiled in "))]  # a cold numba cache
    assert len(err) == 1 and err[0].startswith("fishsim: error: "), err
    return err[0]


def test_only_regular_files_of_bounded_size_are_read(tmp_path: Path, capsys) -> None:
    """A FIFO with no writer and /dev/zero are refused at once (on main both hung); a file over
    MAX_SCENARIO_BYTES is refused without reading it; a folder is refused."""
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    result: list[int] = []
    worker = threading.Thread(target=lambda: result.append(main(["run", str(fifo)])), daemon=True)
    worker.start()
    worker.join(timeout=10)
    assert result == [1], "reading a FIFO hung or did not fail"
    assert "not a regular file" in _one_line_error(capsys)
    for path in ("/dev/zero", str(tmp_path)):
        with pytest.raises(ScenarioError, match="not a regular file"):
            load_scenario(path)
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * MAX_SCENARIO_BYTES + b"\n")
    with pytest.raises(ScenarioError, match="larger than"):
        load_scenario(big)


@pytest.mark.parametrize("text, expected", [
    ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    ("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n", "nested too deeply"),
], ids=["arrays", "tables"])
def test_deeply_nested_toml_is_one_line(tmp_path: Path, capsys, text: str, expected: str) -> None:
    path = tmp_path / "deep.toml"
    path.write_text(text)
    assert main(["run", str(path)]) == 1
    assert expected in _one_line_error(capsys)


@pytest.mark.parametrize("change, expected", [
    (("l0_mm = 288.0", "l0_mm = 1e-300"), "l_0 = 1e-303 m is outside"),
    (("ra_max_mm = 100.0", "ra_max_mm = 1e300"), "r_a_max = 1e+297 m is outside"),
    (("rb_max_mm = 130.0", "rb_max_mm = 1e300"), "r_b_max = 1e+297 m is outside"),
], ids=["l0", "ra", "rb"])
def test_absurd_module_lengths_are_one_line(tmp_path: Path, capsys, change, expected: str) -> None:
    """l0_mm = 1e-300 (main: ZeroDivisionError) and radii 1e300 (main: OverflowError)."""
    path = tmp_path / "m.toml"
    path.write_text((SCENARIOS / "paper_module.toml").read_text().replace(*change))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 1
    assert expected in _one_line_error(capsys)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["..", ".", ".hidden"])
def test_a_scenario_name_stays_inside_the_results_folder(tmp_path: Path, capsys, name: str) -> None:
    """name = ".." wrote the results into the current folder on main."""
    path = tmp_path / "s.toml"
    path.write_text(f'name = "{name}"\n[drive]\nkind = "angle"\namplitude_rad = 0.3\nfrequency_hz = 1.9\n'
                    '[schedule]\nforce_n = 55.0\n')
    assert main(["run", str(path)]) == 1
    assert "name" in _one_line_error(capsys)


def test_runs_with_lost_preload_are_counted_in_the_summary(tmp_path: Path, capsys) -> None:
    """10 N on every leg at 1.55 Hz loses a leg's preload (a status "ok" run): the summary line
    says how many runs did (main said nothing)."""
    path = tmp_path / "s.toml"
    path.write_text('name = "lost"\n[drive]\nkind = "angle"\namplitude_rad = 0.3\nramp_s = 0.5\n'
                    '[run]\nduration_s = 3.0\ndt_s = 0.004\nrecord_every = 5\n'
                    '[sweep]\nfrequencies_hz = [1.55]\nforces_n = [10.0, 55.0]\n[outputs]\nfigures = false\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--workers", "1", "--no-rrd"]) == 0
    summary = [line for line in capsys.readouterr().out.splitlines() if line.startswith("2 rows")]
    assert summary == [f"2 rows (2 runs ran, 0 resumed, 0 failed, 1 with lost preload) -> {tmp_path / 'o' / 'metrics.csv'}"]

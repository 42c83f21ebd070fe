"""``fishsim stiffness``, ``design`` and ``figures`` through the console entry point ``fishsim.cli.main``."""

import json

import numpy as np
import pytest
from matplotlib.image import imread

from fishsim.cli import main

CHECK = ["stiffness", "--ra", "50", "--rb", "50", "--l0", "288", "--lc", "144",
         "--leg-stiffness", "4.1", "--force", "60", "--units", "mm"]


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_stiffness_check_value_json(capsys):
    """DESIGN.md check value: K_a = 8.64, K_p = 20.5 N m/rad (exact arithmetic: 1e-12)."""
    rc, out, err = run(capsys, *CHECK, "--json")
    assert rc == 0 and err == ""
    data = json.loads(out)
    assert data["K_active"] == pytest.approx(8.64, rel=1e-12)
    assert data["K_passive"] == pytest.approx(20.5, rel=1e-12)
    assert data["K_total"] == pytest.approx(29.14, rel=1e-12)
    assert data["preload_lost"] is False
    assert data["leg_forces"] == pytest.approx([60.0, 60.0])
    assert data["torque"] == pytest.approx(0.0, abs=1e-12)
    assert 0 < data["angle_limit"] < np.pi / 2
    assert data["geometry"]["r_a"] == pytest.approx(0.05)  # SI


def test_stiffness_units_m_gives_same_numbers(capsys):
    """--units m with N/m: identical SI output to the mm call (1e-12)."""
    _, mm_out, _ = run(capsys, *CHECK, "--json")
    rc, m_out, _ = run(capsys, "stiffness", "--ra", "0.05", "--rb", "0.05", "--l0", "0.288", "--lc", "0.144",
                       "--leg-stiffness", "4100", "--force", "60", "--units", "m", "--json")
    assert rc == 0
    a, b = json.loads(mm_out), json.loads(m_out)
    for key in ("K_active", "K_passive", "K_total", "angle_limit"):
        assert b[key] == pytest.approx(a[key], rel=1e-12)


def test_stiffness_off_centre_and_preload_lost(capsys):
    """At q != 0 the JSON matches the library; a small force with a big turn loses preload."""
    from fishsim.raprpm import paper_check_module

    rc, out, _ = run(capsys, *CHECK, "--q", "0.3", "--force", "5", "--force2", "7", "--json")
    assert rc == 0
    data = json.loads(out)
    g = paper_check_module()
    k = g.stiffness(0.3, 5.0, 7.0)
    assert data["K_active"] == pytest.approx(float(k.active), rel=1e-12)
    assert data["commanded_forces"] == [5.0, 7.0]
    assert data["preload_lost"] is bool(g.leg_forces(0.3, 5.0, 7.0).preload_lost.any()) is True


def test_stiffness_table(capsys):
    rc, out, _ = run(capsys, *CHECK)
    assert rc == 0
    assert "K_active" in out and "8.64 N·m/rad" in out and "20.5 N·m/rad" in out and "mm" in out


@pytest.mark.parametrize(
    "argv,match",
    [
        (CHECK + ["--bogus"], "no such option"),
        (CHECK[:-2] + ["--units", "inch"], "--units"),
        (["stiffness", "--ra", "50"], "missing option"),
        ([a if a != "60" else "abc" for a in CHECK], "--force"),
        ([a if a != "144" else "400" for a in CHECK], "L_c must lie in"),
        (["stiffness", "--ra", "-5"] + CHECK[3:], "r_a must be > 0"),
        (CHECK + ["--q", "2.0"], "outside the module's valid range"),
        (CHECK + ["--q", "nan"], "finite"),
        (["design", "--mu", "0"], "mu must be"),
        (["design", "--mu", "0.1", "--reading", "wobbly"], "--reading"),
        (["design", "--mu", "0.1", "--r-min", "1"], "too small"),
        (["design", "--mu", "0.01"], "infeasible"),
    ],
)
def test_bad_input_is_one_line(capsys, argv, match):
    """Bad flags and geometry: exactly one stderr line 'fishsim: error: ...', non-zero exit, no traceback."""
    rc, out, err = run(capsys, *argv)
    assert rc != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fishsim: error: ")
    assert match.lower() in lines[0].lower()
    assert "Traceback" not in err


def test_design_json(capsys):
    """--json: SI keys, success, constraint held, uniqueness report."""
    rc, out, err = run(capsys, "design", "--mu", "0.2", "--json")
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert d["success"] is True
    for key in ("ra", "rb", "Lc", "Ka_over_Kp", "dKa_over_Ka0", "uniqueness", "reading", "message"):
        assert key in d
    assert d["reading"] == "rebalanced"
    assert 0.01 < d["ra"] < 0.1 and 0.01 < d["rb"] < 0.13 and 0 < d["Lc"] < 0.288  # metres
    assert d["dKa_over_Ka0"] <= 0.2 * (1 + 1e-6)
    assert d["uniqueness"]["unique"] is True and d["uniqueness"]["n_converged"] == 16
    assert d["uniqueness"]["ridge_relative_spread"] > 0


def test_design_mm_flags_and_table(capsys):
    """Explicit paper flags in mm give the defaults' answer to 1e-6 m (SLSQP stops within
    ~1e-7 m along the flat ridge, and 288 * 1e-3 differs from 0.288 in the last bit); table in mm."""
    rc, out, _ = run(capsys, "design", "--mu", "0.2", "--l0", "288", "--ra-max", "100", "--rb-max", "130",
                     "--leg-stiffness", "4.1", "--force", "60", "--units", "mm", "--json")
    _, default_out, _ = run(capsys, "design", "--mu", "0.2", "--json")
    assert rc == 0
    assert json.loads(out)["ra"] == pytest.approx(json.loads(default_out)["ra"], abs=1e-6)
    rc, table, _ = run(capsys, "design", "--mu", "0.2")
    assert rc == 0 and "r_a = 43.51 mm" in table and "r_b = 43.51 mm" in table


def test_design_infeasible_json_exit_1(capsys):
    """Documented rule: infeasible exits 1 in both modes; --json still prints success false."""
    rc, out, err = run(capsys, "design", "--mu", "0.01", "--json")
    assert rc == 1 and err == ""
    d = json.loads(out)
    assert d["success"] is False and "infeasible" in d["message"]


def test_figures_command_writes_seven_pngs(capsys, tmp_path):
    """Seven non-trivial PNGs: valid signature, > 10 kB, decodable, not a blank canvas."""
    out_dir = tmp_path / "figs"
    rc, out, err = run(capsys, "figures", "--out", str(out_dir))
    assert rc == 0 and err == ""
    paths = out.strip().splitlines()
    assert len(paths) == 7 and len(set(paths)) == 7
    for p in paths:
        data = open(p, "rb").read()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 10_000
        img = imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 400
        assert img[..., :3].std() > 0.05


def test_help_on_every_command(capsys):
    for cmd in ("stiffness", "design", "figures"):
        rc, out, _ = run(capsys, cmd, "--help")
        assert rc == 0 and "--help" in out
    rc, out, _ = run(capsys, "--help")
    assert rc == 0 and all(c in out for c in ("stiffness", "design", "figures"))

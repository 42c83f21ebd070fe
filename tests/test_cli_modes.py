"""``fishsim modes``: the CLI reports exactly fishsim.modes' frequencies and bands."""

import json
from pathlib import Path

import numpy as np
import pytest

from fishsim.body import default_fish
from fishsim.cli import main
from fishsim.modes import tunable_band, wet_modes

ROOT = Path(__file__).resolve().parents[1]


def test_json_equals_library(capsys):
    assert main(["modes", "--modules", "3", "--force", "40", "--count", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    fish = default_fish(3)
    assert out["n_modules"] == 3 and out["force_range_n"] == list(fish.force_range)
    assert [(c["head"], c["drive"]) for c in out["conditions"]] == [
        ("clamped", "held"), ("clamped", "free"), ("free", "held"), ("free", "free")]
    for c in out["conditions"]:
        band = tunable_band(fish, head=c["head"], drive=c["drive"])
        assert c["band_hz"] == [band.low, band.high]
        modes = wet_modes(fish, 40.0, head=c["head"], drive=c["drive"])
        np.testing.assert_array_equal(c["modes"][0]["frequencies_hz"], modes.frequencies[:2])
        assert c["modes"][0]["rigid_body_modes"] == modes.n_rigid


def test_scenario_fish_and_errors(capsys):
    """A scenario's fish is used; a force outside the range and a module scenario are one-line errors."""
    assert main(["modes", str(ROOT / "scenarios" / "resonance_sweep.toml")]) == 0
    assert "first-mode band 1.482-2.212 Hz" in capsys.readouterr().out
    for argv, match in ((["modes", "--force", "500"], "500 N is outside the fish's actuator range [10, 100] N"),
                        (["modes", str(ROOT / "scenarios" / "paper_module.toml")], "kind = 'module' has no fish")):
        assert main(argv) != 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and match in err[0]

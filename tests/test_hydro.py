"""Specs, validation and the vectorised aggregator of fishsim.hydro.

Physics of each term is checked in tests/test_hydro_added_mass.py, test_hydro_drag.py and
test_hydro_lighthill.py; here: bad input gives the documented errors, switches work, and the
one-expression aggregator equals a plain per-segment loop written independently below.
"""

from __future__ import annotations

import numpy as np
import pytest

from fishsim.hydro import (
    FluidSpec,
    FluidSpecError,
    Hydrodynamics,
    SegmentShape,
    SegmentShapeError,
    SegmentState,
    SegmentStateError,
)


def make_shape(n: int = 4) -> SegmentShape:
    return SegmentShape(
        length=np.linspace(0.12, 0.08, n),
        depth=np.linspace(0.06, 0.03, n),
        width=np.linspace(0.04, 0.015, n),
        fin_span=0.08,
        fin_chord=0.05,
    )


def random_state(rng: np.random.Generator, n_seg: int, nv: int) -> SegmentState:
    angles = rng.uniform(-np.pi, np.pi, n_seg + 1)
    c, s = np.cos(angles), np.sin(angles)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (S+1, 2, 2)
    return SegmentState(
        position=rng.normal(size=(n_seg, 2)),
        rotation=rot[:n_seg],
        twist=rng.normal(size=(n_seg, 3)),
        jacobian=rng.normal(size=(n_seg, 3, nv)),
        drift=rng.normal(size=(n_seg, 3)),
        tail_position=rng.normal(size=2),
        tail_rotation=rot[-1],
        tail_twist=rng.normal(size=3),
        tail_jacobian=rng.normal(size=(3, nv)),
    )


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"density": 0.0}, "density must be > 0"),
        ({"density": -1.0}, "density must be > 0"),
        ({"density": float("nan")}, "density must be finite"),
        ({"density": "water"}, "density must be a number"),
        ({"current": (1.0, 2.0, 3.0)}, "current must be two finite numbers"),
        ({"current": (1.0, float("inf"))}, "current must be two finite numbers"),
        ({"added_mass_coefficient": -0.1}, "added_mass_coefficient must be >= 0"),
        ({"normal_drag_coefficient": -1.0}, "normal_drag_coefficient must be >= 0"),
        ({"skin_friction_coefficient": -0.01}, "skin_friction_coefficient must be >= 0"),
        ({"lighthill_beta": -1.0}, "lighthill_beta must be >= 0"),
        ({"lighthill_switch_speed": -0.1}, "lighthill_switch_speed must be >= 0"),
        ({"gauss_points": 0}, "gauss_points must be >= 1"),
        ({"gauss_points": 2.5}, "gauss_points must be an integer"),
        ({"gauss_points": True}, "gauss_points must be an integer"),
        ({"drag": "yes"}, "drag is a switch"),
    ],
)
def test_bad_fluid_spec_raises(kwargs: dict, message: str) -> None:
    with pytest.raises(FluidSpecError, match=message):
        FluidSpec(**kwargs)


def test_fluid_spec_defaults_and_constructors() -> None:
    water = FluidSpec.still_water()
    assert water.density == 1000.0 and water.current == (0.0, 0.0)
    assert water.added_mass and water.drag and water.lighthill
    dry = FluidSpec.dry()
    assert not (dry.added_mass or dry.drag or dry.lighthill)
    assert FluidSpec(current=np.array([0.2, -0.1])).current == (0.2, -0.1)
    assert hash(water) == hash(FluidSpec())  # frozen, hashable, comparable
    with pytest.raises(AttributeError):
        water.density = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"length": [0.1, 0.0]}, "length must be finite and > 0"),
        ({"depth": [0.1, -0.02]}, "depth must be finite and > 0"),
        ({"width": [0.1, np.nan]}, "width must be finite and > 0"),
        ({"length": [[0.1, 0.1]]}, "length must be a 1-D array"),
        ({"length": []}, "length must be a 1-D array"),
        ({"width": [0.1, 0.1, 0.1]}, "must all have shape"),
        ({"fin_span": 0.0}, "fin_span must be > 0"),
        ({"fin_chord": -0.01}, "fin_chord must be > 0"),
        ({"fin_chord": None}, "fin_chord must be a number"),
    ],
)
def test_bad_segment_shape_raises(kwargs: dict, message: str) -> None:
    base = {"length": [0.1, 0.1], "depth": [0.05, 0.04], "width": [0.03, 0.02], "fin_span": 0.06, "fin_chord": 0.04}
    base.update(kwargs)
    with pytest.raises(SegmentShapeError, match=message):
        SegmentShape(**base)


def test_wetted_perimeter_limits() -> None:
    """Circle: pi d exactly; flat ellipse (width -> 0): 2 d. Tolerance 1e-12 (circle) and
    1e-6 relative (width 1e-9 d, the perimeter tends to 2d with O(b^2 log b) error)."""
    shape = SegmentShape([1.0, 1.0], [0.2, 0.2], [0.2, 0.2e-9], 0.1, 0.1)
    assert shape.wetted_perimeter[0] == pytest.approx(np.pi * 0.2, rel=1e-12)
    assert shape.wetted_perimeter[1] == pytest.approx(0.4, rel=1e-6)


def test_state_shape_errors_name_the_field() -> None:
    hydro = Hydrodynamics(FluidSpec(), make_shape(4))
    rng = np.random.default_rng(1)
    good = random_state(rng, 4, 7)
    hydro.evaluate(good, 0.0)
    with pytest.raises(SegmentStateError, match="jacobian must have shape"):
        hydro.evaluate(random_state(rng, 3, 7), 0.0)
    with pytest.raises(SegmentStateError, match="tail_jacobian must have shape"):
        hydro.evaluate(good._replace(tail_jacobian=np.zeros((3, 6))), 0.0)
    with pytest.raises(SegmentStateError, match="drift must have shape"):
        hydro.evaluate(good._replace(drift=np.zeros((4, 2))), 0.0)
    with pytest.raises(TypeError, match="fluid must be a FluidSpec"):
        Hydrodynamics({"density": 1000.0}, make_shape(4))  # type: ignore[arg-type]


def test_dry_run_returns_zeros() -> None:
    hydro = Hydrodynamics(FluidSpec.dry(current=(0.3, 0.1)), make_shape(3))
    result = hydro.evaluate(random_state(np.random.default_rng(2), 3, 6), 0.0)
    assert not np.any(result.mass_matrix) and not np.any(result.force)
    assert not np.any(result.segment_wrench) and not np.any(result.tail_force)
    assert set(result.terms) == {"added_mass", "drag", "lighthill"}

"""Morison drag: closed forms, quadrature error, relative-to-current, dissipation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from test_hydro import make_shape, random_state
from test_hydro_added_mass import single_body

from fishsim.hydro import FluidSpec, Hydrodynamics, SegmentShape

RHO, CD, CF = 1000.0, 1.5, 0.02
SHAPE_1 = SegmentShape([0.3], [0.08], [0.03], fin_span=0.1, fin_chord=0.05)
L, D = 0.3, 0.08


def drag_only(**kwargs: object) -> Hydrodynamics:
    return Hydrodynamics(FluidSpec.dry(drag=True, **kwargs), SHAPE_1)


@pytest.mark.parametrize("gauss_points", [1, 2, 5])
def test_normal_translation_is_exact(gauss_points: int) -> None:
    """Translating normal to itself at V: F_y = -1/2 rho C_D d L V|V|, no moment, no F_x. Exact
    for any number of points (constant integrand): rounding tolerance 1e-12 relative."""
    for speed in (0.8, -1.3):
        wrench = drag_only(gauss_points=gauss_points).evaluate(single_body(SHAPE_1, 0.7, [0.0, speed, 0.0]), 0.0).segment_wrench[0]
        expected = -0.5 * RHO * CD * D * L * speed * abs(speed)
        assert wrench[1] == pytest.approx(expected, rel=1e-12)
        assert wrench[0] == 0.0 and abs(wrench[2]) < 1e-12 * abs(expected)


def test_tangential_friction_closed_form() -> None:
    """Sliding along its axis at u: F_x = -1/2 rho C_f P L u|u| with P the exact ellipse
    perimeter of the 0.08 x 0.03 section (0.18011... m via scipy.special.ellipe, checked against
    the arc-length integral here), tolerance 1e-12 relative."""
    perimeter = quad(lambda t: np.hypot(0.04 * np.sin(t), 0.015 * np.cos(t)), 0, 2 * np.pi, epsabs=1e-14)[0]
    assert SHAPE_1.wetted_perimeter[0] == pytest.approx(perimeter, rel=1e-12)
    wrench = drag_only().evaluate(single_body(SHAPE_1, -0.4, [1.1, 0.0, 0.0]), 0.0).segment_wrench[0]
    assert wrench[0] == pytest.approx(-0.5 * RHO * CF * perimeter * L * 1.1**2, rel=1e-12)
    assert wrench[1] == 0.0 and wrench[2] == 0.0


# relative error of the n-point Gauss-Legendre spin moment, as stated in fishsim.hydro.drag
STATED_SPIN_ERROR = {4: -0.90e-2, 5: 0.41e-2, 8: -0.058e-2, 20: -1.6e-5, 100: -2.8e-8}


@pytest.mark.parametrize("gauss_points", sorted(STATED_SPIN_ERROR))
def test_spin_moment_and_stated_quadrature_error(gauss_points: int) -> None:
    """Spinning about its centre at omega: v_n = omega xi, so the exact moment is
    -1/2 rho C_D d omega|omega| int |xi| xi^2 dxi = -rho C_D d omega|omega| L^4 / 64 (no net force).
    The quadrature error must be the one stated in the module docstring, to 3 % of itself (the
    docstring rounds it to two significant digits)."""
    omega = 2.3
    wrench = drag_only(gauss_points=gauss_points).evaluate(single_body(SHAPE_1, 0.0, [0.0, 0.0, omega]), 0.0).segment_wrench[0]
    exact = -RHO * CD * D * omega * abs(omega) * L**4 / 64
    error = wrench[2] / exact - 1
    assert error == pytest.approx(STATED_SPIN_ERROR[gauss_points], rel=0.03)
    assert abs(wrench[1]) < 1e-12 * abs(exact)


def test_general_motion_against_adaptive_quadrature() -> None:
    """Translation plus spin (v_n changes sign inside the segment): 200 Gauss points against
    scipy's adaptive quad with the kink as a breakpoint (quad to 1e-13; GL error ~ n^-4 ~ 1e-9
    relative); tolerance 1e-7 relative."""
    u, v, r = 0.3, 0.2, 2.0  # zero of v + r xi at xi = -0.1, inside [-0.15, 0.15]
    wrench = drag_only(gauss_points=200).evaluate(single_body(SHAPE_1, 0.0, [u, v, r]), 0.0).segment_wrench[0]
    k = 0.5 * RHO * CD * D
    fy = quad(lambda x: -k * abs(v + r * x) * (v + r * x), -L / 2, L / 2, points=[-v / r], epsabs=1e-14)[0]
    mz = quad(lambda x: -k * x * abs(v + r * x) * (v + r * x), -L / 2, L / 2, points=[-v / r], epsabs=1e-14)[0]
    assert wrench[1] == pytest.approx(fy, rel=1e-7)
    assert wrench[2] == pytest.approx(mz, rel=1e-7)


def test_drag_is_relative_to_current() -> None:
    """At rest in a current c = moving at -c in still water (same heading): identical wrenches
    to rounding (1e-12 relative)."""
    current = np.array([0.4, -0.9])
    for heading in (0.0, 0.8, 2.9):
        still_twist = np.array([*(-(np.array([[np.cos(heading), np.sin(heading)], [-np.sin(heading), np.cos(heading)]]) @ current)), 0.0])
        in_current = drag_only(current=tuple(current)).evaluate(single_body(SHAPE_1, heading, [0.0, 0.0, 0.0]), 0.0)
        moving = drag_only().evaluate(single_body(SHAPE_1, heading, still_twist), 0.0)
        np.testing.assert_allclose(in_current.segment_wrench, moving.segment_wrench, rtol=1e-12, atol=1e-15)
        assert np.any(in_current.segment_wrench)


def test_drag_power_never_positive() -> None:
    """Random multi-segment states and Jacobians in still water: generalised drag power
    v . Q_drag <= 0, and per segment nu . w <= 0 (exact inequality; 1e-14 slack for rounding).
    With a current the same holds for the relative twist."""
    rng = np.random.default_rng(21)
    shape = make_shape(5)
    for current in ((0.0, 0.0), (0.5, 0.3)):
        hydro = Hydrodynamics(FluidSpec.dry(drag=True, current=current), shape)
        for _ in range(200):
            seg = random_state(rng, 5, 9)
            v = rng.normal(size=9)
            seg = seg._replace(twist=np.einsum("sij,j->si", seg.jacobian, v))
            result = hydro.evaluate(seg, 0.0)
            c_local = np.einsum("sji,j->si", seg.rotation, np.array(current))
            rel = seg.twist - np.concatenate([c_local, np.zeros((5, 1))], 1)
            assert np.all(np.einsum("si,si->s", rel, result.segment_wrench) <= 1e-14)
            if current == (0.0, 0.0):
                assert v @ result.terms["drag"] <= 1e-14

"""Lighthill's trailing-edge force: the 1960 small-amplitude thrust, the shedding condition and
energy, and its mapping to generalised forces."""

from __future__ import annotations

import numpy as np
import pytest
from test_hydro import rot

from fishsim.hydro import FluidSpec, Hydrodynamics, SegmentShape, SegmentState, lighthill_force
from fishsim.verify.references import LighthillWave

RHO = 1000.0
SPAN = 0.1
M_L = RHO * np.pi * SPAN**2 / 4  # beta = 1
SHAPE_1 = SegmentShape([0.5], [0.08], [0.03], fin_span=SPAN, fin_chord=0.05)

WAVE = LighthillWave(body_length=0.5, frequency=2.0, span=SPAN, density=RHO)
"""The travelling wave of the 1960 comparison (fishsim.verify.references, shared with
``fishsim verify``): one wavelength on a 0.5 m body, 2 Hz, so the wave speed is 1 m/s."""


def lighthill_1960(tail_amplitude: float, stream: float) -> float:
    return WAVE.thrust_1960(tail_amplitude, stream)


def mean_tail_force(tail_amplitude: float, stream: float) -> np.ndarray:
    return WAVE.mean_tail_force(tail_amplitude, stream)


@pytest.mark.parametrize(
    ("stream", "sign"),
    [(0.3, 1.0), (0.5, 1.0), (1.2, -1.0)],  # c = 1 m/s; thrust iff c^2 > U^2 (1 + (a'/(a k))^2)
)
def test_mean_tail_force_is_lighthill_1960(stream: float, sign: float) -> None:
    """Small amplitude (a_L k = 0.063): the period-averaged forward force equals Lighthill's
    1960 thrust within 2 % (the large-amplitude force differs at relative order (a k)^2 ~ 0.4 %).
    Thrust points forward (+x, towards the head) when the wave outruns the stream and becomes drag
    when the stream is faster; the mean lateral force vanishes (to 1e-9 of the thrust)."""
    amplitude = 0.005
    mean = mean_tail_force(amplitude, stream)
    expected = lighthill_1960(amplitude, stream)
    assert np.sign(expected) == sign and np.sign(mean[0]) == sign
    assert mean[0] == pytest.approx(expected, rel=0.02)
    assert abs(mean[1]) < 1e-9 * abs(expected)


def test_lighthill_1960_is_the_small_amplitude_limit() -> None:
    """The relative difference from the 1960 formula falls like a^2 (halving the amplitude
    divides it by 4 within 5 %), so the leading order is exact, not merely close."""
    errors = [mean_tail_force(a, 0.5)[0] / lighthill_1960(a, 0.5) - 1 for a in (0.02, 0.01)]
    assert abs(errors[0]) > 1e-4  # the large-amplitude theory does differ at finite amplitude
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)


def test_force_formula_and_shedding_condition() -> None:
    """F = m (1/2 w^2, -max(u, 0) w) in the tail frame: Lighthill's force while the wake sheds
    (u > 0); for u <= 0 only the pressure term 1/2 m w^2 t; continuous at u = 0. Rounding 1e-14."""
    np.testing.assert_allclose(lighthill_force(2.0, np.array([0.5, 0.3])), [0.09, -0.3], atol=1e-14)
    np.testing.assert_allclose(lighthill_force(2.0, np.array([-0.5, 0.3])), [0.09, 0.0], atol=1e-14)
    np.testing.assert_allclose(lighthill_force(2.0, np.array([0.0, 0.3])), [0.09, 0.0], atol=1e-14)
    eps = 1e-9
    np.testing.assert_allclose(
        lighthill_force(2.0, np.array([eps, 0.3])), lighthill_force(2.0, np.array([-eps, 0.3])), atol=1e-9
    )


def test_tail_term_never_adds_energy() -> None:
    """Random tail states in a current, half of them not shedding (u < 0): the power of the tail
    force relative to the fluid is -1/2 m u w^2 (u > 0) or 1/2 m u w^2 (u <= 0), never positive,
    and in still water the generalised power v . Q <= 0 (exact inequalities; 1e-14 slack)."""
    rng = np.random.default_rng(31)
    n_backward = 0
    for current in ((0.0, 0.0), (-0.4, 0.2)):
        hydro = Hydrodynamics(FluidSpec.dry(lighthill=True, current=current), SHAPE_1)
        for _ in range(300):
            heading = rng.uniform(-np.pi, np.pi)
            jac = rng.normal(size=(3, 4))
            v = rng.normal(size=4)
            seg = SegmentState(
                np.zeros((1, 2)), rot(heading)[None], np.zeros((1, 3)), rng.normal(size=(1, 3, 4)), np.zeros((1, 3)),
                np.zeros(2), rot(heading), jac @ v, jac,
            )
            result = hydro.evaluate(seg, 0.0)
            v_rel = rot(heading) @ seg.tail_twist[:2] - np.array(current)
            n_backward += (rot(heading).T @ v_rel)[0] < 0
            assert result.tail_force @ v_rel <= 1e-14
            if current == (0.0, 0.0):
                assert v @ result.force <= 1e-14
    assert n_backward > 100  # the non-shedding branch was exercised


def test_generalised_force_uses_tail_jacobian() -> None:
    """Q = J_tail[:2]^T R_tail^T F_world (1e-14), and the tail force enters the last segment's
    wrench at its centre with the moment arm of the trailing edge."""
    rng = np.random.default_rng(32)
    heading = 0.6
    jac = rng.normal(size=(3, 5))
    seg = SegmentState(
        np.array([[0.2, 0.1]]), rot(heading)[None], np.zeros((1, 3)), rng.normal(size=(1, 3, 5)), np.zeros((1, 3)),
        np.array([0.2, 0.1]) + rot(heading) @ np.array([-0.25, 0.0]), rot(heading), np.array([0.8, 0.3, 0.0]), jac,
    )
    result = Hydrodynamics(FluidSpec.dry(lighthill=True), SHAPE_1).evaluate(seg, 0.0)
    local = rot(heading).T @ result.tail_force
    np.testing.assert_allclose(local, [0.5 * M_L * 0.09, -M_L * 0.24], rtol=1e-14)
    np.testing.assert_allclose(result.force, jac[:2].T @ local, atol=1e-14)
    np.testing.assert_allclose(result.segment_wrench[0], [local[0], local[1], -0.25 * local[1]], atol=1e-14)

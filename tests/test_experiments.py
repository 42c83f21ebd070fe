"""Metrics on synthetic trajectories with known answers, and on short real runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fishsim.body import default_fish
from fishsim.drive import AngleDrive
from fishsim.experiments import MetricsError, compute_metrics
from fishsim.hydro import FluidSpec
from fishsim.sim import SERIES, Simulator, Trajectory

F = 2.0  # Hz
U = 0.5  # m/s
A = 0.06  # m peak-to-peak
LAGS = np.array([0.4, 0.9, 1.5, 2.2])  # rad


def synthetic(ramp_periods: float = 0.0, n_periods: int = 10, samples_per_period: int = 40) -> Trajectory:
    """Head moving along a heading of 30 deg at U (after a speed ramp of ``ramp_periods``),
    tail oscillating laterally with peak-to-peak A, module angles lagging the drive by LAGS,
    drive power 2 + sin(2 omega t) W, leg forces 40 +- 5 N."""
    spec = default_fish(4, "free")
    n = n_periods * samples_per_period + 1
    t = np.linspace(0.0, n_periods / F, n)
    omega = 2 * math.pi * F
    heading = math.radians(30.0)
    e = np.array([math.cos(heading), math.sin(heading)])
    e_perp = np.array([-e[1], e[0]])
    t_ramp = ramp_periods / F
    # distance: ramp from speed 0 to U over t_ramp (quadratic), then linear
    s = np.where(t < t_ramp, 0.5 * U * t**2 / max(t_ramp, 1e-12), U * t - 0.5 * U * t_ramp)
    head = s[:, None] * e + 0.3 * e_perp
    tail = head - 0.8 * e + (0.5 * A * np.sin(omega * t))[:, None] * e_perp
    data = {name: np.zeros((n,)) for name in SERIES}
    data["t"] = t
    data["head_position"] = head
    data["tail_position"] = tail
    data["base_pose"] = np.column_stack([head, np.full(n, heading)])
    data["drive_angle"] = 0.3 * np.sin(omega * t)
    data["joint_angle"] = 0.1 * np.sin(omega * t[:, None] - LAGS[None, :])
    data["drive_frequency"] = np.full(n, F)
    data["drive_power"] = 2.0 + np.sin(2 * omega * t)
    legs = 40.0 + 5.0 * np.sin(omega * t)
    data["leg_force"] = np.repeat(legs[:, None, None], 4, axis=1).repeat(2, axis=2)
    data["preload_lost"] = data["leg_force"] <= 0
    for name in SERIES:
        if name not in ("t", "head_position", "tail_position", "base_pose", "drive_angle", "joint_angle",
                        "drive_frequency", "drive_power", "leg_force", "preload_lost"):
            data[name] = np.zeros((n, 1))
    return spec, Trajectory(**data, dt=t[1] - t[0], record_every=1, integrator="rk4",
                            preload_first_loss=np.full((4, 2), np.nan))


def test_synthetic_swimmer_gives_the_known_metrics() -> None:
    """Pure sinusoids sampled 40 times a period over whole periods: the trapezoid rule is exact
    for the Fourier harmonics and means up to round-off, the peak-to-peak of a sampled sine with
    a sample at its crest is exact, so speed, amplitude, lags and power are checked to 1e-9."""
    spec, tr = synthetic()
    m = compute_metrics(tr, spec)
    assert m.periodic
    assert m.mean_speed_m_s == pytest.approx(U, rel=1e-9)
    assert m.mean_speed_bl_s == pytest.approx(U / spec.total_length, rel=1e-9)
    assert m.tail_amplitude_m == pytest.approx(A, rel=1e-9)
    assert m.strouhal == pytest.approx(F * A / U, rel=1e-9)
    np.testing.assert_allclose(m.phase_lag_rad, LAGS, atol=1e-9)
    np.testing.assert_allclose(m.module_amplitude_rad, 0.1, rtol=1e-9)
    assert m.mean_drive_power_w == pytest.approx(2.0, rel=1e-9)
    mass = spec.body_mass_properties()[0].sum() + spec.fin.mass
    assert m.cost_of_transport_j_kg_m == pytest.approx(2.0 / (mass * U), rel=1e-9)
    assert m.peak_leg_force_n == pytest.approx(45.0, rel=1e-12)
    assert m.min_leg_force_n == pytest.approx(35.0, rel=1e-12)
    assert not m.preload_lost
    assert math.isnan(m.mean_thrust_n)  # free head: no tethered thrust


def test_transient_is_detected_where_the_ramp_ends() -> None:
    """A speed ramp over the first 3 periods: periods 0-2 change by more than 2 %, period 3 on
    is constant, so the window starts at period 3 (t = 1.5 s) exactly, and the speed is U."""
    spec, tr = synthetic(ramp_periods=3.0)
    m = compute_metrics(tr, spec)
    assert m.periodic
    assert m.transient_end_s == pytest.approx(3 / F, abs=1e-12)
    assert m.n_periods == 7
    assert m.mean_speed_m_s == pytest.approx(U, rel=1e-9)


def test_never_settling_run_is_reported_not_periodic() -> None:
    """Speed ramping over the whole run: no two successive periods agree within 2 %."""
    spec, tr = synthetic(ramp_periods=10.0)
    m = compute_metrics(tr, spec)
    assert not m.periodic
    assert m.n_periods == 2


def test_too_short_and_varying_frequency_are_errors() -> None:
    spec, tr = synthetic(n_periods=1)
    with pytest.raises(MetricsError, match="whole drive periods"):
        compute_metrics(tr, spec)
    spec, tr = synthetic()
    f = tr.drive_frequency.copy()
    f[-10:] = 3.0
    with pytest.raises(MetricsError, match="constant drive frequency"):
        compute_metrics(dataclasses.replace(tr, drive_frequency=f), spec)


def test_tethered_straight_body_thrust_is_minus_the_skin_friction() -> None:
    """Clamped straight fish, no drive motion (amplitude 0) in a current of -0.3 m/s along x: the
    only fluid force is the tangential skin friction 1/2 rho C_f P |U| U per unit length on every
    body (Lighthill's term vanishes without lateral motion), so the mean thrust is
    -1/2 rho C_f U^2 sum(P_s L_s). Tolerance 1e-9 relative: both are exact at the straight pose."""
    spec = default_fish(4, "clamped")
    fluid = FluidSpec(current=(-0.3, 0.0))
    tr = Simulator(spec, fluid=fluid, drive=AngleDrive(0.0, 2.0), forces=50.0, dt=4e-3).run(2.0, record_every=5)
    m = compute_metrics(tr, spec, fluid=fluid)
    shape = spec.segment_shape()
    expected = -0.5 * 1000.0 * 0.02 * 0.3**2 * float(np.sum(shape.wetted_perimeter * shape.length))
    assert m.mean_thrust_n == pytest.approx(expected, rel=1e-9)


def test_real_free_run_swims_at_a_plausible_strouhal_number() -> None:
    """Default fish, 2.1 Hz, 55 N, 6 s at dt 4 ms: a periodic state is detected, it swims forward
    (seen 0.56 m/s) at St in the efficient-swimmer band 0.2-0.4 (seen 0.25), the lag grows
    from head to tail (a travelling wave) and no leg loses its preload (seen 45-66 N)."""
    spec = default_fish(4, "free")
    tr = Simulator(spec, fluid=FluidSpec(), drive=AngleDrive(0.3, 2.1), forces=55.0, dt=4e-3).run(6.0, record_every=2)
    m = compute_metrics(tr, spec)
    assert m.periodic and 1.0 < m.transient_end_s < 4.0
    assert m.mean_speed_m_s > 0.4
    assert 0.2 < m.strouhal < 0.4
    assert np.all(np.diff(m.phase_lag_rad) > 0)
    assert not m.preload_lost and m.min_leg_force_n > 0
    assert m.mean_drive_power_w > 0 and m.cost_of_transport_j_kg_m > 0


def test_real_tethered_flapping_gives_forward_thrust() -> None:
    """Clamped head in a 0.3 m/s stream, flapping at 2.1 Hz: the mean thrust of drag +
    Lighthill is forward (seen 3.7 N over 8 s) and far above the straight body's drag."""
    spec = default_fish(4, "clamped")
    fluid = FluidSpec(current=(-0.3, 0.0))
    tr = Simulator(spec, fluid=fluid, drive=AngleDrive(0.3, 2.1), forces=55.0, dt=4e-3).run(4.0, record_every=2)
    m = compute_metrics(tr, spec, fluid=fluid)
    assert m.periodic
    assert m.mean_thrust_n > 1.0

"""Tests of fishsim.sim: conservation, closed forms, kinematics, errors and recording."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from fishsim.body import FinSpec, ModuleSpec, SectionSpec, build_model, default_fish
from fishsim.drive import AngleDrive, FrequencyProfile, TorqueDrive
from fishsim.sim import FishDynamics, SimulationError, Simulator, TimeStepError, load_trajectory
from fishsim.sim.trajectory import SERIES, Trajectory
from fishsim.verify.references import measured_period


def _bent(fm, angles):
    q0 = fm.neutral()
    q0[fm.module_indices] = angles
    return q0


@pytest.fixture(scope="module")
def fish4():
    return build_model(default_fish(4, "free"))


# ---------------------------------------------------------------------- energy
def test_dry_energy_conserved(fish4) -> None:
    """Fluid and drive off, constant 40 N forces, 5 s from a bend: kinetic + leg spring energy
    drifts by -4.4e-5 of its initial value per simulated second at the default step dt = 1 ms
    (RK4; dissipative truncation error set by the stiff tail module), asserted < 1e-4 /s; at
    0.5 ms it is 1.4e-6 /s (asserted < 3e-6 /s: the 32x drop shows RK4's h^5 energy error, so
    the drift is integration error, not missing physics)."""
    q0 = _bent(fish4, [0.2, -0.1, 0.15, 0.1])
    for dt, bound in ((1e-3, 1e-4), (5e-4, 3e-6)):
        tr = Simulator(fish4, forces=40.0, dt=dt).run(5.0, q0=q0, record_every=10)
        energy = tr.kinetic_energy + tr.spring_energy
        assert energy[0] > 0.1
        drift_per_second = abs(energy[-1] - energy[0]) / energy[0] / tr.t[-1]
        assert drift_per_second < bound
        assert np.max(np.abs(energy - energy[0])) / energy[0] < 5 * bound * tr.t[-1]


def test_semi_implicit_euler_converges_first_order(fish4) -> None:
    """Semi-implicit Euler against an RK4 reference (dt = 0.1 ms) over 0.5 s: halving the step
    from 0.4 ms to 0.2 ms halves the end-point error (ratio within [1.7, 2.3]: first order).
    (Its energy is not bounded here: in (q, v) with a configuration-dependent M it is not a
    symplectic map; use RK4 for energy-critical runs.)"""
    q0 = _bent(fish4, [0.2, -0.1, 0.15, 0.1])
    ref = Simulator(fish4, forces=40.0, dt=1e-4).run(0.5, q0=q0, record_every=5000)
    errors = []
    for dt in (4e-4, 2e-4):
        tr = Simulator(fish4, forces=40.0, dt=dt, integrator="semi_implicit_euler").run(0.5, q0=q0, record_every=5000)
        errors.append(np.max(np.abs(tr.q[-1] - ref.q[-1])))
    assert 1.7 < errors[0] / errors[1] < 2.3
    assert tr.integrator == "semi_implicit_euler"


def test_wet_energy_never_increases(fish4) -> None:
    """Still water, all fluid terms on, no drive, 3 s from a bend at dt = 1 ms: the mechanical
    energy including the added-mass kinetic energy 1/2 v^T M_A v never increases from one
    record to the next by more than 1e-6 of its initial value (RK4 truncation; seen: it only
    decreases). The Lighthill tail term acts only while the flow passes the tail from head to
    tail (fishsim.hydro) and so never adds energy; the opposite case gets no tail force."""
    from fishsim.hydro import FluidSpec

    q0 = _bent(fish4, [0.2, -0.1, 0.15, 0.1])
    tr = Simulator(fish4, fluid=FluidSpec(), forces=40.0, dt=1e-3).run(3.0, q0=q0)
    energy = tr.mechanical_energy
    assert np.all(tr.added_mass_energy >= 0) and tr.added_mass_energy.max() > 0
    assert np.max(np.diff(energy)) < 1e-6 * energy[0]
    assert energy[-1] < 0.5 * energy[0]  # the fluid really damps


# ---------------------------------------------------------------------- closed form
def test_one_module_clamped_frequency_matches_sqrt_k_over_i() -> None:
    """Head clamped, drive held at 0 by an exact angle drive, one module, dry, amplitude
    1e-3 rad: the period from zero crossings equals 2 pi sqrt(I/K) within 1e-4 relative.
    I = I_zz + m (L/2)^2 of segment 1 about its joint plus the fin (parallel axis), from the
    spec; K = K_a + K_p at q = 0 from the paper's closed forms (eqs. 19, 26). Nonlinearity at
    1e-3 rad shifts the frequency by ~1e-6 and RK4's phase error at omega h = 0.03 is ~1e-9,
    so 1e-4 is loose on both (the brief asked 0.5 %)."""
    measured, period, t, angle = measured_period(force=40.0, periods=12, steps_per_period=200, amplitude=1e-3)
    assert len(t) >= 12 * 200
    assert measured == pytest.approx(period, rel=1e-4)


# ---------------------------------------------------------------------- kinematics for the fluid
def test_segment_state_matches_pinocchio_and_finite_differences(fish4) -> None:
    """SegmentState at a random state: rotations equal Pinocchio's frame rotations (1e-14),
    twist = J v equals Pinocchio's LOCAL frame velocity (1e-13), and the drift equals the central
    finite difference of J(q + s v) v at s = 0 (step 1e-5, error O(1e-10); tolerance 1e-7)."""
    dyn = FishDynamics(fish4)
    rng = np.random.default_rng(3)
    q = rng.uniform(-0.3, 0.3, dyn.nq)
    v = rng.uniform(-1, 1, dyn.nv)
    seg = dyn.segment_state(q, v)
    model, data = fish4.model, fish4.model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    frames = list(fish4.body_frames) + [fish4.trailing_edge_frame]
    rot = np.concatenate([seg.rotation, seg.tail_rotation[None]])
    pos = np.concatenate([seg.position, seg.tail_position[None]])
    twist = np.concatenate([seg.twist, seg.tail_twist[None]])
    for k, fid in enumerate(frames):
        np.testing.assert_allclose(rot[k], data.oMf[int(fid)].rotation[:2, :2], atol=1e-14)
        np.testing.assert_allclose(pos[k], data.oMf[int(fid)].translation[:2], atol=1e-14)
        vel = pin.getFrameVelocity(model, data, int(fid), pin.LOCAL).vector[[0, 1, 5]]
        np.testing.assert_allclose(twist[k], vel, atol=1e-13)
    h = 1e-5
    plus = dyn.segment_state(q + h * v, v)
    minus = dyn.segment_state(q - h * v, v)
    fd = (plus.jacobian @ v - minus.jacobian @ v) / (2 * h)
    np.testing.assert_allclose(seg.drift, fd, atol=1e-7)


def test_lean_torque_equals_full_raprpm() -> None:
    """ModuleStack.torque_and_leg_force (the inner-loop path) equals torque_and_stiffness to 1e-12."""
    stack = default_fish(4).module_stack
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, 4)
    f = rng.uniform(0, 100, (4, 2))
    tau, _, _, force = stack.torque_and_stiffness(q, f)
    tau2, force2 = stack.torque_and_leg_force(q, f)
    np.testing.assert_allclose(tau2, tau, atol=1e-12)
    np.testing.assert_allclose(force2, force, atol=1e-12)


# ---------------------------------------------------------------------- drives
@pytest.mark.parametrize("wet", [False, True])
def test_angle_drive_exact_and_torque_satisfies_equations_of_motion(fish4, wet: bool) -> None:
    """Exact angle drive 0.3 sin(2 pi 1.5 t) on the free fish: the recorded drive angle equals
    the sinusoid to 1e-12 rad, and at each record the inverse dynamics pinocchio.rnea(q, v, vdot)
    equals the applied generalised forces: the drive torque on the drive row, the RAPRPM torques
    on the module rows, zero on the base rows (plus the fluid's H.force - H.mass_matrix vdot when
    wet); tolerance 1e-9 of the largest generalised force (+1e-12 N m at rest)."""
    fluid = None
    if wet:
        from fishsim.hydro import FluidSpec

        fluid = FluidSpec()
    drive = AngleDrive(0.3, 1.5)
    dyn = FishDynamics(fish4, fluid=fluid, drive=drive, forces=40.0)
    tr = Simulator(dynamics=dyn, dt=1e-3).run(1.0, record_every=50)
    np.testing.assert_allclose(tr.drive_angle, 0.3 * np.sin(2 * np.pi * 1.5 * tr.t), atol=1e-12)
    np.testing.assert_allclose(tr.q[:, fish4.drive_index], tr.drive_angle, atol=0)
    model, data = fish4.model, fish4.model.createData()
    for k in range(len(tr)):
        x = np.concatenate([tr.q[k], tr.v[k], tr.force_actual[k].ravel()])
        ev = dyn.evaluate(tr.t[k], x)
        applied = np.zeros(dyn.nv)
        applied[fish4.drive_index] = ev.drive_torque
        applied[fish4.module_indices] = ev.module_torque
        if wet:
            seg = dyn.segment_state(tr.q[k], tr.v[k])
            hydro = dyn.hydro.evaluate(seg, tr.t[k])
            applied += hydro.force - hydro.mass_matrix @ ev.vdot
        rnea = pin.rnea(model, data, tr.q[k], tr.v[k], ev.vdot)
        scale = np.max(np.abs(rnea)) + 1e-12
        np.testing.assert_allclose(rnea, applied, rtol=0, atol=1e-12 + 1e-9 * scale)
    assert np.max(np.abs(tr.drive_torque)) > 0
    np.testing.assert_allclose(tr.drive_power, tr.drive_torque * tr.drive_rate)


def test_torque_drive_applies_the_sinusoid(fish4) -> None:
    """TorqueDrive: the drive row of rnea(q, v, vdot) equals A sin(2 pi f t) (1e-9 relative)."""
    drive = TorqueDrive(0.05, 1.2)
    dyn = FishDynamics(fish4, drive=drive, forces=40.0)
    tr = Simulator(dynamics=dyn, dt=1e-3).run(0.5, record_every=100)
    np.testing.assert_allclose(tr.drive_torque, 0.05 * np.sin(2 * np.pi * 1.2 * tr.t), atol=1e-12)
    model, data = fish4.model, fish4.model.createData()
    x = np.concatenate([tr.q[-1], tr.v[-1], tr.force_actual[-1].ravel()])
    ev = dyn.evaluate(tr.t[-1], x)
    rnea = pin.rnea(model, data, tr.q[-1], tr.v[-1], ev.vdot)
    assert rnea[fish4.drive_index] == pytest.approx(tr.drive_torque[-1], rel=1e-9, abs=1e-12)


def test_pd_servo_tracks_and_saturates(fish4) -> None:
    """PD servo (20 N m/rad, 0.5 N m s/rad) tracks 0.2 sin(2 pi t) within 5 mrad after 1 s; with a 0.05 N m
    limit the recorded torque never exceeds the limit (exactly)."""
    from fishsim.drive import PDServo

    ref = AngleDrive(0.2, 1.0, servo=PDServo(stiffness=20.0, damping=0.5))
    tr = Simulator(fish4, drive=ref, forces=40.0, dt=5e-4).run(2.0, record_every=10)
    late = tr.t > 1.0
    assert np.max(np.abs(tr.drive_angle[late] - 0.2 * np.sin(2 * np.pi * tr.t[late]))) < 5e-3
    weak = AngleDrive(0.2, 1.0, servo=PDServo(stiffness=20.0, damping=0.5, torque_limit=0.05))
    tr = Simulator(fish4, drive=weak, forces=40.0, dt=5e-4).run(0.5, record_every=10)
    assert np.max(np.abs(tr.drive_torque)) == pytest.approx(0.05)


def test_frequency_switch_keeps_phase_and_momentum(fish4) -> None:
    """A profile 1 Hz -> 2 Hz at t = 0.3705 s (inside a step): the drive angle stays the
    continuous-phase sinusoid (1e-12 rad), and the impulse at the switch keeps the generalised
    momentum of every non-drive coordinate, (M v)_o, continuous (1e-12 relative)."""
    profile = FrequencyProfile((0.0, 0.3705), (1.0, 2.0))
    drive = AngleDrive(0.3, profile)
    dyn = FishDynamics(fish4, drive=drive, forces=40.0)
    tr = Simulator(dynamics=dyn, dt=1e-3).run(0.6)
    phase = np.where(tr.t < 0.3705, 2 * np.pi * tr.t, 2 * np.pi * (0.3705 + 2 * (tr.t - 0.3705)))
    np.testing.assert_allclose(tr.drive_angle, 0.3 * np.sin(phase), atol=1e-12)
    np.testing.assert_array_equal(tr.drive_frequency, np.where(tr.t < 0.3705, 1.0, 2.0))
    x = dyn.initial_state(tr.q[370], tr.v[370])
    before = x.copy()
    dyn.apply_rate_jump(0.3705, x)
    jump = drive.rate_jump(0.3705)
    assert jump != 0
    M = dyn.mass_matrix_total(0.3705, before)
    v0, v1 = before[dyn.v_slice], x[dyn.v_slice]
    others = [i for i in range(dyn.nv) if i != fish4.drive_index]
    np.testing.assert_allclose((M @ v1)[others], (M @ v0)[others], rtol=1e-12, atol=1e-12)
    assert v1[fish4.drive_index] - v0[fish4.drive_index] == pytest.approx(jump, rel=1e-12)


def test_frequency_profile_validation() -> None:
    from fishsim.drive import DriveError, PDServo

    with pytest.raises(DriveError, match="must start at 0"):
        FrequencyProfile((1.0,), (1.0,))
    with pytest.raises(DriveError, match="strictly increasing"):
        FrequencyProfile((0.0, 2.0, 1.0), (1.0, 2.0, 3.0))
    with pytest.raises(DriveError, match="equally many"):
        FrequencyProfile((0.0, 1.0), (1.0,))
    with pytest.raises(DriveError, match="frequencies\\[\\] must be >= 0"):
        FrequencyProfile((0.0,), (-1.0,))
    with pytest.raises(DriveError, match="amplitude must be >= 0"):
        AngleDrive(-0.1, 1.0)
    with pytest.raises(DriveError, match="stiffness must be > 0"):
        PDServo(0.0)
    with pytest.raises(DriveError, match="servo must be None or a PDServo"):
        AngleDrive(0.1, 1.0, servo=3)
    p = FrequencyProfile((0.0, 1.0), (1.0, 3.0))
    assert p.phase(1.5) == pytest.approx(2 * np.pi * (1.0 + 3 * 0.5))


# ---------------------------------------------------------------------- divergence and errors
def test_huge_step_diverges_with_named_error(fish4) -> None:
    """dt = 0.2 s is far beyond RK4's stability limit for the module modes: the time-step guard
    refuses it, and with the override the run stops with a SimulationError naming the time, a
    module and the angle."""
    with pytest.raises(TimeStepError, match="dt = 0.2 s"):
        Simulator(fish4, forces=40.0, dt=0.2)
    with pytest.raises(SimulationError) as info:
        Simulator(fish4, forces=40.0, dt=0.2, allow_large_dt=True).run(20.0, q0=_bent(fish4, [0.2, -0.1, 0.15, 0.1]))
    err = info.value
    assert err.module in (1, 2, 3, 4)
    assert "angle" in err.quantity
    assert f"module {err.module}" in str(err) and "t = " in str(err)
    assert err.time > 0


def test_huge_torque_drive_leaves_the_angle_range(fish4) -> None:
    """A 500 N m drive torque bends a module past its valid range |q| < q*: named error."""
    with pytest.raises(SimulationError, match=r"module \d angle") as info:
        Simulator(fish4, drive=TorqueDrive(500.0, 1.0), forces=40.0, dt=1e-3).run(2.0)
    assert abs(info.value.value) >= fish4.spec.modules[0].geometry.angle_limit


def test_non_finite_state_is_named(fish4) -> None:
    x0 = FishDynamics(fish4).initial_state()
    x0[fish4.nv + fish4.module_indices[2]] = np.nan
    with pytest.raises(SimulationError, match="module 3 rate \\(non-finite state\\)"):
        Simulator(fish4).run(0.1, x0=x0)


def test_preload_loss_fatal_or_flagged() -> None:
    """At 10 N preload a 0.3 rad bend unloads a leg (F = f - k' dl < 0): fatal when the spec
    says so (error names module and leg), otherwise flagged in the trajectory."""
    spec = default_fish(2, "clamped")
    fm = build_model(dataclasses.replace(spec, preload_loss_fatal=True))
    with pytest.raises(SimulationError, match=r"module 1 leg \d force"):
        Simulator(fm, forces=10.0).run(0.5, q0=_bent(fm, [0.3, 0.0]))
    fm = build_model(spec)
    tr = Simulator(fm, forces=10.0).run(0.5, q0=_bent(fm, [0.3, 0.0]))
    assert tr.preload_lost[0, 0].any()
    assert np.isfinite(tr.preload_first_loss[0]).any()
    np.testing.assert_array_equal(tr.preload_lost, tr.leg_force <= 0)


def test_bad_simulator_arguments(fish4) -> None:
    with pytest.raises(ValueError, match="dt must be"):
        Simulator(fish4, dt=0.0)
    with pytest.raises(ValueError, match="integrator must be one of"):
        Simulator(fish4, integrator="euler")
    with pytest.raises(ValueError, match="record_every"):
        Simulator(fish4).run(0.1, record_every=0)
    with pytest.raises(ValueError, match="forces must be"):
        FishDynamics(fish4, forces=np.ones(3))
    with pytest.raises(ValueError, match="q0 must have shape"):
        FishDynamics(fish4).initial_state(np.zeros(2))


# ---------------------------------------------------------------------- recording
def test_trajectory_shapes_and_streaming(fish4, tmp_path) -> None:
    """Every documented series has its documented leading shape; streaming in chunks of 7 and
    loading gives exactly the in-memory run; progress is called per record."""
    sim = Simulator(fish4, drive=AngleDrive(0.2, 1.0), forces=40.0, dt=1e-3)
    calls = []
    tr = sim.run(0.1, record_every=3, progress=lambda t, t_end: calls.append(t))
    T, N, S = len(tr), 4, 6
    assert T == 35 and len(calls) == T
    assert set(SERIES) == {f.name for f in dataclasses.fields(Trajectory)} - {
        "dt", "record_every", "integrator", "preload_first_loss"}
    expected = {"q": (T, 8), "force_command": (T, N, 2), "stiffness": (T, N), "fluid_wrench": (T, S, 3),
                "segment_position": (T, S, 2), "tail_position": (T, 2), "base_pose": (T, 3), "t": (T,)}
    for name, shape in expected.items():
        assert getattr(tr, name).shape == shape, name
    np.testing.assert_allclose(tr.stiffness, tr.stiffness_active + tr.stiffness_passive)
    path = sim.run(0.1, record_every=3, stream_to=tmp_path / "run", chunk_size=7)
    assert len(list(path.glob("chunk_*.npz"))) == 5
    loaded = load_trajectory(path)
    for name in SERIES:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(tr, name), err_msg=name)
    assert loaded.dt == tr.dt and loaded.record_every == 3


def test_actuator_lag_state_is_integrated(fish4) -> None:
    """With an ActuatorBank the actual forces are ODE states: a step command from 20 N to 60 N
    at t = 0 (initial state 20 N) through a first-order lag without rate limit reaches
    60 - 40 exp(-t/T) (RK4, 1e-6 N)."""
    schedule = pytest.importorskip("fishsim.schedule")
    spec = schedule.LinearDriverSpec(force_min=0.0, force_max=100.0, rate_limit=math.inf, time_constant=0.05)
    bank = schedule.ActuatorBank(spec, 4)
    dyn = FishDynamics(fish4, forces=60.0, actuators=bank)
    x0 = dyn.initial_state()
    x0[dyn.force_slice] = 20.0
    tr = Simulator(dynamics=dyn, dt=1e-3).run(0.2, x0=x0, record_every=10)
    np.testing.assert_allclose(tr.force_actual[:, 0, 0], 60 - 40 * np.exp(-tr.t / 0.05), atol=1e-6)
    np.testing.assert_array_equal(tr.force_command, 60.0)


def test_constant_forces_outside_the_actuator_range_are_rejected() -> None:
    """Ideal drivers still have the fish's force range: a constant command outside it is a
    ValueError naming the module, the leg and the range, before any step."""
    import pytest

    from fishsim.body import default_fish
    from fishsim.sim import Simulator

    fish = default_fish()  # force_range (10, 100) N
    forces = np.full((4, 2), 50.0)
    forces[2, 1] = 150.0
    with pytest.raises(ValueError, match=r"150 N for module 3 leg 2 is outside the fish's actuator range \[10, 100\] N"):
        Simulator(fish, forces=forces)
    with pytest.raises(ValueError, match=r"5 N for module 1 leg 1 is outside"):
        Simulator(fish, forces=5.0)

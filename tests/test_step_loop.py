"""The optimised step loop (``Simulator.run`` / ``advance`` with the fused compiled RK4 step,
memoised drive references and the cheap state checks) against the step loop as it was.

The reference below is a plain copy of the loop before the speed work, written against the
public API only (``FishDynamics.derivative``, ``apply_constraints``, ``apply_rate_jump``,
``fishsim.sim.integrators.rk4_step``, ``Simulator.record``). The fused step performs the same
floating-point operations in the same order, so every recorded series must be BITWISE equal
(tolerance 0): any reordering of the RK4 sums, a stage at a different time or a stale drive
reference shows up as a difference of at least one ulp. Configurations cover both roots,
exact / servo angle drives and a torque drive, frequency switches (the split-step path), a
time-varying force schedule, an actuator bank (the general path), preload loss and both
backends.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fishsim.body import default_fish
from fishsim.drive import AngleDrive, FrequencyProfile, PDServo, TorqueDrive
from fishsim.hydro import FluidSpec
from fishsim.schedule import ActuatorBank, LinearDriverSpec, PiecewiseLinearForce
from fishsim.sim import FishDynamics, Simulator
from fishsim.sim.integrators import rk4_step
from fishsim.sim.trajectory import SERIES

pytest.importorskip("numba")

SWITCHING = FrequencyProfile((0.0, 0.0374, 0.0805), (1.5, 2.5, 1.0))  # switches inside steps


def _reference_run(sim: Simulator, duration: float, x0: np.ndarray, record_every: int):
    """The step loop before the speed work: (records, preload first-loss times)."""
    dyn = sim.dynamics
    f, nq, dt = dyn.derivative, dyn.nq, sim.dt
    x = np.array(x0, dtype=float)
    dyn.apply_constraints(0.0, x)
    n_steps = max(int(round(duration / dt)), 1)
    t_end = n_steps * dt
    switches = [s for s in (dyn.drive.profile.breakpoints if dyn.drive is not None else ()) if 0.0 < s < t_end]
    first_loss = np.full((dyn.n_modules, 2), np.nan)
    records = []

    def preload(t: float) -> None:
        new = (dyn.last_leg_force <= 0.0) & np.isnan(first_loss)
        first_loss[new] = t

    t = 0.0
    for k in range(n_steps):
        t_next = (k + 1) * dt
        k1 = f(t, x)
        preload(t)
        if k % record_every == 0:
            records.append(sim.record(t, x))
        if switches and switches[0] < t_next - 1e-9 * dt:
            while switches and switches[0] < t_next - 1e-9 * dt:
                t_s = switches.pop(0)
                if t_s > t + 1e-9 * dt:
                    x = rk4_step(f, t, x, math.nextafter(t_s, -math.inf) - t, nq, k1=k1)
                    dyn.apply_constraints(t_s, x)
                t = t_s
                dyn.apply_rate_jump(t, x)
                k1 = None
            x = rk4_step(f, t, x, t_next - t, nq, k1=k1)
        else:
            x = rk4_step(f, t, x, dt, nq, k1=k1)
        dyn.apply_constraints(t_next, x)
        assert np.all(np.isfinite(x))
        t = t_next
    f(t, x)
    preload(t)
    records.append(sim.record(t, x))
    return records, first_loss


def _case(name: str, backend: str = "numba") -> tuple[Simulator, np.ndarray]:
    """(simulator, initial state) of a named configuration."""
    n = 4
    root = "clamped" if "clamped" in name else "free"
    spec = default_fish(2 if "preload" in name else n, root)
    n = spec.n_modules
    fluid = None if "dry" in name else FluidSpec(current=(0.05, 0.02))
    forces = 55.0
    actuators = None
    if "exact" in name:
        drive = AngleDrive(0.2, SWITCHING if "switch" in name else 2.0, phase=0.3)
    elif "servo" in name:
        drive = AngleDrive(0.2, SWITCHING if "switch" in name else 2.0, servo=PDServo(5.0, 0.05, 0.4),
                           ramp_time=0.02)
    else:
        drive = TorqueDrive(0.05, SWITCHING if "switch" in name else 1.7, ramp_time=0.03)
    if "schedule" in name:
        forces = PiecewiseLinearForce([0.0, 0.1], [30.0, 90.0], n)
    if "bank" in name:
        actuators = ActuatorBank(LinearDriverSpec(force_min=10.0, force_max=100.0), n)
    if "preload" in name:
        forces = 10.0
    dyn = FishDynamics(spec, fluid=fluid, drive=drive, forces=forces, actuators=actuators, backend=backend)
    sim = Simulator(dynamics=dyn, dt=2e-3)
    x0 = dyn.initial_state()
    x0[dyn.module_indices] = np.linspace(0.15, -0.1, n)
    x0[dyn.nq + dyn.module_indices[0]] = 0.5
    return sim, x0


CASES = ["free exact", "free exact switch", "clamped exact switch dry", "free servo switch schedule",
         "clamped servo", "free torque switch", "clamped torque dry schedule", "free exact bank schedule",
         "clamped torque preload dry"]


@pytest.mark.parametrize("name", CASES)
def test_run_is_bitwise_the_old_loop(name: str) -> None:
    """Every recorded series and the preload first-loss times: equal to the last bit (see the
    module docstring), recording every step and every 3rd; ``Simulator.run`` now goes through the
    compiled batch loop, and only an exact drive's switch impulse (solved by a different
    elimination there) differs, at rounding level (1e-12)."""
    for record_every in (1, 3):
        sim, x0 = _case(name)
        records, first_loss = _reference_run(sim, 0.12, x0, record_every)
        sim, x0 = _case(name)
        tr = sim.run(0.12, x0=x0, record_every=record_every)
        assert len(tr.t) == len(records)
        for series in SERIES:
            expected = np.array([r[series] for r in records])
            actual = np.asarray(getattr(tr, series))
            if "exact switch" in name:
                # the exact drive's impulse at a switch solves M_oo dv = -M_od jump: LAPACK's LU
                # in the reference loop, the compiled loop's own elimination here (rounding only)
                np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-13 * (np.abs(expected).max() + 1e-300),
                                           err_msg=f"{name}: {series}")
            else:
                np.testing.assert_array_equal(actual, expected, err_msg=f"{name}: {series}")
        np.testing.assert_array_equal(tr.preload_first_loss, first_loss)
        if "preload" in name:
            assert np.isfinite(first_loss).any()  # the case does exercise preload loss


def test_numpy_backend_run_is_bitwise_the_old_loop() -> None:
    """The general (Python) path, which the numpy backend takes: bitwise equal as well."""
    sim, x0 = _case("free exact switch", backend="numpy")
    records, _ = _reference_run(sim, 0.1, x0, 2)
    sim, x0 = _case("free exact switch", backend="numpy")
    tr = sim.run(0.1, x0=x0, record_every=2)
    for series in ("q", "v", "drive_torque", "leg_force"):
        np.testing.assert_array_equal(np.asarray(getattr(tr, series)), np.array([r[series] for r in records]))


@pytest.mark.parametrize("name", ["free exact switch", "free servo switch schedule", "clamped torque dry schedule"])
def test_advance_with_given_k1_is_bitwise_rk4_step(name: str) -> None:
    """``Simulator.advance(t, x, t_next, switches, k1)`` as the environment calls it (k1 from
    ``evaluate``) equals the reference loop's step: bitwise, switches included."""
    sim, x0 = _case(name)
    dyn = sim.dynamics
    nq, nv, dt = dyn.nq, dyn.nv, sim.dt
    x_ref = x = x0.copy()
    dyn.apply_constraints(0.0, x)
    switches = list(dyn.drive.profile.breakpoints)
    switches_ref = list(switches)
    t = 0.0
    for k in range(60):
        t_next = (k + 1) * dt
        ev = dyn.evaluate(t, x)
        k1 = np.concatenate((x[nq:nq + nv], ev.vdot, ev.force_rate.ravel()))
        x = sim.advance(t, x, t_next, switches, k1=k1)
        # the reference step (no switch handling needed where none falls in the step)
        f = dyn.derivative
        if switches_ref and switches_ref[0] < t_next - 1e-9 * dt:
            t_s = switches_ref.pop(0)
            x_ref = rk4_step(f, t, x_ref, math.nextafter(t_s, -math.inf) - t, nq, k1=k1)
            dyn.apply_constraints(t_s, x_ref)
            dyn.apply_rate_jump(t_s, x_ref)
            x_ref = rk4_step(f, t_s, x_ref, t_next - t_s, nq)
        else:
            x_ref = rk4_step(f, t, x_ref, dt, nq, k1=k1)
        dyn.apply_constraints(t_next, x_ref)
        np.testing.assert_array_equal(x, x_ref, err_msg=f"{name}: step {k}")
        t = t_next
    assert not switches  # both switches were consumed


def test_fused_step_equals_rk4_step_and_declines_where_it_does_not_apply() -> None:
    """``FishDynamics.rk4_step`` (k1 computed inside, leg forces returned) equals rk4_step around
    ``derivative`` bitwise; it returns None for the numpy backend and with an actuator bank."""
    sim, x0 = _case("free servo switch schedule")
    dyn = sim.dynamics
    x = x0.copy()
    dyn.apply_constraints(0.0, x)
    leg_force = np.zeros((dyn.n_modules, 2))
    fused = dyn.rk4_step(0.01, x, 1e-3, None, leg_force)
    dyn.derivative(0.01, x)
    np.testing.assert_array_equal(leg_force, dyn.last_leg_force)
    np.testing.assert_array_equal(fused, rk4_step(dyn.derivative, 0.01, x, 1e-3, dyn.nq))
    assert _case("free exact bank schedule")[0].dynamics.rk4_step(0.0, x0, 1e-3) is None
    assert _case("free exact", backend="numpy")[0].dynamics.rk4_step(0.0, x0, 1e-3) is None

"""The native (C) batch engine against the numba one: bit for bit on everything a batch returns.

``BatchSimulator(..., engine="native")`` runs a C port of the compiled loop of
:mod:`fishsim.sim.compiled.batch` (with :mod:`~fishsim.sim.compiled.integrator`,
:mod:`~fishsim.sim.compiled.physics` and the stage modules), written operation for operation, so
it must give the numba engine's results exactly: ``np.array_equal`` (NaN equal to NaN), not a
tolerance. Each case below builds the same batch once per engine, makes the same calls and
compares every array it gets back: the states, steps and first preload-loss times after each
call, every series of every fish's trajectory, the statuses (reason, time, module, leg, value,
the error's type and text), the period means of ``advance`` (its :class:`BatchAdvance` fields,
the electrical power where asked) and any exception a call raises. A mismatch names the array,
how many entries differ and the largest difference.

One case per branch of the compiled loop: the drive kinds (exact with and without a ramp, with a
frequency switch inside a step, two in one step, one within the loop's tolerance of the last
and one exactly at a step's end; servo; torque; torque and servo with a drive motor; none), the
command kinds (constant, piecewise linear in time, per frequency segment), the drivers (ideal,
clip and raise with a hold band), the fluid terms (a current, each term off, dry), the preload
policies (with a leg that loses its preload), the failures (divergence, angle range, actuator
range in a plain step, before, at and after a switch's impulse, at the start), the resets
(default, x0, q0 / v0, a few fish with new drives and commands), ``advance`` (env periods, an
``active`` mask, energetics, a clamped head) and ``run`` (record_every > 1, a record buffer that
fills mid-run), 1, 3 and 5 modules, and threads 1 and 2.

The only skip: ``engine="native"`` refused because this machine has no C compiler.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import pytest

from fishsim.body import build_model, default_fish
from fishsim.drive import AngleDrive, FrequencyProfile, PDServo, TorqueDrive
from fishsim.energetics import (
    DCMotorSpec,
    DriveMotorSpec,
    EnergeticsSpec,
    LegDriverMotorSpec,
    motor_preset,
)
from fishsim.hydro import FluidSpec
from fishsim.schedule import (
    ActuatorBank,
    ActuatorRangeError,
    ConstantForce,
    FrequencyForce,
    FrequencyFunctionForce,
    LinearDriverSpec,
    PiecewiseLinearForce,
)
from fishsim.sim import SERIES
from fishsim.sim.batch import BatchSimulator
from fishsim.sim.dynamics import ConstantCommand

DT = 2e-3
N = 3  # modules, unless a case says otherwise
WATER = FluidSpec()
# switches inside steps of DT: 0.0731 s in step 36 (0.072-0.074 s) and, for the torque and servo
# drives (no impulse), 0.151 s in step 75
PROFILE = FrequencyProfile((0.0, 0.0731, 0.151), (1.9, 1.5, 2.1))
# two switches inside step 36 and a third 1e-13 s after the second, within the loop's tolerance
# 1e-9 dt: there it applies the impulse without integrating the sliver in between
PROFILE_CLOSE = FrequencyProfile((0.0, 0.0731, 0.0735, 0.0735 + 1e-13, 0.151), (1.9, 1.5, 2.1, 1.7, 2.3))
# switches exactly at the ends of steps 35 and 61: the loop's time (step + 1) * dt is the same float
PROFILE_AT_END = FrequencyProfile((0.0, 35 * DT, 61 * DT), (1.9, 1.5, 2.2))
# a switch to the same frequency: the exact drive's rate does not jump (no impulse), the step is still split
PROFILE_SAME = FrequencyProfile((0.0, 0.0731, 0.151), (1.9, 1.9, 2.1))
RE40 = motor_preset("maxon_re40_48v")
MOTOR = DriveMotorSpec(RE40, 30.0, 0.8, supply_voltage=12.0, current_limit=2.0)
# friction, a low voltage and a tight current: the law's saturations (the current limit and both
# voltage lines, the back-EMF's sign) and its friction's sign all act
RUBBING_MOTOR = DriveMotorSpec(DCMotorSpec(0.06, 1.2, 1e-5, viscous_friction=2e-5, coulomb_friction=3e-3), 25.0, 0.7,
                               supply_voltage=2.0, current_limit=0.8)


@functools.cache
def _fish(n_modules: int = N, root: str = "free"):
    return build_model(default_fish(n_modules, root))


def _bank(mode: str = "raise", hold_band: float = 0.0, n_modules: int = N, **spec) -> ActuatorBank:
    spec = {"force_min": 10.0, "force_max": 100.0, "rate_limit": 300.0, "time_constant": 0.02, **spec}
    return ActuatorBank(LinearDriverSpec(hold_band=hold_band, **spec), n_modules, out_of_range=mode)


def _asym(n_modules: int = N) -> np.ndarray:
    """(N, 2) a different force on every leg, N."""
    return np.column_stack([np.linspace(30.0, 70.0, n_modules), np.linspace(60.0, 20.0, n_modules)])


# ---------------------------------------------------------------------------------------------- collection
class Out:
    """The named arrays one engine's run of a case gives back, in the order they were made."""

    def __init__(self, engine: str) -> None:
        self.engine = engine
        self.arrays: dict[str, np.ndarray] = {}
        self.claims: list[tuple[str, bool]] = []  # what the case must do (checked on the numba run)

    def add(self, name: str, value) -> None:
        assert name not in self.arrays, f"output {name!r} collected twice"
        self.arrays[name] = np.array(value, copy=True)

    def claim(self, what: str, holds) -> None:
        self.claims.append((what, bool(holds)))

    def status(self, name: str, statuses) -> None:
        self.add(f"{name}.ok", [s.ok for s in statuses])
        self.add(f"{name}.reason", [s.reason for s in statuses])
        self.add(f"{name}.time", [s.time for s in statuses])
        self.add(f"{name}.value", [s.value for s in statuses])
        self.add(f"{name}.module", [-1 if s.module is None else s.module for s in statuses])
        self.add(f"{name}.leg", [-1 if s.leg is None else s.leg for s in statuses])
        self.add(f"{name}.error", ["" if s.error is None else f"{type(s.error).__name__}: {s.error}" for s in statuses])

    def state(self, name: str, batch: BatchSimulator) -> None:
        """The batch's state after a call: x, steps, t, status and the first preload-loss times."""
        self.add(f"{name}.x", batch.x)
        self.add(f"{name}.steps", batch.steps)
        self.add(f"{name}.t", batch.t)
        self.add(f"{name}.first_loss", batch._first_loss)
        self.status(f"{name}.status", batch.status)

    def advance(self, name: str, result) -> None:
        self.add(f"{name}.steps", result.steps)
        self.add(f"{name}.forward_speed", result.forward_speed)
        self.add(f"{name}.drive_power", result.drive_power)
        self.add(f"{name}.positive_drive_power", result.positive_drive_power)
        self.add(f"{name}.electrical_power", np.full(1, np.nan) if result.electrical_power is None
                 else result.electrical_power)
        self.add(f"{name}.electrical_power_is_none", result.electrical_power is None)
        self.status(f"{name}.status", result.status)

    def trajectories(self, name: str, result) -> None:
        """Every series of every fish's trajectory (a failed fish's up to its failure)."""
        self.status(f"{name}.status", result.status)
        self.add(f"{name}.n_records", result._n_records)
        for i in range(len(result)):
            try:
                tr = result.trajectory(i, allow_failed=True)
            except ValueError as exc:  # recorded nothing: failed at t = 0
                self.add(f"{name}.fish{i}.empty", str(exc))
                continue
            for series in SERIES:
                self.add(f"{name}.fish{i}.{series}", getattr(tr, series))
            self.add(f"{name}.fish{i}.preload_first_loss", tr.preload_first_loss)

    def call(self, name: str, fn: Callable, expect: tuple[type[BaseException], ...] = ()):
        """fn(), recording the exception it raises if it is one of ``expect`` (else it propagates)."""
        try:
            result = fn()
        except expect as exc:
            self.add(f"{name}.raised", f"{type(exc).__name__}: {exc}")
            return None
        self.add(f"{name}.raised", "")
        return result


def _compare(ref: Out, got: Out) -> None:
    """Every array of ``got`` equal to ``ref``'s, bit for bit (NaN = NaN); the message names each
    array that differs, how many entries and the largest difference."""
    assert list(ref.arrays) == list(got.arrays), (
        f"{got.engine} returned other outputs than {ref.engine}: only {ref.engine}: "
        f"{sorted(set(ref.arrays) - set(got.arrays))}, only {got.engine}: {sorted(set(got.arrays) - set(ref.arrays))}")
    problems = [_difference(name, a, got.arrays[name]) for name, a in ref.arrays.items()]
    problems = [p for p in problems if p]
    assert not problems, (f"{got.engine} differs from {ref.engine} in {len(problems)} of {len(ref.arrays)} arrays:\n  "
                          + "\n  ".join(problems))


def _difference(name: str, a: np.ndarray, b: np.ndarray) -> str | None:
    if a.shape != b.shape or a.dtype != b.dtype:
        return f"{name}: shape {a.shape} {a.dtype} vs {b.shape} {b.dtype}"
    if a.dtype.kind in "fc":
        if np.array_equal(a, b, equal_nan=True):
            return None
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        bad = ~same
        finite = bad & np.isfinite(a) & np.isfinite(b)
        first = np.unravel_index(int(np.flatnonzero(bad)[0]), a.shape) if a.ndim else ()
        text = f"{name}: {int(bad.sum())} of {a.size} entries differ, first at {tuple(int(i) for i in first)} " \
               f"({a[first]!r} vs {b[first]!r})"
        if finite.any():
            diff = np.where(finite, np.abs(a - b), 0.0)
            at = np.unravel_index(int(np.argmax(diff)), a.shape) if a.ndim else ()
            scale = abs(float(a[at]))
            text += (f"; largest difference {float(diff[at]):.3e} at {tuple(int(i) for i in at)} "
                     f"({a[at]!r} vs {b[at]!r}, relative {float(diff[at]) / scale if scale else math.inf:.3e})")
        if (bad & ~finite).any():
            text += f"; {int((bad & ~finite).sum())} differ in being non-finite"
        return text
    if np.array_equal(a, b):
        return None
    bad = a != b
    first = np.unravel_index(int(np.flatnonzero(bad)[0]), a.shape) if a.ndim else ()
    text = f"{name}: {int(bad.sum())} of {a.size} entries differ, first at {tuple(int(i) for i in first)} " \
           f"({a[first]!r} vs {b[first]!r})"
    if a.dtype.kind in "iu":
        text += f"; largest difference {int(np.abs(a.astype(np.int64) - b.astype(np.int64)).max())}"
    return text


def _compiler_missing(exc: BaseException) -> bool:
    """The native engine's refusal for want of a C compiler (not a build that failed)."""
    from fishsim.sim.native import NativeEngineError

    return isinstance(exc, NativeEngineError) and "no c compiler" in str(exc).lower()


def _engine_run(case: Callable[[str, Out], None], engine: str, label: str | None = None) -> Out:
    out = Out(label or engine)
    try:
        case(engine, out)
    except Exception as exc:
        if engine == "native" and _compiler_missing(exc):
            pytest.skip(f"engine='native' unavailable (no C compiler): {type(exc).__name__}: {exc}")
        raise
    return out


def _batch(engine: str, fish=None, **kw) -> BatchSimulator:
    kw.setdefault("fluid", WATER)
    kw.setdefault("dt", DT)
    batch = BatchSimulator(_fish() if fish is None else fish, engine=engine, **kw)
    assert batch.engine == engine, f"engine={engine!r} gave a batch on the {batch.engine!r} engine"
    return batch


def _run_case(engine: str, out: Out, drives, forces=None, *, duration: float = 0.2, record_every: int = 3,
              **kw) -> None:
    """The common shape: one batch, one run with records, the state after it."""
    batch = _batch(engine, drives=drives, forces=forces, **kw)
    out.trajectories("run", batch.run(duration, record_every=record_every))
    out.state("after", batch)


def _claim_all_ok(out: Out, prefix: str = "run.status") -> None:
    out.claim("every fish finished", np.all(out.arrays[f"{prefix}.ok"]))


# ---------------------------------------------------------------------------------------------- cases
CASES: dict[str, Callable[[str, Out], None]] = {}


def case(fn: Callable[[str, Out], None]) -> Callable[[str, Out], None]:
    CASES[fn.__name__.removeprefix("case_").replace("_", "-")] = fn
    return fn


# ---- drives
@case
def case_exact_ramp(engine: str, out: Out) -> None:
    _run_case(engine, out, [AngleDrive(0.3, 1.9, ramp_time=0.05), AngleDrive(0.25, 2.2, phase=0.5, ramp_time=0.1)],
              [55.0, 40.0])
    _claim_all_ok(out)


@case
def case_exact_abrupt_start(engine: str, out: Out) -> None:
    """ramp 0: theta'(0) != 0 from rest, the start impulse."""
    _run_case(engine, out, [AngleDrive(0.3, 1.9), AngleDrive(0.25, 1.4, phase=0.6)], [55.0, 40.0])
    _claim_all_ok(out)
    v0 = out.arrays["run.fish0.v"][0]
    out.claim("the start impulse set the head moving", np.abs(v0[:3]).max() > 0.0)


@case
def case_exact_switch_inside_steps(engine: str, out: Out) -> None:
    """Switches inside a step (split, impulse), two in one step, one within 1e-9 dt of another;
    one fish ramped through the first switches (the envelope in the jump), one not; one switching
    to the same frequency (a zero jump)."""
    _run_case(engine, out, [AngleDrive(0.3, PROFILE_CLOSE), AngleDrive(0.25, PROFILE, phase=-0.4, ramp_time=0.1),
                            AngleDrive(0.3, PROFILE), AngleDrive(0.3, PROFILE_SAME)],
              [55.0, 40.0, FrequencyForce([1.5, 2.3], [[30.0] * N, [80.0] * N], N), 50.0], duration=0.2,
              record_every=1)
    _claim_all_ok(out)


@case
def case_exact_switch_at_step_end(engine: str, out: Out) -> None:
    """Switches exactly at a step's end: the step is split at its very end (no remainder)."""
    _run_case(engine, out, [AngleDrive(0.3, PROFILE_AT_END), AngleDrive(0.25, PROFILE_AT_END, ramp_time=0.1)],
              [55.0, FrequencyForce([1.5, 2.2], [[30.0] * N, [80.0] * N], N)], duration=0.2, record_every=1)
    _claim_all_ok(out)


@case
def case_servo(engine: str, out: Out) -> None:
    """PD servos, one saturating at its torque limit, one across the profile's switches."""
    _run_case(engine, out, [AngleDrive(0.2, PROFILE, servo=PDServo(40.0, 0.5, 8.0)),
                            AngleDrive(0.3, 1.9, servo=PDServo(60.0, 1.0, 0.3), ramp_time=0.05)], [55.0, 40.0])
    _claim_all_ok(out)
    tau = out.arrays["run.fish1.drive_torque"]
    out.claim("the second servo saturates", np.isclose(np.abs(tau), 0.3, rtol=0, atol=1e-12).any())


@case
def case_torque(engine: str, out: Out) -> None:
    _run_case(engine, out, [TorqueDrive(1.5, PROFILE, phase=0.3, ramp_time=0.04), TorqueDrive(0.8, 2.0)],
              [55.0, 40.0])
    _claim_all_ok(out)


@case
def case_torque_drive_motor(engine: str, out: Out) -> None:
    """A torque drive's DC motor in the dynamics (its law, limits, friction, reflected inertia)."""
    _run_case(engine, out, [TorqueDrive(0.4, 1.9, ramp_time=0.05, motor=MOTOR),
                            TorqueDrive(2.0, PROFILE, phase=0.2, motor=RUBBING_MOTOR)], [55.0, 40.0])
    _claim_all_ok(out)


@case
def case_servo_drive_motor(engine: str, out: Out) -> None:
    _run_case(engine, out, [AngleDrive(0.3, 1.9, servo=PDServo(20.0, 1.0, 5.0), ramp_time=0.05, motor=MOTOR),
                            AngleDrive(0.25, PROFILE, servo=PDServo(40.0, 0.5, 8.0), motor=RUBBING_MOTOR)],
              [55.0, 40.0])
    _claim_all_ok(out)


@case
def case_no_drive(engine: str, out: Out) -> None:
    """No drive: the legs' asymmetric forces alone, a time ramp, a frequency schedule held at 0 Hz."""
    _run_case(engine, out, [None, None, None],
              [_asym(), PiecewiseLinearForce([0.0, 0.1], [30.0, 80.0], N),
               FrequencyForce([1.0, 2.0], [[30.0] * N, [80.0] * N], N, outside="hold")])
    _claim_all_ok(out)


@case
def case_mixed_drives(engine: str, out: Out) -> None:
    """Every drive kind in one batch (per-fish kinds side by side)."""
    _run_case(engine, out, [AngleDrive(0.3, 1.9), AngleDrive(0.25, PROFILE, ramp_time=0.05),
                            AngleDrive(0.2, PROFILE, servo=PDServo(40.0, 0.5, 8.0)),
                            TorqueDrive(1.5, PROFILE, phase=0.3, ramp_time=0.04), None,
                            TorqueDrive(0.4, 1.9, motor=MOTOR)], [55.0, _asym(), 40.0, 60.0, 30.0, 50.0])
    _claim_all_ok(out)


# ---- commands
@case
def case_schedule_constant(engine: str, out: Out) -> None:
    """A number, an (N, 2) array, a ConstantForce, a ConstantCommand."""
    _run_case(engine, out, [AngleDrive(0.3, 1.9)] * 4,
              [55.0, _asym(), ConstantForce([40.0, 50.0, 60.0], N), ConstantCommand(np.full((N, 2), 35.0))])
    _claim_all_ok(out)


@case
def case_schedule_time(engine: str, out: Out) -> None:
    """PiecewiseLinearForce: held before its first knot and after its last, per module and leg."""
    per_leg = np.stack([_asym(), _asym()[::-1], _asym()[:, ::-1]])
    _run_case(engine, out, [AngleDrive(0.3, 1.9), AngleDrive(0.3, PROFILE), TorqueDrive(1.0, 2.0)],
              [PiecewiseLinearForce([0.03, 0.08, 0.12], [30.0, 80.0, 45.0], N),
               PiecewiseLinearForce([0.0, 0.05, 0.1], per_leg, N),
               PiecewiseLinearForce([0.0, 0.5], [20.0, 90.0], N)])
    _claim_all_ok(out)


@case
def case_schedule_frequency_segment(engine: str, out: Out) -> None:
    """FrequencyForce and FrequencyFunctionForce: one command per segment of the drive's profile."""
    _run_case(engine, out, [AngleDrive(0.3, PROFILE), TorqueDrive(1.2, PROFILE), AngleDrive(0.3, 1.9)],
              [FrequencyForce([1.4, 2.2], [[20.0] * N, [90.0] * N], N),
               FrequencyFunctionForce(lambda f: 10.0 + 30.0 * f, N),
               FrequencyForce([1.4, 2.2], [[20.0] * N, [90.0] * N], N)])
    _claim_all_ok(out)


# ---- drivers
@case
def case_actuators_clip(engine: str, out: Out) -> None:
    """Clip mode with a hold band: commands above the range saturate, the drivers lag and rate-limit
    and hold while within the band."""
    _run_case(engine, out, [AngleDrive(0.3, PROFILE), AngleDrive(0.3, 1.9), TorqueDrive(1.0, PROFILE),
                            AngleDrive(0.25, 1.6)],
              [PiecewiseLinearForce([0.0, 0.1], [60.0, 140.0], N), PiecewiseLinearForce([0.0, 0.2], [40.0, 60.0], N),
               FrequencyForce([1.4, 2.2], [[15.0] * N, [99.0] * N], N), PiecewiseLinearForce([0.0, 0.1], [40.0, 0.0], N)],
              actuators=_bank("clip", hold_band=1.5))
    _claim_all_ok(out)
    actual = out.arrays["run.fish0.force_actual"]
    out.claim("clipped at 100 N", actual.max() <= 100.0 and out.arrays["run.fish0.force_command"].max() > 100.0)
    out.claim("clipped at 10 N", out.arrays["run.fish3.force_actual"].min() >= 10.0
              and out.arrays["run.fish3.force_command"].min() < 10.0)
    moves = np.diff(out.arrays["run.fish1.force_actual"], axis=0) != 0.0
    out.claim("the hold band stops a driver, which then moves", (~moves).any() and moves.any())


@case
def case_actuators_raise(engine: str, out: Out) -> None:
    """Raise mode with a hold band, every command inside the range, initial states off the command."""
    batch = _batch(engine, drives=[AngleDrive(0.3, PROFILE), TorqueDrive(1.0, 2.0)],
                   forces=[PiecewiseLinearForce([0.0, 0.1], [20.0, 95.0], N), 40.0],
                   actuators=_bank("raise", hold_band=2.0))
    x0 = np.zeros((2, batch.n_state))
    x0[:, batch.dynamics.force_slice] = [[30.0], [80.0]]
    out.trajectories("run", batch.run(0.2, record_every=2, x0=x0))
    out.state("after", batch)
    _claim_all_ok(out)


@case
def case_actuators_ideal(engine: str, out: Out) -> None:
    """Ideal drivers: the command is imposed at every stage and after every step."""
    _run_case(engine, out, [AngleDrive(0.3, 1.9), TorqueDrive(1.0, PROFILE)],
              [PiecewiseLinearForce([0.0, 0.1], [20.0, 95.0], N), FrequencyForce([1.4, 2.2], [[20.0] * N,
                                                                                              [90.0] * N], N)])
    _claim_all_ok(out)


# ---- fluids
FLUIDS = {
    "fluid-current": FluidSpec(current=(0.3, -0.1)),
    "fluid-current-against": FluidSpec(current=(-0.4, 0.05), added_mass=False),
    "fluid-no-added-mass": FluidSpec(added_mass=False),
    "fluid-no-drag": FluidSpec(drag=False),
    "fluid-no-lighthill": FluidSpec(lighthill=False),
    "fluid-lighthill-only": FluidSpec(added_mass=False, drag=False, current=(0.2, 0.0)),
    "fluid-dry-spec": FluidSpec.dry(),
    "fluid-none": None,
}


def _fluid_case(fluid):
    def run(engine: str, out: Out) -> None:
        _run_case(engine, out, [AngleDrive(0.3, 1.9), TorqueDrive(1.0, PROFILE), None], [55.0, 40.0, _asym()],
                  fluid=fluid)
        _claim_all_ok(out)
    return run


for _name, _fluid in FLUIDS.items():
    CASES[_name] = _fluid_case(_fluid)


# ---- preload
def _preload_case(policy: str):
    def run(engine: str, out: Out) -> None:
        """Fish 0 (10 N, 0.35 rad at 1.5 Hz) loses a leg's preload at 0.262 s, fish 1 never."""
        _run_case(engine, out, [AngleDrive(0.35, 1.5), AngleDrive(0.3, 1.9)], [10.0, 55.0], duration=0.3,
                  record_every=2, preload=policy)
        loss = out.arrays["after.first_loss"]
        if policy == "record":
            _claim_all_ok(out)
            out.claim("fish 0 lost a leg's preload", np.isfinite(loss[0]).any() and np.isnan(loss[1]).all())
        else:
            reasons = out.arrays["run.status.reason"].tolist()
            out.claim("fish 0 stopped at its preload loss, fish 1 went on", reasons == ["preload_lost", "ok"])
    return run


for _policy in ("record", "fatal", "stop"):
    CASES[f"preload-{_policy}"] = _preload_case(_policy)


@case
def case_preload_stop_in_periods(engine: str, out: Out) -> None:
    """The env's termination: preload "stop" inside advance periods; the stopped fish takes no more steps."""
    batch = _batch(engine, drives=[AngleDrive(0.35, 1.5), AngleDrive(0.3, 1.9)], forces=[10.0, 55.0],
                   preload="stop")
    batch.reset()
    for p in range(7):
        out.advance(f"period{p}", batch.advance(20))
        out.state(f"period{p}.after", batch)
    out.claim("fish 0 stopped mid-period", out.arrays["period6.after.status.reason"].tolist() == ["preload_lost", "ok"]
              and 0 < out.arrays["period6.after.steps"][0] < 140)


# ---- failures
@case
def case_fail_diverged(engine: str, out: Out) -> None:
    """Non-finite states: a torque drive far too strong, and a servo with a motor and an exact drive
    started at an absurd yaw rate; the other fish go on."""
    drives = [TorqueDrive(1e150, 1.9), AngleDrive(0.3, 1.9), AngleDrive(0.3, 1.9, servo=PDServo(40.0, 0.5, 8.0),
                                                                       motor=MOTOR),
              AngleDrive(0.3, 1.9, ramp_time=0.05), TorqueDrive(1.0, PROFILE)]
    batch = _batch(engine, drives=drives, forces=[55.0] * 5)
    v0 = np.zeros((5, batch.dynamics.nq))
    v0[2, 2] = v0[3, 2] = 1e160
    out.trajectories("run", batch.run(0.16, record_every=2, v0=v0))
    out.state("after", batch)
    reasons = out.arrays["run.status.reason"].tolist()
    out.claim("fish 0, 2, 3 diverged, 1 and 4 went on", reasons == ["diverged", "ok", "diverged", "diverged", "ok"])


@case
def case_fail_diverged_at_start(engine: str, out: Out) -> None:
    """A non-finite initial state fails the fish at t = 0 (the reset's check); it never steps."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), AngleDrive(0.3, 1.9)], forces=[55.0, 55.0])
    x0 = np.zeros((2, batch.n_state))
    x0[:, batch.dynamics.force_slice] = 55.0
    x0[0, 1] = np.nan
    batch.reset(x0=x0)
    out.state("reset", batch)
    out.advance("advance", batch.advance(30))
    out.state("after", batch)
    out.claim("fish 0 failed at 0", out.arrays["after.status.reason"].tolist() == ["diverged", "ok"]
              and out.arrays["after.steps"].tolist() == [0, 30])


@case
def case_fail_angle(engine: str, out: Out) -> None:
    """A fish driven far too hard leaves its angle range (at 0.184 s); one started at a module's
    limit moving outwards leaves it in its first step; the others go on."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), AngleDrive(1.5, 2.5), AngleDrive(0.3, 1.9)],
                   forces=[55.0, 10.0, 60.0])
    q0 = np.zeros((3, batch.dynamics.nq))
    v0 = np.zeros((3, batch.dynamics.nq))
    m = batch.dynamics.module_indices[1]
    q0[2, m], v0[2, m] = 0.62, 10.0
    out.trajectories("run", batch.run(0.3, record_every=4, q0=q0, v0=v0))
    out.state("after", batch)
    out.claim("fish 1 and 2 left the angle range", out.arrays["run.status.reason"].tolist() == ["ok", "angle", "angle"])


def _refusal_case(knots, values, drive, expect_time, expect_exact: bool = True):
    def run(engine: str, out: Out) -> None:
        batch = _batch(engine, drives=[drive, AngleDrive(0.3, 1.9)],
                       forces=[PiecewiseLinearForce(knots, values, N), 55.0], actuators=_bank("raise"))
        out.trajectories("run", batch.run(0.16, record_every=1))
        out.state("after", batch)
        out.claim("fish 0 refused, fish 1 went on", out.arrays["run.status.reason"].tolist() == ["actuator_range", "ok"])
        t = float(out.arrays["run.status.time"][0])
        out.claim(f"refused at {expect_time!r} s (got {t!r})", t == expect_time if expect_exact
                  else math.isclose(t, expect_time, rel_tol=0, abs_tol=1e-12))
    return run


_T_SWITCH = 0.0731
_BEFORE = float(np.nextafter(_T_SWITCH, -np.inf))
# a plain step: the ramp leaves the range at 0.05 s, refused at the stage t = 0.05 + dt / 2; one
# leaves it at 0.0515 s, refused at the step's last stage t + dt = 0.052; one falls below the range
CASES["fail-actuator-range"] = _refusal_case([0.0, 0.1], [50.0, 150.0], AngleDrive(0.3, 1.9), 0.051, False)
CASES["fail-actuator-range-last-stage"] = _refusal_case([0.0, 0.0515, 0.2], [50.0, 100.0, 150.0],
                                                        TorqueDrive(1.0, 1.9), 25 * DT + DT)
CASES["fail-actuator-range-below"] = _refusal_case([0.0, 0.1], [50.0, -50.0], AngleDrive(0.3, 1.9), 0.041, False)
# in step 36 (0.072-0.074 s), split at the switch 0.0731 s: refused in the part before the switch
# (stage 0.072 + 0.0011 / 2), at the impulse (the command jumps from 99 N to 101 N at the switch
# itself) and in the remainder after it (stage 0.0731 + 0.0009 / 2)
CASES["fail-actuator-range-before-switch"] = _refusal_case(
    [0.0, 0.0725, 0.2], [50.0, 100.0, 150.0], AngleDrive(0.3, PROFILE), 36 * DT + 0.5 * (_BEFORE - 36 * DT))
CASES["fail-actuator-range-at-impulse"] = _refusal_case(
    [0.0, _BEFORE, _T_SWITCH, 0.2], [50.0, 99.0, 101.0, 101.0], AngleDrive(0.3, PROFILE), _T_SWITCH)
CASES["fail-actuator-range-after-switch"] = _refusal_case(
    [0.0, 0.0733, 0.2], [50.0, 100.0, 150.0], AngleDrive(0.3, PROFILE), _T_SWITCH + 0.5 * (37 * DT - _T_SWITCH))
# a torque drive's switch has no impulse: the jump at the switch is refused in the remainder's first stage
CASES["fail-actuator-range-at-switch-no-impulse"] = _refusal_case(
    [0.0, _BEFORE, _T_SWITCH, 0.2], [50.0, 99.0, 101.0, 101.0], TorqueDrive(1.0, PROFILE), _T_SWITCH)


@case
def case_fail_actuator_range_at_start(engine: str, out: Out) -> None:
    """A command the drivers refuse at t = 0: the reset from q0 raises; from an x0 the abrupt drive's
    start impulse refuses it; a ramped drive from an x0 refuses it in the loop's first stage."""
    drives = [AngleDrive(0.3, 1.9), AngleDrive(0.3, 1.9, ramp_time=0.05)]
    above = ConstantForce(120.0, N)  # a constant number would be refused before the run (force_range)
    batch = _batch(engine, drives=drives, forces=[above, 55.0], actuators=_bank("raise"))
    out.call("run", lambda: batch.run(0.05), expect=(ActuatorRangeError,))
    x0 = np.zeros((1, batch.n_state))
    x0[0, batch.dynamics.force_slice] = 50.0
    out.call("reset_x0_abrupt", lambda: batch.reset([0], x0=x0), expect=(ActuatorRangeError,))
    ramped = _batch(engine, drives=[drives[1], drives[1]], forces=[above, 55.0], actuators=_bank("raise"))
    ramped.reset(x0=np.repeat(x0, 2, axis=0))
    out.state("ramped.reset", ramped)
    out.advance("ramped.advance", ramped.advance(10))
    out.state("ramped.after", ramped)
    out.claim("every refusal raised or stopped", out.arrays["run.raised"] != "" and out.arrays["reset_x0_abrupt.raised"]
              != "" and out.arrays["ramped.after.status.reason"].tolist() == ["actuator_range", "ok"])


# ---- resets
@case
def case_reset_default_and_partial(engine: str, out: Out) -> None:
    """reset() at rest; periods; some fish reset with new drives (a longer profile: the profile axis
    grows) and commands (more knots: the knot axis grows); periods again."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), TorqueDrive(1.0, 2.0), AngleDrive(0.2, 1.6)],
                   forces=[55.0, 40.0, PiecewiseLinearForce([0.0, 0.1], [30.0, 60.0], N)])
    batch.reset()
    out.state("reset", batch)
    out.advance("first", batch.advance(25))
    out.state("first.after", batch)
    batch.reset([0, 2], drives=[AngleDrive(0.25, PROFILE_CLOSE), AngleDrive(0.3, PROFILE, servo=PDServo(40.0, 0.5,
                                                                                                        8.0))],
                forces=[PiecewiseLinearForce([0.0, 0.02, 0.05, 0.09], [30.0, 70.0, 50.0, 90.0], N),
                        FrequencyForce([1.4, 2.2], [[20.0] * N, [90.0] * N], N)])
    out.state("partial", batch)
    for p in range(4):
        out.advance(f"period{p}", batch.advance(25))
        out.state(f"period{p}.after", batch)
    out.claim("every fish went on", np.all(out.arrays["period3.after.status.ok"]))


@case
def case_reset_x0(engine: str, out: Out) -> None:
    """run from given full states (forces off the command with drivers; a drive rate that differs
    from theta'(0): the start impulse from a moving state)."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), AngleDrive(0.3, 1.9, ramp_time=0.05), TorqueDrive(1.0, 2.0)],
                   forces=[55.0, 40.0, 60.0], actuators=_bank("clip", hold_band=0.5))
    rng = np.random.default_rng(7)
    x0 = np.zeros((3, batch.n_state))
    nq = batch.dynamics.nq
    x0[:, batch.dynamics.module_indices] = rng.uniform(-0.1, 0.1, (3, N))
    x0[:, nq:2 * nq] = rng.uniform(-0.2, 0.2, (3, nq))
    x0[:, batch.dynamics.force_slice] = rng.uniform(20.0, 90.0, (3, 2 * N))
    out.trajectories("run", batch.run(0.2, record_every=3, x0=x0))
    out.state("after", batch)
    _claim_all_ok(out)


@case
def case_reset_q0_v0(engine: str, out: Out) -> None:
    """run from q0 / v0: the forces settled on the command at 0, the prescribed entries, the impulse."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), AngleDrive(0.2, PROFILE, phase=-0.4),
                                   AngleDrive(0.3, 1.0, ramp_time=0.1), TorqueDrive(0.5, 1.0)],
                   forces=[55.0, 40.0, 60.0, _asym()], actuators=_bank("raise"))
    rng = np.random.default_rng(3)
    nq = batch.dynamics.nq
    q0 = np.zeros((4, nq))
    q0[:, 3:] = rng.uniform(-0.05, 0.05, (4, nq - 3))
    v0 = rng.uniform(-0.1, 0.1, (4, nq))
    out.trajectories("run", batch.run(0.2, record_every=3, q0=q0, v0=v0))
    out.state("after", batch)
    _claim_all_ok(out)


# ---- advance and run
@case
def case_advance_env_periods(engine: str, out: Out) -> None:
    """An env's loop: commands changed every period ((K, N, 2) and (K, N)), an ``active`` mask, the
    drivers lagging behind."""
    batch = _batch(engine, drives=[AngleDrive(0.3, PROFILE), AngleDrive(0.3, 1.9), TorqueDrive(1.0, PROFILE)],
                   forces=[55.0, 55.0, 55.0], actuators=_bank("clip", hold_band=1.0))
    batch.reset()
    commands = [np.array([30.0, 80.0, 50.0])[:, None, None] * np.ones((3, N, 2)), np.array([[90.0] * N, [20.0] * N,
                                                                                          [60.0] * N]),
                None, _asym()[None] * np.ones((3, 1, 1))]
    for p, forces in enumerate(commands):
        out.advance(f"period{p}", batch.advance(15, forces=forces))
        out.state(f"period{p}.after", batch)
    out.advance("masked", batch.advance(15, active=np.array([True, False, True])))
    out.state("masked.after", batch)
    out.claim("the mask held fish 1", out.arrays["masked.steps"].tolist() == [15, 0, 15])


@case
def case_advance_energetics(engine: str, out: Out) -> None:
    """advance(..., energetics=): every step recorded, the mean supply power of the drive motor and
    the legs' drivers (which pay when the command changes)."""
    energetics = EnergeticsSpec(DriveMotorSpec(RE40, 30.0, 0.8, regeneration="none"), LegDriverMotorSpec("self_locking"))
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), AngleDrive(0.2, PROFILE)], forces=[55.0, 40.0],
                   actuators=_bank("raise"))
    batch.reset()
    out.advance("held", batch.advance(30, energetics=energetics))
    out.advance("changed", batch.advance(30, forces=np.array([[[70.0, 70.0]] * N, [[40.0, 40.0]] * N]),
                                         energetics=energetics))
    out.advance("legs_only", batch.advance(20, forces=np.full((2, N, 2), 50.0),
                                           energetics=EnergeticsSpec(leg_driver=LegDriverMotorSpec("backdrivable"))))
    out.advance("none", batch.advance(5))
    out.state("after", batch)
    out.claim("the supply power was computed", out.arrays["changed.electrical_power"][0] > 0.0
              and np.all(out.arrays["legs_only.electrical_power"] != 0.0))


@case
def case_advance_clamped(engine: str, out: Out) -> None:
    """A clamped head (no root joints: no head surge in the period means)."""
    batch = _batch(engine, _fish(N, "clamped"), drives=[AngleDrive(0.3, 1.9), TorqueDrive(1.0, PROFILE), None],
                   forces=[55.0, 40.0, _asym()])
    batch.reset()
    for p in range(3):
        out.advance(f"period{p}", batch.advance(20, forces=np.full((3, N), 40.0 + 10.0 * p)))
        out.state(f"period{p}.after", batch)
    out.trajectories("run", batch.run(0.16, record_every=5))
    out.state("run.after", batch)
    _claim_all_ok(out)


@case
def case_run_record_every(engine: str, out: Out) -> None:
    """record_every = 7 over 100 steps: the last step recorded off the grid; another run after it."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), TorqueDrive(1.0, PROFILE)], forces=[55.0, 40.0])
    out.trajectories("run7", batch.run(0.2, record_every=7))
    out.state("run7.after", batch)
    out.trajectories("run1", batch.run(0.17, record_every=1))
    out.state("run1.after", batch)
    out.claim("7 records and the last", out.arrays["run7.n_records"].tolist() == [16, 16])


@case
def case_run_record_buffer_fills(engine: str, out: Out) -> None:
    """A record buffer smaller than the run (the streamed run's path, ``_run_blocks`` with a sink):
    a fish whose record is due on a full buffer stops before that step, the buffer is emptied, the
    run goes on. One fish fails mid-run (its last rows handed over then)."""
    batch = _batch(engine, drives=[AngleDrive(0.3, 1.9), AngleDrive(1.5, 2.5), TorqueDrive(1.0, PROFILE)],
                   forces=[55.0, 10.0, 40.0])
    batch.reset()
    chunks: list[tuple[int, np.ndarray]] = []
    records = np.zeros((3, 7, batch._rec_width))
    batch._run_blocks(120, 2, records, None, lambda k, rows: chunks.append((k, rows)))
    out.add("chunk_fish", [k for k, _ in chunks])
    out.add("chunk_rows", [rows.shape[0] for _, rows in chunks])
    for k in range(3):
        mine = [rows for j, rows in chunks if j == k]
        out.add(f"fish{k}.records", np.concatenate(mine) if mine else np.zeros((0, batch._rec_width)))
    out.state("after", batch)
    out.claim("the buffer filled several times", len(chunks) > 6)
    out.claim("fish 1 failed mid-run", out.arrays["after.status.reason"].tolist() == ["ok", "angle", "ok"])


# ---- module counts
def _modules_case(n_modules: int):
    def run(engine: str, out: Out) -> None:
        fish = _fish(n_modules)
        drives = [AngleDrive(0.3, 1.9), AngleDrive(0.25, PROFILE, ramp_time=0.05),
                  AngleDrive(0.2, PROFILE, servo=PDServo(40.0, 0.5, 8.0)), TorqueDrive(1.0, PROFILE), None]
        forces = [55.0, _asym(n_modules), FrequencyForce([1.4, 2.2], [[20.0] * n_modules, [90.0] * n_modules],
                                                         n_modules),
                  PiecewiseLinearForce([0.0, 0.05, 0.12], [30.0, 80.0, 45.0], n_modules), 40.0]
        batch = _batch(engine, fish, drives=drives, forces=forces,
                       actuators=_bank("clip", hold_band=0.5, n_modules=n_modules))
        out.trajectories("run", batch.run(0.16, record_every=2))
        out.state("after", batch)
        _claim_all_ok(out)
    return run


for _n in (1, 3, 5):
    CASES[f"modules-{_n}"] = _modules_case(_n)


# ---------------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", list(CASES))
def test_native_engine_is_numba_bit_for_bit(name: str) -> None:
    fn = CASES[name]
    ref = _engine_run(fn, "numba")
    got = _engine_run(fn, "native")
    _compare(ref, got)
    failed = [what for what, holds in ref.claims if not holds]
    assert not failed, f"the case no longer does what it is for: {failed}"


def _threads_case(threads: int):
    def run(engine: str, out: Out) -> None:
        drives = [AngleDrive(0.3, 1.6 + 0.05 * k) for k in range(3)] + [
            AngleDrive(0.25, PROFILE, ramp_time=0.05), TorqueDrive(1.0, PROFILE), AngleDrive(1.5, 2.5),
            AngleDrive(0.2, PROFILE, servo=PDServo(40.0, 0.5, 8.0), motor=MOTOR), None]
        forces = [20.0 + 12.0 * k for k in range(3)] + [_asym(), 40.0, 10.0, 50.0, 60.0]
        batch = _batch(engine, drives=drives, forces=forces, threads=threads, actuators=_bank("clip", hold_band=0.5))
        out.trajectories("run", batch.run(0.2, record_every=2))
        out.state("run.after", batch)
        batch.reset()
        for p in range(3):
            out.advance(f"period{p}", batch.advance(20, forces=np.full((8, N), 30.0 + 20.0 * p)))
            out.state(f"period{p}.after", batch)
    return run


def test_threads_do_not_change_a_bit() -> None:
    """Eight fish (one failing) with threads=1 and threads=2: each engine's two runs equal, and the
    native engine's equal to numba's at each thread count."""
    runs = {(engine, threads): _engine_run(_threads_case(threads), engine, f"{engine} (threads={threads})")
            for engine in ("numba", "native") for threads in (1, 2)}
    _compare(runs["numba", 1], runs["numba", 2])
    _compare(runs["numba", 1], runs["native", 1])
    _compare(runs["native", 1], runs["native", 2])
    _compare(runs["numba", 2], runs["native", 2])
    assert runs["numba", 1].arrays["run.status.reason"].tolist().count("angle") == 1


# ---------------------------------------------------------------- the single fish's kernel
def _single_fish_cases() -> dict[str, dict]:
    profile = FrequencyProfile((0.0, 0.25), (1.2, 1.9))
    return {
        "exact-ramp": dict(drive=AngleDrive(0.3, 1.6, ramp_time=0.5), forces=40.0),
        "exact-profile-schedule": dict(drive=AngleDrive(0.25, profile, ramp_time=0.1),
                                       forces=PiecewiseLinearForce([0.0, 0.2, 0.4], [20.0, 70.0, 45.0], 4)),
        "servo": dict(drive=AngleDrive(0.3, 1.7, servo=PDServo(4.0, 0.05, 0.2)),
                      forces=55.0),
        "torque": dict(drive=TorqueDrive(0.2, 1.5), forces=70.0),
        "no-drive-current": dict(drive=None, forces=30.0, fluid=FluidSpec(current=(0.2, -0.05))),
        "three-modules-dry": dict(drive=AngleDrive(0.2, 2.0), forces=50.0, n=3, fluid=None),
    }


@pytest.mark.parametrize("case", list(_single_fish_cases()))
def test_the_single_fish_kernel_is_numbas_bit_for_bit(case: str) -> None:
    """FishKernel.run (FishDynamics.derivative / evaluate) and FishKernel.rk4 (the fused
    FishDynamics.rk4_step, with and without k1) on the C engine equal numba's exactly."""
    from fishsim.sim import native
    from fishsim.sim.dynamics import FishDynamics

    if native.compiler() is None and not native.is_built():
        pytest.skip("no C compiler found: the C engine cannot be built here")
    spec = dict(_single_fish_cases()[case])
    n = spec.pop("n", 4)
    fluid = spec.pop("fluid", FluidSpec())
    got = {}
    for engine in ("numba", "native"):
        dyn = FishDynamics(default_fish(n), fluid=fluid, backend="numba", **spec)
        dyn._kernel.engine = engine
        x = dyn.initial_state()
        x[:dyn.nq] += 0.02 * np.sin(np.arange(dyn.nq))
        x[dyn.nq:2 * dyn.nq] += 0.1 * np.cos(np.arange(dyn.nq))
        rows = [dyn.derivative(0.31, x), dyn.evaluate(0.31, x).vdot]
        y, t = x.copy(), 0.0
        legs = np.zeros((dyn.n_modules, 2))
        for i in range(60):
            k1 = dyn.derivative(t, y) if i % 2 else None
            y = dyn.rk4_step(t, y, 2e-3, k1=k1, leg_force_out=legs)
            t += 2e-3
            rows += [y.copy(), legs.copy(), dyn.last_leg_force.copy()]
        got[engine] = rows
    for i, (a, b) in enumerate(zip(got["numba"], got["native"])):
        assert np.array_equal(a, b), f"{case}: output {i} differs by {np.max(np.abs(a - b)):.3g}"

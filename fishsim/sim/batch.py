"""Many fish of one topology in one compiled call: whole runs, or n steps at a time for envs.

:class:`BatchSimulator` advances K fish that share a :class:`~fishsim.body.FishSpec` and a
fluid, each with its own drive, internal-force command, initial state and (shared) linear
drivers, through the compiled loop of :mod:`fishsim.sim.compiled.batch`, parallel over fish.
Every fish gets the :class:`~fishsim.sim.Simulator`'s RK4 step and checks (finite state, valid
module angle range, preload policy, actuator range); a fish that fails stops with its own
reason and time while the others go on. ``BatchSimulator.run(...).trajectory(i)`` equals
``Simulator(fish, fluid, drive=drives[i], forces=forces[i], dt=dt).run(...)`` (``tests/test_batch.py``:
1e-9 relative; it is in fact the same arithmetic), and ``Simulator.run`` itself runs as a
batch of one.

Internal-force commands the compiled loop evaluates (anything else is refused with a
TypeError naming these): None (the middle of the fish's force range), a number or an array
broadcastable to (N, 2) N, :class:`fishsim.sim.ConstantCommand`,
:class:`fishsim.schedule.ConstantForce`, :class:`~fishsim.schedule.PiecewiseLinearForce` (in
time), and schedules of the drive frequency alone (:class:`~fishsim.schedule.FrequencyForce`,
:class:`~fishsim.schedule.FrequencyFunctionForce`), which are evaluated once per segment of the
drive's piecewise-constant frequency profile before the run.

Units SI (s, N, rad). Shapes: K fish, N modules, n_state = nq + nv + 2N.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fishsim.body import FishModel, FishSpec, build_model
from fishsim.drive import AngleDrive, Drive, TorqueDrive, motor_of
from fishsim.schedule import (
    ActuatorBank,
    ActuatorRangeError,
    ConstantForce,
    FrequencyForce,
    FrequencyFunctionForce,
    PiecewiseLinearForce,
    check_command_range,
)
from fishsim.schedule.base import ScheduleError
from fishsim.sim.dynamics import ConstantCommand, FishDynamics
from fishsim.sim.errors import SimulationError

DEFAULT_MAX_RECORD_BYTES = 16_000_000_000
"""Record memory a run may preallocate where the machine's memory is unknown, bytes."""


class RecordMemoryError(ValueError):
    """A run's preallocated record arrays would take more memory than allowed; the message
    gives the estimate and how to lower it."""


def record_memory_limit() -> int:
    """Most bytes of record arrays one ``BatchSimulator.run`` (or compiled ``Simulator.run``)
    may preallocate: half the machine's physical memory (``os.sysconf``), else
    :data:`DEFAULT_MAX_RECORD_BYTES`."""
    import os

    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2)
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return DEFAULT_MAX_RECORD_BYTES


def check_record_memory(n_fish: int, records: int, width: int, limit: float | None = None,
                        stream_hint: bool = False) -> int:
    """Bytes of ``n_fish`` x ``records`` x ``width`` float64 records, if within ``limit``
    (bytes; default :func:`record_memory_limit`).

    Raises:
        RecordMemoryError: over the limit; names the estimate, the limit and how to lower it.
    """
    need = int(n_fish) * int(records) * int(width) * 8
    limit = record_memory_limit() if limit is None else limit
    if need > limit:
        how = "raise record_every or shorten the duration" + (", or run fewer fish at once" if n_fish > 1 else "") \
            + (", or pass stream_to (records go to disk in chunks)" if stream_hint else "")
        raise RecordMemoryError(f"the run's records would take {need / 1e9:.3g} GB ({n_fish} fish x {records} records "
                                f"x {width} values x 8 bytes), more than the {limit / 1e9:.3g} GB allowed: {how}")
    return need
from fishsim.sim.simulator import check_profile, check_ramp, check_record_every, check_seconds
from fishsim.sim.timestep import check_time_step, drive_time_step
from fishsim.sim.trajectory import SERIES, Trajectory

__all__ = ["BatchSimulator", "BatchTrajectory", "BatchAdvance", "FishStatus", "PreloadPolicy", "RecordMemoryError",
           "check_record_memory", "record_memory_limit"]

PreloadPolicy = Literal["spec", "record", "fatal", "stop"]
"""What a leg at F_i <= 0 does: "record" its first time (Trajectory.preload_first_loss),
"fatal" stop the fish with a SimulationError, "stop" stop it with reason "preload_lost" (an
env's termination), "spec" (default) "fatal" if the FishSpec says so, else "record"."""

_SUPPORTED = ("None (mid-range)", "a number or an array broadcastable to (N, 2) N", "ConstantCommand",
              "ConstantForce", "PiecewiseLinearForce", "FrequencyForce", "FrequencyFunctionForce")
_STEPS_PER_CALL = 2048  # steps per compiled call in run(): progress granularity, negligible overhead


def _compiled():
    """The compiled modules (imported on first use: importing them loads numba)."""
    from fishsim.sim.compiled import actuators, batch, drive, integrator, schedule

    return actuators, batch, drive, integrator, schedule


class _NumbaLoop:
    """The numba engine's entry points under the names of :mod:`fishsim.sim.native`'s."""

    def __init__(self, batch_mod: Any, integ: Any) -> None:
        self.advance_batch_serial = batch_mod.advance_batch_serial
        self.initial_state = batch_mod.initial_state
        self.check_state = batch_mod.check_state
        self.apply_start = integ.apply_start
        self._parallel = batch_mod.advance_batch

    def advance_batch(self, *args: Any, threads: int | None = None) -> None:
        """The parallel loop (prange) on ``threads`` numba threads (None: numba's default)."""
        if threads is None:
            self._parallel(*args)
            return
        import numba

        previous = numba.get_num_threads()
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            self._parallel(*args)
        finally:
            numba.set_num_threads(previous)


@dataclass(frozen=True)
class FishStatus:
    """How one fish of a batch stands.

    Attributes:
        ok: True while the fish runs or after it finished; False once it failed.
        reason: "ok", "diverged" (non-finite state), "angle" (a module left its valid range),
            "preload_lost" (a leg's spring force F_i <= 0 under the "fatal" or "stop" policy) or
            "actuator_range" (a command the linear drivers refuse).
        time: when it failed, s (NaN when ok).
        error: the exception the single :class:`~fishsim.sim.Simulator` would have raised
            (:class:`~fishsim.sim.SimulationError`, :class:`~fishsim.schedule.ActuatorRangeError`
            or a ScheduleError for a non-finite command), None when ok.
        module, leg: the culprit's module (1-based) and leg (1, 2) where there is one, else None.
        value: the offending value (NaN when ok).
    """

    ok: bool
    reason: str
    time: float = math.nan
    error: Exception | None = None
    module: int | None = None
    leg: int | None = None
    value: float = math.nan

    def __str__(self) -> str:
        return "ok" if self.ok else str(self.error)


_OK = FishStatus(True, "ok")  # shared (frozen): an env's advance asks every period for every fish


@dataclass(frozen=True)
class BatchAdvance:
    """What one :meth:`BatchSimulator.advance` call did, per fish (arrays of shape (K,)).

    Attributes:
        steps: RK4 steps taken in this call.
        forward_speed: mean head surge velocity (head frame) over the steps' starts, m/s (0 if none).
        drive_power: mean drive power tau theta' over the steps' starts, W.
        positive_drive_power: mean of max(tau theta', 0), W.
        status: the :class:`FishStatus` of every fish after the call.
        electrical_power: mean power the supply pays under the call's ``energetics`` model
            (:mod:`fishsim.energetics`), W (K,); None without one.
    """

    steps: NDArray[np.int64]
    forward_speed: NDArray[np.float64]
    drive_power: NDArray[np.float64]
    positive_drive_power: NDArray[np.float64]
    status: tuple[FishStatus, ...]
    electrical_power: NDArray[np.float64] | None = None


class BatchTrajectory:
    """The recorded runs of a batch: ``len()`` fish, ``status[i]``, ``trajectory(i)``.

    ``trajectory(i)`` is a :class:`fishsim.sim.Trajectory` with every series of
    :data:`fishsim.sim.SERIES`; a fish that failed raises its error there unless
    ``allow_failed=True``, which returns its records up to the failure.
    """

    def __init__(self, records: NDArray[np.float64], n_records: NDArray[np.int64], first_loss: NDArray[np.float64],
                 status: tuple[FishStatus, ...], layout: dict[str, Any], dt: float, record_every: int) -> None:
        self._records = records
        self._n_records = n_records
        self._first_loss = first_loss
        self.status: tuple[FishStatus, ...] = status
        """Per fish: its :class:`FishStatus`."""
        self._layout = layout
        self.dt = dt
        self.record_every = record_every

    def __len__(self) -> int:
        return len(self.status)

    @property
    def ok(self) -> NDArray[np.bool_]:
        """(K,) True for the fish that finished their run."""
        return np.array([s.ok for s in self.status])

    def trajectory(self, i: int, *, allow_failed: bool = False) -> Trajectory:
        """Fish i's :class:`~fishsim.sim.Trajectory` (raises its error if it failed, unless
        ``allow_failed``; then its records up to the failure)."""
        if not 0 <= i < len(self):
            raise IndexError(f"fish index {i} is outside the batch of {len(self)}")
        status = self.status[i]
        if not status.ok and not allow_failed:
            raise status.error  # type: ignore[misc]
        rows = self._records[i, :self._n_records[i]]
        if rows.shape[0] == 0:
            raise ValueError(f"fish {i} recorded nothing (it failed at t = {status.time:.6g} s)")
        return trajectory_from_records(rows, self._layout, dt=self.dt, record_every=self.record_every,
                                       first_loss=self._first_loss[i].copy())


def trajectory_from_records(rows: NDArray[np.float64], layout: dict[str, Any], *, dt: float, record_every: int,
                            first_loss: NDArray[np.float64]) -> Trajectory:
    """A :class:`~fishsim.sim.Trajectory` from compiled record rows (T, W) (the series of
    ``Simulator.record``, derived the same way)."""
    return Trajectory(**series_from_records(rows, layout), dt=dt, record_every=int(record_every),
                      integrator="rk4", preload_first_loss=first_loss)


def series_from_records(rows: NDArray[np.float64], layout: dict[str, Any]) -> dict[str, NDArray[Any]]:
    """Every series of :data:`fishsim.sim.SERIES` from record rows (T, W)."""
    nq, nv, n_mod, n_seg = layout["nq"], layout["nv"], layout["n_modules"], layout["n_bodies"]
    n_state = nq + nv + 2 * n_mod
    T = rows.shape[0]
    c = 0

    def take(width: int, shape: tuple[int, ...] = ()) -> NDArray[np.float64]:
        nonlocal c
        block = rows[:, c:c + width]
        c += width
        return np.ascontiguousarray(block).reshape((T,) + shape) if shape else np.ascontiguousarray(block[:, 0])

    t = take(1)
    x = take(n_state, (n_state,))
    drive_angle, drive_rate, drive_torque, drive_frequency = take(1), take(1), take(1), take(1)
    kinetic, added, spring = take(1), take(1), take(1)
    command = take(2 * n_mod, (n_mod, 2))
    actual = take(2 * n_mod, (n_mod, 2))
    module = take(5 * n_mod, (n_mod, 5))
    wrench = take(3 * n_seg, (n_seg, 3))
    tail_force = take(2, (2,))
    frames = take(2 * (n_seg + 1), (n_seg + 1, 2))
    q = np.ascontiguousarray(x[:, :nq])
    v = np.ascontiguousarray(x[:, nq:nq + nv])
    root = layout["root_indices"]
    if root.size:
        pose, vel = q[:, root], v[:, root]
        c_yaw, s_yaw = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        vel_head = np.stack([c_yaw * vel[:, 0] + s_yaw * vel[:, 1], -s_yaw * vel[:, 0] + c_yaw * vel[:, 1],
                             vel[:, 2]], axis=1)
    else:
        pose = vel = vel_head = np.zeros((T, 3))
    mi = layout["module_indices"]
    leg_force = np.ascontiguousarray(module[:, :, 3:5])
    k_a = np.ascontiguousarray(module[:, :, 1])
    k_p = np.ascontiguousarray(module[:, :, 2])
    segment_position = np.ascontiguousarray(frames[:, :n_seg])
    series = {
        "t": t, "q": q, "v": v, "base_pose": pose, "base_velocity_world": vel, "base_velocity_head": vel_head,
        "joint_angle": q[:, mi], "joint_rate": v[:, mi],
        "drive_angle": drive_angle, "drive_rate": drive_rate, "drive_torque": drive_torque,
        "drive_power": drive_torque * drive_rate, "drive_frequency": drive_frequency,
        "force_command": command, "force_actual": actual, "leg_force": leg_force, "preload_lost": leg_force <= 0.0,
        "module_torque": np.ascontiguousarray(module[:, :, 0]), "stiffness": k_a + k_p,
        "stiffness_active": k_a, "stiffness_passive": k_p,
        "fluid_wrench": wrench, "tail_force": tail_force, "segment_position": segment_position,
        "head_position": np.ascontiguousarray(segment_position[:, 0]),
        "tail_position": np.ascontiguousarray(frames[:, n_seg]),
        "kinetic_energy": kinetic, "added_mass_energy": added, "spring_energy": spring,
    }
    assert set(series) == set(SERIES)
    return series


class BatchSimulator:
    """K fish of one topology advanced together by the compiled loop (RK4, fixed step).

    Args:
        fish: the fish every member of the batch is (FishSpec or FishModel).
        fluid: None (dry) or a ``fishsim.hydro.FluidSpec`` (shared by all fish).
        drives: one drive per fish (None, a TorqueDrive or an AngleDrive, exact or servo);
            the batch size K is its length.
        forces: one internal-force command per fish (see the module docstring for the kinds),
            or None for every fish at the middle of the force range.
        dt: RK4 step, s (> 0).
        actuators: a ``fishsim.schedule.ActuatorBank`` shared by all fish (actual forces lag
            the command, as ODE states), or None for ideal drivers.
        preload: :data:`PreloadPolicy`.
        threads: threads for the batch (None: all cores). Results do not depend on it.
        allow_large_dt: run even with a dt the time-step guard refuses
            (:func:`fishsim.sim.timestep.check_time_step`; results untrustworthy).
        engine: "native" (the C engine, :mod:`fishsim.sim.native`), "numba"
            (:mod:`fishsim.sim.compiled`) or None: ``$FISHSIM_ENGINE``, default "auto" (native
            where a C compiler is found). The two give the same numbers bit for bit.

    Raises:
        ValueError / TypeError: mismatched lengths, an unsupported command kind, a constant
            force outside the fish's actuator range (naming fish, module and leg).
        fishsim.sim.timestep.TimeStepError: dt outside RK4's accuracy region for this fish.
        ActuatorRangeError: a schedule's knot or segment value outside the drivers' range.
    """

    def __init__(self, fish: FishSpec | FishModel, *, fluid: Any = None, drives: Sequence[Drive | None],
                 forces: Sequence[Any] | None = None, dt: float = 1e-3, actuators: ActuatorBank | None = None,
                 preload: PreloadPolicy = "spec", threads: int | None = None, allow_large_dt: bool = False,
                 engine: Literal["auto", "native", "numba"] | None = None) -> None:
        if getattr(fluid, "model", "strip") == "panel" or getattr(fluid, "stateful", False):
            raise ValueError("BatchSimulator runs the strip fluid only (its compiled kernel); run the panel fluid "
                             "(FluidSpec(model='panel')) through fishsim.sim.Simulator")
        if isinstance(drives, (TorqueDrive, AngleDrive)) or drives is None:
            raise TypeError("drives must be a sequence with one drive (or None) per fish")
        drives = list(drives)
        if not drives:
            raise ValueError("a batch needs at least one fish: drives is empty")
        if forces is None:
            forces = [None] * len(drives)
        forces = list(forces)
        if len(forces) != len(drives):
            raise ValueError(f"give one forces entry per fish: {len(drives)} drives but {len(forces)} forces")
        fish_model = fish if isinstance(fish, FishModel) else build_model(fish)
        template = FishDynamics(fish_model, fluid=fluid, actuators=actuators, backend="numba")
        self._init(template, drives, forces, dt, actuators, preload, threads, engine)
        # the time-step guard for the stiffest body any fish may reach (the top of the force
        # range); the drive joint counts as held only if every fish has an exact angle drive;
        # the fastest drive frequency of any fish must be resolved (a torque drive of that
        # profile stands for it where the joint is free)
        held = all(isinstance(d, AngleDrive) and d.is_constraint for d in drives)
        fastest = max(drives, key=lambda d: drive_time_step(d)[0])
        if fastest is not None and not held:
            fastest = TorqueDrive(0.0, fastest.profile)
        self.time_step_limit = check_time_step(self.dt, fish_model, fluid, drive=fastest,
                                               actuators=actuators, allow_large_dt=bool(allow_large_dt))

    @classmethod
    def from_dynamics(cls, dynamics: FishDynamics, dt: float, *, preload: PreloadPolicy = "spec",
                      engine: Literal["auto", "native", "numba"] | None = None) -> BatchSimulator:
        """A batch of one from a ready FishDynamics (numba backend): its fish, fluid, drive,
        command and actuators (what :meth:`fishsim.sim.Simulator.run` uses)."""
        self = cls.__new__(cls)
        self._init(dynamics, [dynamics.drive], [dynamics.schedule], dt, dynamics.actuators, preload, 1, engine)
        return self

    # ------------------------------------------------------------------ construction
    def _init(self, template: FishDynamics, drives: list, forces: list, dt: float, actuators: Any,
              preload: str, threads: int | None, engine: str | None = None) -> None:
        if getattr(template, "_kernel", None) is None:
            raise ValueError("BatchSimulator needs the compiled kernel (numba); it is not available here")
        dt = check_seconds("dt", dt)
        act_mod, batch_mod, drive_mod, integ, _ = _compiled()
        self._act_mod, self._batch, self._drive_mod, self._integ = act_mod, batch_mod, drive_mod, integ
        self.dt = float(dt)
        self.dynamics = template
        spec = template.spec
        self.fish = template.fish
        self.n_fish = len(drives)
        n_mod = template.n_modules
        self.n_modules = n_mod
        self.n_state = template.n_state
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads must be None or an integer >= 1, got {threads!r}")
        self.threads = threads
        policies = ("spec", "record", "fatal", "stop")
        if preload not in policies:
            raise ValueError(f"preload must be one of {policies}, got {preload!r}")
        if preload == "spec":
            preload = "fatal" if spec.preload_loss_fatal else "record"
        self.preload = preload
        kernel = template._kernel
        self._ints, self._floats = kernel._ints, kernel._floats
        base = kernel._buffer.__array_interface__["data"][0]

        def offset(view: NDArray[np.float64]) -> int:
            return (view.__array_interface__["data"][0] - base) // 8

        self._boff = np.array([offset(kernel.forces), offset(kernel.drive), offset(kernel.module_out),
                               offset(kernel.scalars), offset(kernel.pos), offset(kernel.seg_wrench),
                               offset(kernel.tail_world), offset(kernel.mats), offset(kernel.vecs)], dtype=np.int64)
        self._buffer_size = kernel._buffer.size
        root = np.asarray(template.root_indices)
        if actuators is not None and not isinstance(actuators, ActuatorBank):
            raise TypeError(f"actuators must be None or an ActuatorBank, got {type(actuators).__name__}")
        if actuators is not None and actuators.n_modules != n_mod:
            raise ValueError(f"actuators drive {actuators.n_modules} modules, the fish has {n_mod}")
        self.actuators = actuators
        mode = act_mod.ACTUATORS_IDEAL if actuators is None else (
            act_mod.ACTUATORS_CLIP if actuators.out_of_range == "clip" else act_mod.ACTUATORS_RAISE)
        self._bank = np.zeros((5, n_mod, 2))
        if actuators is not None:
            self._bank[0], self._bank[1] = actuators.force_min, actuators.force_max
            self._bank[2], self._bank[3] = actuators.rate_limit, actuators._inv_time_constant
            self._bank[4] = actuators.hold_band
        n_seg = template.n_bodies
        preload_code = {"record": batch_mod.PRELOAD_RECORD, "fatal": batch_mod.PRELOAD_FATAL,
                        "stop": batch_mod.PRELOAD_STOP}[preload]
        self._rec_width = batch_mod.record_width(self.n_state, n_mod, n_seg)
        meta = np.zeros(integ.N_META, dtype=np.int64)
        meta[integ.M_NQ], meta[integ.M_NV], meta[integ.M_NMOD] = template.nq, template.nv, n_mod
        meta[integ.M_DRIVE], meta[integ.M_NSTATE], meta[integ.M_ACTUATORS] = template.drive_index, self.n_state, mode
        meta[integ.M_PRELOAD] = preload_code
        meta[integ.M_ROOT_X] = root[0] if root.size else -1
        meta[integ.M_ROOT_Y] = root[1] if root.size else -1
        meta[integ.M_ROOT_YAW] = root[2] if root.size else -1
        meta[integ.M_NSEG], meta[integ.M_NFRAME], meta[integ.M_REC_WIDTH] = n_seg, n_seg + 1, self._rec_width
        self._meta = meta
        self._module_index = np.ascontiguousarray(template.module_indices, dtype=np.int64)
        self._angle_limit = np.ascontiguousarray(template.angle_limit, dtype=float)
        self._layout = {"nq": template.nq, "nv": template.nv, "n_modules": n_mod, "n_bodies": n_seg,
                        "root_indices": root, "module_indices": np.asarray(template.module_indices)}
        K = self.n_fish
        self._buf = np.zeros((K, self._buffer_size))
        self._work = np.zeros((K, batch_mod.N_WORK, self.n_state))
        self._scratch = np.zeros((K, 2, n_mod, 2))
        self._x = np.zeros((K, self.n_state))
        self._state_i = np.zeros((K, batch_mod.N_STATE_I), dtype=np.int64)
        self._state_f = np.full((K, batch_mod.N_STATE_F), np.nan)
        self._first_loss = np.full((K, n_mod, 2), np.nan)
        self._acc = np.zeros((K, 4))
        self._drives: list[Drive | None] = [None] * K
        self._forces: list[Any] = [None] * K
        self._pack_drives(range(K), drives)
        self._pack_forces(range(K), forces)
        self._started = np.zeros(K, dtype=bool)
        from fishsim.sim.warmup import ensure_compiled

        # after the checks: a bad input is said before a first compile
        ensure_compiled("batch", engine=engine)
        from fishsim.sim import native

        # chosen after the build: "auto" falls back to numba where the C engine did not build
        self.engine = native.engine_choice(engine)
        self._loop = native.NativeLoop() if self.engine == "native" else _NumbaLoop(batch_mod, integ)

    def _pack_drives(self, indices: Sequence[int] | range, drives: Sequence[Drive | None]) -> None:
        """(Re)build the drive arrays of the given fish (grows the profile axis if needed)."""
        dm = self._drive_mod
        drives = list(drives)
        for d in drives:
            if d is not None and not isinstance(d, (TorqueDrive, AngleDrive)):
                raise TypeError(f"a drive must be None, a TorqueDrive or an AngleDrive, got {type(d).__name__}")
        need = max([len(d.profile.times) for d in drives if d is not None] + [1])
        if not hasattr(self, "_profile"):
            K = self.n_fish
            self._dkind = np.zeros(K, dtype=np.int64)
            self._drive_f = np.zeros((K, dm.N_DRIVE_F))
            self._profile = np.zeros((K, 3, need))
            self._n_prof = np.ones(K, dtype=np.int64)
        elif need > self._profile.shape[2]:
            grown = np.zeros((self.n_fish, 3, need))
            grown[:, :, :self._profile.shape[2]] = self._profile
            self._profile = grown
        for k, d in zip(indices, drives):
            self._drives[k] = d
            self._profile[k] = 0.0
            self._drive_f[k] = 0.0
            if d is None:
                self._dkind[k] = dm.DRIVE_NONE
                self._n_prof[k] = 1
                continue
            prof = d.profile
            p = len(prof.times)
            self._profile[k, 0, :p] = prof.times
            self._profile[k, 1, :p] = prof.frequencies
            self._profile[k, 2, :p] = prof._phase_at_switch
            self._n_prof[k] = p
            self._drive_f[k, :3] = (d.amplitude, d.phase, d.ramp_time)
            if isinstance(d, TorqueDrive):
                self._dkind[k] = dm.DRIVE_TORQUE
            elif d.servo is None:
                self._dkind[k] = dm.DRIVE_EXACT
            else:
                self._dkind[k] = dm.DRIVE_SERVO
                self._drive_f[k, 3:6] = (d.servo.stiffness, d.servo.damping, d.servo.torque_limit)
            motor = motor_of(d)
            if motor is not None and self._dkind[k] != dm.DRIVE_EXACT:
                m = motor.motor
                self._drive_f[k, dm.MOTOR:dm.MOTOR_ARMATURE + 1] = (
                    1.0, motor.gear_ratio, motor.gear_efficiency, m.torque_constant, m.resistance,
                    m.viscous_friction, m.coulomb_friction, motor.supply_voltage, motor.current_limit,
                    motor.reflected_inertia)

    def _pack_forces(self, indices: Sequence[int] | range, forces: Sequence[Any]) -> None:
        """(Re)build the command arrays of the given fish (grows the knot axis if needed)."""
        _, _, _, _, sm = _compiled()
        n_mod = self.n_modules
        packed = []
        for k, entry in zip(indices, forces):
            packed.append((k, entry) + self._pack_one_command(k, entry, sm))
        need = max([p[3].shape[0] for p in packed] + [2])
        if not hasattr(self, "_knot_f"):
            K = self.n_fish
            self._skind = np.zeros(K, dtype=np.int64)
            self._knot_t = np.zeros((K, need))
            self._knot_f = np.zeros((K, need, n_mod, 2))
            self._n_knots = np.ones(K, dtype=np.int64)
        elif need > self._knot_t.shape[1]:
            t_grown = np.zeros((self.n_fish, need))
            f_grown = np.zeros((self.n_fish, need, n_mod, 2))
            t_grown[:, :self._knot_t.shape[1]] = self._knot_t
            f_grown[:, :self._knot_f.shape[1]] = self._knot_f
            self._knot_t, self._knot_f = t_grown, f_grown
        for k, entry, kind, times, values in packed:
            self._forces[k] = entry
            self._skind[k] = kind
            self._knot_t[k] = 0.0
            self._knot_f[k] = 0.0
            q = values.shape[0]
            self._knot_t[k, :times.shape[0]] = times
            self._knot_f[k, :q] = values
            self._n_knots[k] = max(times.shape[0], 1)

    def _pack_one_command(self, k: int, entry: Any, sm: Any) -> tuple[int, NDArray[np.float64], NDArray[np.float64]]:
        n_mod = self.n_modules
        if isinstance(entry, (ConstantCommand, ConstantForce)):
            values = np.asarray(entry.forces if isinstance(entry, ConstantCommand) else entry.force, dtype=float)
            return sm.SCHEDULE_CONSTANT, np.zeros(1), np.broadcast_to(values, (n_mod, 2))[None].copy()
        if isinstance(entry, PiecewiseLinearForce):
            self._check_range(k, entry.times, entry.forces)
            return sm.SCHEDULE_TIME, np.asarray(entry.times, dtype=float), np.asarray(entry.forces, dtype=float)
        if isinstance(entry, (FrequencyForce, FrequencyFunctionForce)):
            drive = self._drives[k]
            if drive is None:
                times, freqs = (0.0,), (0.0,)
            else:
                times, freqs = drive.profile.times, drive.profile.frequencies
            values = np.array([np.asarray(entry.command(t, f), dtype=float) for t, f in zip(times, freqs)])
            if values.shape[1:] != (n_mod, 2):
                raise ValueError(f"fish {k}: the schedule gives commands of shape {values.shape[1:]}, "
                                 f"expected (N, 2) = ({n_mod}, 2)")
            self._check_range(k, times, values)
            return sm.SCHEDULE_SEGMENT, np.asarray(times, dtype=float), values
        if entry is None or isinstance(entry, (int, float, np.integer, np.floating, np.ndarray, list, tuple)):
            if isinstance(entry, bool):
                raise TypeError(f"fish {k}: forces must be numbers in N, got {entry!r}")
            # the same coercion and range check as FishDynamics (a constant outside force_range fails)
            try:
                command = self.dynamics._coerce_schedule(entry)
            except ValueError as exc:
                raise ValueError(f"fish {k}: {exc}") from None
            return sm.SCHEDULE_CONSTANT, np.zeros(1), np.array(command.forces)[None]
        raise TypeError(f"fish {k}: the compiled batch cannot evaluate a {type(entry).__name__} command; "
                        f"use one of: {', '.join(_SUPPORTED)}")

    def _check_range(self, k: int, times: Any, values: Any) -> None:
        """With ideal drivers, a schedule's values (its knots, or its value per frequency segment)
        inside the fish's force_range, before the run: the compiled loop checks only an
        ActuatorBank's range (per fish, at run time)."""
        if self.actuators is None:
            check_command_range(values, times, *self.dynamics.spec.force_range)

    # ------------------------------------------------------------------ state
    @property
    def x(self) -> NDArray[np.float64]:
        """(K, n_state) a copy of every fish's state [q, v, actual leg forces], SI."""
        return self._x.copy()

    @property
    def t(self) -> NDArray[np.float64]:
        """(K,) every fish's time, s (its step count times dt)."""
        return self._state_i[:, self._batch.S_STEP] * self.dt

    @property
    def steps(self) -> NDArray[np.int64]:
        """(K,) RK4 steps every fish has taken since its reset."""
        return self._state_i[:, self._batch.S_STEP].copy()

    @property
    def status(self) -> tuple[FishStatus, ...]:
        """Per fish: its :class:`FishStatus`."""
        return tuple(self._status(k) for k in range(self.n_fish))

    @property
    def drives(self) -> tuple[Drive | None, ...]:
        """Per fish: its drive."""
        return tuple(self._drives)

    def __len__(self) -> int:
        return self.n_fish

    def reset(self, indices: Sequence[int] | None = None, *, x0: ArrayLike | None = None,
              q0: ArrayLike | None = None, v0: ArrayLike | None = None,
              drives: Sequence[Drive | None] | None = None, forces: Sequence[Any] | None = None) -> None:
        """Restart the given fish (default all) at t = 0, optionally with new drives and commands.

        Args:
            indices: fish to reset.
            x0: full initial states (len(indices), n_state), used as given apart from the
                prescribed entries; or q0 / v0 (len(indices), nq) with the forces settled on the
                command at t = 0 (``FishDynamics.initial_state``). Default: straight, at rest.
            drives, forces: replacements for those fish (one entry each).

        Raises:
            ActuatorRangeError / ScheduleError: a fish's command at t = 0 refused by the drivers.
        """
        idx = list(range(self.n_fish)) if indices is None else [int(i) for i in indices]
        for i in idx:
            if not 0 <= i < self.n_fish:
                raise IndexError(f"fish index {i} is outside the batch of {self.n_fish}")
        if drives is not None:
            drives = list(drives)
            if len(drives) != len(idx):
                raise ValueError(f"reset: {len(idx)} fish but {len(drives)} drives")
            self._pack_drives(idx, drives)
            if forces is None:  # schedules of the drive frequency follow the new profiles
                self._pack_forces(idx, [self._forces[i] for i in idx])
        if forces is not None:
            forces = list(forces)
            if len(forces) != len(idx):
                raise ValueError(f"reset: {len(idx)} fish but {len(forces)} forces")
            self._pack_forces(idx, forces)
        nq = self.dynamics.nq
        given = {}
        for name, arr, width in (("x0", x0, self.n_state), ("q0", q0, nq), ("v0", v0, nq)):
            if arr is not None:
                a = np.asarray(arr, dtype=float)
                if a.shape != (len(idx), width):
                    raise ValueError(f"{name} must have shape ({len(idx)}, {width}), got {a.shape}")
                given[name] = a
        b = self._batch
        bad = np.zeros(2)
        for n, k in enumerate(idx):
            x = np.zeros(self.n_state)
            if "x0" in given:
                x[:] = given["x0"][n]
            else:
                if "q0" in given:
                    x[:nq] = given["q0"][n]
                if "v0" in given:
                    x[nq:2 * nq] = given["v0"][n]
            # the prescribed entries and an abrupt exact drive's start impulse (FishDynamics.apply_start);
            # without x0 first the forces settled on the command at 0
            start = self._loop.apply_start if "x0" in given else self._loop.initial_state
            code = start(x, self._work[k, b._W_SCRATCH], self._meta, self._ints, self._floats, self._buf[k], self._boff,
                         self._dkind[k], self._drive_f[k], self._profile[k], self._n_prof[k], self._skind[k],
                         self._knot_t[k], self._knot_f[k], self._n_knots[k], self._bank, self._scratch[k], bad)
            if code:
                raise self._refusal(code, 0.0, bad[0], k)
            self._x[k] = x
            self._state_i[k] = 0
            self._state_i[k, b.S_SWITCH] = 1
            self._state_f[k] = np.nan
            self._first_loss[k] = np.nan
            self._started[k] = True
            # the Simulator checks the initial state too: a bad one fails the fish at t = 0
            self._loop.check_state(0.0, self._x[k], self._module_index, self._angle_limit, self._state_i[k], self._state_f[k])

    # ------------------------------------------------------------------ stepping
    def _call(self, n_steps: int, end_step: NDArray[np.int64], final_record: bool, record_every: int,
              active: NDArray[np.bool_], records: NDArray[np.float64]) -> None:
        args = (n_steps, self.dt, end_step, final_record, record_every, active, self._x, self._meta, self._ints,
                self._floats, self._buf, self._boff, self._module_index, self._angle_limit, self._dkind,
                self._drive_f, self._profile, self._n_prof, self._skind, self._knot_t, self._knot_f, self._n_knots,
                self._bank, self._state_i, self._state_f, self._first_loss, self._acc, records, self._work,
                self._scratch)
        if self.n_fish == 1 or self.threads == 1:
            self._loop.advance_batch_serial(*args)
        else:
            self._loop.advance_batch(*args, threads=self.threads)

    def advance(self, n_steps: int, *, forces: ArrayLike | None = None,
                active: ArrayLike | None = None, energetics: Any = None) -> BatchAdvance:
        """Advance every running fish by n RK4 steps (an env's control period).

        Args:
            n_steps: steps (>= 1) of dt.
            forces: new constant commands (K, N, 2) N (or (K, N): both legs), held for these
                steps and after (an env's action); None keeps each fish's command.
            active: (K,) bool, the fish to advance (default all that run).
            energetics: a :class:`fishsim.energetics.EnergeticsSpec`: the call records every step
                and :attr:`BatchAdvance.electrical_power` is the mean supply power over the steps'
                starts (:func:`fishsim.energetics.energetics_series` on those records; a drive motor
                needs each fish's exact angle drive), or None.

        Returns:
            :class:`BatchAdvance` with the steps taken and the period means.

        Raises:
            ValueError: bad ``n_steps`` or ``forces`` shape, or a non-finite force (N) for a fish
                that advances (naming the fish, module and leg).
        """
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        if not self._started.all():
            raise RuntimeError(f"call reset() first: fish {np.flatnonzero(~self._started).tolist()} were never reset")
        K, n_mod = self.n_fish, self.n_modules
        if forces is not None:
            f = np.asarray(forces, dtype=float)
            if f.shape == (K, n_mod):
                f = np.repeat(f[:, :, None], 2, axis=2)
            if f.shape != (K, n_mod, 2):
                raise ValueError(f"forces must have shape ({K}, {n_mod}, 2) or ({K}, {n_mod}) N, got {f.shape}")
            moving = np.ones(K, dtype=bool) if active is None else np.asarray(active, dtype=bool).reshape(K)
            bad = ~np.isfinite(f) & moving[:, None, None]
            if bad.any():  # not a divergence: the command itself is not a number
                k, j, i = (int(v) for v in np.argwhere(bad)[0])
                raise ValueError(f"forces must be finite numbers in N: fish {k}, module {j + 1}, leg {i + 1} is "
                                 f"commanded {f[k, j, i]}")
            self._skind[:] = _compiled()[4].SCHEDULE_CONSTANT
            self._knot_f[:, 0] = f
            self._n_knots[:] = 1
            for k in range(K):
                self._forces[k] = f[k].copy()
        mask = np.ones(K, dtype=bool) if active is None else np.asarray(active, dtype=bool).reshape(K).copy()
        before = self._state_i[:, self._batch.S_STEP].copy()
        self._acc[:] = 0.0
        never = np.full(K, np.iinfo(np.int64).max, dtype=np.int64)
        records = np.zeros((K, int(n_steps) if energetics is not None else 0, self._rec_width))
        self._state_i[:, self._batch.S_RECORDS] = 0
        self._call(int(n_steps), never, False, 1, mask, records)
        samples = self._acc[:, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(samples[:, None] > 0, self._acc[:, 1:] / np.maximum(samples, 1.0)[:, None], 0.0)
        electrical = None if energetics is None else self._electrical_power(energetics, records, mask)
        return BatchAdvance(steps=self._state_i[:, self._batch.S_STEP] - before, forward_speed=mean[:, 0],
                            positive_drive_power=mean[:, 1], drive_power=mean[:, 2], status=self.status,
                            electrical_power=electrical)

    def _electrical_power(self, energetics: Any, records: NDArray[np.float64], mask: NDArray[np.bool_]
                          ) -> NDArray[np.float64]:
        """(K,) mean supply power over each advanced fish's recorded step starts, W (0 with no step)."""
        from fishsim.energetics import mean_supply_power

        out = np.zeros(self.n_fish)
        n_rec = self._state_i[:, self._batch.S_RECORDS]
        for k in np.flatnonzero(mask & (n_rec > 0)):
            series = series_from_records(records[k, :n_rec[k]], self._layout)
            out[k] = mean_supply_power(series, self.fish.spec, energetics, self._drives[k])
        return out

    def run(self, duration: float, *, record_every: int = 1, x0: ArrayLike | None = None,
            q0: ArrayLike | None = None, v0: ArrayLike | None = None,
            progress: Callable[[float, float], None] | None = None,
            max_record_bytes: float | None = None) -> BatchTrajectory:
        """Simulate every fish for ``duration`` seconds from t = 0 (each from its initial state).

        Args:
            duration: s (> 0), rounded to a whole number of steps (at least one).
            record_every: record every k-th step (k >= 1); t = 0 and the last step are recorded.
            x0 / q0 / v0: initial states, as :meth:`reset` ((K, n_state) / (K, nq)).
            progress: called as progress(t, t_end) (s) after every block of steps.
            max_record_bytes: most bytes the preallocated records (K x records x width float64)
                may take (default :func:`record_memory_limit`: half the physical memory).

        Returns:
            :class:`BatchTrajectory`.

        Raises:
            RecordMemoryError: the records would take more than ``max_record_bytes`` (checked
                before anything runs; the message gives the estimate and how to lower it).
        """
        duration = check_seconds("duration", duration)
        record_every = check_record_every(record_every)
        n_steps = max(int(round(duration / self.dt)), 1)
        for k, drive in enumerate(self._drives):
            check_ramp(drive, n_steps * self.dt, f"fish {k}: the drive")
            check_profile(drive, n_steps * self.dt, f"fish {k}: the drive")
        capacity = -(-n_steps // record_every) + 1
        check_record_memory(self.n_fish, capacity, self._rec_width, max_record_bytes)
        self.reset(x0=x0, q0=q0, v0=v0)
        records = np.zeros((self.n_fish, capacity, self._rec_width))
        self._run_blocks(n_steps, int(record_every), records, progress, None)
        n_rec = self._state_i[:, self._batch.S_RECORDS].copy()
        return BatchTrajectory(records, n_rec, self._first_loss.copy(), self.status, self._layout, self.dt,
                               int(record_every))

    def _run_blocks(self, n_steps: int, record_every: int, records: NDArray[np.float64],
                    progress: Callable[[float, float], None] | None,
                    sink: Callable[[int, NDArray[np.float64]], None] | None, per_record: bool = False) -> None:
        """Run every reset fish to n_steps in blocks of steps; with a ``sink``, a full record
        buffer is handed over as sink(fish, rows) and emptied (streaming), and the rest at the end.
        ``progress(t, t_end)`` is called after every block, or (``per_record``, a batch of one)
        once for every record the block made, with the record's time."""
        b = self._batch
        end = np.full(self.n_fish, n_steps, dtype=np.int64)
        t_end = n_steps * self.dt
        while True:
            running = self._state_i[:, b.S_STATUS] == b.STATUS_RUNNING
            if not running.any():
                break
            before = int(self._state_i[0, b.S_RECORDS])
            self._call(_STEPS_PER_CALL, end, True, record_every, running, records)
            if progress is not None and per_record:
                for t_rec in records[0, before:int(self._state_i[0, b.S_RECORDS]), 0]:
                    progress(float(t_rec), t_end)
            if sink is not None:
                full = self._state_i[:, b.S_RECORDS] >= records.shape[1]
                for k in np.flatnonzero(full | (self._state_i[:, b.S_STATUS] != b.STATUS_RUNNING)):
                    n = int(self._state_i[k, b.S_RECORDS])
                    if n:
                        sink(int(k), records[k, :n].copy())
                    self._state_i[k, b.S_RECORDS] = 0
            if progress is not None and not per_record:
                progress(float(min(self._state_i[:, b.S_STEP].min(), n_steps)) * self.dt, t_end)

    # ------------------------------------------------------------------ status
    def _refusal(self, code: int, time: float, value: float, k: int) -> Exception:
        j, i = (code - 1) // 2, (code - 1) % 2
        if not math.isfinite(value):
            return ScheduleError(f"fish {k}: commanded internal force for module {j + 1} leg {i + 1} at "
                                 f"t = {time:.6g} s must be finite, got {value}")
        bank = self.actuators
        return ActuatorRangeError(j + 1, i + 1, value, float(bank.force_min[j, i]), float(bank.force_max[j, i]), time)

    def _status(self, k: int) -> FishStatus:
        b = self._batch
        si, sf = self._state_i[k], self._state_f[k]
        code = int(si[b.S_STATUS])
        if code in (b.STATUS_RUNNING, b.STATUS_DONE):
            return _OK
        t, value = float(sf[b.F_TIME]), float(sf[b.F_VALUE])
        culprit, leg = int(si[b.S_CULPRIT]), int(si[b.S_LEG])
        if code == b.STATUS_NONFINITE:
            module, quantity = self.dynamics.state_name(culprit)
            err = SimulationError(t, module, f"{quantity} (non-finite state)", value,
                                  "the integration diverged; reduce dt or the forcing")
            return FishStatus(False, "diverged", t, err, module, None, value)
        if code == b.STATUS_ANGLE:
            err = SimulationError(t, culprit + 1, "angle", value,
                                  f"outside the module's valid range |q| < {self._angle_limit[culprit]:.6g} rad")
            return FishStatus(False, "angle", t, err, culprit + 1, None, value)
        if code in (b.STATUS_PRELOAD_FATAL, b.STATUS_PRELOAD_STOP):
            detail = ("the leg lost its preload (F_i <= 0) and the spec makes that fatal"
                      if code == b.STATUS_PRELOAD_FATAL else "the leg lost its preload (F_i <= 0)")
            err = SimulationError(t, culprit + 1, f"leg {leg + 1} force", value, detail)
            return FishStatus(False, "preload_lost", t, err, culprit + 1, leg + 1, value)
        err = self._refusal(1 + 2 * culprit + leg, t, value, k)
        return FishStatus(False, "actuator_range", t, err, culprit + 1, leg + 1, value)


"""``fishsim/StiffnessScheduling-v0``: command the modules' internal forces while the drive frequency changes.

The fish swims freely under an exact head angle drive whose frequency jumps between values in
the body's tunable band; the agent sets each module's internal force (its stiffness) and is
rewarded for forward speed minus drive power. Physics: :class:`fishsim.sim.FishDynamics` with
RK4, actuator lag and rate limit from :class:`fishsim.schedule.ActuatorBank`.

Vectorised: ``gymnasium.make_vec(ID, num_envs=n)`` uses fishsim's vector entry point
(:mod:`envs.vector`: one worker process per env, a dead worker raises ``WorkerDiedError``
naming its index and the others are stopped); ``vectorization_mode="sync"`` runs them in this
process, ``"async"`` gives Gymnasium's plain ``AsyncVectorEnv``. There is no native
batched vector env: 90-94 % of a step is the per-fish dynamics (Pinocchio kinematics,
hydrodynamics, RAPRPM legs), which numpy cannot batch cheaply, so batching the rest would gain
< 10 % over "sync"; "async" (one process per env) is what scales with cores. Run async envs with
``OPENBLAS_NUM_THREADS=1`` (each worker otherwise starts its own BLAS pool; see
benchmarks/bench_env.py for the measured effect).
"""

from __future__ import annotations

import math
import os
import tempfile
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from numpy.typing import ArrayLike, NDArray

from fishsim.body import FishModel, FishSpec, build_model, default_fish
from fishsim.drive import AngleDrive, FrequencyProfile
from fishsim.hydro import FluidSpec, Hydrodynamics
from fishsim.modes import Band, ModalAnalysis
from fishsim.schedule import ActuatorBank, LinearDriverSpec
from fishsim.schedule.base import holds_bool
from fishsim.sim import FishDynamics, SimulationError, Simulator, check_time_step

__all__ = ["StiffnessSchedulingEnv", "HeldCommand", "random_frequency_profile"]

# Bounds of the unbounded physical observations. They are far above what the default fish
# reaches under any in-range action (tests/test_envs.py checks the raw observation stays inside
# them over long random rollouts); observations are clipped to them so the Box always holds.
_MODULE_RATE_BOUND = 50.0  # rad/s
_SURGE_SWAY_BOUND = 5.0  # m/s
_YAW_RATE_BOUND = 50.0  # rad/s


class HeldCommand:
    """A zero-order-hold internal-force command (a ``ForceSchedule``): the last action, (N, 2) N."""

    def __init__(self, forces: NDArray[np.float64]) -> None:
        self.forces = np.array(forces, dtype=float)

    def command(self, t: float, drive_frequency: float) -> NDArray[np.float64]:
        """The held (N, 2) command, N (independent of t and the drive frequency)."""
        return self.forces


def random_frequency_profile(rng: np.random.Generator, band: tuple[float, float], duration: float,
                             switch_interval: tuple[float, float]) -> FrequencyProfile:
    """A piecewise-constant frequency profile: values uniform in ``band`` (Hz), held for
    intervals uniform in ``switch_interval`` (s), covering [0, ``duration``] s."""
    lo, hi = band
    times = [0.0]
    while True:
        nxt = times[-1] + float(rng.uniform(*switch_interval))
        if nxt >= duration:
            break
        times.append(nxt)
    freqs = rng.uniform(lo, hi, size=len(times))
    return FrequencyProfile(tuple(times), tuple(float(f) for f in freqs))


def _positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def _non_negative(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


class StiffnessSchedulingEnv(gym.Env, EzPickle):
    r"""
    ## Description
    A free-swimming robotic fish of N RAPRPM variable-stiffness modules (``fishsim``) is driven at
    the head by an exact angle drive theta(t) = A sin(phi(t)) whose frequency f(t) jumps between
    values inside the body's tunable band during an episode. Each module's torsional stiffness
    is set by the internal force of its two elastic legs. The agent commands those forces; a
    good policy keeps the body's first wet mode on the drive frequency (resonance), where the
    fish swims fastest for the power it draws. The forces go through lagging, rate-limited
    linear drivers (:class:`fishsim.schedule.ActuatorBank`), so the stiffness cannot jump.

    One ``step`` holds the action for ``control_period`` seconds, integrated with RK4 in
    ``dt`` steps (a frequency switch inside a step splits it, as in :class:`fishsim.sim.Simulator`).

    ## Action Space
    ``Box(-1, 1, (N,), float32)``: the internal-force command of module j (both legs), mapped
    linearly from [-1, 1] to the driver range [f_min, f_max] N (the fish spec's ``force_range``;
    10-100 N for the default fish). A NaN, infinite, wrongly shaped or out-of-range action raises
    ``ValueError``.

    | Num   | Action                                   | Min | Max | Unit (after mapping) |
    |-------|------------------------------------------|-----|-----|----------------------|
    | j-1   | internal-force command of module j       | -1  | 1   | force (N)            |

    ## Observation Space
    ``Box(low, high, (3N + 8,), float32)`` with finite bounds (``env.observation_layout`` maps
    names to slices); for the default N = 4 it has 20 elements:

    | Num            | Observation                                      | Min          | Max          | Unit    |
    |----------------|--------------------------------------------------|--------------|--------------|---------|
    | 0              | sin of the drive phase phi(t)                    | -1           | 1            |         |
    | 1              | cos of the drive phase                           | -1           | 1            |         |
    | 2              | drive frequency f(t)                             | 0            | f_max of profile band | Hz |
    | 3              | drive joint angle                                | -A           | A            | rad     |
    | 4 .. 3+N       | module joint angles q_1..q_N                      | -q_lim       | q_lim        | rad     |
    | 4+N            | drive joint rate                                 | -2 pi f_max A | 2 pi f_max A | rad/s   |
    | 5+N .. 4+2N    | module joint rates                               | -50          | 50           | rad/s   |
    | 5+2N, 6+2N     | head velocity, surge (forward) and sway, head frame | -5        | 5            | m/s     |
    | 7+2N           | head yaw rate                                    | -50          | 50           | rad/s   |
    | 8+2N .. 7+3N   | actual internal force of module j, scaled like the action | -1  | 1            |         |

    q_lim is the module's valid angle range (beyond it the episode terminates). Observations are
    clipped to these bounds (the rates never reach them in practice; the clip keeps the space
    valid when noise is added or on the terminating step). With ``observation_noise`` > 0
    Gaussian noise of that standard deviation (in each element's unit; a scalar or one value
    per element) is added before clipping.

    ## Rewards
    ***reward*** = ``forward_reward_weight`` x *forward_speed* - ``power_cost_weight`` x *drive_power*

    - *forward_speed*: the mean surge velocity of the head (head frame, m/s) over the control
      period (sampled at every physics step).
    - *drive_power*: the mean positive mechanical power of the drive, max(tau theta', 0), over the
      control period (W); the drive is not assumed to recover energy.

    ``info`` holds both terms (``reward_forward``, ``reward_power``) and the raw quantities.

    ## Starting State
    Straight fish at rest at the origin, heading +x, all actual forces settled on
    ``initial_action`` (default 0: the middle of the range); the module angles are drawn from
    U(-``reset_noise_scale``, ``reset_noise_scale``) rad. The drive-frequency profile is drawn at
    reset (see Arguments) and reported in ``info["frequency_profile"]``.

    ## Episode End
    ### Termination
    - ``"diverged"``: the simulator state became non-finite or a module left its valid angle
      range (a :class:`fishsim.sim.SimulationError`; its message is in ``info["termination_detail"]``).
    - ``"preload_lost"``: a leg's spring force F_i fell to <= 0 (only when
      ``terminate_on_preload_loss``, the default).

    ``info["termination_reason"]`` is ``""`` otherwise.

    ### Truncation
    After ``episode_duration`` seconds (default 10 s = 100 steps of 0.1 s); the env truncates itself.

    ## Arguments
    ```python
    import gymnasium as gym, envs
    env = gym.make("fishsim/StiffnessScheduling-v0", control_period=0.1, episode_duration=10.0)
    ```

    | Parameter                 | Type                 | Default         | Description |
    |---------------------------|----------------------|-----------------|-------------|
    | `fish`                    | FishSpec / FishModel / None | `default_fish(4, "free")` | the fish (free head required) |
    | `fluid`                   | FluidSpec / None     | `FluidSpec()`   | the water (all terms on) |
    | `drive_amplitude`         | float                | `0.3`           | drive angle amplitude A, rad |
    | `frequency_profile`       | FrequencyProfile / float / None | `None` | fixed profile (Hz) for every episode; None draws a random piecewise-constant one per reset |
    | `frequency_band`          | (float, float) / None | `None`         | band the random profile draws from, Hz; None is the tunable band of the fish (head free, drive held, uniform forces) |
    | `switch_interval`         | (float, float)       | `(2.0, 4.0)`    | range of the random profile's hold times, s |
    | `control_period`          | float                | `0.1`           | seconds per step (a whole number of `dt`) |
    | `dt`                      | float                | `4e-3`          | RK4 physics step, s |
    | `episode_duration`        | float                | `10.0`          | truncation time, s (a whole number of control periods) |
    | `forward_reward_weight`   | float                | `1.0`           | weight of forward speed, per m/s |
    | `power_cost_weight`       | float                | `0.1`           | weight of drive power, per W |
    | `observation_noise`       | float / array        | `0.0`           | std of Gaussian observation noise |
    | `reset_noise_scale`       | float                | `0.01`          | initial module angles U(-s, s), rad |
    | `initial_action`          | float                | `0.0`           | action the forces start settled on |
    | `driver`                  | LinearDriverSpec / None | `None`       | driver lag and rate limit; None is the default spec over the fish's force range (T = 0.05 s, 82 N/s) |
    | `terminate_on_preload_loss` | bool               | `True`          | terminate when a leg loses its preload |
    | `render_mode`             | "rgb_array" / "rerun" / None | `None`  | top view image, or a Rerun recording of each episode |
    | `rerun_path`              | str / Path / rerun.RecordingStream / None | `None` | where ``"rerun"`` logs (below); None is ``<tempdir>/fishsim_stiffness_scheduling_{episode}.rrd`` |
    | `rerun_rate_hz`           | float                | `50.0`          | Rerun samples per simulated second (rounded to a whole number of `dt`) |
    | `allow_large_dt`          | bool                 | `False`         | run with a `dt` the time-step guard refuses (`fishsim.sim.check_time_step`) |

    ``render_mode="rerun"``: the env records its own physics (every ``round(1 / (rerun_rate_hz dt))``-th
    RK4 step and the episode's last state, with :class:`fishsim.sim.Simulator`'s record) and logs the
    episode with :func:`fishsim.viz.log_trajectory` (fish view, legs, fluid arrows, every time series)
    when it ends: at termination or truncation, or at the next ``reset`` / ``close`` if it was left
    unfinished. A path is checked at construction; ``"{episode}"`` in it is replaced by the
    episode number (0, 1, ...), otherwise each episode overwrites the file. A
    ``rerun.RecordingStream`` (e.g. :func:`fishsim.viz.open_recording` with ``spawn=True``) gets the
    episodes one after another on the ``sim_time`` timeline and is left open.
    ``env.last_recording`` is the last :class:`fishsim.viz.LoggedRecording`. ``render()`` returns None
    in this mode. Recording does not change the simulation (same observations and rewards).

    ## Info
    ``reset`` and ``step``: ``time`` (s), ``drive_frequency`` (Hz), ``x_position``, ``y_position``
    (head, m), ``force_actual`` (N,) N, ``termination_reason``, ``termination_detail``; ``reset`` also
    ``frequency_profile`` (the :class:`fishsim.drive.FrequencyProfile`: ``times`` s,
    ``frequencies`` Hz). ``step`` adds ``forward_speed`` (m/s),
    ``drive_power`` (W), ``reward_forward``, ``reward_power``, ``force_command`` (N,) N.

    ## Version History
    * v0: initial version (free-swimming fish, exact angle drive, random piecewise-constant
      drive frequency, lagging rate-limited drivers); ``render_mode="rerun"`` (same dynamics, no
      version bump: recording does not change episodes).
    """

    metadata = {"render_modes": ["rgb_array", "rerun"], "render_fps": 10}

    def __init__(
        self,
        fish: FishSpec | FishModel | None = None,
        fluid: FluidSpec | None = None,
        drive_amplitude: float = 0.3,
        frequency_profile: FrequencyProfile | float | None = None,
        frequency_band: tuple[float, float] | None = None,
        switch_interval: tuple[float, float] = (2.0, 4.0),
        control_period: float = 0.1,
        dt: float = 4e-3,
        episode_duration: float = 10.0,
        forward_reward_weight: float = 1.0,
        power_cost_weight: float = 0.1,
        observation_noise: float | ArrayLike = 0.0,
        reset_noise_scale: float = 0.01,
        initial_action: float = 0.0,
        driver: LinearDriverSpec | None = None,
        terminate_on_preload_loss: bool = True,
        render_mode: str | None = None,
        rerun_path: Any = None,
        rerun_rate_hz: float = 50.0,
        allow_large_dt: bool = False,
    ) -> None:
        EzPickle.__init__(self, fish, fluid, drive_amplitude, frequency_profile, frequency_band, switch_interval,
                          control_period, dt, episode_duration, forward_reward_weight, power_cost_weight,
                          observation_noise, reset_noise_scale, initial_action, driver,
                          terminate_on_preload_loss, render_mode, rerun_path, rerun_rate_hz, allow_large_dt)
        if fish is None:
            fish = default_fish(4, "free")
        if not isinstance(fish, (FishSpec, FishModel)):
            raise TypeError(f"fish must be a FishSpec, a FishModel or None, got {type(fish).__name__}")
        self.fish_model = fish if isinstance(fish, FishModel) else build_model(fish)
        self.fish = self.fish_model.spec
        if self.fish.root != "free":
            raise ValueError(f"the fish must swim freely (FishSpec.root = 'free'), got root = {self.fish.root!r}")
        fluid = FluidSpec() if fluid is None else fluid
        if not isinstance(fluid, FluidSpec):
            raise TypeError(f"fluid must be a FluidSpec or None, got {type(fluid).__name__}")
        self.fluid = fluid
        self.n_modules = self.fish.n_modules

        self.drive_amplitude = _positive("drive_amplitude", drive_amplitude)
        self.dt = _positive("dt", dt)
        self.control_period = _positive("control_period", control_period)
        self.substeps = int(round(self.control_period / self.dt))
        if self.substeps < 1 or abs(self.substeps * self.dt - self.control_period) > 1e-9 * self.control_period:
            raise ValueError(f"control_period ({control_period} s) must be a whole number (>= 1) of dt ({dt} s)")
        self.episode_duration = _positive("episode_duration", episode_duration)
        self.max_steps = int(round(self.episode_duration / self.control_period))
        if self.max_steps < 1 or abs(self.max_steps * self.control_period - self.episode_duration) > 1e-9 * self.episode_duration:
            raise ValueError(f"episode_duration ({episode_duration} s) must be a whole number (>= 1) of "
                             f"control_period ({control_period} s)")
        self.forward_reward_weight = _non_negative("forward_reward_weight", forward_reward_weight)
        self.power_cost_weight = _non_negative("power_cost_weight", power_cost_weight)
        self.reset_noise_scale = _non_negative("reset_noise_scale", reset_noise_scale)
        if not (isinstance(initial_action, (int, float, np.floating)) and -1.0 <= float(initial_action) <= 1.0):
            raise ValueError(f"initial_action must be a number in [-1, 1], got {initial_action!r}")
        self.initial_action = float(initial_action)
        self.terminate_on_preload_loss = bool(terminate_on_preload_loss)

        f_min, f_max = self.fish.force_range
        if driver is None:
            driver = LinearDriverSpec(force_min=f_min, force_max=f_max)
        if not isinstance(driver, LinearDriverSpec):
            raise TypeError(f"driver must be a LinearDriverSpec or None, got {type(driver).__name__}")
        self.actuators = ActuatorBank(driver, self.n_modules)
        if self.dt > self.actuators.max_stable_step("rk4"):
            raise ValueError(f"dt = {self.dt} s is too large for the drivers' lag: RK4 needs dt <= "
                             f"{self.actuators.max_stable_step('rk4'):.4g} s")
        self.force_min, self.force_max = driver.force_min, driver.force_max
        # the exact angle drive holds the drive joint; the stiffest body is every leg at force_max
        self.allow_large_dt = bool(allow_large_dt)
        check_time_step(self.dt, self.fish, fluid, drive=AngleDrive(self.drive_amplitude, 1.0),
                        force=self.force_max, actuators=self.actuators, allow_large_dt=self.allow_large_dt)

        self.modal_analysis = ModalAnalysis(self.fish, "free", "held", fluid)
        self.tunable_band: Band = self.modal_analysis.band()
        """The first-mode band of the fish (head free, drive held, uniform forces), Hz."""

        self._fixed_profile: FrequencyProfile | None = None
        if frequency_profile is not None:
            self._fixed_profile = FrequencyProfile.coerce(frequency_profile)
            profile_max = max(self._fixed_profile.frequencies)
        if frequency_band is None:
            frequency_band = (self.tunable_band.low, self.tunable_band.high)
        try:
            lo, hi = (float(v) for v in frequency_band)
        except (TypeError, ValueError):
            raise ValueError(f"frequency_band must be a pair (low, high) in Hz, got {frequency_band!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise ValueError(f"frequency_band must satisfy 0 < low <= high (finite, Hz), got {frequency_band!r}")
        self.frequency_band = (lo, hi)
        try:
            s_lo, s_hi = (float(v) for v in switch_interval)
        except (TypeError, ValueError):
            raise ValueError(f"switch_interval must be a pair (min, max) in s, got {switch_interval!r}") from None
        if not (math.isfinite(s_lo) and math.isfinite(s_hi) and 0 < s_lo <= s_hi):
            raise ValueError(f"switch_interval must satisfy 0 < min <= max (finite, s), got {switch_interval!r}")
        self.switch_interval = (s_lo, s_hi)
        if self._fixed_profile is None:
            profile_max = hi

        self._hydro = Hydrodynamics(fluid, self.fish.segment_shape())
        self._command = HeldCommand(np.full((self.n_modules, 2), self.action_to_force(self.initial_action)))
        self._dynamics: FishDynamics | None = None
        dyn0 = FishDynamics(self.fish_model)
        self._mi = np.asarray(dyn0.module_indices)
        self._d = int(dyn0.drive_index)
        self._root = np.asarray(dyn0.root_indices)
        self._nq, self._nv = dyn0.nq, dyn0.nv
        self.angle_limit = np.asarray(dyn0.angle_limit, dtype=float)

        n = self.n_modules
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        drive_rate_bound = 2.0 * math.pi * profile_max * self.drive_amplitude
        parts = [
            ("drive_phase", 2, -1.0, 1.0),
            ("drive_frequency", 1, 0.0, profile_max),
            ("drive_angle", 1, -self.drive_amplitude, self.drive_amplitude),
            ("module_angles", n, -self.angle_limit, self.angle_limit),
            ("drive_rate", 1, -drive_rate_bound, drive_rate_bound),
            ("module_rates", n, -_MODULE_RATE_BOUND, _MODULE_RATE_BOUND),
            ("head_velocity", 2, -_SURGE_SWAY_BOUND, _SURGE_SWAY_BOUND),
            ("head_yaw_rate", 1, -_YAW_RATE_BOUND, _YAW_RATE_BOUND),
            ("force_actual", n, -1.0, 1.0),
        ]
        low, high, layout, start = [], [], {}, 0
        for name, size, lo_b, hi_b in parts:
            low.append(np.broadcast_to(np.asarray(lo_b, dtype=float), (size,)))
            high.append(np.broadcast_to(np.asarray(hi_b, dtype=float), (size,)))
            layout[name] = slice(start, start + size)
            start += size
        self.observation_layout: dict[str, slice] = layout
        """Observation element names -> slices (see the class docstring)."""
        self._obs_low = np.concatenate(low)
        self._obs_high = np.concatenate(high)
        self.observation_space = spaces.Box(self._obs_low.astype(np.float32), self._obs_high.astype(np.float32),
                                            dtype=np.float32)
        # float64 bounds of exactly the float32 values, so a clipped observation casts inside the Box
        self._obs_low = self.observation_space.low.astype(float)
        self._obs_high = self.observation_space.high.astype(float)
        noise = np.asarray(observation_noise, dtype=float)
        try:
            noise = np.broadcast_to(noise, (start,)).copy()
        except ValueError:
            raise ValueError(f"observation_noise must be a scalar or {start} values, got shape {noise.shape}") from None
        if not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError("observation_noise must be finite and >= 0 (standard deviations)")
        self.observation_noise = noise

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self._renderer = None
        self._rerun = None
        self.last_recording = None
        """The last episode's :class:`fishsim.viz.LoggedRecording` (``render_mode="rerun"``), else None."""
        if render_mode == "rerun":
            from envs.render import RerunEpisodeLogger

            rate = _positive("rerun_rate_hz", rerun_rate_hz)
            if rerun_path is None:
                rerun_path = os.path.join(tempfile.gettempdir(), "fishsim_stiffness_scheduling_{episode}.rrd")
            self._rerun = RerunEpisodeLogger(self.fish_model, rerun_path, self.dt,
                                             max(1, int(round(1.0 / (rate * self.dt)))))
        elif rerun_path is not None:
            raise ValueError(f"rerun_path is only used with render_mode='rerun', got render_mode={render_mode!r}")

        self._t = 0.0
        self._x: NDArray[np.float64] | None = None
        self._steps = 0
        self._switches: list[float] = []
        self._done = False
        self._profile: FrequencyProfile | None = None
        self._drive: AngleDrive | None = None

    # ------------------------------------------------------------------ action mapping
    def action_to_force(self, action: ArrayLike) -> NDArray[np.float64] | float:
        """Internal force (N) for an action in [-1, 1] (scalar or (N,))."""
        a = np.asarray(action, dtype=float)
        f = self.force_min + 0.5 * (a + 1.0) * (self.force_max - self.force_min)
        return float(f) if f.ndim == 0 else f

    def force_to_action(self, force: ArrayLike) -> NDArray[np.float64] | float:
        """Action in [-1, 1] for an internal force (N), the inverse of :meth:`action_to_force`."""
        f = np.asarray(force, dtype=float)
        a = 2.0 * (f - self.force_min) / (self.force_max - self.force_min) - 1.0
        return float(a) if a.ndim == 0 else a

    def _check_action(self, action: ArrayLike) -> NDArray[np.float64]:
        raw = np.asarray(action) if not isinstance(action, str) else None
        # numpy casts complex to float with only a warning (dropping the imaginary part) and
        # booleans to 0/1: both are refused, only real numbers are actions
        if raw is not None and (np.iscomplexobj(raw) or holds_bool(action) or holds_bool(raw)
                                or (raw.dtype == object and any(isinstance(v, complex) for v in raw.flat))):
            raise ValueError(f"action must be real numbers in [-1, 1] (not complex or boolean), got {action!r}")
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"action must be an array of {self.n_modules} numbers in [-1, 1], got {action!r}") from None
        if a.shape != (self.n_modules,):
            raise ValueError(f"action must have shape ({self.n_modules},) (one force command per module), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()} (NaN or inf at index "
                             f"{int(np.flatnonzero(~np.isfinite(a))[0])})")
        if np.any(np.abs(a) > 1.0):
            j = int(np.argmax(np.abs(a) > 1.0))
            raise ValueError(f"action[{j}] = {a[j]:.6g} is outside [-1, 1] (the driver range "
                             f"{self.force_min:g}-{self.force_max:g} N mapped to [-1, 1])")
        return a

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; ``options={"frequency_profile": FrequencyProfile | Hz}`` fixes this
        episode's drive frequency profile (otherwise the constructor's, or a random one)."""
        super().reset(seed=seed)
        if self._rerun is not None and self._x is not None:
            self._log_episode()  # the previous episode, if it was left unfinished
        options = options or {}
        unknown = set(options) - {"frequency_profile"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; allowed: ['frequency_profile']")
        if options.get("frequency_profile") is not None:
            profile = FrequencyProfile.coerce(options["frequency_profile"])
            top = float(self.observation_space.high[self.observation_layout["drive_frequency"]][0])
            if max(profile.frequencies) > top * (1 + 1e-6):
                raise ValueError(f"frequency_profile reaches {max(profile.frequencies):.6g} Hz, above this env's "
                                 f"observation bound {top:.6g} Hz (construct the env with a wider frequency_band)")
        elif self._fixed_profile is not None:
            profile = self._fixed_profile
        else:
            profile = random_frequency_profile(self.np_random, self.frequency_band, self.episode_duration,
                                               self.switch_interval)
        self._profile = profile
        self._drive = AngleDrive(self.drive_amplitude, profile)
        force0 = self.action_to_force(self.initial_action)
        self._command.forces[:] = force0
        self._dynamics = FishDynamics(self.fish_model, fluid=self._hydro, drive=self._drive,
                                      forces=self._command, actuators=self.actuators)
        # the simulator's own step (RK4, split at frequency switches, constraints, state checks)
        self._stepper = Simulator(dynamics=self._dynamics, dt=self.dt, allow_large_dt=self.allow_large_dt)
        q0 = np.zeros(self._nq)
        if self.reset_noise_scale > 0:
            q0[self._mi] = self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, self.n_modules)
        self._x = self._dynamics.initial_state(q0)
        if self._rerun is not None:
            self._rerun.start(self._dynamics)
        self._t = 0.0
        self._steps = 0
        self._done = False
        self._switches = [s for s in profile.breakpoints if 0.0 < s < self.episode_duration]
        obs = self._observation()
        info = self._info("", "")
        # the profile object itself, not arrays: profiles differ in length, and vector envs stack
        # array infos (make_vec keeps unknown objects in an object array)
        info["frequency_profile"] = profile
        return obs, info

    def step(self, action: ArrayLike):
        if self._x is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended (terminated or truncated); call reset() before step()")
        a = self._check_action(action)
        force = self.action_to_force(a)
        self._command.forces[:] = np.asarray(force)[:, None]
        dyn = self._dynamics
        assert dyn is not None
        nq, nv = self._nq, self._nv
        dt = self.dt
        speed_sum = power_sum = 0.0
        samples = 0
        reason = detail = ""
        x, t = self._x, self._t
        k0 = self._steps * self.substeps
        rerun = self._rerun
        for k in range(self.substeps):
            t_next = (k0 + k + 1) * dt
            if rerun is not None and (k0 + k) % rerun.record_every == 0:
                rerun.record(t, x)
            ev = dyn.evaluate(t, x)  # full evaluation: the drive torque for the power term
            if rerun is not None:
                rerun.note_leg_force(t, ev.leg_force)
            if self.terminate_on_preload_loss and np.any(ev.leg_force <= 0.0):
                j, i = (int(v) for v in np.argwhere(ev.leg_force <= 0.0)[0])
                reason = "preload_lost"
                detail = (f"module {j + 1} leg {i + 1} spring force {ev.leg_force[j, i]:.4g} N <= 0 "
                          f"at t = {t:.6g} s")
                break
            yaw = x[self._root[2]]
            vx, vy = x[nq + self._root[0]], x[nq + self._root[1]]
            speed_sum += math.cos(yaw) * vx + math.sin(yaw) * vy
            power_sum += max(ev.drive_torque * ev.drive_rate, 0.0)
            samples += 1
            k1 = np.concatenate((x[nq:nq + nv], ev.vdot, ev.force_rate.ravel()))
            try:
                x = self._stepper.advance(t, x, t_next, self._switches, k1=k1)
                t = t_next
            except (SimulationError, FloatingPointError, np.linalg.LinAlgError) as exc:
                reason, detail = "diverged", str(exc)
                if np.all(np.isfinite(x)):
                    self._x, self._t = x, t
                break
            self._x, self._t = x, t
        self._steps += 1
        terminated = bool(reason)
        truncated = (not terminated) and self._steps >= self.max_steps
        self._done = terminated or truncated
        if rerun is not None and self._done:
            if np.all(np.isfinite(self._x)):
                rerun.record(self._t, self._x)
            self._log_episode()
        speed = speed_sum / samples if samples else 0.0
        power = power_sum / samples if samples else 0.0
        reward_forward = self.forward_reward_weight * speed
        reward_power = -self.power_cost_weight * power
        info = self._info(reason, detail)
        info.update(forward_speed=speed, drive_power=power, reward_forward=reward_forward,
                    reward_power=reward_power, force_command=np.asarray(force, dtype=float).copy())
        return self._observation(), float(reward_forward + reward_power), terminated, truncated, info

    # ------------------------------------------------------------------ observation and info
    def raw_observation(self) -> NDArray[np.float64]:
        """The observation before noise and clipping, float64 (3N + 8,); for checking the bounds."""
        x, t = self._x, self._t
        assert x is not None and self._drive is not None
        nq = self._nq
        phase = self._profile.phase(t) + self._drive.phase  # type: ignore[union-attr]
        yaw = x[self._root[2]]
        c, s = math.cos(yaw), math.sin(yaw)
        vx, vy, r = x[nq + self._root[0]], x[nq + self._root[1]], x[nq + self._root[2]]
        forces = x[nq + self._nv:].reshape(self.n_modules, 2).mean(axis=1)
        return np.concatenate((
            [math.sin(phase), math.cos(phase), self._drive.frequency_at(t), x[self._d]],
            x[self._mi],
            [x[nq + self._d]],
            x[nq + self._mi],
            [c * vx + s * vy, -s * vx + c * vy, r],
            self.force_to_action(forces),
        ))

    def _observation(self) -> NDArray[np.float32]:
        obs = self.raw_observation()
        if np.any(self.observation_noise > 0):
            obs = obs + self.observation_noise * self.np_random.standard_normal(obs.shape)
        obs = np.nan_to_num(obs, nan=0.0)
        return np.clip(obs, self._obs_low, self._obs_high).astype(np.float32)

    def _info(self, reason: str, detail: str) -> dict[str, Any]:
        x = self._x
        assert x is not None
        nq = self._nq
        return {
            "time": self._t,
            "drive_frequency": self._drive.frequency_at(self._t),  # type: ignore[union-attr]
            "x_position": float(x[self._root[0]]),
            "y_position": float(x[self._root[1]]),
            "force_actual": x[nq + self._nv:].reshape(self.n_modules, 2).mean(axis=1).copy(),
            "termination_reason": reason,
            "termination_detail": detail,
        }

    @property
    def state(self) -> NDArray[np.float64]:
        """A copy of the simulator state [q, v, actual leg forces (N, 2) flattened] (SI)."""
        if self._x is None:
            raise RuntimeError("call reset() first")
        return self._x.copy()

    @property
    def time(self) -> float:
        """Simulated time of the episode, s."""
        return self._t

    @property
    def frequency_profile(self) -> FrequencyProfile | None:
        """This episode's drive frequency profile (None before the first reset)."""
        return self._profile

    # ------------------------------------------------------------------ rendering
    def render(self):
        """``render_mode="rgb_array"``: (H, W, 3) uint8 top view of the fish (None otherwise)."""
        if self.render_mode == "rerun":
            return None  # the episode is logged when it ends (see the class docstring)
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; construct the env with render_mode='rgb_array'")
            return None
        if self._x is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from envs.render import TopViewRenderer

            self._renderer = TopViewRenderer(self.fish_model, self.force_min, self.force_max)
        phase = self._profile.phase(self._t) + self._drive.phase  # type: ignore[union-attr]
        return self._renderer.render(self._x, self._t, phase, self._drive.frequency_at(self._t))  # type: ignore[union-attr]

    def _log_episode(self) -> None:
        """``render_mode="rerun"``: log the recorded episode (if any) through fishsim.viz."""
        assert self._rerun is not None
        if self._rerun.n_records and not self._done and self._x is not None and np.all(np.isfinite(self._x)):
            self._rerun.record(self._t, self._x)  # an unfinished episode ends at its current state
        logged = self._rerun.finish(metadata={"env": self._episode_text()})
        if logged is not None:
            self.last_recording = logged

    def _episode_text(self) -> str:
        profile = self._profile
        rows = "" if profile is None else "\n".join(
            f"| {t:.4g} | {f:.4g} |" for t, f in zip(profile.times, profile.frequencies))
        return (f"# fishsim/StiffnessScheduling-v0 episode\n\ncontrol period {self.control_period:g} s, dt {self.dt:g} s, "
                f"{self._steps} steps, drive amplitude {self.drive_amplitude:g} rad, reward weights: forward "
                f"{self.forward_reward_weight:g} per m/s, power {self.power_cost_weight:g} per W; tunable band "
                f"{self.tunable_band.low:.4g}-{self.tunable_band.high:.4g} Hz ({self.tunable_band.describe()}).\n\n"
                f"Drive frequency profile:\n\n| from t (s) | f (Hz) |\n|---|---|\n{rows}\n")

    def close(self) -> None:
        if self._rerun is not None:
            if self._x is not None:
                self._log_episode()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

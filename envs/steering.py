"""``fishsim/Steering-v0``: follow a target heading with the legs' common and differential forces.

Each RAPRPM module is redundantly actuated: the two legs' common internal force sets the
module's stiffness, their difference a bias torque that bends the module to a static angle
(the root of tau(q, f1, f2) = 0, :func:`bias_angle`). A bent body swims a curve, so the same
drivers that tune the stiffness can steer the fish. Physics, drive and drivers are those of
:class:`envs.stiffness_scheduling.StiffnessSchedulingEnv`; what changes is the action (two
numbers per module), the observation (heading error added) and the reward (speed along the
target heading).

Sign convention (tests/test_steering.py checks both): a positive differential (leg 1 above
leg 2, f1 > f2) gives a negative bias torque and a negative (clockwise) module angle: each
segment is rotated clockwise from the one ahead of it, so the tail sits to the fish's left
(+y for a fish heading +x). That fish turns counter-clockwise seen from above: positive yaw
rate, heading increasing (measured: 55 ± 15 N on every module at 1.9 Hz, 0.3 rad gives a mean
module angle of -0.085 rad and a yaw rate of +0.259 rad/s; -15 N gives +0.085 rad and
-0.259 rad/s). Headings are world yaw angles, counter-clockwise positive, 0 along +x (the
fish starts heading +x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from envs.stiffness_scheduling import ControlPeriod, StiffnessSchedulingEnv
from fishsim.raprpm import ModuleGeometry

__all__ = ["SteeringEnv", "TargetProfile", "bias_angle", "wrap_angle", "random_target_profile"]


@dataclass(frozen=True)
class TargetProfile:
    """An episode's piecewise-constant target heading: ``headings[k]`` (rad, world frame,
    counter-clockwise positive) from ``times[k]`` (s) on. One object in ``info`` (not two arrays)
    because episodes differ in their number of targets and vector envs stack array infos."""

    times: tuple[float, ...]
    headings: tuple[float, ...]


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Angle(s) wrapped into [-pi, pi), rad."""
    a = (np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
    return float(a) if a.ndim == 0 else a


def bias_angle(module: ModuleGeometry, f1: float, f2: float, xtol: float = 1e-14) -> float:
    """The static angle q (rad) of one unloaded module whose legs hold internal forces f1, f2 (N).

    The root of the exact torque tau(q, f1, f2) = sum_i F_i(q) m_i(q) = 0 of
    :mod:`fishsim.raprpm` inside the module's valid range (Brent's method on a bracket that
    tau changes sign over; tau is decreasing through the root because K = -d tau/dq > 0).
    f1 > f2 gives q < 0 (leg 1 sits at -X: its larger push turns the platform clockwise).

    Raises:
        ValueError: no root inside the valid range (the difference is too large for the
            module: it would bend past its limit).
    """
    lim = module.angle_limit * (1.0 - 1e-9)

    def tau(q: float) -> float:
        return float(module.torque(q, f1, f2))

    if f1 == f2:
        return 0.0
    lo, hi = (-lim, 0.0) if f1 > f2 else (0.0, lim)
    if np.sign(tau(lo)) == np.sign(tau(hi)):
        raise ValueError(f"no static angle inside the module's valid range (±{module.angle_limit:.4g} rad) for "
                         f"leg forces f1 = {f1:g} N, f2 = {f2:g} N")
    return float(brentq(tau, lo, hi, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200))


def random_target_profile(rng: np.random.Generator, duration: float, hold: tuple[float, float],
                          target_range: float, control_period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Piecewise-constant target headings: (switch times (K,) s, targets (K,) rad).

    Targets are uniform in [-target_range, target_range] (world frame); each is held for a
    time uniform in ``hold`` (s), rounded to a whole number of control periods (>= 1), so a
    target changes only between steps. The first starts at t = 0.
    """
    times, targets = [0.0], [float(rng.uniform(-target_range, target_range))]
    while True:
        held = max(1, round(float(rng.uniform(*hold)) / control_period)) * control_period
        nxt = times[-1] + held
        if nxt >= duration - 1e-9:
            break
        times.append(nxt)
        targets.append(float(rng.uniform(-target_range, target_range)))
    return np.array(times), np.array(targets)


class SteeringEnv(StiffnessSchedulingEnv):
    r"""
    ## Description
    The fish of :class:`envs.stiffness_scheduling.StiffnessSchedulingEnv` swims under its head
    drive (default: a constant 1.9 Hz, 0.3 rad) and must follow a target heading that changes at
    random times (piecewise constant, each target uniform within ±``target_range``, default ±90°,
    of the starting heading). Per module the agent sets the common internal force of the two
    legs (stiffness) and their difference (bias torque; see the module docstring for the sign).

    ## Action Space
    ``Box(-1, 1, (2N,), float32)``, layout ``[c_1..c_N, d_1..d_N]``. Module j's common force is
    C_j = f_min + (c_j + 1)/2 (f_max - f_min) N (v0's mapping) and its differential
    D_j = d_j x ``differential_range`` N; leg 1 is commanded C_j + D_j and leg 2 C_j - D_j.
    The legs are kept inside the drivers' range [f_min, f_max] by clipping the differential to
    the room the common force leaves, |D_j| <= min(C_j - f_min, f_max - C_j), so the common force
    (the stiffness) is always exactly what was asked. A NaN, infinite, wrongly shaped or
    out-of-range action raises ``ValueError``.

    ## Observation Space
    v0's observation (3N + 8 elements, ``observation_layout``), then ``force_differential``
    (N: the actual (F_1 - F_2)/2 of each module over ``differential_range``, in [-1, 1]) and
    ``heading_error`` (2: sin and cos of target - heading). 4N + 10 elements; 26 for N = 4.

    ## Rewards
    ***reward*** = ``forward_reward_weight`` x *speed along the target heading* -
    ``power_cost_weight`` x *drive power*: the head's world velocity, averaged over the control
    period, projected on (cos target, sin target) (m/s); the power term is v0's (W).

    ## Episode End
    v0's terminations (``"diverged"``, ``"preload_lost"``: a low leg force with a large
    differential can lose its preload) and truncation at ``episode_duration`` (default 20 s).

    ## Info
    v0's keys, plus ``heading`` (the head's yaw averaged over the last drive period, rad, world
    frame, counter-clockwise positive, continuous: not wrapped; :attr:`heading` says why), ``target_heading`` (rad, same frame), ``heading_error``
    (wrap(target - heading) in [-pi, pi), rad), ``target_profile`` (reset only: the episode's
    :class:`TargetProfile`), and on ``step``
    ``speed_along_target`` (m/s) and ``force_differential_command`` ((N,) N, after clipping);
    ``force_command`` is the common force (N,) N.

    ## Arguments
    v0's (see :class:`envs.stiffness_scheduling.StiffnessSchedulingEnv`), with these defaults
    changed or added:

    | Parameter            | Type   | Default       | Description |
    |----------------------|--------|---------------|-------------|
    | `frequency_profile`  | FrequencyProfile / float / None | `1.9` | drive frequency (Hz); None draws v0's random profile |
    | `episode_duration`   | float  | `20.0`        | truncation time, s |
    | `differential_range` | float  | `20.0`        | differential force at d = ±1, N |
    | `target_interval`    | (float, float) | `(5.0, 10.0)` | hold times of a target heading, s |
    | `target_range`       | float  | `pi / 2`      | targets are uniform in ±target_range, rad (<= pi) |
    | `drive_ramp_time`    | float  | `1.0`         | smooth start-up of the drive amplitude, s (:class:`fishsim.drive.AngleDrive`); without it the first strokes from rest turn the fish by ~35° |

    ## Version History
    * v0: initial version.
    """

    def __init__(self, fish=None, fluid=None, drive_amplitude: float = 0.3, frequency_profile: Any = 1.9,
                 frequency_band=None, switch_interval=(2.0, 4.0), control_period: float = 0.1, dt: float = 4e-3,
                 episode_duration: float = 20.0, forward_reward_weight: float = 1.0, power_cost_weight: float = 0.1,
                 differential_range: float = 20.0, target_interval: tuple[float, float] = (5.0, 10.0),
                 target_range: float = math.pi / 2, drive_ramp_time: float = 1.0, observation_noise: float | ArrayLike = 0.0,
                 reset_noise_scale: float = 0.01, initial_action: float = 0.0, driver=None,
                 terminate_on_preload_loss: bool = True, render_mode: str | None = None, rerun_path: Any = None,
                 rerun_rate_hz: float = 50.0, allow_large_dt: bool = False) -> None:
        super().__init__(fish=fish, fluid=fluid, drive_amplitude=drive_amplitude, frequency_profile=frequency_profile,
                         frequency_band=frequency_band, switch_interval=switch_interval,
                         control_period=control_period, dt=dt, episode_duration=episode_duration,
                         forward_reward_weight=forward_reward_weight, power_cost_weight=power_cost_weight,
                         observation_noise=0.0, reset_noise_scale=reset_noise_scale, initial_action=initial_action,
                         driver=driver, terminate_on_preload_loss=terminate_on_preload_loss,
                         render_mode=render_mode, rerun_path=rerun_path, rerun_rate_hz=rerun_rate_hz,
                         allow_large_dt=allow_large_dt)
        # EzPickle: the steering arguments, so copies and sub-process envs get them too
        self._ezpickle_args = ()
        self._ezpickle_kwargs = dict(
            fish=fish, fluid=fluid, drive_amplitude=drive_amplitude, frequency_profile=frequency_profile,
            frequency_band=frequency_band, switch_interval=switch_interval, control_period=control_period, dt=dt,
            episode_duration=episode_duration, forward_reward_weight=forward_reward_weight,
            power_cost_weight=power_cost_weight, differential_range=differential_range,
            target_interval=target_interval, target_range=target_range, drive_ramp_time=drive_ramp_time,
            observation_noise=observation_noise,
            reset_noise_scale=reset_noise_scale, initial_action=initial_action, driver=driver,
            terminate_on_preload_loss=terminate_on_preload_loss, render_mode=render_mode, rerun_path=rerun_path,
            rerun_rate_hz=rerun_rate_hz, allow_large_dt=allow_large_dt)
        rng_d = float(differential_range) if isinstance(differential_range, (int, float)) else math.nan
        if isinstance(differential_range, bool) or not (math.isfinite(rng_d) and rng_d > 0):
            raise ValueError(f"differential_range must be a finite number > 0 N, got {differential_range!r}")
        if rng_d > 0.5 * (self.force_max - self.force_min):
            raise ValueError(f"differential_range must be <= half the driver range "
                             f"({0.5 * (self.force_max - self.force_min):g} N), got {rng_d:g} N")
        self.differential_range = rng_d
        try:
            t_lo, t_hi = (float(v) for v in target_interval)
        except (TypeError, ValueError):
            raise ValueError(f"target_interval must be a pair (min, max) in s, got {target_interval!r}") from None
        if not (math.isfinite(t_lo) and math.isfinite(t_hi) and 0 < t_lo <= t_hi):
            raise ValueError(f"target_interval must satisfy 0 < min <= max (finite, s), got {target_interval!r}")
        self.target_interval = (t_lo, t_hi)
        if isinstance(target_range, bool) or not isinstance(target_range, (int, float)) \
                or not (0 <= target_range <= math.pi):
            raise ValueError(f"target_range must be a number in [0, pi] rad, got {target_range!r}")
        self.target_range = float(target_range)
        if isinstance(drive_ramp_time, bool) or not isinstance(drive_ramp_time, (int, float)) \
                or not (math.isfinite(drive_ramp_time) and drive_ramp_time >= 0):
            raise ValueError(f"drive_ramp_time must be a finite number >= 0 s, got {drive_ramp_time!r}")
        self.drive_ramp_time = float(drive_ramp_time)

        n = self.n_modules
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2 * n,), dtype=np.float32)
        start = self._obs_low.size
        self.observation_layout = dict(self.observation_layout, force_differential=slice(start, start + n),
                                       heading_error=slice(start + n, start + n + 2))
        low = np.concatenate((self._obs_low, -np.ones(n + 2)))
        high = np.concatenate((self._obs_high, np.ones(n + 2)))
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._obs_low = self.observation_space.low.astype(float)
        self._obs_high = self.observation_space.high.astype(float)
        noise = np.asarray(observation_noise, dtype=float)
        try:
            noise = np.broadcast_to(noise, (low.size,)).copy()
        except ValueError:
            raise ValueError(f"observation_noise must be a scalar or {low.size} values, got shape {noise.shape}") from None
        if not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError("observation_noise must be finite and >= 0 (standard deviations)")
        self.observation_noise = noise
        self._noisy = bool(np.any(noise > 0))
        self._target_times = np.zeros(1)
        self._targets = np.zeros(1)
        self._differential = np.zeros(n)
        self._track: list[tuple[float, float, float, float, float]] = []  # (t, x, y, heading, target) per step
        lo_f = min(self.frequency_band[0], *(self._fixed_profile.frequencies if self._fixed_profile else ()))
        self._yaw_window_max = int(math.ceil(1.0 / (lo_f * self.dt))) + 1
        self._yaws = np.zeros(1)  # the head yaw at the last physics steps (at most one drive period), rad

    def _make_drive(self, profile):
        from fishsim.drive import AngleDrive

        return AngleDrive(self.drive_amplitude, profile, ramp_time=self.drive_ramp_time)

    # ------------------------------------------------------------------ action mapping
    def leg_commands(self, action: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(common force (N,), clipped differential (N,)) in N for an action ``[c_1..c_N, d_1..d_N]``;
        leg 1 gets common + differential, leg 2 common - differential."""
        a = np.asarray(action, dtype=float)
        n = self.n_modules
        common = np.asarray(self.action_to_force(a[:n]), dtype=float)
        room = np.minimum(common - self.force_min, self.force_max - common)
        differential = np.clip(a[n:] * self.differential_range, -room, room)
        return common, differential

    def _check_action(self, action: ArrayLike) -> NDArray[np.float64]:
        n = self.n_modules
        self._refuse_complex_or_bool("action", action)
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"action must be an array of {2 * n} numbers in [-1, 1], got {action!r}") from None
        if a.shape != (2 * n,):
            raise ValueError(f"action must have shape ({2 * n},) ([c_1..c_{n}, d_1..d_{n}]: common and differential "
                             f"force per module), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        if np.any(np.abs(a) > 1.0):
            j = int(np.argmax(np.abs(a) > 1.0))
            raise ValueError(f"action[{j}] = {a[j]:.6g} is outside [-1, 1]")
        return a

    def _apply_action(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        common, differential = self.leg_commands(a)
        self._command.forces[:, 0] = common + differential
        self._command.forces[:, 1] = common - differential
        self._differential = differential
        return common.copy()

    # ------------------------------------------------------------------ heading and reward
    @property
    def heading(self) -> float:
        """The swimming heading, rad: the head's yaw averaged over the last drive period (world frame,
        counter-clockwise positive, continuous). The head recoils at the drive frequency (about
        ±0.2 rad std at 1.9 Hz, 0.3 rad), which would swamp the heading error; the average over
        one period removes it and lags a steady turn by half a period."""
        m = max(1, int(round(1.0 / (self._drive.frequency_at(self._t) * self.dt))))  # type: ignore[union-attr]
        return float(self._yaws[-m:].mean())

    def target_at(self, t: float) -> float:
        """The target heading at time t (s), rad."""
        k = int(np.searchsorted(self._target_times, t + 1e-9, side="right")) - 1
        return float(self._targets[max(k, 0)])

    def _reward(self, period: ControlPeriod) -> tuple[float, dict[str, float]]:
        # the target that held during the period (targets change only between steps)
        target = self.target_at(self._t - 0.5 * self.control_period)
        along = period.velocity[0] * math.cos(target) + period.velocity[1] * math.sin(target)
        reward_forward = self.forward_reward_weight * along
        reward_power = -self.power_cost_weight * period.drive_power
        return float(reward_forward + reward_power), {
            "reward_forward": reward_forward, "reward_power": reward_power, "speed_along_target": along,
            "force_differential_command": self._differential.copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: v0's reset (``options={"frequency_profile": ...}``) and a new target
        profile; ``options={"target_headings": (times s, headings rad)}`` fixes this episode's."""
        options = dict(options or {})
        fixed_targets = options.pop("target_headings", None)
        self._yaws = np.zeros(1)
        obs, info = super().reset(seed=seed, options=options)
        self._yaws = np.array([float(self._x[self._root[2]])])
        if fixed_targets is not None:
            times, targets = (np.atleast_1d(np.asarray(v, dtype=float)) for v in fixed_targets)
            if times.shape != targets.shape or times.size < 1 or times[0] != 0.0 or np.any(np.diff(times) <= 0) \
                    or not np.all(np.isfinite(targets)):
                raise ValueError("target_headings must be (times, headings) of equal length, times starting at 0 "
                                 "and increasing, headings finite (rad)")
        else:
            times, targets = random_target_profile(self.np_random, self.episode_duration, self.target_interval,
                                                   self.target_range, self.control_period)
        self._target_times, self._targets = times, targets
        self._track = [(self._t, float(self._x[self._root[0]]), float(self._x[self._root[1]]), self.heading,
                        self.target_at(self._t))]
        obs = self._observation()  # with this episode's target
        info = self._info("", "")
        info["frequency_profile"] = self._profile
        info["target_profile"] = TargetProfile(tuple(float(t) for t in times), tuple(float(h) for h in targets))
        return obs, info

    def _simulate_control_period(self) -> ControlPeriod:
        period = super()._simulate_control_period()
        self._yaws = np.concatenate((self._yaws, period.yaw))[-self._yaw_window_max:]
        x = self._x
        # before v0's step logs a finished episode, so the recording's track ends at the last state
        self._track.append((self._t, float(x[self._root[0]]), float(x[self._root[1]]), self.heading,
                            self.target_at(self._t - 1e-9)))
        return period

    # ------------------------------------------------------------------ observation and info
    def raw_observation(self) -> NDArray[np.float64]:
        """v0's raw observation, the actual differential forces over ``differential_range`` and
        (sin, cos) of the heading error; float64 (4N + 10,)."""
        base = super().raw_observation()
        x = self._x
        forces = x[self._nq + self._nv:].reshape(self.n_modules, 2)
        error = self.target_at(self._t) - self.heading
        return np.concatenate((base, 0.5 * (forces[:, 0] - forces[:, 1]) / self.differential_range,
                               [math.sin(error), math.cos(error)]))

    def _info(self, reason: str, detail: str) -> dict[str, Any]:
        info = super()._info(reason, detail)
        heading, target = self.heading, self.target_at(self._t)
        info.update(heading=heading, target_heading=target, heading_error=float(wrap_angle(target - heading)))
        return info

    # ------------------------------------------------------------------ recording
    def _rerun_extra(self):
        track = np.array(self._track, dtype=float)
        if track.shape[0] < 2:
            return None

        def log(rec, time_offset: float) -> None:
            import rerun as rr

            from fishsim.viz import TIMELINE

            t = track[:, 0] + time_offset
            time = [rr.TimeColumn(TIMELINE, duration=t)]
            arrow = 0.25 * self.fish.total_length  # m
            vectors = arrow * np.stack([np.cos(track[:, 4]), np.sin(track[:, 4])], axis=-1)
            rec.log("fish/target_heading", rr.Arrows2D.from_fields(colors=(230, 60, 60), radii=0.004), static=True)
            rec.send_columns("fish/target_heading", indexes=time,
                             columns=rr.Arrows2D.columns(origins=track[:, 1:3], vectors=vectors))
            rec.log("series/motion/heading", rr.SeriesLines(names=["heading", "target heading"]), static=True)
            rec.send_columns("series/motion/heading", indexes=time,
                             columns=rr.Scalars.columns(scalars=track[:, 3:5].reshape(-1, 2)))

        return log

    def _episode_text(self) -> str:
        rows = "\n".join(f"| {t:.4g} | {math.degrees(h):.1f} |" for t, h in zip(self._target_times, self._targets))
        return (super()._episode_text() + "\nTarget headings (world frame, counter-clockwise positive; red arrow at "
                f"the head in the fish view; series/motion/heading):\n\n| from t (s) | target (deg) |\n|---|---|\n"
                f"{rows}\n")

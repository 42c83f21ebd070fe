"""Scripted baseline policies for ``fishsim/Steering-v0`` (same :class:`envs.baselines.Policy` protocol).

* :class:`HeadingController`: a PI controller on the heading error through the differential
  force; the common force is the modal plan (:class:`envs.baselines.MatchedForce`) at the
  observed drive frequency.
* :class:`StraightMatched`: the modal plan's common force and no differential: the fish swims
  straight on, whatever the target (what steering is measured against).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from envs.baselines import MatchedForce
from envs.steering import SteeringEnv

__all__ = ["HeadingController", "StraightMatched", "STEERING_BASELINES"]


def _unwrap(env: gym.Env) -> SteeringEnv:
    base = env.unwrapped
    if not isinstance(base, SteeringEnv):
        raise TypeError(f"expected a SteeringEnv (or a wrapper of one), got {type(base).__name__}")
    return base


class StraightMatched:
    """Common force from the modal plan (MatchedForce), zero differential."""

    name = "StraightMatched"

    def __init__(self, env: gym.Env) -> None:
        base = _unwrap(env)
        self.n_modules = base.n_modules
        self.matched = MatchedForce(env)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset."""

    def common(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        """The common-force half of the action, (N,) in [-1, 1]."""
        return self.matched(observation)

    def __call__(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        return np.concatenate((self.common(observation), np.zeros(self.n_modules, dtype=np.float32)))


class HeadingController(StraightMatched):
    """PI on the heading error e = wrap(target - heading) (rad), the same differential on every module.

    d = clip(kp e + ki ∫e dt, -1, 1) (in units of the env's ``differential_range``); a positive
    differential turns the fish counter-clockwise (:mod:`envs.steering`), which reduces a
    positive error. Anti-windup: the error is integrated only while |e| < ``integral_band``
    (during a large turn the proportional term saturates and an integral would only overshoot:
    measured, integrating through a 45° turn with ki = 0.2 left a -7.7° overshoot that took 10 s
    to decay) and ki ∫e is clamped to ±``integral_limit``. The integral is reset with the policy.

    Args:
        env: the env (or a wrapper of it).
        kp: proportional gain, per rad (default 4: a 0.25 rad error asks for the full differential).
        ki: integral gain, per rad s.
        integral_band: |e| below which the error is integrated, rad.
        integral_limit: bound of the integral term (action units).
    """

    name = "HeadingController"

    def __init__(self, env: gym.Env, kp: float = 4.0, ki: float = 0.2, integral_band: float = 0.1,
                 integral_limit: float = 0.5) -> None:
        super().__init__(env)
        for label, value in (("kp", kp), ("ki", ki), ("integral_band", integral_band),
                             ("integral_limit", integral_limit)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{label} must be a finite number >= 0, got {value!r}")
        base = _unwrap(env)
        self.kp, self.ki = float(kp), float(ki)
        self.integral_band, self.integral_limit = float(integral_band), float(integral_limit)
        self.control_period = base.control_period
        self._error = base.observation_layout["heading_error"]
        self.integral = 0.0
        """∫e dt so far, rad s."""

    def reset(self, seed: int | None = None) -> None:
        """Clear the integral."""
        self.integral = 0.0

    def __call__(self, observation: NDArray[np.float32]) -> NDArray[np.float32]:
        sin_e, cos_e = (float(v) for v in observation[self._error])
        error = math.atan2(sin_e, cos_e)
        if abs(error) < self.integral_band:
            self.integral += error * self.control_period
        if self.ki > 0:
            bound = self.integral_limit / self.ki
            self.integral = min(max(self.integral, -bound), bound)
        d = min(max(self.kp * error + self.ki * self.integral, -1.0), 1.0)
        return np.concatenate((self.common(observation), np.full(self.n_modules, d, dtype=np.float32)))


STEERING_BASELINES = {"heading": HeadingController, "straight": StraightMatched}
"""Policy name (as in ``fishsim evaluate --env fishsim/Steering-v0 --policy``) -> class."""

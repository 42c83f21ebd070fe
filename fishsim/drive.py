"""The head drive: what moves the drive joint between the head and segment 0.

Three kinds, all sinusoidal with amplitude A and a frequency that may follow a
piecewise-constant profile with continuous phase (:class:`FrequencyProfile`):

* :class:`TorqueDrive`: a torque tau(t) = A sin(phi(t) + phi_0) at the drive joint (N m); the
  drive joint is a normal degree of freedom.
* :class:`AngleDrive` without a servo: the drive angle follows theta(t) = A sin(phi(t) + phi_0)
  EXACTLY, as a kinematic constraint. ``fishsim.sim`` removes the drive coordinate from the
  unknowns, moves its prescribed acceleration to the right-hand side and returns the drive
  torque as an output of the dynamics. Where the frequency jumps, theta'(t) jumps; the
  simulator applies the matching impulse (see ``fishsim.sim``).
* :class:`AngleDrive` with a :class:`PDServo`: the drive joint is a normal DoF pushed by a PD
  servo towards theta(t), its torque saturated at the servo's limit.

phi(t) = 2 pi int_0^t f(s) ds is continuous, so a frequency change never jumps the angle.
Units: s, Hz, rad, N m, N m/rad, N m s/rad.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Union

import numpy as np

from fishsim.validation import checked_number

__all__ = [
    "DriveError",
    "FrequencyProfile",
    "TorqueDrive",
    "AngleDrive",
    "PDServo",
    "Drive",
    "DriveReference",
]


class DriveError(ValueError):
    """An invalid drive or frequency profile; the message names the field and what is allowed."""


def _number(owner: str, name: str, value: object, *, minimum: float | None = None,
            strict: bool = False, allow_inf: bool = False) -> float:
    return checked_number(f"{owner}.{name}", value, error=DriveError, minimum=minimum, strict=strict,
                          allow_inf=allow_inf)


@dataclass(frozen=True)
class FrequencyProfile:
    """A piecewise-constant drive frequency with continuous phase.

    f(t) = ``frequencies[k]`` for ``times[k] <= t < times[k + 1]`` (the last value holds for
    ever); ``times[0]`` must be 0.

    Args:
        times: (K,) switch times, s, strictly increasing, starting at 0.
        frequencies: (K,) frequencies, Hz, each >= 0.

    Raises:
        DriveError: mismatched lengths, no entries, times not starting at 0 or not increasing,
            negative or non-finite frequencies.
    """

    times: tuple[float, ...]
    frequencies: tuple[float, ...]
    _phase_at_switch: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            times = tuple(_number("FrequencyProfile", "times[]", t) for t in self.times)
            freqs = tuple(_number("FrequencyProfile", "frequencies[]", f, minimum=0.0) for f in self.frequencies)
        except TypeError:
            raise DriveError("FrequencyProfile.times and .frequencies must be sequences of numbers") from None
        if not times or len(times) != len(freqs):
            raise DriveError(
                f"FrequencyProfile needs equally many times and frequencies (>= 1), got {len(times)} and {len(freqs)}"
            )
        if times[0] != 0.0:
            raise DriveError(f"FrequencyProfile.times must start at 0 s, got {times[0]} s")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise DriveError(f"FrequencyProfile.times must be strictly increasing, got {list(times)}")
        phase = [0.0]
        for k in range(1, len(times)):
            phase.append(phase[-1] + 2.0 * math.pi * freqs[k - 1] * (times[k] - times[k - 1]))
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "frequencies", freqs)
        object.__setattr__(self, "_phase_at_switch", tuple(phase))

    @classmethod
    def constant(cls, frequency: float) -> FrequencyProfile:
        """A single frequency (Hz) for all time."""
        return cls((0.0,), (frequency,))

    @classmethod
    def coerce(cls, frequency: float | FrequencyProfile) -> FrequencyProfile:
        """A profile from a profile or a constant frequency in Hz."""
        if isinstance(frequency, FrequencyProfile):
            return frequency
        return cls.constant(_number("drive", "frequency", frequency, minimum=0.0))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The switch times after 0, s (where f jumps)."""
        return self.times[1:]

    def _segment(self, t: float) -> int:
        return max(bisect.bisect_right(self.times, t) - 1, 0)

    def frequency(self, t: float) -> float:
        """f(t), Hz (right-continuous: the new value holds from a switch time on)."""
        return self.frequencies[self._segment(t)]

    def phase(self, t: float) -> float:
        """phi(t) = 2 pi int_0^t f(s) ds, rad (continuous)."""
        k = self._segment(t)
        return self._phase_at_switch[k] + 2.0 * math.pi * self.frequencies[k] * (t - self.times[k])


class DriveReference(NamedTuple):
    """A prescribed drive angle and its derivatives at one instant (rad, rad/s, rad/s^2)."""

    angle: float
    rate: float
    acceleration: float


def _sinusoid(profile: FrequencyProfile, amplitude: float, phase0: float, t: float) -> DriveReference:
    k = profile._segment(t)
    omega = 2.0 * math.pi * profile.frequencies[k]
    phi = profile._phase_at_switch[k] + omega * (t - profile.times[k]) + phase0
    s, c = math.sin(phi), math.cos(phi)
    return DriveReference(amplitude * s, amplitude * omega * c, -amplitude * omega * omega * s)


@dataclass(frozen=True)
class TorqueDrive:
    """Sinusoidal torque at the drive joint: tau(t) = amplitude sin(phi(t) + phase), N m.

    Args:
        amplitude: torque amplitude, N m (>= 0).
        frequency: Hz (>= 0) or a :class:`FrequencyProfile`.
        phase: phase offset phi_0, rad.
    """

    amplitude: float
    frequency: float | FrequencyProfile
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _number("TorqueDrive", "amplitude", self.amplitude, minimum=0.0))
        object.__setattr__(self, "phase", _number("TorqueDrive", "phase", self.phase))
        object.__setattr__(self, "frequency", FrequencyProfile.coerce(self.frequency))

    @property
    def profile(self) -> FrequencyProfile:
        """The frequency profile."""
        return self.frequency  # type: ignore[return-value]

    def frequency_at(self, t: float) -> float:
        """Drive frequency at time t, Hz."""
        return self.profile.frequency(t)

    def torque(self, t: float) -> float:
        """Drive torque at time t, N m."""
        return self.amplitude * math.sin(self.profile.phase(t) + self.phase)


@dataclass(frozen=True)
class PDServo:
    """A PD position servo at the drive joint with torque saturation.

    tau = clip(stiffness (theta_ref - theta) + damping (theta_ref' - theta'), -torque_limit, torque_limit).

    Args:
        stiffness: proportional gain, N m/rad (> 0).
        damping: derivative gain, N m s/rad (>= 0).
        torque_limit: saturation, N m (> 0; math.inf for none).
    """

    stiffness: float
    damping: float = 0.0
    torque_limit: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", _number("PDServo", "stiffness", self.stiffness, minimum=0.0, strict=True))
        object.__setattr__(self, "damping", _number("PDServo", "damping", self.damping, minimum=0.0))
        object.__setattr__(
            self, "torque_limit",
            _number("PDServo", "torque_limit", self.torque_limit, minimum=0.0, strict=True, allow_inf=True),
        )

    def torque(self, reference: DriveReference, angle: float, rate: float) -> float:
        """Servo torque (N m) for the reference and the joint's angle (rad) and rate (rad/s)."""
        tau = self.stiffness * (reference.angle - angle) + self.damping * (reference.rate - rate)
        return min(max(tau, -self.torque_limit), self.torque_limit)


@dataclass(frozen=True)
class AngleDrive:
    """Drive angle following theta(t) = amplitude sin(phi(t) + phase), rad.

    Args:
        amplitude: angle amplitude, rad (>= 0).
        frequency: Hz (>= 0) or a :class:`FrequencyProfile`.
        phase: phase offset phi_0, rad.
        servo: None (default) imposes theta(t) exactly as a kinematic constraint (the drive
            torque is computed from the equations of motion); a :class:`PDServo` tracks it
            with a saturated PD torque instead.
    """

    amplitude: float
    frequency: float | FrequencyProfile
    phase: float = 0.0
    servo: PDServo | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _number("AngleDrive", "amplitude", self.amplitude, minimum=0.0))
        object.__setattr__(self, "phase", _number("AngleDrive", "phase", self.phase))
        object.__setattr__(self, "frequency", FrequencyProfile.coerce(self.frequency))
        if self.servo is not None and not isinstance(self.servo, PDServo):
            raise DriveError(f"AngleDrive.servo must be None or a PDServo, got {type(self.servo).__name__}")

    @property
    def profile(self) -> FrequencyProfile:
        """The frequency profile."""
        return self.frequency  # type: ignore[return-value]

    @property
    def is_constraint(self) -> bool:
        """True when the angle is imposed exactly (no servo)."""
        return self.servo is None

    def frequency_at(self, t: float) -> float:
        """Drive frequency at time t, Hz."""
        return self.profile.frequency(t)

    def reference(self, t: float) -> DriveReference:
        """theta, theta', theta'' at time t (between switches; theta' jumps at a switch)."""
        return _sinusoid(self.profile, self.amplitude, self.phase, t)

    def rate_jump(self, t_switch: float) -> float:
        """theta'(t+) - theta'(t-) at a switch time (rad/s): A (omega+ - omega-) cos(phi + phi_0)."""
        prof = self.profile
        k = prof._segment(t_switch)
        if k == 0 or prof.times[k] != t_switch:
            return 0.0
        phi = prof._phase_at_switch[k] + self.phase
        d_omega = 2.0 * math.pi * (prof.frequencies[k] - prof.frequencies[k - 1])
        return self.amplitude * d_omega * math.cos(phi)


Drive = Union[TorqueDrive, AngleDrive]
"""Any head drive."""


def breakpoints(drive: Drive | None) -> Sequence[float]:
    """Switch times of a drive's frequency profile (s), empty for no drive."""
    return () if drive is None else drive.profile.breakpoints

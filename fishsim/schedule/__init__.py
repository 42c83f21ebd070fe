"""Internal-force schedules and the linear drivers that realise them.

Each RAPRPM module has two elastic legs (leg 1 = A1B1 with s_1 = -1, leg 2 = A2B2 with
s_2 = +1, as in :mod:`fishsim.raprpm`). A linear driver per leg sets the leg's internal
force (its compressive preload at q = 0, N). This module provides

* **schedules**: what the controller *commands*, ``command(t, drive_frequency) -> (N, 2)``
  in N (:class:`ConstantForce`, :class:`PiecewiseLinearForce` in time,
  :class:`FrequencyForce` tabulated over the drive frequency, :class:`FrequencyFunctionForce`
  for any callable of the drive frequency);
* **actuators**: what the drivers actually *deliver* (:class:`LinearDriverSpec`,
  :class:`ActuatorBank`): a first-order lag with a rate limit inside a force range, so the
  actual forces trail the commanded ones as on hardware. ``fishsim.sim`` keeps the actual
  forces in its ODE state and integrates :meth:`ActuatorBank.derivative`;
* :func:`validate_schedule`, which checks a schedule against the actuator range over a
  run's whole time grid before any simulation starts.

Numbering in messages and error attributes is 1-based, as in the chain (module 1 .. N, the
module nearest the head first) and in the paper (leg 1, leg 2). Arrays are 0-based:
``forces[j - 1, i - 1]`` is module j, leg i.

Units: N, s, Hz, N/s. The code: :mod:`fishsim.schedule.schedules`, :mod:`fishsim.schedule.actuators`,
:mod:`fishsim.schedule.base` (errors, the schedule protocol, shared checks).
"""

from fishsim.schedule.actuators import (
    RK4_REAL_STABILITY_LIMIT,
    ActuatorBank,
    LinearDriverSpec,
    check_command_range,
    validate_schedule,
)
from fishsim.schedule.base import ActuatorRangeError, ForceSchedule, ScheduleError
from fishsim.schedule.schedules import (
    ConstantForce,
    FrequencyForce,
    FrequencyFunctionForce,
    PiecewiseLinearForce,
)

__all__ = [
    "ScheduleError",
    "ActuatorRangeError",
    "ForceSchedule",
    "ConstantForce",
    "PiecewiseLinearForce",
    "FrequencyForce",
    "FrequencyFunctionForce",
    "LinearDriverSpec",
    "ActuatorBank",
    "validate_schedule",
    "check_command_range",
    "RK4_REAL_STABILITY_LIMIT",
]

"""The verified fish simulator.

* :mod:`fishsim.sim.dynamics`: :class:`FishDynamics`, the physics behind one small interface
  (``derivative(t, x) -> xdot``) so that a batched or compiled kernel can replace it.
* :mod:`fishsim.sim.integrators`: fixed-step RK4 (default) and semi-implicit Euler.
* :mod:`fishsim.sim.simulator`: :class:`Simulator`, the step loop with divergence checks.
* :mod:`fishsim.sim.timestep`: the time-step guard (:func:`max_time_step`, :func:`check_time_step`)
  from the fish's fastest mode and the integrator's accuracy region.
* :mod:`fishsim.sim.batch`: :class:`BatchSimulator`, K fish of one topology per compiled call
  (whole runs, or n steps at a time for envs); ``Simulator.run`` is a batch of one.
* :mod:`fishsim.sim.native`: the batch loop in C (built on first use in about a second), bit for
  bit the numba loop of :mod:`fishsim.sim.compiled`; the default where a C compiler is found.
* :mod:`fishsim.sim.trajectory`: :class:`Trajectory` and streaming to disk.
"""

from fishsim.sim.batch import BatchAdvance, BatchSimulator, BatchTrajectory, FishStatus, RecordMemoryError
from fishsim.sim.dynamics import ConstantCommand, Evaluation, FishDynamics
from fishsim.sim.errors import SimulationError
from fishsim.sim.integrators import INTEGRATORS, rk4_step, semi_implicit_euler_step
from fishsim.sim.simulator import Simulator
from fishsim.sim.timestep import TimeStepError, TimeStepLimit, check_time_step, max_time_step, time_step_limit
from fishsim.sim.trajectory import SERIES, Trajectory, TrajectoryRecorder, load_trajectory

__all__ = [
    "BatchAdvance",
    "BatchSimulator",
    "BatchTrajectory",
    "FishStatus",
    "RecordMemoryError",
    "ConstantCommand",
    "Evaluation",
    "FishDynamics",
    "INTEGRATORS",
    "SERIES",
    "SimulationError",
    "Simulator",
    "TimeStepError",
    "TimeStepLimit",
    "Trajectory",
    "TrajectoryRecorder",
    "check_time_step",
    "load_trajectory",
    "max_time_step",
    "rk4_step",
    "semi_implicit_euler_step",
    "time_step_limit",
]

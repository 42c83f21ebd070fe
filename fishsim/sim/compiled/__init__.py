"""The compiled (numba) engine, one small module per pipeline stage.

Each module mirrors a numpy reference module of fishsim and is tested against it:

* the derivative's stages (:mod:`fishsim.sim.kernels` and the modules it composes): kinematics,
  mass matrix and bias, each hydrodynamic term, the RAPRPM legs, the linear solve;
* :mod:`.drive`: the head drive's reference angle, rate and acceleration, its torque and the
  rate jump at a frequency switch (``fishsim.drive``);
* :mod:`.schedule`: the commanded internal forces at a time (``fishsim.schedule.schedules``);
* :mod:`.actuators`: what the linear drivers admit and their force rates
  (``fishsim.schedule.ActuatorBank``);
* :mod:`.integrator`: one RK4 stage, one RK4 step, the constraints and the impulse at a switch
  (``fishsim.sim.integrators`` and ``fishsim.sim.Simulator.advance``);
* :mod:`.batch`: the loop over steps and fish, with the Simulator's checks and records
  (``fishsim.sim.Simulator.run``), parallel over fish.
"""

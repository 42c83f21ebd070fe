"""The compiled (numba) engine, one small module per pipeline stage.

Each module mirrors a numpy reference module of fishsim and is tested against it
(``tests/test_compiled_stages.py`` for the derivative's stages, ``tests/test_fastpath.py`` for
the whole derivative, the batch tests for the rest):

* :mod:`.kinematics`: forward kinematics of the planar chain, frame twists and drifts
  (Pinocchio ``forwardKinematics`` / ``computeJointJacobiansTimeVariation`` as used by
  ``FishDynamics._segment_kinematics``);
* :mod:`.rigid`: the composite-rigid-body mass matrix and the Newton-Euler bias (Pinocchio
  ``crba`` and ``nonLinearEffects``), with each segment's added mass folded into its body's
  planar inertia;
* :mod:`.added_mass`, :mod:`.drag`, :mod:`.lighthill`: the fluid terms of :mod:`fishsim.hydro`;
* :mod:`.raprpm`: the legs (:class:`fishsim.raprpm.ModuleStack`);
* :mod:`.linalg`: the Cholesky solve (LAPACK ``dposv`` in the reference);
* :mod:`.physics`: the derivative's composition, ``fish_physics`` and ``fish_physics_packed``
  (``FishDynamics._physics``; :mod:`fishsim.sim.kernels` packs a fish for it);
* :mod:`.drive`: the head drive's reference angle, rate and acceleration, its torque and the
  rate jump at a frequency switch (``fishsim.drive``);
* :mod:`.schedule`: the commanded internal forces at a time (``fishsim.schedule.schedules``);
* :mod:`.actuators`: what the linear drivers admit and their force rates
  (``fishsim.schedule.ActuatorBank``);
* :mod:`.integrator`: one RK4 stage, one RK4 step, the constraints and the impulse at a switch
  (``fishsim.sim.integrators`` and ``fishsim.sim.Simulator.advance``);
* :mod:`.batch`: the loop over steps and fish, with the Simulator's checks and records
  (``fishsim.sim.Simulator.run``), parallel over fish.

Planar spatial algebra of the derivative's stages (world axes, one reference point P per
evaluation, the origin of the first revolute joint so that the numbers stay small wherever the
fish swims): a motion is (omega, v_x, v_y) with v the velocity of the body-fixed point at P; a
wrench is (n_z about P, f_x, f_y); a planar body inertia is a symmetric 3 x 3 matrix stored as
its six entries (I00, I01, I02, I11, I12, I22) in that ordering. A joint's motion subspace S_j
is (1, r_y, -r_x) for a revolute joint at r = o - P, (0, axis) for a prismatic one; the mass
matrix is M_ij = S_i . (I^c_j S_j) for i an ancestor of j (I^c the composite inertia of j's
subtree), a generalised force Q_j = S_j . (sum of the wrenches on j's subtree).
"""

"""The compiled (numba) physics of :class:`fishsim.sim.dynamics.FishDynamics`, one file per stage.

Each stage mirrors one reference module and is tested against it (``tests/test_compiled_stages.py``):

* :mod:`.kinematics`: forward kinematics of the planar chain, frame twists and drifts
  (Pinocchio ``forwardKinematics`` / ``computeJointJacobiansTimeVariation`` as used by
  ``FishDynamics._segment_kinematics``);
* :mod:`.rigid`: the composite-rigid-body mass matrix and the Newton-Euler bias (Pinocchio
  ``crba`` and ``nonLinearEffects``), with each segment's added mass folded into its body's
  planar inertia;
* :mod:`.added_mass`, :mod:`.drag`, :mod:`.lighthill`: the fluid terms of :mod:`fishsim.hydro`;
* :mod:`.raprpm`: the legs (:class:`fishsim.raprpm.ModuleStack`);
* :mod:`.linalg`: the Cholesky solve (LAPACK ``dposv`` in the reference);
* :mod:`.physics`: the composition, ``fish_physics`` and ``fish_physics_packed``.

Planar spatial algebra used throughout (world axes, one reference point P per evaluation, the
origin of the first revolute joint so that the numbers stay small wherever the fish swims):
a motion is (omega, v_x, v_y) with v the velocity of the body-fixed point at P; a wrench is
(n_z about P, f_x, f_y); a planar body inertia is a symmetric 3 x 3 matrix stored as its six
entries (I00, I01, I02, I11, I12, I22) in that ordering. A joint's motion subspace S_j is
(1, r_y, -r_x) for a revolute joint at r = o - P, (0, axis) for a prismatic one; the mass
matrix is M_ij = S_i . (I^c_j S_j) for i an ancestor of j (I^c the composite inertia of j's
subtree), a generalised force Q_j = S_j . (sum of the wrenches on j's subtree).
"""

"""The compiled (numba) engine, one small module per pipeline stage.

The batch loop's modules (from :mod:`.drive` to :mod:`.batch`) each have a C twin of the same
name in :mod:`fishsim.sim.native` (``drive.c``, ..., ``batch.c``), the same arithmetic in the same
order: the batch runs on the C engine where a C compiler is found (it builds in about a second,
where this package compiles for 30-60 s on 2 cores), on this one otherwise, bit for bit alike
(``tests/test_native_engine.py``). An edit here is an edit there.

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

import hashlib
from pathlib import Path


def _drop_stale_caches(here: Path) -> None:
    """Empty numba's on-disk caches of this package and of ``fishsim.sim.kernels`` when any of
    their sources changed since the caches were written.

    numba re-validates a cached function against its own file only; a cached caller (e.g. the
    batch loop) would keep the machine code of an edited callee (e.g. the derivative) and run
    stale physics without a word. One digest over all compiled sources closes that hole.
    ``here`` is this package's folder (its parent holds kernels.py).
    """
    sources = sorted(here.glob("*.py")) + [here.parent / "kernels.py"]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources if p.exists())).hexdigest()
    caches = [here / "__pycache__", here.parent / "__pycache__"]
    stamp = caches[0] / "fishsim_compiled_sources.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for folder in caches:
            for pattern in ("*.nbi", "*.nbc"):
                for cached in folder.glob(pattern):
                    cached.unlink()
        caches[0].mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass


from fishsim.sim.kernel_cache import install_cache_locator  # noqa: E402

# the kernels' cache: a user-level folder per build (fishsim.sim.kernel_cache), before any kernel
# below is decorated; where that cannot be, numba's in-tree default with stale caches dropped
if not install_cache_locator():
    _drop_stale_caches(Path(__file__).resolve().parent)

from fishsim.sim.warmup import install_compile_notice  # noqa: E402  (numba only now: the compiled package)

install_compile_notice()

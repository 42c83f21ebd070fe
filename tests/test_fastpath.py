"""The compiled kernel (``FishDynamics(..., backend="numba")``) against the numpy reference path.

Tolerances, and why they are tight but not zero: both paths evaluate the same equations, but
with different summation orders, different algorithms (the kernel's recursions refer everything
to one point of the fish and fold the added mass into the composite-rigid-body pass; Pinocchio
runs crba in joint frames and the hydro classes sum Jacobians) and a different Cholesky (the
kernel's own vs LAPACK dposv).
Their rounding differences are ~1e-16 times the condition number of M + H (below 1e5 for these
fish), so the derivative must agree to 1e-10 relative to its largest entry, and a whole
Simulator run, whose RK4 steps carry the differences along, to 1e-9. A wrong or missing term
(a dropped Munk moment, the current's rotation, the u+ rule) changes the derivative by 1e-4
relative or more, so these tests do fail on a modelling difference.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pinocchio as pin
import pytest

from fishsim.body import default_fish
from fishsim.drive import AngleDrive, PDServo, TorqueDrive
from fishsim.hydro import FluidSpec, Hydrodynamics
from fishsim.hydro.base import TermOutput
from fishsim.schedule import ActuatorBank, LinearDriverSpec, PiecewiseLinearForce
from fishsim.sim import Simulator
from fishsim.sim.dynamics import FishDynamics

pytest.importorskip("numba")

DERIVATIVE_RTOL = 1e-10
RUN_RTOL = 1e-9

FLUIDS = {
    "dry": None,
    "still, all terms": FluidSpec(),
    "current, all terms": FluidSpec(current=(0.15, -0.07)),
    "current, added mass only": FluidSpec(current=(-0.1, 0.2), drag=False, lighthill=False),
    "current, drag only": FluidSpec(current=(0.1, 0.1), added_mass=False, lighthill=False),
    "current, Lighthill only": FluidSpec(current=(0.3, -0.1), added_mass=False, drag=False),
    "still, no added mass": FluidSpec(added_mass=False),
    "current, 8 Gauss points": FluidSpec(current=(0.05, 0.05), gauss_points=8),
    "current, all terms, fin strip": FluidSpec(current=(0.1, -0.05), fin_added_mass=True),
    "still, fin strip added mass only": FluidSpec(drag=False, lighthill=False, fin_added_mass=True),
}
DRIVES = {
    "none": None,
    "exact angle": AngleDrive(0.25, 1.7),
    "servo": AngleDrive(0.25, 1.7, servo=PDServo(20.0, 0.3, torque_limit=1.5)),
    "torque": TorqueDrive(0.4, 1.3, phase=0.3),
}


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |a| (the vectors' own scale)."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), 1e-300))


def _damped(spec):
    """The spec with distinct structural damping per module (the fish defaults to none)."""
    modules = tuple(dataclasses.replace(m, damping=0.02 * (j + 1)) for j, m in enumerate(spec.modules))
    return dataclasses.replace(spec, modules=modules)


def _random_states(dyn: FishDynamics, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    states = []
    for _ in range(count):
        x = dyn.initial_state()
        x[dyn.q_slice] = rng.uniform(-0.3, 0.3, dyn.nq)
        x[dyn.v_slice] = rng.uniform(-1.5, 1.5, dyn.nv)
        x[dyn.force_slice] = rng.uniform(20.0, 90.0, 2 * dyn.n_modules)
        states.append(x)
    return states


def _pair(spec, **kwargs) -> tuple[FishDynamics, FishDynamics]:
    return FishDynamics(spec, backend="numpy", **kwargs), FishDynamics(spec, backend="numba", **kwargs)


@pytest.mark.parametrize("n_modules", [1, 4, 8])
@pytest.mark.parametrize("root", ["free", "clamped"])
@pytest.mark.parametrize("drive_name", list(DRIVES))
@pytest.mark.parametrize("fluid_name", list(FLUIDS))
def test_derivative_equals_numpy(n_modules: int, root: str, drive_name: str, fluid_name: str) -> None:
    """derivative and evaluate agree to 1e-10 relative at random states (see module docstring)."""
    spec = _damped(default_fish(n_modules, root=root))
    forces = np.linspace(30.0, 80.0, 2 * n_modules).reshape(n_modules, 2)
    reference, fast = _pair(spec, fluid=FLUIDS[fluid_name], drive=DRIVES[drive_name], forces=forces)
    assert fast.backend == "numba" and reference.backend == "numpy"
    rng = np.random.default_rng(n_modules * 100 + len(fluid_name) + len(drive_name))
    for k, x in enumerate(_random_states(reference, rng, 3)):
        t = 0.17 + 0.31 * k
        expected = reference.derivative(t, x)
        got = fast.derivative(t, x)
        assert _relative(expected, got) < DERIVATIVE_RTOL
        np.testing.assert_allclose(fast.last_leg_force, reference.last_leg_force, rtol=1e-12, atol=0.0)
        ev_ref, ev_fast = reference.evaluate(t, x), fast.evaluate(t, x)
        for name in ev_ref._fields:
            a, b = np.asarray(getattr(ev_ref, name), dtype=float), np.asarray(getattr(ev_fast, name), dtype=float)
            assert a.shape == b.shape, name
            if np.any(a != 0.0):
                assert _relative(a, b) < DERIVATIVE_RTOL, name
            else:
                assert np.max(np.abs(b), initial=0.0) < 1e-12, name


@pytest.mark.parametrize("n_modules", [1, 4])
def test_actuator_lag_and_schedule_equal_numpy(n_modules: int) -> None:
    """With an ActuatorBank (forces are states) and a time-varying schedule: 1e-10 relative."""
    spec = default_fish(n_modules)
    bank = ActuatorBank(LinearDriverSpec(force_min=10.0, force_max=100.0), n_modules)
    schedule = PiecewiseLinearForce([0.0, 1.0], [30.0, 90.0], n_modules)
    reference, fast = _pair(spec, fluid=FluidSpec(current=(0.1, 0.0)), drive=DRIVES["exact angle"],
                            forces=schedule, actuators=bank)
    for k, x in enumerate(_random_states(reference, np.random.default_rng(3), 4)):
        t = 0.2 * k
        assert _relative(reference.derivative(t, x), fast.derivative(t, x)) < DERIVATIVE_RTOL


@pytest.mark.parametrize("root", ["free", "clamped"])
def test_kernel_kinematics_and_mass_against_pinocchio(root: str) -> None:
    """Kernel frame kinematics vs the numpy path (Pinocchio data.J / dJ), and the kernel's own
    rigid-body M(q) and nle(q, v) vs Pinocchio's crba and nonLinearEffects: 1e-12 relative
    (different algorithms, rounding only)."""
    n = 4
    reference, fast = _pair(default_fish(n, root=root), fluid=FluidSpec(), drive=None)
    kernel = fast._kernel
    model, data = reference.model, reference.model.createData()
    for x in _random_states(reference, np.random.default_rng(11), 5):
        q, v = x[reference.q_slice], x[reference.v_slice]
        fast.derivative(0.0, x)
        kernel.terms(x, np.empty(fast.n_state))  # also M, H and the dense Jacobians (not on the hot path)
        reference._segment_kinematics(q, v)
        for name, a, b in (("pos", reference._pos, kernel.pos), ("rot", reference._rot, kernel.rot),
                           ("jac", reference._jac, kernel.jac), ("drift", reference._drift, kernel.drift)):
            assert _relative(a, b) < 1e-12, name
        upper = pin.crba(model, data, q)
        mass = np.triu(upper) + np.triu(upper, 1).T
        assert _relative(mass, kernel.mats[0]) < 1e-12
        assert _relative(pin.nonLinearEffects(model, data, q, v), kernel.vecs[1]) < 1e-12
        hydro = reference.hydro.evaluate(reference.segment_state(q, v), 0.0)
        assert _relative(hydro.mass_matrix, kernel.mats[1]) < 1e-12
        assert _relative(hydro.force, kernel.vecs[2]) < 1e-12


@pytest.mark.parametrize("drive_name", ["exact angle", "torque"])
def test_lu_fallback_matches_cholesky(drive_name: str) -> None:
    """The LU path taken when the kernel's Cholesky fails gives the Cholesky's vdot (1e-12)."""
    fast = FishDynamics(default_fish(4), fluid=FluidSpec(), drive=DRIVES[drive_name], backend="numba")
    x = _random_states(fast, np.random.default_rng(5), 1)[0]
    xdot = fast.derivative(0.4, x)
    torque = float(fast._kernel.scalars[0])
    vdot = np.empty(fast.nv)
    fast._solve_lu(fast._kernel, vdot)
    assert _relative(xdot[fast.v_slice], vdot) < 1e-12
    assert abs(fast._kernel.scalars[0] - torque) <= 1e-12 * max(abs(torque), 1.0)


@pytest.mark.parametrize("n_modules", [1, 4])
def test_simulator_run_equals_numpy(n_modules: int) -> None:
    """A 0.3 s RK4 run (default fish, all fluid terms, current, exact angle drive) records the
    same trajectory with both backends: 1e-9 relative per series."""
    spec = default_fish(n_modules)
    kwargs = dict(fluid=FluidSpec(current=(0.05, 0.02)), drive=AngleDrive(0.2, 2.0), forces=55.0)
    runs = [Simulator(dynamics=FishDynamics(spec, backend=b, **kwargs), dt=2e-3).run(0.3, record_every=5)
            for b in ("numpy", "numba")]
    for name in ("q", "v", "drive_torque", "fluid_wrench", "tail_force", "segment_position",
                 "kinetic_energy", "added_mass_energy", "stiffness", "leg_force"):
        a, b = (np.asarray(getattr(r, name)) for r in runs)
        assert a.shape == b.shape and a.shape[0] == 31, name
        assert _relative(a, b) < RUN_RTOL, name


def test_backend_choice_and_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    """"auto" (the default, unless FISHSIM_BACKEND says otherwise) picks numba where it imports and
    numpy (silently) where it does not; an explicit "numba" without numba raises ImportError; an
    unknown name raises ValueError."""
    spec = default_fish(1)
    assert FishDynamics(spec, backend="auto").backend == "numba"
    with pytest.raises(ValueError, match="backend must be one of"):
        FishDynamics(spec, backend="jax")
    monkeypatch.setenv("FISHSIM_BACKEND", "numpy")  # the default (backend=None) follows the variable
    assert FishDynamics(spec).backend == "numpy"
    assert FishDynamics(spec, backend="numba").backend == "numba"
    monkeypatch.setenv("FISHSIM_BACKEND", "fortran")
    with pytest.raises(ValueError, match="FISHSIM_BACKEND must be one of"):
        FishDynamics(spec)
    monkeypatch.delenv("FISHSIM_BACKEND")
    assert FishDynamics(spec).backend == "numba"
    monkeypatch.setitem(sys.modules, "fishsim.sim.kernels", None)  # import now raises ImportError
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert FishDynamics(spec, backend="auto").backend == "numpy"
    with pytest.raises(ImportError, match="numba"):
        FishDynamics(spec, backend="numba")


def test_unknown_fluid_term_is_rejected() -> None:
    """A Hydrodynamics with a term the kernel does not implement: a clear ValueError."""

    class ExtraTerm:
        name = "extra"

        def local_mass(self):
            return None

        def evaluate(self, flow):
            return TermOutput(np.zeros_like(flow.twist), None)

    spec = default_fish(1)
    hydro = Hydrodynamics(FluidSpec(), spec.segment_shape())
    hydro.terms = hydro.terms + (ExtraTerm(),)
    with pytest.raises(ValueError, match="does not implement the fluid term ExtraTerm"):
        FishDynamics(spec, fluid=hydro, backend="numba")

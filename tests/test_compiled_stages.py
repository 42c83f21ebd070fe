"""Each compiled stage of :mod:`fishsim.sim.compiled` against the numpy reference it mirrors.

The stages are called directly (they are numba functions on plain arrays) at random states of
the default fish, with the base far from the world origin and turned (so the reference point of
the recursions matters), in a current. Every stage must reproduce its reference to 1e-12
relative to the reference's own scale: they evaluate the same formulas, in other orders (the
recursions at one reference point instead of Pinocchio's joint frames, Gauss sums in another
order), so only rounding separates them; a wrong term or sign is 1e-3 or more.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("numba")

from fishsim.body import default_fish
from fishsim.hydro import FluidSpec
from fishsim.hydro.added_mass import StripAddedMass
from fishsim.hydro.base import relative_flow
from fishsim.hydro.drag import MorisonDrag
from fishsim.hydro.lighthill import LighthillTail
from fishsim.hydro.lighthill import lighthill_force as reference_lighthill_force
from fishsim.hydro.model import Hydrodynamics
from fishsim.sim.compiled import (
    added_mass,
    drag,
    kinematics,
    lighthill,
    linalg,
    raprpm,
    rigid,
)
from fishsim.sim.dynamics import FishDynamics
from fishsim.sim.kernels import FishKernel

RTOL = 1e-12
CURRENT = (0.12, -0.07)


def _relative(expected: np.ndarray, got: np.ndarray) -> float:
    """max |expected - got| / max |expected|."""
    expected, got = np.asarray(expected, dtype=float), np.asarray(got, dtype=float)
    return float(np.max(np.abs(expected - got)) / max(np.max(np.abs(expected)), 1e-300))


class Stage:
    """A fish (numpy reference) with its kernel constants and the compiled kinematics at one state."""

    def __init__(self, root: str, seed: int, n_modules: int = 4) -> None:
        self.dyn = FishDynamics(default_fish(n_modules, root=root), fluid=FluidSpec(current=CURRENT),
                                backend="numpy")
        self.kernel = FishKernel(self.dyn)
        self.chain = self.kernel.chain
        rng = np.random.default_rng(seed)
        nq = self.dyn.nq
        self.q = rng.uniform(-0.4, 0.4, nq)
        self.v = rng.uniform(-1.5, 1.5, nq)
        if root == "free":  # far from the origin, turned: the reference point matters
            self.q[self.dyn.root_indices] = (4.7, -3.1, 2.3)
        nj = self.chain.joint_int.shape[0]
        self.state = np.zeros((nj, kinematics.JOINT_STATE_COLUMNS))
        self.trig = np.zeros((2, nq))
        kinematics.joint_kinematics(self.q, self.v, self.chain.joint_int, self.chain.joint_float, self.state,
                                    self.trig)
        self.ref = kinematics.reference_point(self.chain.reference_joint, self.state)
        self.motion = np.zeros((nj, 3))
        kinematics.joint_motion(self.chain.joint_int, self.state, self.ref[0], self.ref[1], self.motion)
        n_frames = self.chain.frame_joint.shape[0]
        self.pos, self.rot = np.zeros((n_frames, 2)), np.zeros((n_frames, 2, 2))
        self.twist, self.drift = np.zeros((n_frames, 3)), np.zeros((n_frames, 3))
        kinematics.frame_kinematics(self.chain.frame_joint, self.chain.frame_offset, self.state, self.pos,
                                    self.rot, self.twist, self.drift)
        self.seg = self.dyn.segment_state(self.q, self.v)
        self.flow = relative_flow(self.seg, np.asarray(CURRENT))

    def term(self, kind: type):
        return next(t for t in self.dyn.hydro.terms if isinstance(t, kind))

    def body_inertia(self, local: np.ndarray | None, with_rigid: bool = True) -> np.ndarray:
        """(nj, 6) planar inertias at the reference point: rigid and/or the segments' added mass
        ``local`` (S, 3, 3) (None: none)."""
        nj = self.chain.joint_int.shape[0]
        inertia, wrench = np.zeros((nj, 6)), np.zeros((nj, 3))
        if with_rigid:
            rigid.rigid_bodies(self.chain.joint_float, self.state, self.ref[0], self.ref[1], inertia, wrench)
        if local is not None:
            for s in range(self.dyn.n_bodies):
                added_mass.add_added_mass_inertia(
                    local[s, 0, 0], local[s, 1, 1], local[s, 2, 2], local[s, 1, 2], self.rot[s, 0, 0],
                    self.rot[s, 1, 0], self.pos[s, 0] - self.ref[0], self.pos[s, 1] - self.ref[1], inertia,
                    self.chain.frame_joint[s])
        return inertia


CASES = [("free", 1), ("free", 2), ("clamped", 3)]


@pytest.mark.parametrize("root,seed", CASES)
def test_kinematics_against_pinocchio(root: str, seed: int) -> None:
    """Frame positions, rotations, LOCAL twists J v and drifts Jdot v, and the dense LOCAL
    Jacobians, against FishDynamics._segment_kinematics (Pinocchio data.J, dJ)."""
    st = Stage(root, seed)
    s = st.dyn.n_bodies
    ref = st.seg
    assert _relative(np.vstack([ref.position, ref.tail_position]), st.pos) < RTOL
    assert _relative(np.concatenate([ref.rotation, ref.tail_rotation[None]]), st.rot) < RTOL
    assert _relative(np.vstack([ref.twist, ref.tail_twist]), st.twist) < RTOL
    assert _relative(ref.drift, st.drift[:s]) < RTOL
    jac = np.zeros((s + 1, 3, st.dyn.nv))
    kinematics.frame_jacobians(st.chain.frame_joint, st.chain.joint_int, st.state, st.pos, st.rot, jac)
    assert _relative(np.concatenate([ref.jacobian, ref.tail_jacobian[None]]), jac) < RTOL
    assert _relative(np.cos(st.q[st.dyn.module_indices]), st.trig[0, st.dyn.module_indices]) < 1e-15


@pytest.mark.parametrize("root,seed", CASES)
def test_rigid_mass_matrix_and_bias_against_crba_and_nle(root: str, seed: int) -> None:
    """The composite-rigid-body M against pin.crba, the Newton-Euler bias against
    pin.nonLinearEffects, the kinetic energy against 1/2 v^T M v."""
    st = Stage(root, seed)
    model, data = st.dyn.model, st.dyn.model.createData()
    nj, nv = st.chain.joint_int.shape[0], st.dyn.nv
    inertia, wrench = np.zeros((nj, 6)), np.zeros((nj, 3))
    kinetic = rigid.rigid_bodies(st.chain.joint_float, st.state, st.ref[0], st.ref[1], inertia, wrench)
    mass, nle = np.zeros((nv, nv)), np.zeros(nv)
    rigid.composite_mass_matrix(st.chain.joint_int, st.motion, inertia, mass)
    rigid.generalized_forces(st.chain.joint_int, st.motion, wrench, nle)
    upper = pin.crba(model, data, st.q)
    expected = np.triu(upper) + np.triu(upper, 1).T
    assert _relative(expected, mass) < RTOL
    assert _relative(pin.nonLinearEffects(model, data, st.q, st.v), nle) < RTOL
    assert abs(kinetic - 0.5 * st.v @ expected @ st.v) < RTOL * abs(kinetic)


def _with_surge(local: np.ndarray) -> np.ndarray:
    """The local added mass with a surge entry m11 = 0.3 m22 (strip theory has m11 = 0, which
    would leave the m11 terms of the compiled formulas untested)."""
    local = local.copy()
    local[:, 0, 0] = 0.3 * local[:, 1, 1]
    return local


@pytest.mark.parametrize("surge", [False, True])
@pytest.mark.parametrize("root,seed", CASES)
def test_mass_plus_added_mass_against_crba_and_hydro(root: str, seed: int, surge: bool) -> None:
    """M + H from one composite-rigid-body pass (added mass folded into each body's inertia)
    against pin.crba + Hydrodynamics' sum_j J_j^T M_A,j J_j; H alone too."""
    st = Stage(root, seed)
    model, data = st.dyn.model, st.dyn.model.createData()
    nv = st.dyn.nv
    upper = pin.crba(model, data, st.q)
    mass = np.triu(upper) + np.triu(upper, 1).T
    local = st.term(StripAddedMass).local_mass()
    if surge:
        local = _with_surge(local)
        hydro_mass = np.einsum("sai,sab,sbk->ik", st.seg.jacobian, local, st.seg.jacobian)
    else:
        hydro_mass = st.dyn.hydro.evaluate(st.seg, 0.0).mass_matrix
    total, added = np.zeros((nv, nv)), np.zeros((nv, nv))
    rigid.composite_mass_matrix(st.chain.joint_int, st.motion, st.body_inertia(local), total)
    rigid.composite_mass_matrix(st.chain.joint_int, st.motion, st.body_inertia(local, with_rigid=False), added)
    assert _relative(mass + hydro_mass, total) < RTOL
    assert _relative(hydro_mass, added) < RTOL


@pytest.mark.parametrize("surge", [False, True])
@pytest.mark.parametrize("fin", [True, False])
@pytest.mark.parametrize("root,seed", CASES)
def test_added_mass_wrench_against_strip_added_mass(root: str, seed: int, fin: bool, surge: bool) -> None:
    """Per segment: the bias wrench against StripAddedMass.evaluate (current included, the fin's
    m26 on the last segment, optionally a surge entry m11) and 1/2 nu^T M_A nu."""
    st = Stage(root, seed)
    term = StripAddedMass(FluidSpec(current=CURRENT, fin_added_mass=fin), st.dyn.spec.segment_shape())
    if surge:
        term._mass = _with_surge(term.local_mass())
    expected = term.evaluate(st.flow).segment_wrench
    local = term.local_mass()
    got = np.zeros_like(expected)
    for s in range(st.dyn.n_bodies):
        c, sn = st.seg.rotation[s, 0, 0], st.seg.rotation[s, 1, 0]
        clx, cly = c * CURRENT[0] + sn * CURRENT[1], -sn * CURRENT[0] + c * CURRENT[1]
        u, w, r = st.seg.twist[s]
        m = (local[s, 0, 0], local[s, 1, 1], local[s, 2, 2], local[s, 1, 2])
        got[s] = added_mass.added_mass_wrench(*m, u - clx, w - cly, r, st.seg.drift[s, 0] - r * cly,
                                              st.seg.drift[s, 1] + r * clx)
        nu = st.seg.twist[s]
        assert abs(added_mass.added_mass_energy(*m, *nu) - 0.5 * nu @ local[s] @ nu) < 1e-14
    assert _relative(expected, got) < RTOL


@pytest.mark.parametrize("gauss_points", [5, 8])
@pytest.mark.parametrize("root,seed", CASES)
def test_drag_wrench_against_morison(root: str, seed: int, gauss_points: int) -> None:
    """Per segment: the Gauss-point drag against MorisonDrag.evaluate on the relative twist."""
    st = Stage(root, seed)
    term = MorisonDrag(FluidSpec(current=CURRENT, gauss_points=gauss_points), st.dyn.spec.segment_shape())
    expected = term.evaluate(st.flow).segment_wrench
    got = np.array([drag.drag_wrench(*st.flow.twist[s], term._nodes[s], term._weights, term._normal_factors[s, 0],
                                     term._normal_factors[s, 1], term._tangential[s])
                    for s in range(st.dyn.n_bodies)])
    assert _relative(expected, got) < RTOL


@pytest.mark.parametrize("root,seed", CASES)
def test_lighthill_against_reference(root: str, seed: int) -> None:
    """The tail force (both signs of u: the u+ rule) against lighthill_force, and the recorded
    wrench of the last segment against Hydrodynamics' tail-wrench move."""
    st = Stage(root, seed)
    vm = st.term(LighthillTail).virtual_mass
    for u, w in ((0.4, -0.3), (-0.2, 0.5), (st.flow.tail_twist[0], st.flow.tail_twist[1])):
        assert _relative(reference_lighthill_force(vm, np.array([u, w])), lighthill.lighthill_force(vm, u, w)) < RTOL
    tail = st.seg.tail_rotation @ reference_lighthill_force(vm, st.flow.tail_twist[:2])
    wrench = np.zeros((st.dyn.n_bodies, 3))
    expected = Hydrodynamics._add_tail_wrench(wrench.copy(), st.seg, tail)
    lighthill.add_tail_to_segment(tail[0], tail[1], st.pos[-1, 0], st.pos[-1, 1], st.dyn.n_bodies - 1, st.pos, st.rot,
                                  wrench)
    assert _relative(expected, wrench) < RTOL


@pytest.mark.parametrize("seed", [1, 2])
def test_module_torques_against_module_stack(seed: int) -> None:
    """tau, K_a, K_p, leg forces and spring energy against ModuleStack (exact leg geometry), and
    the damped torques added to the right rows."""
    st = Stage("free", seed)
    dyn, kernel = st.dyn, st.kernel
    rng = np.random.default_rng(seed)
    forces = rng.uniform(20.0, 90.0, (dyn.n_modules, 2))
    damping = rng.uniform(0.0, 0.1, dyn.n_modules)
    const = kernel.module_const.copy()
    const[:, :, 6] = damping[:, None]
    mi = dyn.module_indices
    out, rhs = np.zeros((dyn.n_modules, 6)), np.zeros(dyn.nv)
    spring = raprpm.module_torques(np.cos(st.q), np.sin(st.q), st.v, kernel.module_index, const, forces, out, rhs)
    tau, k_a, k_p, leg = dyn.stack.torque_and_stiffness(st.q[mi], forces)
    for name, expected, got in (("tau", tau, out[:, 0]), ("K_a", k_a, out[:, 1]), ("K_p", k_p, out[:, 2]),
                                ("leg forces", leg, out[:, 3:5]), ("rhs", tau - damping * st.v[mi], rhs[mi])):
        assert _relative(expected, got) < RTOL, name
    assert np.all(np.delete(rhs, mi) == 0.0)
    expected_spring = float(dyn.stack.spring_energy(st.q[mi], forces))
    assert abs(spring - expected_spring) < RTOL * max(abs(expected_spring), 1.0)


@pytest.mark.parametrize("skip", [-1, 0, 3, 7])
def test_cholesky_solve_against_numpy(skip: int) -> None:
    """The solve with and without a removed row/column against np.linalg.solve; a matrix that is
    not positive definite is reported, not solved."""
    rng = np.random.default_rng(7)
    n = 8
    base = rng.normal(size=(n, n))
    a = base @ base.T + 0.1 * np.eye(n)
    keep = [i for i in range(n) if i != skip]
    b = rng.normal(size=n)
    y = b[keep].copy()
    work = np.zeros((n + 1, n))
    assert linalg.cholesky_solve(a, skip, work, y)
    expected = np.linalg.solve(a[np.ix_(keep, keep)], b[keep])
    assert _relative(expected, y[:len(keep)]) < 1e-10  # cond(a) ~ 1e3: rounding x cond
    indefinite = a.copy()
    indefinite[keep[-1], keep[-1]] = -1.0
    assert not linalg.cholesky_solve(indefinite, skip, work, b[keep].copy())

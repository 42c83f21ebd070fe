"""Tests of fishsim.body: the fish spec, its validation and the Pinocchio model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from fishsim.body import (
    FinSpec,
    FishSpec,
    FishSpecError,
    HeadSpec,
    ModuleSpec,
    SectionSpec,
    build_model,
    default_fish,
    default_module_geometry,
    rest_mass_matrix,
)
from fishsim.raprpm import ModuleGeometry


def _rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("root", ["free", "clamped"])
@pytest.mark.parametrize("n", [1, 4])
def test_dimensions_and_names(n: int, root: str) -> None:
    fm = build_model(default_fish(n, root))
    extra = 3 if root == "free" else 0
    assert fm.model.nq == fm.model.nv == n + 1 + extra
    assert fm.drive_index == extra
    np.testing.assert_array_equal(fm.module_indices, np.arange(n) + extra + 1)
    assert len(fm.body_frames) == n + 2
    names = {f.name for f in fm.model.frames}
    expected = {"head_centre", "trailing_edge"} | {f"segment{j}_centre" for j in range(n + 1)}
    expected |= {f"module{j}_leg{i}_{p}" for j in range(1, n + 1) for i in (1, 2) for p in ("lower", "upper")}
    assert expected <= names


def test_straight_pose_positions_follow_the_module_spacing() -> None:
    """At q = 0 every joint, centre and the trailing edge sit on the x axis at the documented
    distances (exact sums of lengths; tolerance 1e-14 m, round-off)."""
    spec = default_fish(3, "free")
    fm = build_model(spec)
    data = fm.model.createData()
    pin.framesForwardKinematics(fm.model, data, fm.neutral())
    g = spec.modules[0].geometry
    # module 1 joint is behind the head by segment 0 = neck_gap + (l_0 - L_c)
    x_joint = [-spec.head.length, -spec.head.length - (spec.neck_gap + g.l_0 - g.L_c)]
    for j in range(1, 3):
        x_joint.append(x_joint[-1] - (g.L_c + spec.modules[j - 1].gap + g.l_0 - g.L_c))
    joints = [fm.model.getJointId(n) for n in ("drive", "module1", "module2", "module3")]
    for jid, x in zip(joints, x_joint):
        np.testing.assert_allclose(data.oMi[jid].translation, [x, 0, 0], atol=1e-14)
    lengths = spec.body_lengths
    ends = np.concatenate([[0.0], -np.cumsum(lengths)])
    for s, fid in enumerate(fm.body_frames):
        np.testing.assert_allclose(data.oMf[int(fid)].translation, [(ends[s] + ends[s + 1]) / 2, 0, 0], atol=1e-14)
    np.testing.assert_allclose(data.oMf[fm.trailing_edge_frame].translation, [ends[-1] - spec.fin.chord, 0, 0], atol=1e-14)
    assert spec.total_length == pytest.approx(-ends[-1] + spec.fin.chord, abs=1e-14)


def test_leg_frames_reproduce_raprpm_leg_vectors() -> None:
    """The Pinocchio leg attachment frames at random poses give exactly raprpm's leg vectors
    l_i(q_j) (module frame: X_mod = +y_local, Y_mod = -x_local of the proximal body). Tolerance
    1e-12 m: both are exact trigonometry, differences are round-off."""
    spec = default_fish(4, "free")
    fm = build_model(spec)
    data = fm.model.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-0.4, 0.4, fm.model.nq)
        q[:2] = rng.uniform(-1, 1, 2)
        q[2] = rng.uniform(-np.pi, np.pi)
        pin.framesForwardKinematics(fm.model, data, q)
        for j in range(spec.n_modules):
            kin = spec.modules[j].geometry.legs(q[fm.module_indices[j]])
            proximal = fm.model.frames[int(fm.leg_frames[j, 0, 0])].parentJoint
            rot = data.oMi[proximal].rotation[:2, :2]
            for i in range(2):
                lower = data.oMf[int(fm.leg_frames[j, i, 0])].translation[:2]
                upper = data.oMf[int(fm.leg_frames[j, i, 1])].translation[:2]
                local = rot.T @ (upper - lower)
                module_frame = np.array([local[1], -local[0]])
                np.testing.assert_allclose(module_frame, kin.vector[i], atol=1e-12)


def test_derived_mass_properties_and_total_mass() -> None:
    """Derived masses are rho pi d w L/4 and I_zz = m (L^2/12 + w^2/16); Pinocchio's total
    mass equals their sum plus the fin (relative 1e-13)."""
    spec = default_fish(4, "free")
    m, izz = spec.body_mass_properties()
    L, d, w = spec.body_lengths, spec.body_depths, spec.body_widths
    np.testing.assert_allclose(m, spec.density * np.pi * d * w * L / 4, rtol=1e-14)
    np.testing.assert_allclose(izz, m * (L**2 / 12 + w**2 / 16), rtol=1e-14)
    fm = build_model(spec)
    total = pin.computeTotalMass(fm.model)
    assert total == pytest.approx(m.sum() + spec.fin.mass, rel=1e-13)
    given = SectionSpec(depth=0.1, width=0.1, mass=2.0, yaw_inertia=0.05)
    assert given.mass_properties(0.3, 1000.0) == (2.0, 0.05)


def test_rest_mass_matrix_is_symmetric_positive_definite_and_matches_closed_form() -> None:
    """For a free fish the (x, x) entry of M(q0) is the total mass and (yaw, yaw) the total
    yaw inertia about the nose (parallel axis), relative 1e-12; M is symmetric positive definite."""
    spec = default_fish(2, "free")
    rm = rest_mass_matrix(spec)
    M = rm.mass_matrix
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    m, izz = spec.body_mass_properties()
    ends = np.concatenate([[0.0], -np.cumsum(spec.body_lengths)])
    centres = (ends[:-1] + ends[1:]) / 2
    fin_x = ends[-1] - spec.fin.chord / 2
    assert M[0, 0] == pytest.approx(m.sum() + spec.fin.mass, rel=1e-12)
    i_nose = np.sum(izz + m * centres**2) + spec.fin.mass * (spec.fin.chord**2 / 12 + fin_x**2)
    assert M[2, 2] == pytest.approx(i_nose, rel=1e-12)
    np.testing.assert_array_equal(rm.root_indices, [0, 1, 2])
    assert rm.drive_index == 3


def _wet_first_mode_hz(spec: FishSpec, force: float) -> float:
    """Linear estimate of the first wet mode with the drive joint held: strip-theory added
    mass rho pi d^2/4 L normal to each body (rotary part times L^2/12) plus M(q0), K from
    raprpm at q = 0."""
    fm = build_model(spec)
    data = fm.model.createData()
    q0 = fm.neutral()
    M = rest_mass_matrix(fm).mass_matrix
    pin.computeJointJacobians(fm.model, data, q0)
    pin.updateFramePlacements(fm.model, data)
    ma = spec.density * np.pi * spec.body_depths**2 / 4 * spec.body_lengths
    for s, fid in enumerate(fm.body_frames):
        J = pin.getFrameJacobian(fm.model, data, int(fid), pin.LOCAL)[[0, 1, 5]]
        M = M + J.T @ np.diag([0.0, ma[s], ma[s] * spec.body_lengths[s] ** 2 / 12]) @ J
    k = spec.module_stack.torque_and_stiffness(np.zeros(spec.n_modules), np.full((spec.n_modules, 2), force))
    K = np.zeros_like(M)
    K[fm.module_indices, fm.module_indices] = k[1] + k[2]
    keep = np.array([i for i in range(fm.nv) if i != fm.drive_index])
    w2 = scipy.linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return float(np.sqrt(np.min(w2[w2 > 1e-9])) / (2 * np.pi))


@pytest.mark.parametrize("root", ["free", "clamped"])
def test_default_fish_first_wet_mode_in_target_band(root: str) -> None:
    """The default N = 4 fish's first wet mode (linear estimate, drive held) lies in
    [0.3, 3] Hz at both ends of its internal-force range and rises with the force."""
    spec = default_fish(4, root)
    lo, hi = (_wet_first_mode_hz(spec, f) for f in spec.force_range)
    assert 0.3 < lo < hi < 3.0


def test_default_module_is_the_papers_mu_02_optimum() -> None:
    g = default_module_geometry()
    assert (g.r_a, g.r_b, g.l_0, g.leg_stiffness) == (0.030, 0.064, 0.288, 4100.0)
    assert g.L_c == pytest.approx((0.064**2 - 0.030**2) / (2 * 0.288) + 0.144, rel=1e-14)


# ---------------------------------------------------------------------- validation
def _spec(**changes) -> FishSpec:
    return dataclasses.replace(default_fish(2), **changes)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: SectionSpec(depth=-0.1, width=0.1), "SectionSpec.depth must be > 0"),
        (lambda: SectionSpec(depth=0.1, width=float("nan")), "SectionSpec.width must be finite"),
        (lambda: SectionSpec(depth=0.1, width=0.1, mass=0.0), "SectionSpec.mass must be > 0"),
        (lambda: SectionSpec(depth=0.1, width="wide"), "must be a number"),
        (lambda: HeadSpec(depth=0.1, width=0.1), "HeadSpec.length must be > 0"),
        (lambda: FinSpec(span=0.1, chord=0.0), "FinSpec.chord must be > 0"),
        (lambda: FinSpec(span=0.1, chord=0.1, mass=-1), "FinSpec.mass must be >= 0"),
        (lambda: ModuleSpec(geometry="module", section=SectionSpec(0.1, 0.1)), "must be a fishsim.raprpm.ModuleGeometry"),
        (lambda: ModuleSpec(geometry=default_module_geometry(), section=SectionSpec(0.1, 0.1), damping=-1), "damping must be >= 0"),
        (lambda: ModuleSpec(geometry=default_module_geometry(), section=SectionSpec(0.1, 0.1), gap=-0.01), "gap must be >= 0"),
        (lambda: _spec(modules=()), "at least one ModuleSpec"),
        (lambda: _spec(modules=(1, 2)), r"modules\[0\] \(module 1\) must be a ModuleSpec"),
        (lambda: _spec(root="tethered"), "root must be 'free' or 'clamped'"),
        (lambda: _spec(force_range=(50.0, 10.0)), "0 <= f_min < f_max"),
        (lambda: _spec(force_range=(-1.0, 10.0)), "0 <= f_min < f_max"),
        (lambda: _spec(force_range=5.0), "must be a pair"),
        (lambda: _spec(density=0.0), "density must be > 0"),
        (lambda: _spec(head=SectionSpec(0.1, 0.1)), "head must be a HeadSpec"),
        (lambda: default_fish(0), "n_modules must be an integer >= 1"),
        (lambda: default_fish(2, scale=-1.0), "scale must be > 0"),
    ],
)
def test_invalid_specs_raise_clear_errors(build, match: str) -> None:
    with pytest.raises(FishSpecError, match=match):
        build()


def test_zero_length_segment_is_rejected() -> None:
    """L_c = 0 with no gap makes the last segment length zero: named in the error."""
    g = ModuleGeometry(0.03, 0.03, 0.2, 0.0, 4000.0)
    mod = ModuleSpec(geometry=g, section=SectionSpec(0.1, 0.1), gap=0.0)
    with pytest.raises(FishSpecError, match="segment 1 has length 0.0 m"):
        _spec(modules=(mod,))


def test_spec_is_frozen() -> None:
    spec = default_fish(1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.root = "clamped"  # type: ignore[misc]


def test_segment_shape_for_the_fluid() -> None:
    """The hydro SegmentShape holds S = N + 2 bodies (head, segment 0..N) and the fin."""
    spec = default_fish(3)
    shape = spec.segment_shape()
    assert shape.n_segments == 5
    np.testing.assert_array_equal(shape.length, spec.body_lengths)
    np.testing.assert_array_equal(shape.depth, spec.body_depths)
    assert (shape.fin_span, shape.fin_chord) == (spec.fin.span, spec.fin.chord)

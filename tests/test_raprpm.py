"""The exact RAPRPM model against the paper's closed forms, finite differences and the paper's check value."""

import numpy as np
import pytest

from fishsim.raprpm import (
    AngleRangeError,
    GeometryError,
    ModuleGeometry,
    ModuleStack,
    optimal_center_height,
    paper_check_module,
)
from fishsim.verify.references import PAPER_GEOMETRIES_MM

GEOMETRIES_MM = PAPER_GEOMETRIES_MM  # the design space, shared with ``fishsim verify``


@pytest.fixture(params=GEOMETRIES_MM, ids=lambda g: "-".join(str(v) for v in g))
def geom(request) -> ModuleGeometry:
    return ModuleGeometry.from_mm(*request.param)


def test_design_check_value():
    """The paper's check module (docs/model.md): K_a = 8.64 N m/rad and K_p = 20.5 N m/rad (exact arithmetic, so 1e-12)."""
    g = paper_check_module()
    k = g.stiffness(0.0, 60.0)
    assert k.active == pytest.approx(8.64, rel=1e-12)
    assert k.passive == pytest.approx(20.5, rel=1e-12)
    assert k.total == pytest.approx(29.14, rel=1e-12)


@pytest.mark.parametrize("f", [0.0, 25.0, 60.0, 200.0])
def test_closed_forms_at_rest(geom, f):
    """Eqs. 17, 19, 22, 24, 26, 27 equal the exact model at q = 0 to round-off (1e-10 rel)."""
    exact = geom.stiffness(0.0, f)
    tol = dict(rel=1e-10, abs=1e-12)
    assert geom.active_stiffness_closed_form(f) == pytest.approx(exact.active, **tol)
    assert geom.active_stiffness_leg_closed_form(f) == pytest.approx(exact.active / 2, **tol)
    c = geom.preload_strain(f)
    assert geom.active_stiffness_from_strain(c) == pytest.approx(exact.active, **tol)
    assert geom.passive_stiffness_closed_form() == pytest.approx(exact.passive, **tol)
    assert geom.passive_stiffness_leg_closed_form() == pytest.approx(exact.passive / 2, **tol)
    assert geom.total_stiffness_closed_form(f) == pytest.approx(exact.total, **tol)


def test_per_leg_split_is_symmetric_at_rest(geom):
    """Paper: K_1a = K_2a and K_1p = K_2p at q = 0 (mirror symmetry), to round-off."""
    kin = geom.legs(0.0)
    assert kin.moment_arm[0] == pytest.approx(-kin.moment_arm[1], rel=1e-12)
    assert kin.moment_arm_rate[0] == pytest.approx(kin.moment_arm_rate[1], rel=1e-12)
    assert kin.length[0] == pytest.approx(geom.rest_leg_length, rel=1e-14)


@pytest.mark.parametrize("ra,rb", [(22, 130), (30, 64), (50, 50), (80, 20)])
def test_eq28_ratio_at_optimal_center(ra, rb):
    """Eq. 28 equals the exact K_a/K_p with L_c from eq. 20 (rel 1e-10)."""
    g = ModuleGeometry.with_optimal_center(ra * 1e-3, rb * 1e-3, 0.288, 4100.0)
    f = 60.0
    k = g.stiffness(0.0, f)
    assert g.stiffness_ratio_closed_form(g.preload_strain(f)) == pytest.approx(
        k.active / k.passive, rel=1e-10
    )


def test_stiffness_is_minus_torque_derivative(geom):
    """K(q) = -dtau/dq against a central difference (h = 1e-6 rad) over the valid range, 1e-7 rel."""
    lim = geom.angle_limit
    q = np.linspace(-0.95 * lim, 0.95 * lim, 41)
    h = 1e-6
    for f1, f2 in [(60.0, 60.0), (80.0, 35.0), (0.0, 0.0)]:
        fd = -(geom.torque(q + h, f1, f2) - geom.torque(q - h, f1, f2)) / (2 * h)
        k = geom.stiffness(q, f1, f2).total
        scale = np.max(np.abs(k))
        np.testing.assert_allclose(k, fd, rtol=0, atol=1e-7 * scale)


def test_moment_arm_rate_and_length_rate_are_derivatives(geom):
    """dm/dq and d|l|/dq = m against central differences (1e-7 of the scale)."""
    q = np.linspace(-0.9 * geom.angle_limit, 0.9 * geom.angle_limit, 31)
    h = 1e-6
    kp, km, k0 = geom.legs(q + h), geom.legs(q - h), geom.legs(q)
    np.testing.assert_allclose(
        (kp.moment_arm - km.moment_arm) / (2 * h), k0.moment_arm_rate, atol=1e-7 * geom.l_0
    )
    np.testing.assert_allclose((kp.length - km.length) / (2 * h), k0.moment_arm, atol=1e-7 * geom.l_0)


def test_passive_part_is_spring_part():
    """With zero internal force and zero leg stiffness contributions split: K_p scales with k', K_a with f."""
    g1 = ModuleGeometry.from_mm(30, 64, 288, 149.5, 4.1)
    g2 = ModuleGeometry.from_mm(30, 64, 288, 149.5, 8.2)
    q = np.linspace(-0.3, 0.3, 7)
    np.testing.assert_allclose(g2.stiffness(q, 0.0).passive, 2 * g1.stiffness(q, 0.0).passive, rtol=1e-12)
    np.testing.assert_allclose(g1.stiffness(0.0, 120.0).active, 2 * g1.stiffness(0.0, 60.0).active, rtol=1e-12)


def test_spring_energy_gives_torque(geom):
    """-dU/dq = tau for constant internal forces (central difference, 1e-7 of scale)."""
    q = np.linspace(-0.9 * geom.angle_limit, 0.9 * geom.angle_limit, 21)
    h = 1e-6
    fd = -(geom.spring_energy(q + h, 70.0, 40.0) - geom.spring_energy(q - h, 70.0, 40.0)) / (2 * h)
    tau = geom.torque(q, 70.0, 40.0)
    np.testing.assert_allclose(fd, tau, atol=1e-7 * np.max(np.abs(tau)))
    assert geom.spring_energy(0.0, 70.0, 40.0) == 0.0


def test_eq20_is_argmax_of_active_stiffness():
    """Eq. 20's L_c maximises the exact K_a(q=0) over a dense L_c grid (within one grid step)."""
    for ra, rb in [(50, 50), (30, 64), (22, 130), (60, 40)]:
        lc_grid = np.linspace(0.0, 288.0, 28801)  # 0.01 mm step
        ka = [ModuleGeometry.from_mm(ra, rb, 288, lc, 4.1).stiffness(0.0, 60.0).active for lc in lc_grid[::10]]
        best = lc_grid[::10][int(np.argmax(ka))]
        lc_opt = optimal_center_height(ra, rb, 288.0)
        assert abs(best - lc_opt) <= 0.1 + 1e-9
        # and it is a true maximum of the concave quadratic: nudging either way lowers K_a
        g = ModuleGeometry.from_mm(ra, rb, 288, float(lc_opt), 4.1)
        for d in (-1.0, 1.0):
            other = ModuleGeometry.from_mm(ra, rb, 288, float(lc_opt) + d, 4.1)
            assert other.stiffness(0.0, 60.0).active < g.stiffness(0.0, 60.0).active


def test_paper_check_lc_is_eq20():
    """For r_a = r_b, eq. 20 gives l_0/2 = 144 mm (the paper's fig. 7 peak)."""
    assert optimal_center_height(0.05, 0.05, 0.288) == pytest.approx(0.144, rel=1e-15)


@pytest.mark.parametrize("lc", [0.0, 288.0])
def test_no_tuning_condition(lc):
    """r_a = r_b with L_c in {0, l_0}: K_a = 0 for any force (fig. 6), while K_p > 0."""
    g = ModuleGeometry.from_mm(50, 50, 288, lc, 4.1)
    assert g.no_tuning
    for f in (0.0, 60.0, 500.0):
        k = g.stiffness(0.0, f)
        assert abs(k.active) < 1e-12
        assert k.passive > 1.0
        assert g.active_stiffness_closed_form(f) == pytest.approx(0.0, abs=1e-12)


def test_tuning_possible_otherwise():
    assert not ModuleGeometry.from_mm(50, 50, 288, 144, 4.1).no_tuning
    assert not ModuleGeometry.from_mm(50, 60, 288, 0, 4.1).no_tuning
    assert abs(ModuleGeometry.from_mm(50, 60, 288, 0, 4.1).stiffness(0.0, 60).active) > 0.01


def test_balancing_force_eq15():
    """Eq. 15's f_2 makes the legs' torques cancel at any q in range (1e-12 rel)."""
    g = ModuleGeometry.from_mm(30, 64, 288, 149.5, 4.1)
    q = np.array([0.0, 0.05, 0.1, -0.2])
    f1 = 60.0
    f2 = g.balancing_force(q, f1)
    kin = g.legs(q)
    np.testing.assert_allclose(kin.moment_arm[:, 0] * f1 + kin.moment_arm[:, 1] * f2, 0.0, atol=1e-12)
    assert f2[0] == pytest.approx(f1, rel=1e-12)  # symmetric at rest


def test_preload_and_leg_force_model():
    """F_i(0) = f_i; a leg lengthening by d loses k' d of compression; F <= 0 is flagged."""
    g = paper_check_module()
    lf = g.leg_forces(0.0, 60.0, 45.0)
    np.testing.assert_allclose(lf.force, [60.0, 45.0])
    assert not lf.preload_lost.any()
    q = 0.3
    kin = g.legs(q)
    stretch = kin.length - g.rest_leg_length
    lf = g.leg_forces(q, 60.0)
    np.testing.assert_allclose(lf.force, 60.0 - 4100.0 * stretch, rtol=1e-14)
    # small preload, big rotation: the lengthening leg goes slack
    lf = g.leg_forces(0.5, 5.0)
    assert lf.preload_lost.any()
    assert (lf.force[lf.preload_lost] <= 0).all()


def test_angle_limit_is_where_a_moment_arm_vanishes(geom):
    """At q* one moment arm is zero; inside, both keep their rest signs (checked on a grid)."""
    lim = geom.angle_limit
    assert 0 < lim <= np.pi / 2 + 1e-12
    m_lim = geom.legs(np.array([lim, -lim])).moment_arm
    assert min(abs(m_lim[0, 1]), abs(m_lim[0, 0])) < 1e-12
    assert min(abs(m_lim[1, 1]), abs(m_lim[1, 0])) < 1e-12
    q = np.linspace(-lim, lim, 2001)[1:-1]
    m = geom.legs(q).moment_arm
    assert (m[:, 0] < 0).all() and (m[:, 1] > 0).all()
    geom.check_angle(q)
    with pytest.raises(AngleRangeError, match="outside the module's valid range"):
        geom.check_angle(lim * 1.001)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(r_a=0.0), "r_a must be > 0"),
        (dict(r_b=-1e-3), "r_b must be > 0"),
        (dict(l_0=0.0), "l_0 must be > 0"),
        (dict(L_c=0.3), r"L_c must lie in \[0, l_0\]"),
        (dict(L_c=-0.01), r"L_c must lie in \[0, l_0\]"),
        (dict(leg_stiffness=0.0), "leg_stiffness must be > 0"),
        (dict(r_a=float("nan")), "r_a must be finite"),
        (dict(r_a="abc"), "r_a must be a number"),
    ],
)
def test_invalid_geometry(kwargs, match):
    base = dict(r_a=0.05, r_b=0.05, l_0=0.288, L_c=0.144, leg_stiffness=4100.0)
    base.update(kwargs)
    with pytest.raises(GeometryError, match=match):
        ModuleGeometry(**base)


def test_from_mm_units():
    g = ModuleGeometry.from_mm(50, 60, 288, 144, 4.1)
    assert (g.r_a, g.r_b, g.l_0, g.L_c, g.leg_stiffness) == pytest.approx((0.05, 0.06, 0.288, 0.144, 4100.0))


def test_vectorised_shapes():
    g = paper_check_module()
    q = np.zeros((3, 4))
    assert g.stiffness(q, 60.0).active.shape == (3, 4)
    assert g.legs(q).unit.shape == (3, 4, 2, 2)
    assert g.torque(q, np.full((3, 4), 60.0), 50.0).shape == (3, 4)


def test_stack_matches_single_modules():
    """ModuleStack evaluates N modules at once identically to N separate modules."""
    mods = [ModuleGeometry.from_mm(*p) for p in GEOMETRIES_MM]
    stack = ModuleStack(tuple(mods))
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.3, 0.3, size=(5, len(mods)))
    f = rng.uniform(10, 90, size=(5, len(mods), 2))
    tau, ka, kp, force = stack.torque_and_stiffness(q, f)
    for j, m in enumerate(mods):
        np.testing.assert_allclose(tau[:, j], m.torque(q[:, j], f[:, j, 0], f[:, j, 1]), rtol=1e-13)
        k = m.stiffness(q[:, j], f[:, j, 0], f[:, j, 1])
        np.testing.assert_allclose(ka[:, j], k.active, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(kp[:, j], k.passive, rtol=1e-13)
        np.testing.assert_allclose(force[:, j], m.leg_forces(q[:, j], f[:, j, 0], f[:, j, 1]).force, rtol=1e-13)
    u = stack.spring_energy(q, f)
    np.testing.assert_allclose(
        u, sum(m.spring_energy(q[:, j], f[:, j, 0], f[:, j, 1]) for j, m in enumerate(mods)), rtol=1e-12
    )

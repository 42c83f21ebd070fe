"""Strip added mass: Munk moment, C_A does no work, mass matrix, Kirchhoff closed forms,
Lagrange's equations for a chain and the uniform-current derivation (fluid impulse)."""

from __future__ import annotations

import numpy as np
import pytest
from test_hydro import make_shape, planar_chain_state, random_state, rot

from fishsim.hydro import FluidSpec, Hydrodynamics, SegmentShape, SegmentState, StripAddedMass

ADDED_MASS_ONLY = FluidSpec.dry(added_mass=True, fin_added_mass=True)


def single_body(shape: SegmentShape, angle: float, twist: np.ndarray, drift: np.ndarray | None = None) -> SegmentState:
    """One free rigid segment whose generalised velocity IS its local twist (J = identity)."""
    return SegmentState(
        position=np.zeros((1, 2)),
        rotation=rot(angle)[None],
        twist=np.asarray(twist, float)[None],
        jacobian=np.eye(3)[None],
        drift=np.zeros((1, 3)) if drift is None else np.asarray(drift, float)[None],
        tail_position=rot(angle) @ np.array([-shape.length[0] / 2, 0.0]),
        tail_rotation=rot(angle),
        tail_twist=np.asarray(twist, float),
        tail_jacobian=np.eye(3),
    )


SHAPE_1 = SegmentShape([0.3], [0.08], [0.03], fin_span=0.1, fin_chord=0.05)
M22 = 1000.0 * np.pi * 0.08**2 / 4 * 0.3  # C_a = 1
M66 = M22 * 0.3**2 / 12
# the caudal fin (span 0.1, chord 0.05) as a strip centred E = -(0.3 + 0.05)/2 from the centre
M_FIN = 1000.0 * np.pi * 0.1**2 / 4 * 0.05
E = -(0.3 + 0.05) / 2
MASS_1 = np.array([[0.0, 0.0, 0.0], [0.0, M22 + M_FIN, M_FIN * E], [0.0, M_FIN * E, M66 + M_FIN * (0.05**2 / 12 + E**2)]])


def test_added_mass_values() -> None:
    """m22 = C_a rho pi d^2 L / 4, m66 = m22 L^2/12, m11 = 0, plus the fin strip
    m_f = C_a rho pi s^2 c / 4 moved by e = -(L + c)/2: m22 += m_f, m26 += m_f e,
    m66 += m_f (c^2/12 + e^2) (rounding tolerance)."""
    term = StripAddedMass(FluidSpec(added_mass_coefficient=1.3, density=1025.0, fin_added_mass=True), SHAPE_1)
    scale = 1.3 * 1.025
    np.testing.assert_allclose(term.local_mass(), [scale * MASS_1], rtol=1e-14, atol=1e-16)
    assert term.fin_mass == pytest.approx(scale * M_FIN, rel=1e-14)
    assert term.fin_offset == pytest.approx(E, rel=1e-14)
    two = StripAddedMass(FluidSpec(fin_added_mass=True), make_shape(2))  # the fin sits on the last segment only
    assert not np.any(two.local_mass()[0][[0, 0, 1, 2], [1, 2, 2, 1]])
    assert two.local_mass()[1][1, 2] < 0


def test_fin_strip_kinetic_energy() -> None:
    """Independent of the parallel-axis algebra: 1/2 nu^T M_A nu of one segment equals the
    added-mass energy integrated along segment plus fin, 1/2 int m'(x) (v + r x)^2 dx with
    m' = rho pi d^2/4 on the segment and rho pi s^2/4 on the fin (Gauss-Legendre, exact for
    this quadratic; tolerance 1e-12 relative)."""
    rng = np.random.default_rng(21)
    mass = StripAddedMass(FluidSpec(fin_added_mass=True), SHAPE_1).local_mass()[0]
    nodes, weights = np.polynomial.legendre.leggauss(3)
    for _ in range(10):
        u, v, r = rng.normal(size=3)
        energy = 0.0
        for lo, hi, depth in ((-0.15, 0.15, 0.08), (-0.15 - 0.05, -0.15, 0.1)):
            x = (hi - lo) / 2 * nodes + (hi + lo) / 2
            energy += 0.5 * np.sum((hi - lo) / 2 * weights * 1000.0 * np.pi * depth**2 / 4 * (v + r * x) ** 2)
        nu = np.array([u, v, r])
        assert 0.5 * nu @ mass @ nu == pytest.approx(energy, rel=1e-12)


def test_munk_moment() -> None:
    """Velocity at an angle to the axis, no rotation: moment -(m22 - m11) u w on the body (m22
    with the fin's m_f), no force (closed form, rounding tolerance 1e-12). Negative for u, w > 0: it turns the body
    broadside to its motion (Munk's destabilising moment)."""
    hydro = Hydrodynamics(ADDED_MASS_ONLY, SHAPE_1)
    speed, alpha = 0.7, np.deg2rad(20.0)
    u, w = speed * np.cos(alpha), speed * np.sin(alpha)
    for angle in (0.0, 1.1):  # the world heading does not matter in still water
        result = hydro.evaluate(single_body(SHAPE_1, angle, [u, w, 0.0]), 0.0)
        np.testing.assert_allclose(result.segment_wrench[0], [0.0, 0.0, -(MASS_1[1, 1] - 0.0) * u * w], atol=1e-12)
        assert result.segment_wrench[0, 2] < 0


def test_coriolis_does_no_work() -> None:
    """nu_r^T C_A(nu_r) nu_r = 0: with the relative acceleration zeroed (drift = d/dt(R^T c, 0),
    zero in still water) the bias wrench is -C_A nu_r nu_r alone, so nu_r . w = 0 for random
    twists and headings, to 1e-12 of nu_r^T M_A nu_r / 1 s (rounding)."""
    rng = np.random.default_rng(11)
    shape = make_shape(6)
    term = StripAddedMass(FluidSpec(fin_added_mass=True), shape)
    mass = term.local_mass()
    for current in ((0.0, 0.0), (0.7, -0.3)):
        hydro = Hydrodynamics(FluidSpec.dry(added_mass=True, fin_added_mass=True, current=current), shape)
        for _ in range(50):
            seg = random_state(rng, 6, 8)
            c_local = np.einsum("sji,j->si", seg.rotation, np.array(current))
            r = seg.twist[:, 2]
            drift = np.stack([r * c_local[:, 1], -r * c_local[:, 0], np.zeros(6)], 1)
            wrench = hydro.evaluate(seg._replace(drift=drift), 0.0).segment_wrench
            nu_r = seg.twist - np.concatenate([c_local, np.zeros((6, 1))], 1)
            work = np.einsum("si,si->s", nu_r, wrench)
            assert np.any(wrench)
            assert np.all(np.abs(work) <= 1e-12 * np.einsum("si,sij,sj->s", nu_r, mass, nu_r))


def test_mass_matrix_symmetric_psd() -> None:
    """sum J^T M_A J is symmetric to rounding and has no eigenvalue below -1e-12 * its largest."""
    rng = np.random.default_rng(12)
    hydro = Hydrodynamics(FluidSpec(fin_added_mass=True), make_shape(5))
    for _ in range(20):
        mass = hydro.evaluate(random_state(rng, 5, 9), 0.0).mass_matrix
        np.testing.assert_allclose(mass, mass.T, rtol=0, atol=1e-15 * np.abs(mass).max())
        eig = np.linalg.eigvalsh(mass)
        assert eig.min() >= -1e-12 * eig.max()


def test_single_free_body_is_kirchhoff_closed_form() -> None:
    """J = identity, Jdot = 0: mass_matrix = M_A (the segment's diag(0, m22, m66) plus the fin
    moved by the parallel-axis offset) and force = -C_A(nu) nu = (r p_y, -r p_x, -(u p_y - v p_x))
    with p = M_A nu, p_x = 0 (Fossen 2011, eq. 6.43 planar), to 1e-12.
    A nonzero drift enters as -M_A drift."""
    hydro = Hydrodynamics(ADDED_MASS_ONLY, SHAPE_1)
    u, v, r = 0.4, -0.25, 1.3
    result = hydro.evaluate(single_body(SHAPE_1, 0.3, [u, v, r]), 0.0)
    np.testing.assert_allclose(result.mass_matrix, MASS_1, rtol=1e-14, atol=1e-15)
    p_y = MASS_1[1, 1] * v + MASS_1[1, 2] * r  # fluid lateral momentum, fin included
    np.testing.assert_allclose(result.force, [p_y * r, 0.0, -p_y * u], rtol=1e-12, atol=1e-14)
    drift = np.array([0.2, -0.7, 3.0])
    with_drift = hydro.evaluate(single_body(SHAPE_1, 0.3, [u, v, r], drift), 0.0)
    np.testing.assert_allclose(
        with_drift.force, np.array([p_y * r, 0.0, -p_y * u]) - MASS_1 @ drift, rtol=1e-12, atol=1e-14
    )


def test_chain_satisfies_lagrange_equations() -> None:
    """Still water: Kirchhoff per segment must equal Lagrange's equations for the added-mass
    kinetic energy T = 1/2 sum nu_j^T M_A nu_j of the chain. The generalised fluid force is
    -(d/dt dT/dv - dT/dq) = -M_H vdot + H.force for any vdot, i.e. H.force = -Mdot_H v + dT/dq.
    Mdot_H and dT/dq by central differences (h = 1e-6; truncation and rounding ~1e-10 relative to
    the force scale, tolerance 1e-7 of it)."""
    rng = np.random.default_rng(13)
    shape = make_shape(4)
    hydro = Hydrodynamics(ADDED_MASS_ONLY, shape)
    h = 1e-6

    def mass_at(q: np.ndarray) -> np.ndarray:
        return hydro.evaluate(planar_chain_state(q, np.zeros_like(q), shape.length), 0.0).mass_matrix

    for _ in range(5):
        q, v = rng.normal(size=6), rng.normal(size=6)
        force = hydro.evaluate(planar_chain_state(q, v, shape.length), 0.0).force
        mass_rate = (mass_at(q + h * v) - mass_at(q - h * v)) / (2 * h)
        grad_t = np.array(
            [0.5 * v @ (mass_at(q + h * e) - mass_at(q - h * e)) @ v / (2 * h) for e in np.eye(6)]
        )
        expected = -mass_rate @ v + grad_t
        np.testing.assert_allclose(force, expected, rtol=0, atol=1e-7 * np.abs(expected).max())


@pytest.mark.parametrize("current", [(0.0, 0.0), (0.6, -0.4)])
def test_current_matches_fluid_impulse(current: tuple[float, float]) -> None:
    """Independent of the body-frame derivation: in the frame moving with a uniform steady
    current the fluid is at rest, and the fluid wrench on the body is minus the rate of change of
    the fluid impulse (Lamb, Hydrodynamics, sec. 119): world force -dP/dt with P = R (M_A nu_r)_lin,
    moment about the frame's origin -dL/dt with L = H + X' x P, X' the centre in that frame.
    Prescribed accelerating, spinning body; the library's full wrench -M_A nudot + bias (nudot
    exact) must match the central-difference impulse rate (h = 1e-5, tolerance 1e-7 N)."""
    hydro = Hydrodynamics(FluidSpec.dry(added_mass=True, fin_added_mass=True, current=current), SHAPE_1)
    mass = MASS_1  # the fin's m26 coupling included
    c = np.array(current)
    x0, vel0, acc = np.array([0.1, -0.2]), np.array([0.5, 0.3]), np.array([-0.4, 0.9])
    th0, om0, alpha = 0.4, 1.7, -2.5

    def kin(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
        return (x0 + vel0 * t + 0.5 * acc * t * t, vel0 + acc * t, acc, th0 + om0 * t + 0.5 * alpha * t * t, om0 + alpha * t, alpha)

    def impulse(t: float) -> tuple[np.ndarray, float]:
        x, xd, _, th, om, _ = kin(t)
        r = rot(th)
        nu_r = np.array([*(r.T @ (xd - c)), om])
        p_local = mass @ nu_r
        p_world = r @ p_local[:2]
        x_rel = x - c * t
        return p_world, p_local[2] + x_rel[0] * p_world[1] - x_rel[1] * p_world[0]

    h = 1e-5
    for t in (0.0, 0.37, 1.2):
        x, xd, xdd, th, om, al = kin(t)
        r = rot(th)
        nu = np.array([*(r.T @ xd), om])
        nu_dot = np.array([*(r.T @ xdd + om * np.array([nu[1], -nu[0]])), al])  # d/dt body components
        result = hydro.evaluate(single_body(SHAPE_1, th, nu), t)
        wrench = -mass @ nu_dot + result.force  # J = I, so generalised = local wrench
        force_world = r @ wrench[:2]
        (p1, l1), (p0, l0) = impulse(t + h), impulse(t - h)
        expected_force = -(p1 - p0) / (2 * h)
        x_rel = x - c * t
        expected_moment = -(l1 - l0) / (2 * h) - (x_rel[0] * expected_force[1] - x_rel[1] * expected_force[0])
        np.testing.assert_allclose(force_world, expected_force, atol=1e-7)
        assert wrench[2] == pytest.approx(expected_moment, abs=1e-7)


def test_added_mass_energy_balance_in_still_water() -> None:
    """Power of the added-mass forces equals -dT_A/dt along a chain trajectory (this is what makes
    the simulator's energy including added-mass kinetic energy a Lyapunov function). Central
    difference in time of T_A along q(t) = q + v t + a t^2/2 (h = 1e-6, tolerance 1e-7 W)."""
    rng = np.random.default_rng(14)
    shape = make_shape(3)
    hydro = Hydrodynamics(ADDED_MASS_ONLY, shape)
    q, v, a = rng.normal(size=5), rng.normal(size=5), rng.normal(size=5)

    def kinetic(t: float) -> float:
        qt, vt = q + v * t + 0.5 * a * t * t, v + a * t
        return 0.5 * vt @ hydro.evaluate(planar_chain_state(qt, vt, shape.length), t).mass_matrix @ vt

    result = hydro.evaluate(planar_chain_state(q, v, shape.length), 0.0)
    power = v @ (-result.mass_matrix @ a + result.force)
    h = 1e-6
    assert power == pytest.approx(-(kinetic(h) - kinetic(-h)) / (2 * h), abs=1e-7)


def test_fin_strip_is_a_switch() -> None:
    """FluidSpec.fin_added_mass off: the last segment's M_A is the plain strip (no fin, no m26
    coupling); on (the default): m22 grows by exactly m_f."""
    off = StripAddedMass(FluidSpec(fin_added_mass=False), SHAPE_1)
    assert FluidSpec().fin_added_mass is True
    on = StripAddedMass(FluidSpec(fin_added_mass=True), SHAPE_1)
    assert off.fin_mass == 0.0 and off.local_mass()[0, 1, 2] == 0.0
    assert on.local_mass()[0, 1, 1] - off.local_mass()[0, 1, 1] == pytest.approx(on.fin_mass, rel=1e-14)
    assert on.local_mass()[0, 1, 2] == pytest.approx(on.fin_mass * on.fin_offset, rel=1e-14)

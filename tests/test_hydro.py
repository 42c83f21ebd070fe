"""Specs, validation and the vectorised aggregator of fishsim.hydro.

Physics of each term is checked in tests/test_hydro_added_mass.py, test_hydro_drag.py and
test_hydro_lighthill.py; here: bad input gives the documented errors, switches work, and the
one-expression aggregator equals a plain per-segment loop written independently below.
"""

from __future__ import annotations

import numpy as np
import pytest

from fishsim.hydro import (
    FluidSpec,
    FluidSpecError,
    Hydrodynamics,
    SegmentShape,
    SegmentShapeError,
    SegmentState,
    SegmentStateError,
)


def make_shape(n: int = 4) -> SegmentShape:
    return SegmentShape(
        length=np.linspace(0.12, 0.08, n),
        depth=np.linspace(0.06, 0.03, n),
        width=np.linspace(0.04, 0.015, n),
        fin_span=0.08,
        fin_chord=0.05,
    )


def random_state(rng: np.random.Generator, n_seg: int, nv: int) -> SegmentState:
    angles = rng.uniform(-np.pi, np.pi, n_seg + 1)
    c, s = np.cos(angles), np.sin(angles)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (S+1, 2, 2)
    return SegmentState(
        position=rng.normal(size=(n_seg, 2)),
        rotation=rot[:n_seg],
        twist=rng.normal(size=(n_seg, 3)),
        jacobian=rng.normal(size=(n_seg, 3, nv)),
        drift=rng.normal(size=(n_seg, 3)),
        tail_position=rng.normal(size=2),
        tail_rotation=rot[-1],
        tail_twist=rng.normal(size=3),
        tail_jacobian=rng.normal(size=(3, nv)),
    )


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"density": 0.0}, "density must be > 0"),
        ({"density": -1.0}, "density must be > 0"),
        ({"density": float("nan")}, "density must be finite"),
        ({"density": "water"}, "density must be a number"),
        ({"current": (1.0, 2.0, 3.0)}, "current must be two finite numbers"),
        ({"current": (1.0, float("inf"))}, "current must be two finite numbers"),
        ({"added_mass_coefficient": -0.1}, "added_mass_coefficient must be >= 0"),
        ({"normal_drag_coefficient": -1.0}, "normal_drag_coefficient must be >= 0"),
        ({"skin_friction_coefficient": -0.01}, "skin_friction_coefficient must be >= 0"),
        ({"lighthill_beta": -1.0}, "lighthill_beta must be >= 0"),
        ({"gauss_points": 0}, "gauss_points must be >= 1"),
        ({"gauss_points": 2.5}, "gauss_points must be an integer"),
        ({"gauss_points": True}, "gauss_points must be an integer"),
        ({"drag": "yes"}, "drag is a switch"),
    ],
)
def test_bad_fluid_spec_raises(kwargs: dict, message: str) -> None:
    with pytest.raises(FluidSpecError, match=message):
        FluidSpec(**kwargs)


def test_fluid_spec_defaults_and_constructors() -> None:
    water = FluidSpec.still_water()
    assert water.density == 1000.0 and water.current == (0.0, 0.0)
    assert water.added_mass and water.drag and water.lighthill
    dry = FluidSpec.dry()
    assert not (dry.added_mass or dry.drag or dry.lighthill)
    assert FluidSpec(current=np.array([0.2, -0.1])).current == (0.2, -0.1)
    assert hash(water) == hash(FluidSpec())  # frozen, hashable, comparable
    with pytest.raises(AttributeError):
        water.density = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"length": [0.1, 0.0]}, "length must be finite and > 0"),
        ({"depth": [0.1, -0.02]}, "depth must be finite and > 0"),
        ({"width": [0.1, np.nan]}, "width must be finite and > 0"),
        ({"length": [[0.1, 0.1]]}, "length must be a 1-D array"),
        ({"length": []}, "length must be a 1-D array"),
        ({"width": [0.1, 0.1, 0.1]}, "must all have shape"),
        ({"fin_span": 0.0}, "fin_span must be > 0"),
        ({"fin_chord": -0.01}, "fin_chord must be > 0"),
        ({"fin_chord": None}, "fin_chord must be a number"),
    ],
)
def test_bad_segment_shape_raises(kwargs: dict, message: str) -> None:
    base = {"length": [0.1, 0.1], "depth": [0.05, 0.04], "width": [0.03, 0.02], "fin_span": 0.06, "fin_chord": 0.04}
    base.update(kwargs)
    with pytest.raises(SegmentShapeError, match=message):
        SegmentShape(**base)


def test_wetted_perimeter_limits() -> None:
    """Circle: pi d exactly; flat ellipse (width -> 0): 2 d. Tolerance 1e-12 (circle) and
    1e-6 relative (width 1e-9 d, the perimeter tends to 2d with O(b^2 log b) error)."""
    shape = SegmentShape([1.0, 1.0], [0.2, 0.2], [0.2, 0.2e-9], 0.1, 0.1)
    assert shape.wetted_perimeter[0] == pytest.approx(np.pi * 0.2, rel=1e-12)
    assert shape.wetted_perimeter[1] == pytest.approx(0.4, rel=1e-6)


def test_state_shape_errors_name_the_field() -> None:
    hydro = Hydrodynamics(FluidSpec(), make_shape(4))
    rng = np.random.default_rng(1)
    good = random_state(rng, 4, 7)
    hydro.evaluate(good, 0.0)
    with pytest.raises(SegmentStateError, match="jacobian must have shape"):
        hydro.evaluate(random_state(rng, 3, 7), 0.0)
    with pytest.raises(SegmentStateError, match="tail_jacobian must have shape"):
        hydro.evaluate(good._replace(tail_jacobian=np.zeros((3, 6))), 0.0)
    with pytest.raises(SegmentStateError, match="drift must have shape"):
        hydro.evaluate(good._replace(drift=np.zeros((4, 2))), 0.0)
    with pytest.raises(TypeError, match="fluid must be a FluidSpec"):
        Hydrodynamics({"density": 1000.0}, make_shape(4))  # type: ignore[arg-type]


def test_dry_run_returns_zeros() -> None:
    hydro = Hydrodynamics(FluidSpec.dry(current=(0.3, 0.1)), make_shape(3))
    result = hydro.evaluate(random_state(np.random.default_rng(2), 3, 6), 0.0)
    assert not np.any(result.mass_matrix) and not np.any(result.force)
    assert not np.any(result.segment_wrench) and not np.any(result.tail_force)
    assert set(result.terms) == {"added_mass", "drag", "lighthill"}


# ----------------------------------------------------------------------------- planar chain kinematics
def rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def planar_chain_state(q: np.ndarray, v: np.ndarray, lengths: np.ndarray) -> SegmentState:
    """Analytic kinematics of a free planar chain, q = [x, y, theta_0, phi_1, ..., phi_{S-1}].

    Segment k's proximal joint is P_k, P_0 = (x, y); it points along e(theta_k) (local x,
    forward), occupies [-L_k, 0] of its local x, so its centre is P_k - L_k/2 e(theta_k) and
    P_{k+1} = P_k - L_k e(theta_k); theta_k = theta_0 + phi_1 + ... + phi_k. The tail is the
    distal end of the last segment. Written for the tests only, independent of fishsim.
    """
    n_seg = len(lengths)
    nv = n_seg + 2
    rate_map = np.zeros((n_seg, nv))  # theta_dot = rate_map @ v
    for k in range(n_seg):
        rate_map[k, 2] = 1.0
        rate_map[k, 3 : 3 + k] = 1.0
    theta = rate_map @ q
    theta_dot = rate_map @ v
    e = np.stack([np.cos(theta), np.sin(theta)], 1)
    e_perp = np.stack([-np.sin(theta), np.cos(theta)], 1)
    base = np.zeros((2, nv))
    base[0, 0] = base[1, 1] = 1.0

    def point(k: int, back: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World position, world linear Jacobian (2, nv) and vdot = 0 acceleration of the
        point at distance ``back`` behind joint P_k on segment k."""
        pos = q[:2].copy()
        jac = base.copy()
        acc = np.zeros(2)
        for i in range(k + 1):
            arm = lengths[i] if i < k else back
            pos = pos - arm * e[i]
            jac = jac - arm * np.outer(e_perp[i], rate_map[i])
            acc = acc + arm * theta_dot[i] ** 2 * e[i]
        return pos, jac, acc

    def local(k: int, back: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        pos, jac_w, acc_w = point(k, back)
        r_k = rot(theta[k])
        jac = np.vstack([r_k.T @ jac_w, rate_map[k]])
        twist = jac @ v
        # d/dt (R^T pdot) = R^T pddot - omega x (R^T pdot), omega x (a, b) = omega (-b, a)
        drift = np.array([*(r_k.T @ acc_w + theta_dot[k] * np.array([twist[1], -twist[0]])), 0.0])
        return pos, jac, twist, drift

    centres = [local(k, 0.5 * lengths[k]) for k in range(n_seg)]
    tail = local(n_seg - 1, lengths[-1])
    return SegmentState(
        position=np.array([c[0] for c in centres]),
        rotation=np.array([rot(a) for a in theta]),
        twist=np.array([c[2] for c in centres]),
        jacobian=np.array([c[1] for c in centres]),
        drift=np.array([c[3] for c in centres]),
        tail_position=tail[0],
        tail_rotation=rot(theta[-1]),
        tail_twist=tail[2],
        tail_jacobian=tail[1],
    )


def test_chain_helper_drift_is_jdot_v() -> None:
    """The helper's analytic drift equals d/dt twist along q(t) = q + t v at fixed v (central
    difference, h = 1e-5: truncation ~h^2 |q'''| ~ 1e-10, tolerance 1e-8)."""
    rng = np.random.default_rng(3)
    lengths = np.array([0.2, 0.1, 0.12])
    q, v = rng.normal(size=5), rng.normal(size=5)
    state = planar_chain_state(q, v, lengths)
    h = 1e-5
    plus, minus = planar_chain_state(q + h * v, v, lengths), planar_chain_state(q - h * v, v, lengths)
    np.testing.assert_allclose(state.drift, (plus.twist - minus.twist) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(state.twist, np.einsum("sij,j->si", state.jacobian, v), atol=1e-14)
    tail_velocity = (plus.tail_position - minus.tail_position) / (2 * h)
    np.testing.assert_allclose(state.tail_twist[:2], state.tail_rotation.T @ tail_velocity, atol=1e-8)


# ----------------------------------------------------------------------------- reference loop
def reference_loop(fluid: FluidSpec, shape: SegmentShape, seg: SegmentState) -> tuple:
    """Per-segment loop written from the formulas in DESIGN.md / the brief, not from the library:
    explicit 3x3 M_A and C_A(nu) matrices, a loop over Gauss points, the Lighthill end force; the
    caudal fin as a separate strip at its own centre (not the library's parallel-axis M_A)."""
    nv = seg.jacobian.shape[2]
    rho, current = fluid.density, np.array(fluid.current)
    mass = np.zeros((nv, nv))
    terms = {"added_mass": np.zeros(nv), "drag": np.zeros(nv), "lighthill": np.zeros(nv)}
    nodes, weights = np.polynomial.legendre.leggauss(fluid.gauss_points)
    for j in range(shape.n_segments):
        length, depth, width = shape.length[j], shape.depth[j], shape.width[j]
        r_j, jac = seg.rotation[j], seg.jacobian[j]
        c_local = r_j.T @ current
        nu_r = seg.twist[j] - np.array([c_local[0], c_local[1], 0.0])
        u, v, w = nu_r
        if fluid.added_mass:
            m22 = fluid.added_mass_coefficient * rho * np.pi * depth**2 / 4 * length
            m_a = np.diag([0.0, m22, m22 * length**2 / 12])
            c_a = np.array([[0, 0, -m22 * v], [0, 0, 0.0 * u], [m22 * v, -0.0 * u, 0]])
            omega_skew = np.array([[0.0, -seg.twist[j][2]], [seg.twist[j][2], 0.0]])
            c_dot = -omega_skew @ c_local
            bias = m_a @ (seg.drift[j] - np.array([c_dot[0], c_dot[1], 0.0])) + c_a @ nu_r
            terms["added_mass"] -= jac.T @ bias
            mass += jac.T @ m_a @ jac
            if fluid.fin_added_mass and j == shape.n_segments - 1:
                # the caudal fin: its own strip (length c, depth s) at its own centre, e behind the
                # last segment's centre, with that segment's twist, drift and Jacobian moved there
                chord = shape.fin_chord
                m_f = fluid.added_mass_coefficient * rho * np.pi * shape.fin_span**2 / 4 * chord
                e = -(length + chord) / 2
                move = np.array([[1.0, 0, 0], [0, 1, e], [0, 0, 1]])  # twist at centre -> at fin centre
                u_f, v_f, _ = move @ nu_r
                m_fin = np.diag([0.0, m_f, m_f * chord**2 / 12])
                c_fin = np.array([[0, 0, -m_f * v_f], [0, 0, 0.0 * u_f], [m_f * v_f, -0.0 * u_f, 0]])
                bias_fin = m_fin @ move @ (seg.drift[j] - np.array([c_dot[0], c_dot[1], 0.0])) + c_fin @ move @ nu_r
                terms["added_mass"] -= (move @ jac).T @ bias_fin
                mass += (move @ jac).T @ m_fin @ (move @ jac)
        if fluid.drag:
            a, b = max(depth, width) / 2, min(depth, width) / 2
            from scipy.special import ellipe

            perimeter = 4 * a * ellipe(1 - (b / a) ** 2)
            wrench = np.zeros(3)
            for x_gl, w_gl in zip(nodes, weights):
                xi, dxi = x_gl * length / 2, w_gl * length / 2
                vt, vn = u, v + w * xi
                ft = -0.5 * rho * fluid.skin_friction_coefficient * perimeter * abs(vt) * vt
                fn = -0.5 * rho * fluid.normal_drag_coefficient * depth * abs(vn) * vn
                wrench += dxi * np.array([ft, fn, xi * fn])
            terms["drag"] += jac.T @ wrench
    tail_world = np.zeros(2)
    if fluid.lighthill:
        rel = seg.tail_twist[:2] - seg.tail_rotation.T @ current
        u, w = rel
        m_l = fluid.lighthill_beta * rho * np.pi * shape.fin_span**2 / 4
        force = m_l * np.array([0.5 * w * w, -(u if u > 0 else 0.0) * w])
        terms["lighthill"] += seg.tail_jacobian[:2].T @ force
        tail_world = seg.tail_rotation @ force
    return mass, terms, tail_world


@pytest.mark.parametrize("fin", [True, False])
@pytest.mark.parametrize("shedding", [True, False])
@pytest.mark.parametrize("gauss_points", [1, 5, 8])
def test_vectorised_aggregator_equals_reference_loop(gauss_points: int, shedding: bool, fin: bool) -> None:
    """Random states (and a planar chain) with a current, with and without the fin strip: every
    output equals the loop to 1e-12 absolute (values are O(1-10), so this is rounding level)."""
    rng = np.random.default_rng(gauss_points)
    shape = make_shape(5)
    fluid = FluidSpec(current=(0.3, -0.2), gauss_points=gauss_points, fin_added_mass=fin)
    hydro = Hydrodynamics(fluid, shape)
    states = [random_state(rng, 5, 9) for _ in range(20)]
    states.append(planar_chain_state(rng.normal(size=7), rng.normal(size=7), shape.length))
    for seg in states:
        # mostly shedding (u > 0) or mostly not (u < 0): both branches of the tail force
        seg = seg._replace(tail_twist=seg.tail_twist + np.array([1.0 if shedding else -1.0, 0.0, 0.0]))
        result = hydro.evaluate(seg, 0.0)
        mass, terms, tail_world = reference_loop(fluid, shape, seg)
        np.testing.assert_allclose(result.mass_matrix, mass, rtol=0, atol=1e-12)
        for name in terms:
            np.testing.assert_allclose(result.terms[name], terms[name], rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.force, sum(terms.values()), rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.tail_force, tail_world, rtol=0, atol=1e-12)


def test_segment_wrench_is_consistent_with_generalised_force() -> None:
    """On a rigid chain the tail force moved to the last centre gives the same generalised force
    as tail_jacobian^T F, so sum_j J_j^T w_j must equal H.force (1e-12 absolute)."""
    rng = np.random.default_rng(7)
    shape = make_shape(4)
    hydro = Hydrodynamics(FluidSpec(current=(0.1, 0.2)), shape)
    for _ in range(10):
        q, v = rng.normal(size=6), rng.normal(size=6)
        v[0] += 3.0  # swim forward so the tail sheds
        seg = planar_chain_state(q, v, shape.length)
        result = hydro.evaluate(seg, 0.0)
        generalised = np.einsum("sai,sa->i", seg.jacobian, result.segment_wrench)
        np.testing.assert_allclose(generalised, result.force, rtol=0, atol=1e-12)


def test_switches_turn_terms_off() -> None:
    rng = np.random.default_rng(8)
    shape = make_shape(3)
    seg = random_state(rng, 3, 5)._replace(tail_twist=np.array([1.0, 0.5, 0.0]))
    full = Hydrodynamics(FluidSpec(), shape).evaluate(seg, 0.0)
    for name in ("added_mass", "drag", "lighthill"):
        part = Hydrodynamics(FluidSpec.dry(**{name: True}), shape).evaluate(seg, 0.0)
        np.testing.assert_allclose(part.force, full.terms[name], atol=1e-13)
        assert np.any(part.force)
        if name != "added_mass":
            assert not np.any(part.mass_matrix)
    assert not np.any(Hydrodynamics(FluidSpec(added_mass=False), shape).evaluate(seg, 0.0).mass_matrix)


def test_fluid_never_adds_energy_to_a_chain_in_still_water() -> None:
    """All terms on, planar chain, random states and accelerations: the fluid's power on the body
    plus the rate of change of the added-mass kinetic energy T_A = 1/2 v^T M_H v is <= 0 (this is
    what makes body + added-mass energy non-increasing in the simulator). dT_A/dt by central
    difference (h = 1e-6, error ~1e-9 W); slack 1e-7 W."""
    rng = np.random.default_rng(9)
    shape = make_shape(4)
    hydro = Hydrodynamics(FluidSpec(), shape)
    h = 1e-6
    dissipated = []
    for _ in range(30):
        q, v, a = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        v[0] += rng.choice([-2.0, 2.0])  # both shedding and non-shedding tails

        def kinetic(t: float) -> float:
            qt, vt = q + v * t + 0.5 * a * t * t, v + a * t
            return 0.5 * vt @ hydro.evaluate(planar_chain_state(qt, vt, shape.length), t).mass_matrix @ vt

        result = hydro.evaluate(planar_chain_state(q, v, shape.length), 0.0)
        power = v @ (-result.mass_matrix @ a + result.force)
        balance = power + (kinetic(h) - kinetic(-h)) / (2 * h)
        assert balance <= 1e-7
        dissipated.append(balance)
    assert min(dissipated) < -1e-3  # drag does dissipate: the inequality is not trivially 0 <= 0

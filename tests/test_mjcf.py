"""fishsim.mjcf: the MuJoCo model of the fish has Pinocchio's masses, joints and torques."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fishsim.body import build_model, default_fish, symmetric_mass_matrix
from fishsim.mjcf import fish_mjcf, module_passive_callback

mujoco = pytest.importorskip("mujoco")


def _mujoco_mass_matrix(xml: str, q: np.ndarray) -> np.ndarray:
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return full


@pytest.mark.parametrize("n_modules", [1, 4])
@pytest.mark.parametrize("root", ["free", "clamped"])
@pytest.mark.parametrize("fluid", [False, True])
def test_mass_matrix_matches_pinocchio(n_modules: int, root: str, fluid: bool) -> None:
    """MuJoCo's M(q) equals Pinocchio's crba to 1e-10 (absolute, kg / kg m / kg m^2; entries are
    1e-3 .. 4) at the straight pose and at a bent pose, with and without the fluid geoms (which
    must add no mass). Both engines evaluate the same rigid-body sums in different orders, so
    they agree to round-off (~1e-16); 1e-10 leaves room for nothing but rounding."""
    fm = build_model(default_fish(n_modules, root))
    xml = fish_mjcf(fm, fluid=fluid)
    rng = np.random.default_rng(3)
    for q in (fm.neutral(), rng.uniform(-0.3, 0.3, fm.model.nq)):
        expected = symmetric_mass_matrix(fm.model, fm.model.createData(), q)
        np.testing.assert_allclose(_mujoco_mass_matrix(xml, q), expected, atol=1e-10, rtol=0)
    if root == "free":
        masses = mujoco.MjModel.from_xml_string(xml).body_mass
        assert masses.sum() == pytest.approx(sum(i.mass for i in fm.model.inertias), rel=1e-14)


def test_joint_order_and_fluid_geoms() -> None:
    """qpos follows Pinocchio's joint order; one contact-free fluid ellipsoid per body plus the fin,
    sized (L/2, w/2, d/2); the fluid option carries the density and viscosity."""
    spec = default_fish(3)
    fm = build_model(spec)
    m = mujoco.MjModel.from_xml_string(fish_mjcf(fm, fluid=True, density=998.0, viscosity=1e-3))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names == [fm.model.names[i] for i in range(1, fm.model.njoints)]
    assert m.ngeom == spec.n_bodies + 1
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    np.testing.assert_allclose(m.geom_size[:spec.n_bodies],
                               np.stack([spec.body_lengths / 2, spec.body_widths / 2, spec.body_depths / 2], 1),
                               rtol=1e-15)
    assert np.all(m.geom_fluid[:, 0] == 1.0)  # fluidshape="ellipsoid" switches the geom's fluid model on
    assert m.opt.density == 998.0 and m.opt.viscosity == 1e-3


def test_module_torques_through_passive_callback() -> None:
    """With the passive callback MuJoCo's qfrc_passive at a bent pose is exactly the ModuleStack
    torques (1e-12 N m: the same function evaluated on the same numbers); with linear_stiffness
    instead it is -K q (MuJoCo's joint spring, same tolerance)."""
    fm = build_model(default_fish(3, "clamped"))
    forces = np.array([[30.0, 40.0], [50.0, 50.0], [60.0, 20.0]])
    q = np.array([0.1, 0.2, -0.15, 0.25])
    mi = fm.module_indices
    m = mujoco.MjModel.from_xml_string(fish_mjcf(fm))
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.set_mjcb_passive(module_passive_callback(fm, forces))
    try:
        mujoco.mj_forward(m, d)
    finally:
        mujoco.set_mjcb_passive(None)
    expected = np.zeros(m.nv)
    expected[mi] = fm.spec.module_stack.torque_and_stiffness(q[mi], forces)[0]
    assert np.max(np.abs(expected)) > 0.1
    np.testing.assert_allclose(d.qfrc_passive, expected, atol=1e-12, rtol=0)

    stiffness = np.array([5.0, 6.0, 7.0])
    m = mujoco.MjModel.from_xml_string(fish_mjcf(fm, linear_stiffness=stiffness))
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    expected = np.zeros(m.nv)
    expected[mi] = -stiffness * q[mi]
    np.testing.assert_allclose(d.qfrc_passive, expected, atol=1e-12, rtol=0)


def test_bad_arguments() -> None:
    """Bad arguments name the argument and what is allowed."""
    spec = default_fish(2)
    with pytest.raises(ValueError, match="dt must be > 0, got 0.0"):
        fish_mjcf(spec, dt=0.0)
    with pytest.raises(ValueError, match=r"linear_stiffness must be \(2,\)"):
        fish_mjcf(spec, linear_stiffness=[1.0])
    with pytest.raises(ValueError, match="integrator must be"):
        fish_mjcf(spec, integrator="rk4")
    with pytest.raises(ValueError, match="forces must be finite"):
        module_passive_callback(spec, np.nan)

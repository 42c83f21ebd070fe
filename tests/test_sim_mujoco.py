"""Dry dynamics of the fish chain against MuJoCo, an independent rigid-body engine."""

from __future__ import annotations

import numpy as np
import pytest

from fishsim.body import FishModel, build_model, default_fish
from fishsim.mjcf import fish_mjcf, module_passive_callback
from fishsim.sim import Simulator

mujoco = pytest.importorskip("mujoco")


def _run_mujoco(fm: FishModel, forces: np.ndarray, q0: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """MuJoCo trajectory of qpos (n_steps + 1, nq) of the same chain (``fishsim.mjcf``: same
    masses, centres, inertias, joint placements; RK4, no gravity, damping, armature or
    contacts), with the module torques from MuJoCo's own qpos at every RK4 stage through the
    passive-force callback."""
    m = mujoco.MjModel.from_xml_string(fish_mjcf(fm, dt, integrator="RK4"))
    d = mujoco.MjData(m)
    assert m.nq == fm.model.nq
    d.qpos[:] = q0
    out = np.empty((n_steps + 1, m.nq))
    out[0] = d.qpos
    mujoco.set_mjcb_passive(module_passive_callback(fm, forces))
    try:
        for k in range(n_steps):
            mujoco.mj_step(m, d)
            out[k + 1] = d.qpos
    finally:
        mujoco.set_mjcb_passive(None)
    return out


@pytest.mark.parametrize("root", ["free", "clamped"])
def test_free_oscillation_matches_mujoco(root: str) -> None:
    """5 s of free oscillation of the dry 3-module fish (drive joint free, no torque) from a
    non-zero bend, constant internal forces 30 N, both engines RK4 at dt = 1 ms: every joint
    (and the free base) agrees to 1e-9 rad (m). Same ODE and same integrator, so the
    difference is round-off between the engines' different algorithms (measured 1.5e-12 free,
    3e-13 clamped, on joint motions of 0.4 rad and a base yaw drift of 2.9 rad)."""
    spec = default_fish(3, root)
    fm = build_model(spec)
    forces = np.full((3, 2), 30.0)
    q0 = fm.neutral()
    q0[fm.module_indices] = [0.25, -0.15, 0.2]
    q0[fm.drive_index] = 0.1
    dt, duration = 1e-3, 5.0
    tr = Simulator(fm, forces=forces, dt=dt).run(duration, q0=q0)
    mj = _run_mujoco(fm, forces, q0, dt, len(tr.t) - 1)
    assert np.max(np.abs(tr.q)) > 0.1  # it really moved
    np.testing.assert_allclose(tr.q, mj, atol=1e-9, rtol=0)

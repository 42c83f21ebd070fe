"""Dry dynamics of the fish chain against MuJoCo, an independent rigid-body engine (the MuJoCo
side is fishsim.verify.references.mujoco_trajectory, shared with ``fishsim verify``)."""

from __future__ import annotations

import numpy as np
import pytest

from fishsim.body import build_model, default_fish
from fishsim.sim import Simulator
from fishsim.verify.references import mujoco_trajectory

mujoco = pytest.importorskip("mujoco")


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
    mj = mujoco_trajectory(fm, forces, q0, dt, len(tr.t) - 1)
    assert np.max(np.abs(tr.q)) > 0.1  # it really moved
    np.testing.assert_allclose(tr.q, mj, atol=1e-9, rtol=0)

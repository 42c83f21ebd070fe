"""Dry dynamics of the fish chain against MuJoCo, an independent rigid-body engine."""

from __future__ import annotations

import numpy as np
import pytest

from fishsim.body import FishModel, build_model, default_fish
from fishsim.sim import Simulator

mujoco = pytest.importorskip("mujoco")


def _mjcf(fm: FishModel, dt: float) -> str:
    """The same chain in MJCF: same masses, centres, yaw inertias, joint positions and axes.

    Free root: slide x, slide y, hinge z on the head body (as Pinocchio's PX, PY, RZ). No
    gravity, no damping, armature or contacts (there are no geoms); RK4 at step dt. The fin's
    out-of-plane I_xx is raised by 1 % so MuJoCo's A + B >= C check passes on a thin
    plate; out-of-plane moments play no part in planar motion.
    """
    spec = fm.spec
    masses, izz = spec.body_mass_properties()
    lengths = spec.body_lengths

    def inertial(s: int) -> str:
        L, d, w, m = (float(a[s]) for a in (lengths, spec.body_depths, spec.body_widths, masses))
        ixx, iyy = m * (d**2 + w**2) / 16, m * (L**2 / 12 + d**2 / 16)
        return f'<inertial pos="{-L / 2!r} 0 0" mass="{m!r}" diaginertia="{ixx!r} {iyy!r} {float(izz[s])!r}"/>'

    fin = spec.fin
    fin_body = (
        f'<body name="fin" pos="{-float(lengths[-1] + fin.chord / 2)!r} 0 0"><inertial pos="0 0 0" mass="{fin.mass!r}" '
        f'diaginertia="{fin.mass * fin.span**2 / 12 * 1.01!r} {fin.mass * (fin.chord**2 + fin.span**2) / 12!r} '
        f'{fin.mass * fin.chord**2 / 12!r}"/></body>'
    )
    root = (
        '<joint name="root_x" type="slide" axis="1 0 0"/><joint name="root_y" type="slide" axis="0 1 0"/>'
        '<joint name="root_yaw" type="hinge" axis="0 0 1"/>'
        if spec.root == "free" else ""
    )
    xml = f'<body name="head" pos="0 0 0">{root}{inertial(0)}'
    xml += f'<body name="segment0" pos="{-spec.head.length!r} 0 0"><joint name="drive" type="hinge" axis="0 0 1"/>{inertial(1)}'
    for j in range(1, spec.n_modules + 1):
        xml += f'<body name="segment{j}" pos="{-float(lengths[j])!r} 0 0"><joint name="module{j}" type="hinge" axis="0 0 1"/>{inertial(j + 1)}'
    xml += fin_body + "</body>" * (spec.n_modules + 2)
    return (
        f'<mujoco><option timestep="{dt!r}" integrator="RK4" gravity="0 0 0"/>'
        f"<worldbody>{xml}</worldbody></mujoco>"
    )


def _run_mujoco(fm: FishModel, forces: np.ndarray, q0: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """MuJoCo trajectory of qpos (n_steps + 1, nq); module torques from MuJoCo's own qpos at
    every RK4 stage through the passive-force callback."""
    m = mujoco.MjModel.from_xml_string(_mjcf(fm, dt))
    d = mujoco.MjData(m)
    assert m.nq == fm.model.nq
    stack = fm.spec.module_stack
    idx = fm.module_indices

    def passive(model, data):
        tau = stack.torque_and_stiffness(data.qpos[idx], forces)[0]
        data.qfrc_passive[idx] += tau

    d.qpos[:] = q0
    out = np.empty((n_steps + 1, m.nq))
    out[0] = d.qpos
    mujoco.set_mjcb_passive(passive)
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

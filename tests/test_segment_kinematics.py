"""FishDynamics' batched segment kinematics equal Pinocchio's own per-frame answers.

The simulator moves Pinocchio's world joint Jacobian and its time variation to all frames in one
numpy expression (for speed); this checks it against ``pin.getFrameJacobian``,
``pin.getFrameAcceleration`` (LOCAL, vdot = 0) and ``data.oMf`` frame by frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fishsim.body import default_fish
from fishsim.hydro import FluidSpec
from fishsim.sim import FishDynamics

_PLANAR = [0, 1, 5]


@pytest.mark.parametrize("n_modules", [1, 4, 8])
@pytest.mark.parametrize("root", ["free", "clamped"])
def test_batched_kinematics_match_pinocchio_per_frame(n_modules: int, root: str) -> None:
    """Positions, rotations, Jacobians, twists and drifts of every segment centre and the trailing
    edge agree with Pinocchio's per-frame calls to 1e-12 (absolute, SI; values are O(1) at these
    random poses and rates of up to 2 rad/s: the same products summed in another order, so only
    round-off, ~1e-15, separates them)."""
    dyn = FishDynamics(default_fish(n_modules, root), fluid=FluidSpec())
    model, data = dyn.model, dyn.model.createData()
    rng = np.random.default_rng(n_modules)
    frames = [int(f) for f in dyn.fish.body_frames] + [int(dyn.fish.trailing_edge_frame)]
    for _ in range(3):
        q = rng.uniform(-0.4, 0.4, dyn.nq)
        if root == "free":
            q[:2] = rng.uniform(-2.0, 2.0, 2)  # the base far from the origin: the shift matters
        v = rng.uniform(-2.0, 2.0, dyn.nv)
        seg = dyn.segment_state(q, v)
        pin.forwardKinematics(model, data, q, v, np.zeros(dyn.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for k, fid in enumerate(frames):
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL)[_PLANAR]
            drift = pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector[_PLANAR]
            placement = data.oMf[fid]
            if k < len(frames) - 1:
                got = (seg.position[k], seg.rotation[k], seg.jacobian[k], seg.twist[k], seg.drift[k])
            else:
                got = (seg.tail_position, seg.tail_rotation, seg.tail_jacobian, seg.tail_twist, None)
            np.testing.assert_allclose(got[0], placement.translation[:2], atol=1e-12, rtol=0)
            np.testing.assert_allclose(got[1], placement.rotation[:2, :2], atol=1e-12, rtol=0)
            np.testing.assert_allclose(got[2], jac, atol=1e-12, rtol=0)
            np.testing.assert_allclose(got[3], jac @ v, atol=1e-12, rtol=0)
            if got[4] is not None:
                np.testing.assert_allclose(got[4], drift, atol=1e-12, rtol=0)
            else:
                np.testing.assert_allclose(dyn._drift[k], drift, atol=1e-12, rtol=0)
        assert np.max(np.abs(seg.drift)) > 0.01 # the drift check had something to check

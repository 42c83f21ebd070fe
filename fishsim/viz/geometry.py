"""What the fish view draws, computed from a trajectory: which records are logged
(:func:`sample_indices`), the world geometry of every body, leg and the fin from Pinocchio
forward kinematics (:func:`fish_geometry`), the drive phase, leg colours and view bounds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fishsim.body import FishModel, FishSpec, build_model
from fishsim.sim.trajectory import Trajectory
from fishsim.viz.conventions import PRELOAD_LOST_COLOUR

__all__ = ["sample_indices", "FishGeometry", "fish_geometry", "drive_phase", "as_fish_model", "leg_colours",
           "fish_bounds"]


def sample_indices(t: NDArray[np.float64], rate_hz: float | None) -> NDArray[np.intp]:
    """Record indices to log: the record nearest each sample time t_0 + k / rate_hz.

    Args:
        t: (T,) record times, s, increasing.
        rate_hz: samples per simulated second (> 0), or None for every record. A rate above
            the record rate gives every record once (never duplicates).

    Returns:
        (K,) increasing unique indices into ``t``; the first record is always included.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array of times, got shape {t.shape}")
    if rate_hz is None:
        return np.arange(t.size)
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float, np.number)) or not (
        math.isfinite(rate_hz) and rate_hz > 0
    ):
        raise ValueError(f"rate_hz must be a finite number > 0 (samples per simulated second) or None, got {rate_hz!r}")
    span = t[-1] - t[0]
    targets = t[0] + np.arange(int(math.floor(span * rate_hz + 1e-9)) + 1) / rate_hz
    right = np.clip(np.searchsorted(t, targets), 1, t.size - 1) if t.size > 1 else np.zeros(targets.size, dtype=np.intp)
    if t.size > 1:
        left = right - 1
        nearest = np.where(np.abs(t[left] - targets) <= np.abs(t[right] - targets), left, right)
    else:
        nearest = right
    return np.unique(nearest)


@dataclass(frozen=True)
class FishGeometry:
    """World geometry of the fish at K logged samples (top view, world x, y in m).

    Attributes:
        body_centre: (K, S, 2) centres of head, segment 0..N.
        body_yaw: (K, S) yaw of each body frame, rad.
        body_outline: (K, S, 5, 2) closed rectangle outline (length x width) of each body.
        leg_lower: (K, N, 2, 2) lower (fixed-platform) leg joints [sample, module, leg, xy].
        leg_upper: (K, N, 2, 2) upper (top-platform) leg joints.
        joints: (K, N + 1, 2) drive joint and module joints 1..N.
        fin: (K, 2, 2) caudal fin root (distal end of segment N) and trailing edge.
    """

    body_centre: NDArray[np.float64]
    body_yaw: NDArray[np.float64]
    body_outline: NDArray[np.float64]
    leg_lower: NDArray[np.float64]
    leg_upper: NDArray[np.float64]
    joints: NDArray[np.float64]
    fin: NDArray[np.float64]


def as_fish_model(fish: FishSpec | FishModel) -> FishModel:
    if isinstance(fish, FishModel):
        return fish
    if isinstance(fish, FishSpec):
        return build_model(fish)
    raise TypeError(f"fish must be a fishsim.body.FishSpec or FishModel, got {type(fish).__name__}")


def fish_geometry(fish: FishSpec | FishModel, q: NDArray[np.float64]) -> FishGeometry:
    """World geometry for generalised coordinates ``q`` (K, nq) of ``fish`` (Pinocchio FK).

    One ``framesForwardKinematics`` per sample; everything else is vectorised.
    """
    fm = as_fish_model(fish)
    spec, model = fm.spec, fm.model
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[1] != model.nq:
        raise ValueError(f"q must have shape (K, {model.nq}) for this fish, got {q.shape}")
    frames = np.concatenate([fm.body_frames, fm.leg_frames.reshape(-1), [fm.trailing_edge_frame]])
    data = model.createData()
    k, s, n = q.shape[0], spec.n_bodies, spec.n_modules
    pos = np.empty((k, frames.size, 2))
    cos_sin = np.empty((k, s, 2))
    for i in range(k):
        pin.framesForwardKinematics(model, data, q[i])
        for f_i, f in enumerate(frames):
            pos[i, f_i] = data.oMf[int(f)].translation[:2]
        for b, f in enumerate(fm.body_frames):
            rot = data.oMf[int(f)].rotation
            cos_sin[i, b] = rot[0, 0], rot[1, 0]
    centre = pos[:, :s]
    yaw = np.arctan2(cos_sin[..., 1], cos_sin[..., 0])
    axis = cos_sin  # (K, S, 2) body x axis in the world
    normal = np.stack([-axis[..., 1], axis[..., 0]], axis=-1)
    half_length = spec.body_lengths[None, :, None] / 2.0
    half_width = spec.body_widths[None, :, None] / 2.0
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]], dtype=float)  # (5, 2) in (x, y) half-sizes
    outline = (centre[:, :, None, :]
               + corners[None, None, :, 0, None] * (half_length * axis)[:, :, None, :]
               + corners[None, None, :, 1, None] * (half_width * normal)[:, :, None, :])
    distal = centre - half_length * axis  # (K, S, 2) rear end of every body
    legs = pos[:, s:s + 4 * n].reshape(k, n, 2, 2, 2)
    tail = pos[:, -1]
    return FishGeometry(
        body_centre=centre,
        body_yaw=yaw,
        body_outline=outline,
        leg_lower=legs[:, :, :, 0],
        leg_upper=legs[:, :, :, 1],
        joints=distal[:, :-1],
        fin=np.stack([distal[:, -1], tail], axis=1),
    )


def drive_phase(trajectory: Trajectory) -> NDArray[np.float64]:
    """(T,) drive cycle phase 2 pi int f dt wrapped to [0, 2 pi), rad, from the recorded frequency.

    Trapezoidal integration of the recorded ``drive_frequency`` from the first record: exact for
    a constant frequency; the drive's own phase offset is not included.
    """
    f, t = trajectory.drive_frequency, trajectory.t
    cycles = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    return np.mod(2.0 * np.pi * cycles, 2.0 * np.pi)


def leg_colours(force: NDArray[np.float64], force_max: float) -> NDArray[np.uint8]:
    """(..., 3) RGB for leg forces (N): viridis over [0, force_max], magenta where F <= 0."""
    from matplotlib import colormaps

    rgb = colormaps["viridis"](np.clip(force / force_max, 0.0, 1.0))[..., :3]
    out = np.round(rgb * 255).astype(np.uint8)
    out[force <= 0.0] = PRELOAD_LOST_COLOUR
    return out


def fish_bounds(geo: "FishGeometry", paths: Sequence[NDArray[np.float64]], margin: float = 0.05):
    """((x_min, x_max), (y_min, y_max)) around every outline, the fin and the paths, m, padded by ``margin``."""
    xy = np.concatenate([geo.body_outline.reshape(-1, 2), geo.fin.reshape(-1, 2), *[np.reshape(p, (-1, 2)) for p in paths]])
    low, high = xy.min(axis=0), xy.max(axis=0)
    pad = margin * float(np.max(high - low))
    return ((float(low[0] - pad), float(high[0] + pad)), (float(low[1] - pad), float(high[1] + pad)))

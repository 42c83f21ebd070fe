"""Top-view image of the fish for ``render_mode="rgb_array"`` (matplotlib Agg, no display needed)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fishsim.body import FishModel

__all__ = ["TopViewRenderer"]


class TopViewRenderer:
    """Draws segments (rectangles), legs (coloured by their internal force), the caudal fin and
    a drive-phase dial, in a window of ``view_size`` m that follows the head.

    Args:
        fish: the built fish model.
        force_min, force_max: the colour range of the legs, N.
        size_px: image width and height, pixels.
        view_size: side of the square view, m (None: 1.3 x the fish length).
    """

    def __init__(self, fish: FishModel, force_min: float, force_max: float, size_px: int = 400,
                 view_size: float | None = None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.fish = fish
        self.data = fish.model.createData()
        self.force_range = (force_min, force_max)
        self.view_size = 1.3 * fish.spec.total_length if view_size is None else float(view_size)
        dpi = 100
        self.figure = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        self.dial = self.figure.add_axes((0.78, 0.78, 0.2, 0.2))
        spec = fish.spec
        self.lengths = np.asarray(spec.body_lengths)
        self.widths = np.asarray(spec.body_widths)

    def _frame(self, frame_id: int) -> tuple[NDArray[np.float64], float]:
        placement = self.data.oMf[int(frame_id)]
        rot = placement.rotation
        return placement.translation[:2].copy(), math.atan2(rot[1, 0], rot[0, 0])

    def render(self, x: NDArray[np.float64], t: float, phase: float, frequency: float) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 image of state ``x`` (the simulator's state vector) at time t (s),
        drive phase (rad) and frequency (Hz)."""
        from matplotlib import colormaps
        from matplotlib.patches import Circle, Polygon

        fish = self.fish
        model = fish.model
        nq, nv = model.nq, model.nv
        q = np.asarray(x[:nq], dtype=float)
        forces = np.asarray(x[nq + nv:], dtype=float).reshape(-1, 2)
        pin.framesForwardKinematics(model, self.data, q)
        ax = self.axes
        ax.clear()
        # the view follows the mean of the body centres, so the whole fish stays in the picture
        middle = np.mean([self._frame(fid)[0] for fid in fish.body_frames], axis=0)
        half = self.view_size / 2
        ax.set_xlim(middle[0] - half, middle[0] + half)
        ax.set_ylim(middle[1] - half, middle[1] + half)
        ax.set_aspect("equal")
        ax.set_facecolor("#d8ecf7")
        ax.set_xticks([])
        ax.set_yticks([])
        for s, fid in enumerate(fish.body_frames):
            centre, yaw = self._frame(fid)
            c, sn = math.cos(yaw), math.sin(yaw)
            hl, hw = self.lengths[s] / 2, self.widths[s] / 2
            corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
            world = centre + corners @ np.array([[c, sn], [-sn, c]])
            ax.add_patch(Polygon(world, closed=True, facecolor="#8a9bb0" if s else "#5b6f87",
                                 edgecolor="k", linewidth=0.8, alpha=0.85))
        cmap = colormaps["plasma"]
        lo, hi = self.force_range
        for j in range(fish.leg_frames.shape[0]):
            for i in range(2):
                a, _ = self._frame(fish.leg_frames[j, i, 0])
                b, _ = self._frame(fish.leg_frames[j, i, 1])
                level = float(np.clip((forces[j, i] - lo) / (hi - lo), 0.0, 1.0))
                ax.plot([a[0], b[0]], [a[1], b[1]], color=cmap(level), linewidth=2.5, solid_capstyle="round")
        # caudal fin: from segment N's distal end to the trailing edge
        last_centre, last_yaw = self._frame(fish.body_frames[-1])
        root = last_centre - (self.lengths[-1] / 2) * np.array([math.cos(last_yaw), math.sin(last_yaw)])
        tip, _ = self._frame(fish.trailing_edge_frame)
        ax.plot([root[0], tip[0]], [root[1], tip[1]], color="#e07b00", linewidth=4, solid_capstyle="butt")
        ax.text(0.02, 0.97, f"t = {t:5.2f} s   f = {frequency:4.2f} Hz", transform=ax.transAxes,
                va="top", fontsize=9, family="monospace")
        dial = self.dial
        dial.clear()
        dial.set_xlim(-1.1, 1.1)
        dial.set_ylim(-1.1, 1.1)
        dial.set_aspect("equal")
        dial.axis("off")
        dial.add_patch(Circle((0, 0), 1.0, facecolor="white", edgecolor="k", linewidth=0.8))
        dial.plot([0, math.cos(phase)], [0, math.sin(phase)], color="crimson", linewidth=2)
        dial.text(0, -1.05, "drive phase", ha="center", va="top", fontsize=7)
        self.canvas.draw()
        image = np.asarray(self.canvas.buffer_rgba())[..., :3]
        return np.ascontiguousarray(image, dtype=np.uint8)

    def close(self) -> None:
        """Release the figure."""
        self.figure.clear()

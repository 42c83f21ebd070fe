"""Rendering of the env: a top-view image for ``render_mode="rgb_array"`` (matplotlib Agg, no display
needed) and the episode logger for ``render_mode="rerun"`` (through :mod:`fishsim.viz`)."""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fishsim.body import FishModel

__all__ = ["TopViewRenderer", "RerunEpisodeLogger"]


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


class RerunEpisodeLogger:
    """Records an episode of the env in memory and logs it to Rerun with :func:`fishsim.viz.log_trajectory`.

    The env calls :meth:`start` at reset, :meth:`record` at the physics steps it samples (every
    ``record_every``-th RK4 step, with exactly :class:`fishsim.sim.Simulator`'s record, so the
    recording has every series a ``fishsim run`` recording has) and :meth:`finish` when the
    episode ends (or is abandoned by a reset or close).

    Destination (``target``): a ``.rrd`` path, where ``"{episode}"`` in the name is replaced by
    the number of the episode (0, 1, ...; otherwise every episode overwrites the file), or a
    ``rerun.RecordingStream`` (from :func:`fishsim.viz.open_recording`), which gets every
    episode one after another on the ``sim_time`` timeline (episode k starts where episode k-1
    ended) and is left open.

    Args:
        fish: the built fish model.
        target: path or stream, as above.
        dt: the env's physics step, s.
        record_every: physics steps per record (>= 1).

    Raises:
        fishsim.viz.OutputPathError: the (first) path cannot be written; checked here, before any run.
    """

    def __init__(self, fish: FishModel, target, dt: float, record_every: int) -> None:
        import rerun as rr

        from fishsim import viz

        self.fish = fish
        self.dt = float(dt)
        self.record_every = int(record_every)
        self.episode = 0
        self._time_offset = 0.0
        self._records: list[dict[str, object]] = []
        self._first_loss: NDArray[np.float64] = np.full((fish.spec.n_modules, 2), np.nan)
        self._simulator = None
        self.last: "viz.LoggedRecording | None" = None
        """What the last logged episode wrote (a :class:`fishsim.viz.LoggedRecording`)."""
        if isinstance(target, rr.RecordingStream):
            self.stream, self.path_pattern = target, None
        else:
            if not isinstance(target, (str, os.PathLike)):
                raise TypeError(f"rerun_path must be a .rrd path or a rerun.RecordingStream, got {type(target).__name__}")
            self.stream, self.path_pattern = None, str(target)
            viz.check_output_path(self.path(0))

    def path(self, episode: int) -> str:
        """The .rrd path of episode ``episode`` (``{episode}`` in the pattern replaced)."""
        assert self.path_pattern is not None
        return self.path_pattern.replace("{episode}", str(episode))

    def start(self, dynamics) -> None:
        """Begin a new episode of ``dynamics`` (a :class:`fishsim.sim.FishDynamics`); drops unlogged records."""
        from fishsim.sim import Simulator

        # only its record() is used; the env's constructor has already applied the time-step guard
        self._simulator = Simulator(dynamics=dynamics, dt=self.dt, allow_large_dt=True)
        self._records = []
        self._first_loss = np.full((self.fish.spec.n_modules, 2), np.nan)

    def record(self, t: float, x: NDArray[np.float64]) -> None:
        """Append the record of state ``x`` at time ``t`` (s); a repeated time is ignored."""
        if self._records and self._records[-1]["t"] >= t:
            return
        # Simulator's own record (one extra evaluation per record), so the series match a fishsim run
        self._records.append(self._simulator.record(t, x))  # type: ignore[union-attr]

    def note_leg_force(self, t: float, leg_force: NDArray[np.float64]) -> None:
        """Track the first time (s) each leg's spring force reached <= 0 (the Trajectory's preload_first_loss)."""
        new = (leg_force <= 0.0) & np.isnan(self._first_loss)
        self._first_loss[new] = t

    @property
    def n_records(self) -> int:
        """Records of the current episode so far."""
        return len(self._records)

    def finish(self, modal_frequencies=None, metadata=None):
        """Log the current episode (if it has >= 2 records) and clear it; returns the LoggedRecording or None."""
        from fishsim import viz
        from fishsim.sim.trajectory import TrajectoryRecorder

        records, self._records = self._records, []
        if len(records) < 2:
            return None
        recorder = TrajectoryRecorder()
        for rec in records:
            if self.stream is not None:
                rec = dict(rec, t=rec["t"] + self._time_offset)
            recorder.append(rec)
        trajectory = recorder.finish(dt=self.dt, record_every=self.record_every, integrator="rk4",
                                     preload_first_loss=self._first_loss.copy())
        target = self.stream if self.stream is not None else self.path(self.episode)
        self.last = viz.log_trajectory(trajectory, self.fish, target, rate_hz=None,
                                       modal_frequencies=modal_frequencies, metadata=metadata)
        if self.stream is not None:
            self._time_offset = float(trajectory.t[-1]) + self.dt
        self.episode += 1
        return self.last

"""Rerun recordings of a run (every Rerun call of fishsim lives in this module).

A recording holds, on the ``sim_time`` timeline (simulation time, a Rerun duration):

* ``/fish/...``: the fish in a top view (world x, y in m): body outlines, each module's two
  elastic legs coloured by their spring-law force, the caudal fin, the joints, fluid force
  arrows per body and the Lighthill tail force, the current head and tail points, and (static)
  the whole head and tail paths.
* ``/series/...``: scalar time series (joint angles, stiffness K, K_a, K_p, commanded / driver /
  leg forces, drive angle, phase, torque and power, forward speed, Lighthill thrust).
* ``/meta/...`` (static): the fish spec, the run settings, modal frequencies and any scenario
  text, as text documents.

A default blueprint (fish view beside stacked time-series panels) is sent with the recording.
Samples are taken from the trajectory at a chosen rate (independent of the physics step, by
picking the record nearest each sample time) and sent as bulk columns (``send_columns``),
one call per entity rather than one per sample.

Geometry (world positions of legs, bodies, fin) comes from Pinocchio forward kinematics of the
recorded ``q`` with the fish's own model (:func:`fishsim.body.build_model` frames), so the
recording shows exactly the model that was simulated.

Rerun stores positions, vectors and radii as float32 and scalars as float64.

Pinned against rerun-sdk 0.41 (``rerun.chunk.RrdReader`` reads recordings back).
"""

from __future__ import annotations

import math
import os
import pprint
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fishsim.body import FishModel, FishSpec, build_model
from fishsim.sim.trajectory import Trajectory

__all__ = [
    "DEFAULT_RATE_HZ",
    "TIMELINE",
    "OutputPathError",
    "ViewerStreamError",
    "DEFAULT_VIEWER_PORT",
    "FishGeometry",
    "LoggedRecording",
    "check_output_path",
    "sample_indices",
    "fish_geometry",
    "default_blueprint",
    "log_trajectory",
    "open_recording",
    "close_recording",
    "viewer_url",
    "check_connect_url",
    "find_viewer",
    "read_recording",
    "read_recording_summary",
    "read_blueprint_layout",
    "render_replay_png",
]

DEFAULT_RATE_HZ = 50.0
"""Default logging rate, samples per simulated second (24 per cycle at the 2.1 Hz drive)."""

TIMELINE = "sim_time"
"""Name of the simulation-time timeline (a Rerun duration timeline, s)."""

APPLICATION_ID = "fishsim"

DEFAULT_VIEWER_PORT = 9876
"""Port a Rerun viewer (and ``rerun.spawn``) listens on for SDK streams by default."""

_STREAM_TIMEOUT_S = 10.0
"""How long closing a live stream waits for the viewer to take the data, s."""

# Colours (RGB 0-255).
_BODY_COLOUR = (70, 130, 180)
_FIN_COLOUR = (30, 80, 140)
_JOINT_COLOUR = (40, 40, 40)
_FLUID_COLOUR = (0, 170, 170)
_TAIL_FORCE_COLOUR = (220, 50, 50)
_HEAD_PATH_COLOUR = (120, 120, 120)
_TAIL_PATH_COLOUR = (230, 140, 30)
_PRELOAD_LOST_COLOUR = (255, 0, 255)

_ARROW_LENGTH = 0.1
"""Length (m) drawn for the 95th-percentile fluid force magnitude of a run."""


class OutputPathError(ValueError):
    """An output path for a recording that cannot be written; the message says why."""


class ViewerStreamError(ValueError):
    """A live viewer stream that cannot be opened or was lost (bad URL, nothing listening)."""


def check_output_path(path: str | Path) -> Path:
    """Check that a recording can be written at ``path``, before any run starts.

    The path must end in ``.rrd``, its parent directory must exist and be writable, and the
    path must not be a directory; an existing file is overwritten and must be writable. The
    check opens (and, if new, removes) the file for real, so it also holds for root and for
    read-only file systems.

    Returns:
        The path as an absolute :class:`~pathlib.Path`.

    Raises:
        OutputPathError: naming the path and what is wrong with it.
    """
    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise OutputPathError(f"recording path must be a non-empty file path ending in .rrd, got {path!r}")
    p = Path(path).expanduser().absolute()
    if p.suffix != ".rrd":
        raise OutputPathError(f"recording path {str(path)!r} must end in .rrd (a Rerun recording)")
    if p.is_dir():
        raise OutputPathError(f"recording path {str(path)!r} is a directory; give a file name ending in .rrd")
    parent = p.parent
    if not parent.exists():
        raise OutputPathError(f"cannot write recording {str(path)!r}: directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise OutputPathError(f"cannot write recording {str(path)!r}: {str(parent)!r} is not a directory")
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise OutputPathError(f"cannot write recording {str(path)!r}: {exc.strerror or exc}") from None
    if not existed:
        p.unlink()
    return p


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


# ---------------------------------------------------------------------- geometry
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


def _as_fish_model(fish: FishSpec | FishModel) -> FishModel:
    if isinstance(fish, FishModel):
        return fish
    if isinstance(fish, FishSpec):
        return build_model(fish)
    raise TypeError(f"fish must be a fishsim.body.FishSpec or FishModel, got {type(fish).__name__}")


def fish_geometry(fish: FishSpec | FishModel, q: NDArray[np.float64]) -> FishGeometry:
    """World geometry for generalised coordinates ``q`` (K, nq) of ``fish`` (Pinocchio FK).

    One ``framesForwardKinematics`` per sample; everything else is vectorised.
    """
    fm = _as_fish_model(fish)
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


def _leg_colours(force: NDArray[np.float64], force_max: float) -> NDArray[np.uint8]:
    """(..., 3) RGB for leg forces (N): viridis over [0, force_max], magenta where F <= 0."""
    from matplotlib import colormaps

    rgb = colormaps["viridis"](np.clip(force / force_max, 0.0, 1.0))[..., :3]
    out = np.round(rgb * 255).astype(np.uint8)
    out[force <= 0.0] = _PRELOAD_LOST_COLOUR
    return out


# ---------------------------------------------------------------------- blueprint
def default_blueprint(fish_bounds: tuple[tuple[float, float], tuple[float, float]] | None = None):
    """The default layout: the fish's top view (tab: metadata) beside stacked time-series panels.

    One panel per unit, so no series is flattened by another's scale (the drive phase's 0..2 pi
    beside a torque of a few N m, the start-up thrust beside a speed of 0.5 m/s).

    Args:
        fish_bounds: ((x_min, x_max), (y_min, y_max)) world region the fish view shows, m;
            None lets the viewer fit whatever it sees first.

    Returns:
        A ``rerun.blueprint.Blueprint``.
    """
    import rerun.blueprint as rrb

    bounds = None if fish_bounds is None else rrb.VisualBounds2D(x_range=fish_bounds[0], y_range=fish_bounds[1])
    fish_view = rrb.Spatial2DView(origin="/fish", name="Fish (top view, m)", visual_bounds=bounds)
    meta_view = rrb.TextDocumentView(origin="/meta", name="Metadata")
    panels = [
        rrb.TimeSeriesView(origin="/series/joint_angle", name="Joint angles (rad)"),
        rrb.TimeSeriesView(origin="/series/stiffness", name="Stiffness K, K_a, K_p (N m/rad)"),
        rrb.TimeSeriesView(origin="/series/force", name="Forces: commanded, driver, leg (N)"),
        rrb.TimeSeriesView(origin="/series/drive", contents=["$origin/angle", "$origin/phase"],
                           name="Drive angle, drive phase (rad)"),
        rrb.TimeSeriesView(origin="/series/drive", contents=["$origin/torque", "$origin/power"],
                           name="Drive torque (N m), power (W)"),
        rrb.TimeSeriesView(origin="/series/motion/forward_speed", name="Forward speed (m/s)"),
        rrb.TimeSeriesView(origin="/series/motion/thrust", name="Lighthill thrust (N)"),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(fish_view, meta_view), rrb.Vertical(*panels), column_shares=[3, 2]),
        collapse_panels=True,
    )


def _fish_bounds(geo: "FishGeometry", paths: Sequence[NDArray[np.float64]], margin: float = 0.05):
    """((x_min, x_max), (y_min, y_max)) around every outline, the fin and the paths, m, padded by ``margin``."""
    xy = np.concatenate([geo.body_outline.reshape(-1, 2), geo.fin.reshape(-1, 2), *[np.reshape(p, (-1, 2)) for p in paths]])
    low, high = xy.min(axis=0), xy.max(axis=0)
    pad = margin * float(np.max(high - low))
    return ((float(low[0] - pad), float(high[0] + pad)), (float(low[1] - pad), float(high[1] + pad)))


# ---------------------------------------------------------------------- logging
@dataclass(frozen=True)
class LoggedRecording:
    """What :func:`log_trajectory` wrote.

    Attributes:
        path: the .rrd file (None when logging to a caller's stream).
        indices: (K,) trajectory record indices that were logged.
        times: (K,) their simulation times, s.
        force_arrow_scale: drawn arrow length per newton of fluid force, m/N.
    """

    path: Path | None
    indices: NDArray[np.intp]
    times: NDArray[np.float64]
    force_arrow_scale: float


def _spec_text(spec: FishSpec) -> str:
    body = pprint.pformat(spec, width=100, sort_dicts=False)
    lengths = ", ".join(f"{x:.4f}" for x in spec.body_lengths)
    return (f"# Fish spec\n\nN = {spec.n_modules} modules, root {spec.root}, total length "
            f"{spec.total_length:.4f} m; body lengths (head, segment 0..N) [{lengths}] m.\n\n"
            f"```\n{body}\n```\n")


def _modes_text(frequencies: Sequence[float]) -> str:
    rows = "\n".join(f"| {i} | {f:.4f} |" for i, f in enumerate(frequencies, start=1))
    return f"# Modal frequencies\n\n| mode | frequency (Hz) |\n|---|---|\n{rows}\n"


def _open_stream(path_or_stream, blueprint):  # -> tuple[RecordingStream, Path | None]
    import rerun as rr

    if isinstance(path_or_stream, rr.RecordingStream):
        path_or_stream.send_blueprint(blueprint, make_active=True, make_default=True)
        return path_or_stream, None
    path = check_output_path(path_or_stream)
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(path, default_blueprint=blueprint)
    return rec, path


def viewer_url(port: int = DEFAULT_VIEWER_PORT, host: str = "127.0.0.1") -> str:
    """The gRPC URL an SDK streams to for a viewer or ``rerun --serve-grpc`` on ``host:port``."""
    return f"rerun+http://{host}:{int(port)}/proxy"


def check_connect_url(url: str, *, timeout_s: float = 2.0) -> str:
    """Check a viewer URL before a run: Rerun accepts it and something listens at its host and port.

    Args:
        url: ``rerun+http://HOST:PORT/proxy`` (also ``rerun+https://``, ``rerun://``).
        timeout_s: how long to try the TCP connection, s.

    Returns:
        ``url`` unchanged.

    Raises:
        ViewerStreamError: Rerun rejects the URL (its message, and the allowed form), or no
            server accepts a connection at its host and port (start a viewer first).
    """
    import socket
    from urllib.parse import urlsplit

    import rerun as rr

    if not isinstance(url, str) or not url:
        raise ViewerStreamError(f"viewer URL must be text like {viewer_url()}, got {url!r}")
    try:
        rr.GrpcSink(url)  # Rerun's own URL parser (creating a sink connects nothing)
    except RuntimeError as exc:
        raise ViewerStreamError(f"bad viewer URL {url!r} ({exc}); allowed: rerun+http://HOST:PORT/proxy, "
                                f"rerun+https://HOST:PORT/proxy or rerun://HOST:PORT/proxy") from None
    parts = urlsplit(url)
    default_port = 443 if parts.scheme in ("rerun", "rerun+https") else 80
    host, port = parts.hostname or "127.0.0.1", parts.port or default_port
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise ViewerStreamError(
            f"nothing listens at {url} ({exc.strerror or exc}): start a viewer first (`rerun`, or headless "
            f"`rerun --serve-grpc --port {port}` / `rerun --save FILE.rrd --port {port}`), or use --spawn"
        ) from None
    return url


def open_recording(path: str | Path | None = None, *, spawn: bool = False, connect_url: str | None = None,
                   port: int = DEFAULT_VIEWER_PORT):
    """A ``rerun.RecordingStream`` writing to any of a file, a spawned viewer and a viewer at a URL.

    Every destination is checked before the stream is made (so before a run that logs to it):
    the path with :func:`check_output_path`, the URL with :func:`check_connect_url`, and a spawned
    viewer must be found (:func:`find_viewer`) and be listening on ``port`` once started.

    Args:
        path: a ``.rrd`` file or None.
        spawn: start a local Rerun viewer (the SDK's ``rerun`` executable, :func:`find_viewer`)
            listening on ``port`` and stream to it; a viewer already listening there is reused.
        connect_url: stream to a running viewer (or gRPC server) at this URL
            (``rerun+http://host:9876/proxy``).
        port: TCP port of the spawned viewer.

    Raises:
        OutputPathError: bad ``path``. ViewerStreamError: bad URL, nothing listening, no viewer
        executable or the spawned one did not start (no display). ValueError: no destination.
    """
    import rerun as rr

    if path is None and not spawn and connect_url is None:
        raise ValueError("a recording needs a destination: a .rrd path, spawn=True or a connect_url")
    checked = None if path is None else check_output_path(path)
    if connect_url is not None:
        check_connect_url(connect_url)
    spawned_url = viewer_url(port) if spawn else None
    rec = rr.RecordingStream(APPLICATION_ID)
    if spawn:
        viewer = find_viewer()
        if viewer is None:
            raise ViewerStreamError("cannot spawn a viewer: no Rerun viewer executable `rerun` beside Python or on "
                                    "PATH (it comes with rerun-sdk 0.41: pip install 'rerun-sdk>=0.41,<0.42')")
        # Blocks until the viewer listens (or gives up after a few seconds with a warning only).
        rr.spawn(port=port, connect=False, executable_path=viewer, recording=rec)
        try:
            check_connect_url(spawned_url)
        except ViewerStreamError:
            display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
            raise ViewerStreamError(
                f"the spawned viewer ({viewer}) is not listening on port {port}"
                + ("" if display else " (no display: DISPLAY and WAYLAND_DISPLAY are unset)")
                + "; write a .rrd and open it later, or --connect to a running viewer"
            ) from None
    sinks = []
    for url in dict.fromkeys(u for u in (spawned_url, connect_url) if u is not None):  # one sink per URL
        sinks.append(rr.GrpcSink(url))
    if checked is not None:
        sinks.append(rr.FileSink(checked))
    # No blueprint here: log_trajectory sends the default one (with the run's view bounds).
    rec.set_sinks(*sinks)
    return rec


def close_recording(recording, *, timeout_s: float = _STREAM_TIMEOUT_S) -> None:
    """Flush a stream from :func:`open_recording` and close its sinks (finalises a .rrd file).

    Raises:
        ViewerStreamError: a live viewer did not take the data within ``timeout_s`` (it went
            away or never answered); the sinks are closed all the same, a file is complete.
    """
    try:
        recording.flush(timeout_sec=timeout_s)
    except RuntimeError as exc:  # what rerun raises when a gRPC sink cannot deliver
        recording.disconnect()
        raise ViewerStreamError(f"the live viewer stream failed: {exc}") from None
    recording.disconnect()


def find_viewer() -> str | None:
    """Path of the Rerun viewer executable (``rerun``, installed with rerun-sdk), or None.

    Looked for beside the running Python and in its environment's scripts folder (a venv's
    ``bin`` works without activating it), then on PATH.
    """
    import shutil
    import sys

    name = "rerun.exe" if sys.platform == "win32" else "rerun"
    scripts = "Scripts" if sys.platform == "win32" else "bin"
    for folder in (Path(sys.executable).parent, Path(sys.prefix) / scripts):
        candidate = folder / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    return shutil.which("rerun")


def log_trajectory(
    trajectory: Trajectory,
    fish: FishSpec | FishModel,
    path_or_stream,
    *,
    rate_hz: float | None = DEFAULT_RATE_HZ,
    fluid_arrows: bool = True,
    metadata: Mapping[str, str] | None = None,
    modal_frequencies: Sequence[float] | None = None,
    log_extra: Callable[[Any], None] | None = None,
) -> LoggedRecording:
    """Write a run to a Rerun recording (see the module docstring for the entities).

    Args:
        trajectory: the run (from :meth:`fishsim.sim.Simulator.run`).
        fish: the fish that was simulated (spec or its built model).
        path_or_stream: a ``.rrd`` file path (checked first, overwritten) or a
            ``rerun.RecordingStream`` the caller has connected (spawn / gRPC / file); the
            caller's stream is left open.
        rate_hz: samples per simulated second (> 0), or None for every record.
        fluid_arrows: draw the fluid force on each body and the Lighthill tail force.
        metadata: extra static text documents, name -> text (markdown), logged at
            ``/meta/<name>``; e.g. {"scenario": <resolved scenario>}. Names are letters,
            digits and ``_``.
        modal_frequencies: natural frequencies to list in ``/meta/modes``, Hz.
        log_extra: called with the open ``rerun.RecordingStream`` after the run's entities and
            before a file is finalised, to log the caller's own entities (e.g. an env's target
            heading) into the same recording on the ``sim_time`` timeline.

    Returns:
        :class:`LoggedRecording` (which records were logged, the arrow scale).

    Raises:
        OutputPathError: the path cannot be written (raised before anything is logged).
        ValueError: the trajectory does not fit the fish, or bad rate / metadata names.
    """
    import rerun as rr

    fm = _as_fish_model(fish)
    spec = fm.spec
    if not isinstance(trajectory, Trajectory):
        raise TypeError(f"trajectory must be a fishsim.sim.Trajectory, got {type(trajectory).__name__}")
    if trajectory.q.shape[1] != fm.model.nq or trajectory.joint_angle.shape[1] != spec.n_modules:
        raise ValueError(
            f"trajectory has nq = {trajectory.q.shape[1]}, N = {trajectory.joint_angle.shape[1]} but the fish "
            f"has nq = {fm.model.nq}, N = {spec.n_modules}: log it with the fish that was simulated"
        )
    meta = dict(metadata or {})
    for name, text in meta.items():
        if not (isinstance(name, str) and name and name.replace("_", "").isalnum()):
            raise ValueError(f"metadata names must be letters, digits and '_', got {name!r}")
        if not isinstance(text, str):
            raise ValueError(f"metadata[{name!r}] must be text (str), got {type(text).__name__}")
    idx = sample_indices(trajectory.t, rate_hz)
    if not isinstance(path_or_stream, rr.RecordingStream):
        check_output_path(path_or_stream)  # before the geometry work: a bad path fails at once
    geo = fish_geometry(fm, trajectory.q[idx])
    bounds = _fish_bounds(geo, [trajectory.head_position[idx], trajectory.tail_position[idx]])
    rec, path = _open_stream(path_or_stream, default_blueprint(bounds))

    n, s, k = spec.n_modules, spec.n_bodies, idx.size
    t = trajectory.t[idx]
    time = [rr.TimeColumn(TIMELINE, duration=t)]

    # --- static metadata
    run_text = (f"# Run\n\nintegrator {trajectory.integrator}, dt = {trajectory.dt:g} s, record every "
                f"{trajectory.record_every} steps; {len(trajectory)} records over {trajectory.t[-1] - trajectory.t[0]:g} s; "
                f"logged {k} samples at {'every record' if rate_hz is None else f'{rate_hz:g} Hz'}.\n")
    rec.log("meta/fish_spec", rr.TextDocument(_spec_text(spec), media_type=rr.MediaType.MARKDOWN), static=True)
    if modal_frequencies is not None:
        rec.log("meta/modes", rr.TextDocument(_modes_text([float(f) for f in modal_frequencies]),
                                              media_type=rr.MediaType.MARKDOWN), static=True)
    for name, text in meta.items():
        rec.log(f"meta/{name}", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)

    # --- fish geometry (one send_columns per entity; static colours / radii)
    def send(entity: str, columns) -> None:
        rec.send_columns(entity, indexes=time, columns=columns)

    rec.log("fish/body", rr.LineStrips2D.from_fields(colors=_BODY_COLOUR, radii=0.003), static=True)
    send("fish/body", rr.LineStrips2D.columns(strips=geo.body_outline.reshape(k * s, 5, 2)).partition(np.full(k, s)))
    rec.log("fish/fin", rr.LineStrips2D.from_fields(colors=_FIN_COLOUR, radii=0.006), static=True)
    send("fish/fin", rr.LineStrips2D.columns(strips=geo.fin))
    rec.log("fish/joints", rr.Points2D.from_fields(colors=_JOINT_COLOUR, radii=0.006), static=True)
    send("fish/joints", rr.Points2D.columns(positions=geo.joints.reshape(k * (n + 1), 2)).partition(np.full(k, n + 1)))
    legs = np.stack([geo.leg_lower, geo.leg_upper], axis=3).reshape(k * n * 2, 2, 2)  # (module, leg) order
    leg_force = trajectory.leg_force[idx]
    leg_names = [f"module{j}_leg{i}" for j in range(1, n + 1) for i in (1, 2)]
    rec.log("fish/legs", rr.LineStrips2D.from_fields(radii=0.004), static=True)
    colours = _leg_colours(leg_force.reshape(-1), max(spec.force_range[1], float(np.max(trajectory.leg_force))))
    send("fish/legs", rr.LineStrips2D.columns(strips=legs, colors=colours).partition(np.full(k, 2 * n)))

    force_scale = 0.0
    if fluid_arrows:
        cos, sin = np.cos(geo.body_yaw), np.sin(geo.body_yaw)
        local = trajectory.fluid_wrench[idx, :, :2]
        world = np.stack([cos * local[..., 0] - sin * local[..., 1], sin * local[..., 0] + cos * local[..., 1]], -1)
        tail_force = trajectory.tail_force[idx]
        # Scale to the 95th percentile, not the maximum: the start-up transient would shrink the rest.
        magnitudes = np.concatenate([np.linalg.norm(world, axis=-1).ravel(), np.linalg.norm(tail_force, axis=-1)])
        largest = float(np.percentile(magnitudes, 95))
        force_scale = _ARROW_LENGTH / largest if largest > 0 else 0.0
        rec.log("fish/fluid_force", rr.Arrows2D.from_fields(colors=_FLUID_COLOUR, radii=0.002), static=True)
        send("fish/fluid_force", rr.Arrows2D.columns(origins=geo.body_centre.reshape(k * s, 2),
                                                     vectors=(force_scale * world).reshape(k * s, 2)).partition(np.full(k, s)))
        rec.log("fish/tail_force", rr.Arrows2D.from_fields(colors=_TAIL_FORCE_COLOUR, radii=0.003), static=True)
        send("fish/tail_force", rr.Arrows2D.columns(origins=geo.fin[:, 1], vectors=force_scale * tail_force))

    for name, colour, xy in (("head", _HEAD_PATH_COLOUR, trajectory.head_position[idx]),
                             ("tail", _TAIL_PATH_COLOUR, trajectory.tail_position[idx])):
        rec.log(f"fish/path/{name}", rr.LineStrips2D([xy], colors=colour, radii=0.0015), static=True)
        rec.log(f"fish/trace/{name}", rr.Points2D.from_fields(colors=colour, radii=0.008), static=True)
        send(f"fish/trace/{name}", rr.Points2D.columns(positions=xy))

    # --- time series (float64 scalars; names as static SeriesLines)
    def series(entity: str, values: NDArray[np.float64], names: Sequence[str]) -> None:
        rec.log(entity, rr.SeriesLines(names=list(names)), static=True)
        send(entity, rr.Scalars.columns(scalars=np.asarray(values, dtype=float).reshape(k, len(names))))

    module_names = [f"module{j}" for j in range(1, n + 1)]
    series("series/joint_angle", trajectory.joint_angle[idx], [f"q{j}" for j in range(1, n + 1)])
    series("series/stiffness/K", trajectory.stiffness[idx], [f"K {m}" for m in module_names])
    series("series/stiffness/K_a", trajectory.stiffness_active[idx], [f"K_a {m}" for m in module_names])
    series("series/stiffness/K_p", trajectory.stiffness_passive[idx], [f"K_p {m}" for m in module_names])
    series("series/force/command", trajectory.force_command[idx].reshape(k, 2 * n), [f"cmd {x}" for x in leg_names])
    series("series/force/driver", trajectory.force_actual[idx].reshape(k, 2 * n), [f"driver {x}" for x in leg_names])
    series("series/force/leg", leg_force.reshape(k, 2 * n), [f"leg {x}" for x in leg_names])
    series("series/drive/angle", trajectory.drive_angle[idx], ["drive angle"])
    series("series/drive/phase", drive_phase(trajectory)[idx], ["drive phase"])
    series("series/drive/torque", trajectory.drive_torque[idx], ["drive torque"])
    series("series/drive/power", trajectory.drive_power[idx], ["drive power"])
    series("series/motion/forward_speed", trajectory.base_velocity_head[idx, 0], ["forward speed"])
    head_yaw = geo.body_yaw[:, 0]
    thrust = trajectory.tail_force[idx, 0] * np.cos(head_yaw) + trajectory.tail_force[idx, 1] * np.sin(head_yaw)
    series("series/motion/thrust", thrust, ["Lighthill tail force along the head axis"])

    rec.log("meta/run", rr.TextDocument(run_text + (f"Fluid force arrows: {force_scale:.4g} m per N.\n" if fluid_arrows else ""),
                                        media_type=rr.MediaType.MARKDOWN), static=True)
    if log_extra is not None:
        log_extra(rec)
    rec.flush()
    if path is not None:
        rec.disconnect()  # finalises the file (footer) so the .rrd is complete on return
    return LoggedRecording(path=path, indices=idx, times=t, force_arrow_scale=force_scale)


# ---------------------------------------------------------------------- reading back
def read_recording(path: str | Path) -> dict[str, dict[str, object]]:
    """Read a .rrd back with Rerun's own reader (``rerun.chunk.RrdReader``).

    Returns:
        entity path (``/fish/legs``, ...) -> {"sim_time": (R,) times in s (float64 from Rerun's
        integer nanoseconds) of the R temporal rows in time order, component name
        (``Scalars:scalars``, ``LineStrips2D:strips``, ...) -> list of R rows as Rerun stored
        them (Python lists), "static": {component name -> list of static rows}}. Entities
        with only static data have an empty "sim_time".
    """
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {str(path)!r}")
    temporal: dict[str, dict[str, list]] = {}
    static: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(p).stream():
        batch = chunk.to_record_batch()
        target = (static if chunk.is_static else temporal).setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if name.startswith("rerun.controls"):
                continue
            column = batch.column(batch.schema.names.index(name))
            if name == TIMELINE:
                values = (column.cast("int64").to_numpy(zero_copy_only=False) / 1e9).tolist()
            else:
                values = column.to_pylist()
            target.setdefault(name, []).extend(values)
    result: dict[str, dict[str, object]] = {}
    for entity in sorted(set(temporal) | set(static)):
        columns = temporal.get(entity, {})
        times = np.asarray(columns.pop(TIMELINE, []), dtype=float)
        order = np.argsort(times, kind="stable")
        entry: dict[str, object] = {TIMELINE: times[order]}
        entry.update({c: [v[i] for i in order] for c, v in columns.items()})
        entry["static"] = static.get(entity, {})
        result[entity] = entry
    return result


def read_recording_summary(path: str | Path) -> dict[str, object]:
    """Check that ``path`` is a Rerun recording and summarise it without loading its data.

    Returns:
        {"application_id": str, "recordings": int, "blueprints": int}.

    Raises:
        FileNotFoundError: no file. ValueError: not a readable .rrd (Rerun's message).
    """
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {str(path)!r}")
    try:
        reader = RrdReader(p)
        recordings, blueprints = reader.recordings(), reader.blueprints()
    except RuntimeError as exc:  # what rerun's reader raises for undecodable files
        raise ValueError(str(exc)) from None
    if not recordings:
        raise ValueError(f"{str(path)!r} holds no recording (only {len(blueprints)} blueprint(s))")
    return {"application_id": recordings[0].application_id, "recordings": len(recordings), "blueprints": len(blueprints)}


def read_blueprint_layout(path: str | Path) -> dict[str, object]:
    """The view layout of the last blueprint in a .rrd, read back with ``rerun.chunk.RrdReader``.

    This is what the viewer lays out when it opens the file (the newest default blueprint).

    Returns:
        A tree of dicts: a container is {"container": "tabs" | "horizontal" | "vertical" |
        "grid", "column_shares": list[float] | None, "contents": [children]}; a view is
        {"view": Rerun's class ("2D", "TimeSeries", "TextDocument"), "name": str, "origin": str,
        "contents": [entity queries], "visual_bounds": {"x_range": [lo, hi], "y_range": [lo, hi]}
        or None}.

    Raises:
        FileNotFoundError: no file. ValueError: the file holds no blueprint.
    """
    import uuid

    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no recording at {str(path)!r}")
    reader = RrdReader(p)
    blueprints = reader.blueprints()
    if not blueprints:
        raise ValueError(f"{str(path)!r} holds no blueprint")
    rows: dict[str, dict[str, object]] = {}  # entity -> component -> last value
    for chunk in reader.stream(store=blueprints[-1]):
        batch = chunk.to_record_batch()
        target = rows.setdefault(chunk.entity_path, {})
        for i, name in enumerate(batch.schema.names):
            if ":" in name:  # components (Archetype:field), not row ids or log times
                values = batch.column(i).to_pylist()
                if values:
                    target[name] = values[-1]

    def first(entity: str, component: str):
        value = rows.get(entity, {}).get(component)
        return value[0] if isinstance(value, list) and value else value

    kinds = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}

    def node(entity: str) -> dict[str, object]:
        if entity.startswith("/view/"):
            bounds = first(f"{entity}/VisualBounds2D", "VisualBounds2D:range")
            return {"view": first(entity, "ViewBlueprint:class_identifier"),
                    "name": first(entity, "ViewBlueprint:display_name"),
                    "origin": first(entity, "ViewBlueprint:space_origin"),
                    "contents": rows.get(f"{entity}/ViewContents", {}).get("ViewContents:query"),
                    "visual_bounds": bounds}
        shares = rows.get(entity, {}).get("ContainerBlueprint:col_shares")
        children = rows.get(entity, {}).get("ContainerBlueprint:contents") or []
        return {"container": kinds.get(first(entity, "ContainerBlueprint:container_kind")),
                "column_shares": shares, "contents": [node("/" + c) for c in children]}

    root = first("/viewport", "ViewportBlueprint:root_container")
    if root is None:
        raise ValueError(f"{str(path)!r}: its blueprint has no viewport root container")
    return node(f"/container/{uuid.UUID(bytes=bytes(root))}")


def render_replay_png(path: str | Path, png: str | Path, *, n_frames: int = 3, start: float = 0.0,
                      series: str = "/series/joint_angle") -> Path:
    """Draw a recording's fish view at ``n_frames`` evenly spaced samples with matplotlib.

    Everything drawn is read back from the ``.rrd`` (not from the trajectory): top panel the
    fish outlines, force-coloured legs, fin, fluid arrows and head / tail paths (later frames
    darker) from simulation time ``start`` (s) to the end; bottom panel the ``series`` entity
    over time with the frame times marked.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    data = read_recording(path)
    times = data["/fish/body"]["sim_time"]
    if len(times) == 0:
        raise ValueError(f"{str(path)!r} has no fish geometry to draw")
    first = int(np.searchsorted(times, start))
    rows = np.unique(np.linspace(min(first, len(times) - 1), len(times) - 1, max(1, n_frames)).round().astype(int))

    def unpack(packed):
        packed = np.asarray(packed, dtype=np.uint32)
        return np.stack([(packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255], -1) / 255.0

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7.5), gridspec_kw={"height_ratios": [3, 1.3]})
    for name, colour in (("head", "0.5"), ("tail", "tab:orange")):
        xy = np.asarray(data[f"/fish/path/{name}"]["static"]["LineStrips2D:strips"][0][0])
        top.plot(xy[:, 0], xy[:, 1], color=colour, lw=1, label=f"{name} path")
    for n_drawn, r in enumerate(rows):
        alpha = 0.35 + 0.65 * n_drawn / max(1, len(rows) - 1)
        body = np.asarray(data["/fish/body"]["LineStrips2D:strips"][r])
        top.add_collection(LineCollection(body, colors="steelblue", lw=1.2, alpha=alpha))
        fin = np.asarray(data["/fish/fin"]["LineStrips2D:strips"][r])
        top.add_collection(LineCollection(fin, colors="navy", lw=3, alpha=alpha))
        legs = np.asarray(data["/fish/legs"]["LineStrips2D:strips"][r])
        top.add_collection(LineCollection(legs, colors=unpack(data["/fish/legs"]["LineStrips2D:colors"][r]), lw=2.5))
        if "/fish/fluid_force" in data:
            origin = np.asarray(data["/fish/fluid_force"]["Arrows2D:origins"][r])
            vector = np.asarray(data["/fish/fluid_force"]["Arrows2D:vectors"][r])
            top.quiver(origin[:, 0], origin[:, 1], vector[:, 0], vector[:, 1], angles="xy", scale_units="xy",
                       scale=1, color="c", width=0.002, alpha=alpha)
        top.annotate(f"{times[r]:.2f} s", body[0][0], fontsize=7, color="0.3")
    top.set_aspect("equal")
    top.autoscale_view()
    top.set_xlabel("world x (m)")
    top.set_ylabel("world y (m)")
    top.set_title("fishsim replay drawn from the .rrd: legs coloured by spring force (viridis, 0 to f_max; "
                  "magenta: preload lost), fluid forces cyan", fontsize=9)
    top.legend(loc="upper left", fontsize=8)
    values = np.asarray(data[series]["Scalars:scalars"])
    names = data[series]["static"].get("SeriesLines:names", [[]])[0]
    for c in range(values.shape[1]):
        bottom.plot(data[series]["sim_time"], values[:, c], lw=1, label=names[c] if c < len(names) else None)
    for r in rows:
        bottom.axvline(times[r], color="0.8", lw=0.8)
    bottom.set_xlabel("sim_time (s)")
    bottom.set_ylabel(series.rsplit("/", 1)[-1])
    bottom.legend(fontsize=7, ncol=4, loc="upper left")
    fig.tight_layout()
    out = Path(png)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out

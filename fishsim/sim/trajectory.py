"""Recorded time series of a run, in memory or streamed to disk in npz chunks.

Shapes: T records, nq = nv generalised coordinates, N modules, S = N + 2 bodies (head,
segment 0..N). Units SI. Angles in rad; the base pose is the head frame's (the nose's) pose.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fishsim.atomic import atomic_open, write_text

__all__ = ["Trajectory", "TrajectoryRecorder", "load_trajectory", "SERIES"]

SERIES: dict[str, str] = {
    "t": "(T,) time, s",
    "q": "(T, nq) generalised coordinates",
    "v": "(T, nv) generalised velocities",
    "base_pose": "(T, 3) head frame (nose) x, y (m), yaw (rad) in the world (zeros when clamped)",
    "base_velocity_world": "(T, 3) nose velocity x, y (m/s) and yaw rate (rad/s), world frame",
    "base_velocity_head": "(T, 3) nose velocity forward, leftward (m/s) and yaw rate, head frame",
    "joint_angle": "(T, N) module angles q_1..q_N, rad",
    "joint_rate": "(T, N) module rates, rad/s",
    "drive_angle": "(T,) drive joint angle, rad",
    "drive_rate": "(T,) drive joint rate, rad/s",
    "drive_torque": "(T,) drive torque, N m (the constraint torque for an exact angle drive)",
    "drive_power": "(T,) drive torque x drive rate, W",
    "drive_frequency": "(T,) drive frequency, Hz",
    "force_command": "(T, N, 2) commanded internal forces, N",
    "force_actual": "(T, N, 2) actual driver forces (internal forces f_i), N",
    "leg_force": "(T, N, 2) spring-law leg forces F_i(q) = f_i - k'(|l_i| - |l_i0|), N",
    "preload_lost": "(T, N, 2) bool, leg_force <= 0",
    "module_torque": "(T, N) RAPRPM torques at the module joints (without damping), N m",
    "stiffness": "(T, N) K = K_a + K_p, N m/rad",
    "stiffness_active": "(T, N) K_a, N m/rad",
    "stiffness_passive": "(T, N) K_p, N m/rad",
    "fluid_wrench": "(T, S, 3) local fluid wrench (F_x, F_y, M_z) at each centre without -M_A nudot, N, N m",
    "tail_force": "(T, 2) world Lighthill tail force, N",
    "segment_position": "(T, S, 2) world positions of the body centres (head, segment 0..N), m",
    "head_position": "(T, 2) world position of the head's centre, m",
    "tail_position": "(T, 2) world position of the trailing edge, m",
    "kinetic_energy": "(T,) rigid-body kinetic energy 1/2 v^T M v, J",
    "added_mass_energy": "(T,) added-mass kinetic energy 1/2 v^T H.mass_matrix v, J",
    "spring_energy": "(T,) leg potential energy at the actual forces, J",
}
"""Every recorded series and its shape/units."""


@dataclass(frozen=True)
class Trajectory:
    """A run's recorded time series (see :data:`SERIES` for each array's shape and units).

    Attributes besides the series: ``dt`` (integrator step, s), ``record_every`` (steps per
    record), ``integrator`` (name), ``preload_first_loss`` ((N, 2) first time in s each leg's
    spring-law force reached <= 0 at any step, NaN if never).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    base_pose: NDArray[np.float64]
    base_velocity_world: NDArray[np.float64]
    base_velocity_head: NDArray[np.float64]
    joint_angle: NDArray[np.float64]
    joint_rate: NDArray[np.float64]
    drive_angle: NDArray[np.float64]
    drive_rate: NDArray[np.float64]
    drive_torque: NDArray[np.float64]
    drive_power: NDArray[np.float64]
    drive_frequency: NDArray[np.float64]
    force_command: NDArray[np.float64]
    force_actual: NDArray[np.float64]
    leg_force: NDArray[np.float64]
    preload_lost: NDArray[np.bool_]
    module_torque: NDArray[np.float64]
    stiffness: NDArray[np.float64]
    stiffness_active: NDArray[np.float64]
    stiffness_passive: NDArray[np.float64]
    fluid_wrench: NDArray[np.float64]
    tail_force: NDArray[np.float64]
    segment_position: NDArray[np.float64]
    head_position: NDArray[np.float64]
    tail_position: NDArray[np.float64]
    kinetic_energy: NDArray[np.float64]
    added_mass_energy: NDArray[np.float64]
    spring_energy: NDArray[np.float64]
    dt: float
    record_every: int
    integrator: str
    preload_first_loss: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def mechanical_energy(self) -> NDArray[np.float64]:
        """(T,) kinetic + added-mass kinetic + leg spring energy, J."""
        return self.kinetic_energy + self.added_mass_energy + self.spring_energy


_META = ("dt", "record_every", "integrator", "preload_first_loss")


class TrajectoryRecorder:
    """Collects records; optionally writes every ``chunk_size`` records to ``directory`` as npz.

    Args:
        directory: None (keep everything in memory) or a directory for ``chunk_NNNNNN.npz`` files
            plus ``meta.json``; it must be empty or not exist.
        chunk_size: records per chunk file (>= 1).
    """

    def __init__(self, directory: str | Path | None = None, chunk_size: int = 10_000) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.directory = None if directory is None else Path(directory)
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            if any(self.directory.iterdir()):
                raise FileExistsError(f"stream directory {self.directory} is not empty")
        self.chunk_size = chunk_size
        self._rows: dict[str, list] = {name: [] for name in SERIES}
        self._chunks: list[dict[str, NDArray]] = []
        self._n_chunks = 0
        self.n_records = 0

    def append(self, record: dict[str, object]) -> None:
        """Add one record (a dict with every key of :data:`SERIES`)."""
        for name, rows in self._rows.items():
            rows.append(record[name])
        self.n_records += 1
        if len(self._rows["t"]) >= self.chunk_size:
            self._flush()

    def append_block(self, series: dict[str, NDArray]) -> None:
        """Add a block of records at once: arrays (T, ...) for every key of :data:`SERIES`
        (written as its own chunk when streaming)."""
        self._flush()
        n = int(np.asarray(series["t"]).shape[0])
        if n == 0:
            return
        if self.directory is None:
            self._chunks.append({name: np.asarray(series[name]) for name in SERIES})
        else:
            np.savez(self.directory / f"chunk_{self._n_chunks:06d}.npz", **{name: series[name] for name in SERIES})
        self._n_chunks += 1
        self.n_records += n

    def _flush(self) -> None:
        if not self._rows["t"]:
            return
        chunk = {name: np.asarray(rows) for name, rows in self._rows.items()}
        self._rows = {name: [] for name in SERIES}
        if self.directory is None:
            self._chunks.append(chunk)
        else:
            with atomic_open(self.directory / f"chunk_{self._n_chunks:06d}.npz", "wb") as fh:
                np.savez(fh, **chunk)
        self._n_chunks += 1

    def finish(self, **meta: object) -> Trajectory | Path:
        """Close the recording: the in-memory Trajectory, or the stream directory's path."""
        self._flush()
        if self.directory is None:
            if not self._chunks:
                raise ValueError("nothing was recorded")
            data = {name: np.concatenate([c[name] for c in self._chunks]) for name in SERIES}
            return Trajectory(**data, **meta)  # type: ignore[arg-type]
        serial = {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in meta.items()}
        write_text(self.directory / "meta.json", json.dumps(serial))  # last: it marks the run finished
        return self.directory


def load_trajectory(directory: str | Path) -> Trajectory:
    """Load a streamed run (npz chunks + meta.json written by a run with ``stream_to``)."""
    directory = Path(directory)
    meta_file = directory / "meta.json"
    if not meta_file.exists():
        raise FileNotFoundError(f"{directory} holds no finished streamed run (no meta.json)")
    meta = json.loads(meta_file.read_text())
    meta["preload_first_loss"] = np.array(meta["preload_first_loss"], dtype=float)
    chunks = sorted(directory.glob("chunk_*.npz"))
    loaded = [np.load(c) for c in chunks]
    data = {name: np.concatenate([c[name] for c in loaded]) for name in SERIES}
    return Trajectory(**data, **{k: meta[k] for k in _META})



"""The compiled (numba) kernel of :meth:`fishsim.sim.dynamics.FishDynamics.derivative`: its
constant arrays, its buffers and the fused RK4 step.

The numpy path in :mod:`fishsim.sim.dynamics` (Pinocchio + the documented hydro classes in
:mod:`fishsim.hydro` + :class:`fishsim.raprpm.ModuleStack`) is the reference implementation;
the compiled derivative evaluates the same equations in one call, because at N = 4-8 the numpy
path is all call overhead on arrays of a few dozen numbers. Its stages live in
:mod:`fishsim.sim.compiled` (one file per stage, each beside the reference it mirrors: recursive
O(nv) kinematics, the composite-rigid-body M + H with the added mass folded into each body's
planar inertia, a Newton-Euler backward pass for the bias and fluid forces, the legs, the
Cholesky solve); ``tests/test_fastpath.py`` checks the derivative (1e-10 relative) and whole
runs (1e-9) against the reference, ``tests/test_compiled_stages.py`` each stage.

This module packs a :class:`FishDynamics`'s model into three flat arrays (:class:`FishKernel`:
ints, floats, buffer; a call passes five arrays) and holds the fused RK4 step
(:func:`rk4_packed`). It does not import :mod:`fishsim.sim.dynamics` (``compile_kernels``, which
builds a fish, lives in :mod:`fishsim.sim.warmup`).

Compiled with ``cache=True``: the first call on a machine compiles (about 15 s on the 2-core
development machine, :func:`fishsim.sim.warmup.compile_kernels`); later processes load the
cached machine code. Where a C compiler is found the kernel runs on the C engine's twins of
:func:`fish_physics_packed` and :func:`rk4_packed` instead (:mod:`fishsim.sim.native`, built in
about a second, bit for bit the same; ``FISHSIM_ENGINE=numba`` keeps numba's). numba is optional: ``FishDynamics(backend="auto")``, the default, falls
back to the numpy path when this module cannot be imported.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from fishsim.sim.compiled.kinematics import (
    JOINT_PX,
    JOINT_PY,
    JOINT_RZ,
    JOINT_STATE_COLUMNS,
    JOINT_UNIVERSE,
)
from fishsim.sim.compiled.physics import (
    _D_ANGLE,
    _D_RATE,
    _D_TORQUE,
    _DRIVE,
    _N_GAUSS,
    _NQ,
    _NV,
    _OFFSETS,
    _REF_JOINT,
    BUFFER_PIECES,
    FLOAT_PIECES,
    INT_PIECES,
    fish_physics,
    fish_physics_packed,
    fish_terms_packed,
    unowned,
)

__all__ = [
    "BUFFER_PIECES",
    "FLOAT_PIECES",
    "INT_PIECES",
    "JOINT_PX",
    "JOINT_PY",
    "JOINT_RZ",
    "JOINT_UNIVERSE",
    "FishKernel",
    "PlanarChain",
    "fish_kernel",
    "fish_physics",
    "fish_physics_packed",
    "fish_terms_packed",
    "rk4_packed",
]


@njit(cache=True)
def _rk4_stage(xs, row, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, xdot):
    """One derivative of :func:`rk4_packed`: set the drive inputs and forces of stage ``row``, run the
    kernel at xs into xdot (ideal drivers: zero force rates); False if the Cholesky solve failed."""
    nq = ints[_NQ]
    nv = ints[_NV]
    d = ints[_DRIVE]
    for c in range(4):
        drive[c] = stage_drive[row, c]
    if servo[0] != 0.0:
        # PDServo.torque with the same operations in the same order (bitwise equal results)
        tau = servo[1] * (stage_drive[row, _D_ANGLE] - xs[d]) + servo[2] * (stage_drive[row, _D_RATE] - xs[nq + d])
        drive[_D_TORQUE] = min(max(tau, -servo[3]), servo[3])
    else:
        drive[_D_TORQUE] = stage_drive[row, _D_TORQUE]
    frow = min(row, stage_forces.shape[0] - 1)
    for j in range(forces.shape[0]):
        forces[j, 0] = stage_forces[frow, j, 0]
        forces[j, 1] = stage_forces[frow, j, 1]
    ok = fish_physics_packed(xs, ints, floats, buffer, xdot)
    for i in range(nq + nv, xdot.shape[0]):
        xdot[i] = 0.0
    return ok


@njit(cache=True)
def rk4_packed(x, h, k1, have_k1, stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces,
               module_out, work, out, leg_force_1):
    """One classical RK4 step of the ideal-driver derivative, all four stages in one call.

    The same arithmetic, in the same order, as :func:`fishsim.sim.integrators.rk4_step` around
    ``FishDynamics.derivative`` (so the result is bitwise the same): stages at t, t + h/2 (twice)
    and t + h use rows 0, 1, 2 of ``stage_drive`` (3, 5) (the kernel's drive inputs at that time;
    for a servo, servo = (1, stiffness, damping, torque limit) and the torque is computed from
    the stage state) and of ``stage_forces`` (1 or 3, N, 2) (the commanded forces, N). ``k1``
    (n,) is the derivative at x if ``have_k1``, else it is computed here (and its leg forces
    copied to ``leg_force_1`` (N, 2)). ``work`` (4, n) is scratch. Writes out (n,) = x(t + h);
    False if any stage's Cholesky solve failed (the caller then takes the general path).
    """
    # views without a memory owner: no reference counting through the four stages
    x, k1, stage_drive, stage_forces, servo = unowned(x), unowned(k1), unowned(stage_drive), unowned(stage_forces), unowned(servo)
    ints, floats, buffer, drive, forces = unowned(ints), unowned(floats), unowned(buffer), unowned(drive), unowned(forces)
    module_out, work, out, leg_force_1 = unowned(module_out), unowned(work), unowned(out), unowned(leg_force_1)
    n = x.shape[0]
    k2 = work[0]
    k3 = work[1]
    k4 = work[2]
    xs = work[3]
    if not have_k1:
        if not _rk4_stage(x, np.int64(0), stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k1):
            return False
        for j in range(module_out.shape[0]):
            leg_force_1[j, 0] = module_out[j, 3]
            leg_force_1[j, 1] = module_out[j, 4]
    half = 0.5 * h
    for i in range(n):
        xs[i] = x[i] + half * k1[i]
    if not _rk4_stage(xs, np.int64(1), stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k2):
        return False
    for i in range(n):
        xs[i] = x[i] + half * k2[i]
    if not _rk4_stage(xs, np.int64(1), stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k3):
        return False
    for i in range(n):
        xs[i] = x[i] + h * k3[i]
    if not _rk4_stage(xs, np.int64(2), stage_drive, stage_forces, servo, ints, floats, buffer, drive, forces, k4):
        return False
    sixth = h / 6.0
    for i in range(n):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return True


# the C engine's single-fish entry points (fishsim/sim/native/engine.c) and its address table:
# ints, floats, buffer, drive, forces, module_out, then the call's arrays
_C_RUN, _C_RK4 = 0, 1
_C_FIXED = 6


def _pack(pieces: dict[str, NDArray[Any]], dtype: Any) -> tuple[NDArray[Any], list[int], dict[str, NDArray[Any]]]:
    """One flat array holding the pieces (C order); their offsets; views of it with the pieces' shapes."""
    offsets, total = [], 0
    for array in pieces.values():
        offsets.append(total)
        total += array.size
    flat = np.zeros(max(total, 1), dtype=dtype)
    views = {}
    for (name, array), start in zip(pieces.items(), offsets):
        flat[start:start + array.size] = array.ravel()
        views[name] = flat[start:start + array.size].reshape(array.shape)
    return flat, offsets, views


class PlanarChain:
    """The Pinocchio model of a planar fish as the kernel's constant arrays.

    Args:
        model: a ``pinocchio.Model`` whose joints are all PX, PY or RZ with unrotated, in-plane
            placements and zero gravity (what :func:`fishsim.body.build_model` builds).
        frames: Pinocchio frame ids whose kinematics the kernel returns (each an unrotated,
            in-plane offset of its joint).

    Attributes:
        joint_int: (nj + 1, 3) int64 (kind, parent, v index) per joint, row 0 the universe.
        joint_float: (nj + 1, 6) (t_x, t_y, mass, COM x, COM y, I_zz about the COM), SI.
        frame_joint: (F,) int64 parent joint of every frame; frame_offset: (F, 2) m.
        reference_joint: the first revolute joint (0 if none): its origin is the point the
            compiled recursions refer their spatial quantities to (small numbers anywhere).

    Raises:
        ValueError: a joint or frame the planar kernel cannot represent (names it).
    """

    def __init__(self, model: Any, frames: list[int]) -> None:
        kinds = {"JointModelPX": JOINT_PX, "JointModelPY": JOINT_PY, "JointModelRZ": JOINT_RZ}
        if np.any(np.asarray(model.gravity.linear) != 0.0) or np.any(np.asarray(model.gravity.angular) != 0.0):
            raise ValueError("the planar kernel needs a model with zero gravity (the fish's plane is horizontal)")
        n = model.njoints
        self.joint_int = np.zeros((n, 3), dtype=np.int64)
        self.joint_float = np.zeros((n, 6))
        self.joint_int[0] = (JOINT_UNIVERSE, 0, 0)
        for j in range(1, n):
            joint = model.joints[j]
            kind = kinds.get(joint.shortname())
            if kind is None:
                raise ValueError(f"joint {model.names[j]} is a {joint.shortname()}; the planar kernel allows PX, PY, RZ")
            placement = model.jointPlacements[j]
            _check_planar(placement, f"joint {model.names[j]}")
            inertia = model.inertias[j]
            self.joint_int[j] = (kind, model.parents[j], joint.idx_v)
            self.joint_float[j] = (placement.translation[0], placement.translation[1], inertia.mass,
                                   inertia.lever[0], inertia.lever[1], inertia.inertia[2, 2])
        self.frame_joint = np.zeros(len(frames), dtype=np.int64)
        self.frame_offset = np.zeros((len(frames), 2))
        for k, fid in enumerate(frames):
            frame = model.frames[fid]
            _check_planar(frame.placement, f"frame {frame.name}")
            self.frame_joint[k] = frame.parentJoint
            self.frame_offset[k] = frame.placement.translation[:2]
        self.nv = int(model.nv)
        revolute = [j for j in range(1, n) if self.joint_int[j, 0] == JOINT_RZ]
        self.reference_joint = revolute[0] if revolute else 0


def _check_planar(placement: Any, what: str) -> None:
    if not np.array_equal(placement.rotation, np.eye(3)) or placement.translation[2] != 0.0:
        raise ValueError(f"{what} must be a planar, unrotated offset for the planar kernel")


class FishKernel:
    """Everything the compiled kernel needs for one FishDynamics, and its output buffers.

    Args:
        dynamics: the :class:`~fishsim.sim.dynamics.FishDynamics` (its model, frames, module
            stack, damping and ``hydro``; the hydro terms must be fishsim's own three classes).

    Raises:
        ValueError: a model or fluid term the kernel does not implement.
    """

    def __init__(self, dynamics: Any) -> None:
        from fishsim.hydro.added_mass import StripAddedMass
        from fishsim.hydro.drag import MorisonDrag
        from fishsim.hydro.lighthill import LighthillTail

        dyn = dynamics
        self.chain = PlanarChain(dyn.model, dyn._all_frames)
        nq, nv, n_mod = dyn.nq, dyn.nv, dyn.n_modules
        if nq != nv:
            raise ValueError(f"the planar kernel needs nq = nv, got nq = {nq}, nv = {nv}")
        n_frames = len(dyn._all_frames)
        n_seg = dyn.n_bodies
        hydro = dyn.hydro
        flags = {"added_mass": 0, "drag": 0, "lighthill": 0}
        self.hydro_seg = np.zeros((n_seg, 7))
        self.gauss_nodes = np.zeros((n_seg, 1))
        self.gauss_weights = np.zeros((1, 2))
        self.hydro_scalar = np.zeros(3)
        has_current = 0
        if hydro is not None:
            for term in hydro.terms:
                if isinstance(term, StripAddedMass):
                    local = term.local_mass()
                    self.hydro_seg[:, 0:3] = np.diagonal(local, axis1=1, axis2=2)
                    if np.any(local[:, 0, 1:] != 0.0):
                        raise ValueError("the compiled kernel implements added mass with m12 = m16 = 0 only")
                    self.hydro_seg[:, 3] = local[:, 1, 2]  # m26 = m62: nonzero where the fin is
                elif isinstance(term, MorisonDrag):
                    self.hydro_seg[:, 4:6] = term._normal_factors
                    self.hydro_seg[:, 6] = term._tangential
                    self.gauss_nodes = np.ascontiguousarray(term._nodes, dtype=float)
                    self.gauss_weights = np.ascontiguousarray(term._weights, dtype=float)
                elif isinstance(term, LighthillTail):
                    self.hydro_scalar[0] = term.virtual_mass
                else:
                    raise ValueError(f"the compiled kernel does not implement the fluid term {type(term).__name__}")
                flags[term.name] = 1
            if hydro._current is not None:
                has_current = 1
                self.hydro_scalar[1:3] = hydro._current
            if hydro.n_segments != n_seg:
                raise ValueError(f"fluid model has {hydro.n_segments} segments, the fish {n_seg}")
        self.layout = np.array([nq, nv, n_mod, dyn.drive_index, n_frames, n_seg, flags["added_mass"],
                                flags["drag"], flags["lighthill"], has_current, dyn.model.njoints], dtype=np.int64)
        self.module_index = np.ascontiguousarray(dyn.module_indices, dtype=np.int64)
        stack = dyn.stack
        p, q_coef, radius2, k, k_rest = stack._lean
        const = np.zeros((n_mod, 2, 7))
        const[:, :, 0], const[:, :, 1], const[:, :, 2] = p, q_coef, radius2
        const[:, :, 3], const[:, :, 4] = k, k_rest
        const[:, :, 5] = np.asarray(stack.rest_leg_length)[:, None]
        const[:, :, 6] = np.broadcast_to(np.asarray(dyn.damping, dtype=float), (n_mod,))[:, None]
        self.module_const = const
        nj, n_gauss = dyn.model.njoints, self.gauss_nodes.shape[1]
        ints, int_offsets, _ = _pack({"joint_int": self.chain.joint_int, "frame_joint": self.chain.frame_joint,
                                      "module_index": self.module_index}, np.int64)
        floats, float_offsets, _ = _pack({
            "joint_float": self.chain.joint_float, "frame_offset": self.chain.frame_offset,
            "module_const": const, "hydro_seg": self.hydro_seg, "gauss_nodes": self.gauss_nodes,
            "gauss_weights": self.gauss_weights, "hydro_scalar": self.hydro_scalar}, np.float64)
        shapes = {"forces": (n_mod, 2), "drive": (6,), "joint_state": (nj, JOINT_STATE_COLUMNS), "pos": (n_frames, 2),
                  "rot": (n_frames, 2, 2), "jac": (n_frames, 3, nv), "drift": (n_frames, 3),
                  "twist": (n_frames, 3), "mats": (3, nv, nv), "vecs": (3, nv), "seg_wrench": (n_seg, 3),
                  "tail_world": (2,), "module_out": (n_mod, 6), "scalars": (5,), "inertia": (2, nj, 6),
                  "joint_wrench": (2, nj, 3), "motion": (nj, 3), "solve_work": (nv + 4, nv), "joint_trig": (2, nv)}
        assert tuple(shapes) == BUFFER_PIECES
        buffer, buffer_offsets, views = _pack({k: np.zeros(v) for k, v in shapes.items()}, np.float64)
        header = np.zeros(_OFFSETS, dtype=np.int64)
        header[:self.layout.size] = self.layout
        header[_N_GAUSS] = n_gauss
        header[_REF_JOINT] = self.chain.reference_joint
        self._ints = np.concatenate([header, np.array(int_offsets + float_offsets + buffer_offsets, dtype=np.int64)])
        self._ints = np.concatenate([self._ints, ints])
        # int pieces' offsets are relative to the int data: shift them past the header
        self._ints[_OFFSETS:_OFFSETS + len(INT_PIECES)] += _OFFSETS + len(int_offsets + float_offsets + buffer_offsets)
        self._floats = floats
        self._buffer = buffer
        # named views of the buffer (inputs: forces, drive; outputs: the rest; see
        # fishsim.sim.compiled.physics; mats[0], mats[1] and jac are filled by terms() only)
        self.forces = views["forces"]
        self.drive = views["drive"]
        self.joint_state = views["joint_state"]
        self.pos, self.rot, self.jac = views["pos"], views["rot"], views["jac"]
        self.drift, self.twist = views["drift"], views["twist"]
        self.mats, self.vecs = views["mats"], views["vecs"]
        self.seg_wrench, self.tail_world = views["seg_wrench"], views["tail_world"]
        self.module_out, self.scalars = views["module_out"], views["scalars"]
        from fishsim.sim import native

        self.engine: str = native.engine_choice()
        """Which engine runs :meth:`run` and :meth:`rk4`: "native" (the C engine,
        :mod:`fishsim.sim.native`) or "numba" (``$FISHSIM_ENGINE``, default auto: native where a C
        compiler is found). :meth:`terms` (diagnostics) is numba's on either."""
        self._c_table: NDArray[np.int64] | None = None  # the C engine's address table (_c_bind)

    def run(self, x: NDArray[np.float64], xdot: NDArray[np.float64]) -> bool:
        """Fill xdot[:nq + nv] and the output buffers at state x (float64, C-contiguous), with
        ``self.forces`` and ``self.drive`` set by the caller; False if the total mass matrix was
        not positive definite (then ``mats[2]`` and ``vecs[0]`` hold the system for an LU solve).
        On :attr:`engine` "native" the C engine's twin (``fs_physics_table``), bit for bit."""
        if self.engine == "native":
            ok = self._c_call(_C_RUN, (x, xdot))
            if ok is not None:
                return bool(ok)
        return fish_physics_packed(x, self._ints, self._floats, self._buffer, xdot)

    def _c_call(self, entry: int, arrays: tuple, *scalars: Any) -> int | None:
        """Call the C engine's entry ``entry`` (_C_RUN, _C_RK4) with ``arrays`` in the address table
        after the kernel's own (their addresses read only when another array object comes: an
        address costs about a microsecond from Python) and ``scalars`` after the table. None
        where "auto" fell back to numba because the C engine did not build (said once)."""
        table = self._c_table
        if table is None:
            table = self._c_bind()
            if table is None:
                return None
        seen = self._c_seen
        for slot, a in enumerate(arrays, start=_C_FIXED):
            if a is not seen[slot]:
                seen[slot] = a
                table[slot] = a.ctypes.data
        return self._c_entries[entry](self._c_table_address, *scalars)

    def _c_bind(self) -> NDArray[np.int64] | None:
        """The address table (the kernel's own arrays first) and the C entry points, once; None
        (and :attr:`engine` "numba") where "auto" falls back because the C engine did not build."""
        from fishsim.sim import native

        try:
            lib = native.load()
        except native.NativeEngineError as exc:
            if native.requested() != "auto":
                raise
            native.fall_back(exc)
            self.engine = "numba"
            return None
        table = np.zeros(_C_FIXED + 8, dtype=np.int64)
        own = (self._ints, self._floats, self._buffer, self.drive, self.forces, self.module_out)
        table[:_C_FIXED] = [a.ctypes.data for a in own]
        self._c_seen: list[Any] = [*own, *([None] * 8)]  # keeps every array in the table alive
        self._c_entries = (lib.fs_physics_table, lib.fs_rk4_table)
        self._c_table_address = table.ctypes.data
        self._c_table = table
        return table

    def terms(self, x: NDArray[np.float64], xdot: NDArray[np.float64]) -> bool:
        """As :meth:`run` (the same derivative), and also the rigid mass matrix M (``mats[0]``), the
        added-mass matrix H (``mats[1]``) and the dense LOCAL frame Jacobians (``jac`` (F, 3, nv)):
        for diagnostics and tests (slower)."""
        return fish_terms_packed(x, self._ints, self._floats, self._buffer, xdot)

    def rk4(self, x: NDArray[np.float64], h: float, k1: NDArray[np.float64], have_k1: bool,
            stage_drive: NDArray[np.float64], stage_forces: NDArray[np.float64], servo: NDArray[np.float64],
            work: NDArray[np.float64], out: NDArray[np.float64], leg_force_1: NDArray[np.float64]) -> bool:
        """One fused RK4 step (:func:`rk4_packed`; arrays float64, C-contiguous); False if a
        stage's Cholesky solve failed. On :attr:`engine` "native" the C engine's twin
        (``fs_rk4_table``), bit for bit."""
        if self.engine == "native":
            ok = self._c_call(_C_RK4, (x, out, k1, stage_drive, stage_forces, servo, work, leg_force_1), float(h),
                              1 if have_k1 else 0, stage_forces.shape[0])
            if ok is not None:
                return bool(ok)
        return rk4_packed(x, h, k1, have_k1, stage_drive, stage_forces, servo, self._ints, self._floats,
                          self._buffer, self.drive, self.forces, self.module_out, work, out, leg_force_1)


def fish_kernel(dynamics: Any) -> FishKernel:
    """The :class:`FishKernel` of a FishDynamics (see there)."""
    return FishKernel(dynamics)



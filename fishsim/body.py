"""The fish body: a validated specification and its Pinocchio rigid-body model.

Chain (see ``docs/model.md``, "The body"):
head (rigid, carries the drive) -> drive joint -> segment 0 -> module 1 joint -> segment 1
-> ... -> module N joint -> segment N (carries the caudal fin; trailing edge behind it).

Frames and conventions (planar, z out of the swimming plane, angles positive about +z):

* Every body's local frame has the orientation of the head frame at the straight pose:
  local x points forward (towards the head), local y to the fish's left.
* The head frame's origin is the nose; the head occupies local x in [-length, 0]. The base
  pose (x, y, yaw) of a free fish is the pose of this frame.
* A segment's frame origin is its proximal joint; it occupies local x in [-length, 0] and its
  centre is at (-length/2, 0).
* Module j (1-based) has its joint (rotation centre O) at the distal end of segment j-1.
  Its lower leg joints sit on segment j-1 at local (l_0 - L_c, s_i r_b) relative to the joint,
  its upper leg joints on segment j at local (-L_c, s_i r_a); s_1 = -1 (leg 1, the fish's
  right, -y), s_2 = +1. The joint angle q_j is raprpm's platform angle.
* Lengths: segment 0 = ``neck_gap + (l_0 - L_c)_1``; segment j (1 <= j < N) =
  ``L_c,j + gap_j + (l_0 - L_c)_{j+1}``; segment N = ``L_c,N + gap_N``. The caudal fin (chord c)
  hangs behind segment N: the trailing edge is at local (-(length_N + c), 0) on segment N.
* Generalised coordinates q = [x, y, yaw, drive, q_1..q_N] (root ``free``: Pinocchio
  PrismaticX + PrismaticY + RevoluteZ with massless intermediate bodies) or
  [drive, q_1..q_N] (root ``clamped``); nv = nq.

Mass properties not given are those of a neutrally buoyant elliptic cylinder of length L,
depth d (normal to the swimming plane) and width w (lateral) in fluid of density rho:
m = rho pi d w L / 4, yaw inertia about the centre I_zz = m (L^2/12 + w^2/16).

Units: SI (m, kg, kg m^2, N, N m s/rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from fishsim.raprpm import ModuleGeometry, ModuleStack, optimal_center_height
from fishsim.validation import checked_number

__all__ = [
    "FishSpecError",
    "SectionSpec",
    "HeadSpec",
    "ModuleSpec",
    "FinSpec",
    "FishSpec",
    "FishModel",
    "RestMassMatrix",
    "build_model",
    "rest_mass_matrix",
    "symmetric_mass_matrix",
    "default_fish",
    "default_module_geometry",
    "WATER_DENSITY",
]

WATER_DENSITY = 1000.0
"""Fresh water density used for derived masses, kg/m^3."""

RootKind = Literal["free", "clamped"]
_SIDES = (-1.0, 1.0)  # s_1 (leg 1, fish's right), s_2 (leg 2, fish's left)


class FishSpecError(ValueError):
    """An invalid fish specification; the message names the field and what is allowed."""


def _positive(owner: str, name: str, value: object, *, allow_zero: bool = False) -> float:
    return checked_number(f"{owner}.{name}", value, error=FishSpecError, minimum=0.0, strict=not allow_zero)


def _elliptic_cylinder(length: float, depth: float, width: float, density: float) -> tuple[float, float]:
    """(mass kg, yaw inertia about the centre kg m^2) of a neutrally buoyant elliptic cylinder."""
    mass = density * math.pi * depth * width * length / 4.0
    return mass, mass * (length**2 / 12.0 + width**2 / 16.0)


@dataclass(frozen=True)
class SectionSpec:
    """Cross-section (and optional mass properties) of one rigid body of the chain.

    Args:
        depth: dorso-ventral height d, normal to the swimming plane, m (> 0).
        width: lateral width w, m (> 0).
        mass: body mass, kg (> 0); None derives it from a neutrally buoyant elliptic cylinder.
        yaw_inertia: inertia about the vertical axis through the centre, kg m^2 (> 0); None
            derives it from the elliptic cylinder of the (given or derived) mass.
    """

    depth: float
    width: float
    mass: float | None = None
    yaw_inertia: float | None = None

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in ("depth", "width"):
            object.__setattr__(self, name, _positive(owner, name, getattr(self, name)))
        for name in ("mass", "yaw_inertia"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _positive(owner, name, getattr(self, name)))

    def mass_properties(self, length: float, density: float) -> tuple[float, float]:
        """(mass kg, yaw inertia about the centre kg m^2) for a body of this section and length (m)."""
        mass, inertia = _elliptic_cylinder(length, self.depth, self.width, density)
        if self.mass is not None:
            inertia *= self.mass / mass  # same shape, given mass
            mass = self.mass
        if self.yaw_inertia is not None:
            inertia = self.yaw_inertia
        return mass, inertia


@dataclass(frozen=True)
class HeadSpec(SectionSpec):
    """The head: a rigid body of its own length carrying the drive joint at its rear end.

    Args:
        length: head length from nose to drive joint, m (> 0).
        depth, width, mass, yaw_inertia: as :class:`SectionSpec`.
    """

    length: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "length", _positive("HeadSpec", "length", self.length))


@dataclass(frozen=True)
class ModuleSpec:
    """One RAPRPM module and the segment distal of it.

    Args:
        geometry: the module (fishsim.raprpm.ModuleGeometry).
        section: cross-section / mass properties of the distal segment.
        gap: length of the distal segment between this module's top platform and the next
            module's fixed platform (or, for the last module, the segment's free end), m (>= 0).
        damping: structural viscous damping of the joint, N m s/rad (>= 0; default 0: the
            paper gives no value; the legs' own friction is small next to the fluid's).
    """

    geometry: ModuleGeometry
    section: SectionSpec
    gap: float = 0.02
    damping: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.geometry, ModuleGeometry):
            raise FishSpecError(
                f"ModuleSpec.geometry must be a fishsim.raprpm.ModuleGeometry, got {type(self.geometry).__name__}"
            )
        if not isinstance(self.section, SectionSpec) or isinstance(self.section, HeadSpec):
            raise FishSpecError(
                f"ModuleSpec.section must be a SectionSpec, got {type(self.section).__name__}"
            )
        object.__setattr__(self, "gap", _positive("ModuleSpec", "gap", self.gap, allow_zero=True))
        object.__setattr__(
            self, "damping", _positive("ModuleSpec", "damping", self.damping, allow_zero=True)
        )


@dataclass(frozen=True)
class FinSpec:
    """Caudal fin attached behind the last segment.

    Args:
        span: trailing-edge height (used for Lighthill's virtual mass m(L)), m (> 0).
        chord: fin length along the body, m (> 0); the trailing edge is this far behind the
            last segment's distal end.
        mass: fin mass, kg (>= 0), lumped as a thin plate at the fin's mid-chord.
    """

    span: float
    chord: float
    mass: float = 0.0

    def __post_init__(self) -> None:
        for name in ("span", "chord"):
            object.__setattr__(self, name, _positive("FinSpec", name, getattr(self, name)))
        object.__setattr__(self, "mass", _positive("FinSpec", "mass", self.mass, allow_zero=True))


@dataclass(frozen=True)
class FishSpec:
    """A fish: head, N >= 1 modules with their distal segments, segment 0, caudal fin.

    Args:
        head: the head.
        neck: cross-section of segment 0 (drive joint to module 1).
        modules: N >= 1 module specs, head to tail.
        fin: the caudal fin.
        neck_gap: length of segment 0 in front of module 1's fixed platform, m (>= 0).
        root: ``"free"`` (planar x, y, yaw) or ``"clamped"`` (head fixed to the world).
        force_range: (f_min, f_max) internal-force range of the linear drivers, N,
            0 <= f_min < f_max; the stiffness band of the fish follows from it.
        preload_loss_fatal: if True a leg with F_i <= 0 stops a simulation; otherwise it is
            recorded and flagged.
        density: fluid density used to derive unspecified masses, kg/m^3 (> 0).

    Raises:
        FishSpecError: any invalid field (the message names it and what is allowed).
    """

    head: HeadSpec
    neck: SectionSpec
    modules: tuple[ModuleSpec, ...]
    fin: FinSpec
    neck_gap: float = 0.02
    root: RootKind = "free"
    force_range: tuple[float, float] = (20.0, 200.0)
    preload_loss_fatal: bool = False
    density: float = WATER_DENSITY
    _lengths: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.head, HeadSpec):
            raise FishSpecError(f"FishSpec.head must be a HeadSpec, got {type(self.head).__name__}")
        if not isinstance(self.neck, SectionSpec) or isinstance(self.neck, HeadSpec):
            raise FishSpecError(f"FishSpec.neck must be a SectionSpec, got {type(self.neck).__name__}")
        if not isinstance(self.fin, FinSpec):
            raise FishSpecError(f"FishSpec.fin must be a FinSpec, got {type(self.fin).__name__}")
        try:
            modules = tuple(self.modules)
        except TypeError:
            raise FishSpecError("FishSpec.modules must be a sequence of ModuleSpec") from None
        if len(modules) < 1:
            raise FishSpecError("FishSpec.modules must hold at least one ModuleSpec (N >= 1), got none")
        for j, m in enumerate(modules, start=1):
            if not isinstance(m, ModuleSpec):
                raise FishSpecError(f"FishSpec.modules[{j - 1}] (module {j}) must be a ModuleSpec, got {type(m).__name__}")
        object.__setattr__(self, "modules", modules)
        object.__setattr__(self, "neck_gap", _positive("FishSpec", "neck_gap", self.neck_gap, allow_zero=True))
        if self.root not in ("free", "clamped"):
            raise FishSpecError(f"FishSpec.root must be 'free' or 'clamped', got {self.root!r}")
        object.__setattr__(self, "density", _positive("FishSpec", "density", self.density))
        try:
            f_min, f_max = (float(v) for v in self.force_range)
        except (TypeError, ValueError):
            raise FishSpecError(f"FishSpec.force_range must be a pair (f_min, f_max) in N, got {self.force_range!r}") from None
        if not (math.isfinite(f_min) and math.isfinite(f_max) and 0.0 <= f_min < f_max):
            raise FishSpecError(
                f"FishSpec.force_range must satisfy 0 <= f_min < f_max (finite, N), got ({f_min}, {f_max})"
            )
        object.__setattr__(self, "force_range", (f_min, f_max))
        object.__setattr__(self, "preload_loss_fatal", bool(self.preload_loss_fatal))
        lengths = np.empty(len(modules) + 1)
        g = [m.geometry for m in modules]
        lengths[0] = self.neck_gap + (g[0].l_0 - g[0].L_c)
        for j in range(1, len(modules)):
            lengths[j] = g[j - 1].L_c + modules[j - 1].gap + (g[j].l_0 - g[j].L_c)
        lengths[-1] = g[-1].L_c + modules[-1].gap
        if np.any(lengths <= 0.0):
            j = int(np.argmax(lengths <= 0.0))
            raise FishSpecError(
                f"segment {j} has length {lengths[j]} m <= 0: give a positive gap "
                f"({'neck_gap' if j == 0 else f'modules[{j - 1}].gap'}) or a module with L_c > 0"
            )
        lengths.setflags(write=False)
        object.__setattr__(self, "_lengths", lengths)

    # ------------------------------------------------------------------ derived numbers
    @property
    def n_modules(self) -> int:
        """N, the number of RAPRPM modules."""
        return len(self.modules)

    @property
    def n_bodies(self) -> int:
        """S = N + 2: the bodies that see the fluid (head, segments 0..N)."""
        return len(self.modules) + 2

    @property
    def segment_lengths(self) -> NDArray[np.float64]:
        """(N + 1,) lengths of segments 0..N, m (the fin is not included)."""
        return self._lengths

    @property
    def body_lengths(self) -> NDArray[np.float64]:
        """(S,) lengths of head, segment 0..N, m."""
        return np.concatenate([[self.head.length], self._lengths])

    @property
    def body_depths(self) -> NDArray[np.float64]:
        """(S,) depths d (normal to the swimming plane) of head, segment 0..N, m."""
        return np.array([self.head.depth, self.neck.depth] + [m.section.depth for m in self.modules])

    @property
    def body_widths(self) -> NDArray[np.float64]:
        """(S,) lateral widths of head, segment 0..N, m."""
        return np.array([self.head.width, self.neck.width] + [m.section.width for m in self.modules])

    @property
    def total_length(self) -> float:
        """Nose to trailing edge at the straight pose, m."""
        return float(self.head.length + self._lengths.sum() + self.fin.chord)

    def body_mass_properties(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """((S,) masses kg, (S,) yaw inertias about each centre kg m^2) of head, segment 0..N (fin excluded)."""
        sections = [self.head, self.neck] + [m.section for m in self.modules]
        props = [s.mass_properties(length, self.density) for s, length in zip(sections, self.body_lengths)]
        return np.array([p[0] for p in props]), np.array([p[1] for p in props])

    @property
    def module_stack(self) -> ModuleStack:
        """The N module geometries as a :class:`fishsim.raprpm.ModuleStack`."""
        return ModuleStack(tuple(m.geometry for m in self.modules))

    @property
    def damping(self) -> NDArray[np.float64]:
        """(N,) structural damping per module joint, N m s/rad."""
        return np.array([m.damping for m in self.modules])

    def segment_shape(self):  # -> fishsim.hydro.SegmentShape
        """The geometry the fluid sees (``fishsim.hydro.SegmentShape``): S = N + 2 bodies + the fin."""
        from fishsim.hydro import SegmentShape  # hydro depends on nothing here; import late

        return SegmentShape(
            length=self.body_lengths,
            depth=self.body_depths,
            width=self.body_widths,
            fin_span=self.fin.span,
            fin_chord=self.fin.chord,
        )


# ---------------------------------------------------------------------- Pinocchio model
@dataclass(frozen=True)
class FishModel:
    """A fish's Pinocchio model and the indices the simulator needs (built once, reused).

    Attributes:
        spec: the fish.
        model: pinocchio.Model (nq = nv; planar, z out of plane; no gravity).
        root_indices: (3,) v indices of x, y, yaw (free root) or (0,) when clamped.
        drive_index: v index of the drive joint.
        module_indices: (N,) v indices of module joints 1..N.
        body_frames: (S,) frame ids of the centres of head, segment 0..N.
        trailing_edge_frame: frame id of the trailing edge (on segment N).
        leg_frames: (N, 2, 2) frame ids [module, leg, (lower, upper)].
    """

    spec: FishSpec
    model: pin.Model
    root_indices: NDArray[np.intp]
    drive_index: int
    module_indices: NDArray[np.intp]
    body_frames: NDArray[np.intp]
    trailing_edge_frame: int
    leg_frames: NDArray[np.intp]

    @property
    def nv(self) -> int:
        """Number of generalised velocities (= nq)."""
        return int(self.model.nv)

    def neutral(self) -> NDArray[np.float64]:
        """(nq,) the straight pose at the origin, all zeros."""
        return np.zeros(self.model.nq)


def _inertia(mass: float, yaw_inertia: float, centre_x: float, length: float, depth: float, width: float) -> pin.Inertia:
    """Spatial inertia of a body centred at local (centre_x, 0, 0).

    Only mass and I_zz act in planar motion; the out-of-plane moments are those of the
    elliptic cylinder, scaled to the mass (they must be positive for Pinocchio, nothing more).
    """
    i_xx = mass * (depth**2 + width**2) / 16.0
    i_yy = mass * (length**2 / 12.0 + depth**2 / 16.0)
    return pin.Inertia(mass, np.array([centre_x, 0.0, 0.0]), np.diag([i_xx, i_yy, yaw_inertia]))


def _translation(x: float, y: float = 0.0) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, 0.0]))


def build_model(spec: FishSpec) -> FishModel:
    """Build the Pinocchio model of ``spec`` (see the module docstring for frames and q).

    Joint names: ``root_x``, ``root_y``, ``root_yaw`` (free root), ``drive``, ``module1`` ..
    ``moduleN``. Frame names: ``head_centre``, ``segment{j}_centre`` (j = 0..N),
    ``module{j}_leg{i}_lower`` / ``module{j}_leg{i}_upper`` (i = 1, 2), ``trailing_edge``.
    """
    model = pin.Model()
    model.name = "fish"
    model.gravity = pin.Motion.Zero()  # gravity is normal to the plane and balanced by buoyancy
    masses, yaw_inertias = spec.body_mass_properties()
    lengths, depths, widths = spec.body_lengths, spec.body_depths, spec.body_widths

    parent = 0
    root_indices: list[int] = []
    if spec.root == "free":
        for name, joint in (("root_x", pin.JointModelPX()), ("root_y", pin.JointModelPY()), ("root_yaw", pin.JointModelRZ())):
            parent = model.addJoint(parent, joint, pin.SE3.Identity(), name)
            root_indices.append(model.joints[parent].idx_v)
    head_joint = parent  # the universe (0) when clamped

    def add_body(joint_id: int, s: int, frame_name: str) -> int:
        centre = -lengths[s] / 2.0
        inertia = _inertia(masses[s], yaw_inertias[s], centre, lengths[s], depths[s], widths[s])
        model.appendBodyToJoint(joint_id, inertia, pin.SE3.Identity())
        return model.addFrame(pin.Frame(frame_name, joint_id, _translation(centre), pin.FrameType.OP_FRAME))

    body_frames = [add_body(head_joint, 0, "head_centre")]
    joint = model.addJoint(head_joint, pin.JointModelRZ(), _translation(-spec.head.length), "drive")
    drive_index = model.joints[joint].idx_v
    body_frames.append(add_body(joint, 1, "segment0_centre"))

    module_indices: list[int] = []
    leg_frames = np.zeros((spec.n_modules, 2, 2), dtype=np.intp)
    for j, mod in enumerate(spec.modules, start=1):
        g = mod.geometry
        proximal = joint
        joint_x = -lengths[j]  # segment j-1's distal end, in its frame
        joint = model.addJoint(proximal, pin.JointModelRZ(), _translation(joint_x), f"module{j}")
        module_indices.append(model.joints[joint].idx_v)
        body_frames.append(add_body(joint, j + 1, f"segment{j}_centre"))
        for i, side in enumerate(_SIDES):
            leg_frames[j - 1, i, 0] = model.addFrame(pin.Frame(
                f"module{j}_leg{i + 1}_lower", proximal,
                _translation(joint_x + g.l_0 - g.L_c, side * g.r_b), pin.FrameType.OP_FRAME))
            leg_frames[j - 1, i, 1] = model.addFrame(pin.Frame(
                f"module{j}_leg{i + 1}_upper", joint,
                _translation(-g.L_c, side * g.r_a), pin.FrameType.OP_FRAME))

    tail_x = -(lengths[-1] + spec.fin.chord)
    if spec.fin.mass > 0.0:
        fin_centre = -(lengths[-1] + spec.fin.chord / 2.0)
        fin_i_zz = spec.fin.mass * spec.fin.chord**2 / 12.0  # thin plate
        model.appendBodyToJoint(
            joint,
            pin.Inertia(spec.fin.mass, np.array([fin_centre, 0.0, 0.0]),
                        np.diag([spec.fin.mass * spec.fin.span**2 / 12.0, spec.fin.mass * (spec.fin.chord**2 + spec.fin.span**2) / 12.0, fin_i_zz])),
            pin.SE3.Identity(),
        )
    trailing_edge = model.addFrame(pin.Frame("trailing_edge", joint, _translation(tail_x), pin.FrameType.OP_FRAME))

    arr = lambda v: np.asarray(v, dtype=np.intp)  # noqa: E731
    return FishModel(
        spec=spec,
        model=model,
        root_indices=arr(root_indices),
        drive_index=int(drive_index),
        module_indices=arr(module_indices),
        body_frames=arr(body_frames),
        trailing_edge_frame=int(trailing_edge),
        leg_frames=leg_frames,
    )


class RestMassMatrix(NamedTuple):
    """The rigid-body mass matrix at the straight pose and where each DoF sits in it.

    Attributes:
        mass_matrix: (nv, nv) symmetric M(q0), SI (kg, kg m, kg m^2).
        root_indices: (3,) indices of x, y, yaw (free root) or (0,) when clamped.
        drive_index: index of the drive joint.
        module_indices: (N,) indices of module joints 1..N.
    """

    mass_matrix: NDArray[np.float64]
    root_indices: NDArray[np.intp]
    drive_index: int
    module_indices: NDArray[np.intp]


def symmetric_mass_matrix(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Full symmetric M(q) (nv, nv); Pinocchio's crba fills only the upper triangle."""
    upper = pin.crba(model, data, q)
    return np.triu(upper) + np.triu(upper, 1).T


def rest_mass_matrix(fish: FishSpec | FishModel) -> RestMassMatrix:
    """M(q0) of the dry fish at the straight pose (q0 = 0), with the DoF indices (for modal analysis)."""
    fm = fish if isinstance(fish, FishModel) else build_model(fish)
    m = symmetric_mass_matrix(fm.model, fm.model.createData(), fm.neutral())
    return RestMassMatrix(m, fm.root_indices, fm.drive_index, fm.module_indices)


# ---------------------------------------------------------------------- the default fish
def default_module_geometry(scale: float = 1.0) -> ModuleGeometry:
    """The paper's mu = 0.2 optimum (section 3), lengths multiplied by ``scale``.

    At scale 1: r_a = 30 mm, r_b = 64 mm, l_0 = 288 mm, L_c from eq. 20 (149.5 mm),
    k' = 4.1 N/mm (kept at every scale), giving K_p = 18.4 N m/rad and K_a = 0.145 N m/rad
    per N of internal force at q = 0. K_p scales as scale^2, K_a per N as scale.
    """
    scale = _positive("default_module_geometry", "scale", scale)
    r_a, r_b, l_0 = 0.030 * scale, 0.064 * scale, 0.288 * scale
    return ModuleGeometry(r_a, r_b, l_0, float(optimal_center_height(r_a, r_b, l_0)), 4100.0)


def default_fish(n_modules: int = 4, root: RootKind = "free", scale: float = 0.5) -> FishSpec:
    """A fish built from the paper's mu = 0.2 module, every length times ``scale`` (default 1/2).

    Why half scale: the paper's module is 288 mm tall; a full-scale chain of four is a 1.7 m,
    30 kg fish whose first wet mode with the head clamped sits near 0.2 Hz. Lengths scale by
    s, masses by s^3, leg stiffness k' = 4.1 N/mm is kept, so frequencies scale as s^-1.5.
    At scale s: module r_a = 30 s mm, r_b = 64 s mm, l_0 = 288 s mm, L_c from eq. 20; head
    0.30 s m long; 20 s mm gaps (50 s mm behind the last module); fin span 0.25 s m, chord
    0.08 s m, mass 0.1 s^3 kg; elliptic neutrally buoyant sections
    tapering from depth 0.17 s, width 0.16 s (head 0.18 s x 0.16 s) to 0.12 s x 0.14 s at the
    tail, so the width always houses the lower joints 2 r_b = 128 s mm apart.
    Internal-force range (20 s, 200 s) N: at most about 17 % preload strain of the legs.

    At the default scale 1/2 and N = 4 (0.83 m nose to tail, 3.6 kg), a linear estimate of the
    first wet mode (strip-theory added mass rho pi d^2/4 per length normal to each body, see
    tests/test_body.py) moves over the force range 10-100 N from 1.48 to 2.21 Hz with the head
    free and the drive joint held (the free-swimming, angle-driven case), and from 0.39 to
    0.58 Hz with the head clamped (still water, the caudal fin's added mass included): inside
    the 0.3-3 Hz target.

    Args:
        n_modules: N >= 1.
        root: "free" or "clamped".
        scale: length scale factor relative to the paper's module (> 0).
    """
    if not isinstance(n_modules, (int, np.integer)) or isinstance(n_modules, bool) or n_modules < 1:
        raise FishSpecError(f"n_modules must be an integer >= 1, got {n_modules!r}")
    s = _positive("default_fish", "scale", scale)
    geometry = default_module_geometry(s)
    depths = np.linspace(0.17, 0.12, n_modules + 1) * s
    widths = np.linspace(0.16, 0.14, n_modules + 1) * s
    modules = tuple(
        ModuleSpec(
            geometry=geometry,
            section=SectionSpec(depth=float(depths[j + 1]), width=float(widths[j + 1])),
            gap=(0.02 if j < n_modules - 1 else 0.05) * s,
        )
        for j in range(n_modules)
    )
    return FishSpec(
        head=HeadSpec(depth=0.18 * s, width=0.16 * s, length=0.30 * s),
        neck=SectionSpec(depth=float(depths[0]), width=float(widths[0])),
        modules=modules,
        fin=FinSpec(span=0.25 * s, chord=0.08 * s, mass=0.1 * s**3),
        neck_gap=0.02 * s,
        root=root,
        force_range=(20.0 * s, 200.0 * s),
    )

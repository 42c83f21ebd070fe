"""One RAPRPM module: exact kinematics, leg forces, torque and torsional stiffness.

Conventions (see ``docs/model.md``, "One module", and Li et al., §2):

* Frame XOY sits at the rotation centre O, Y along OB3 towards the top platform.
* At platform angle ``q`` (rad) the upper joints are ``r_i = R(q) (s_i r_a, L_c)`` with
  ``s_1 = -1, s_2 = +1`` (paper eqs. 10, 13); the lower joints sit at
  ``b_i = (s_i r_b, -(l_0 - L_c))``. Leg vectors ``l_i = r_i - b_i`` (eqs. 12, 14).
* Moment arm ``m_i = (r_i x l_i)_z / |l_i|``: the paper's ``r^T E l_n``.
* Legs are preloaded compression springs of stiffness ``k'``:
  ``F_i(q) = f_i - k' (|l_i(q)| - |l_i(0)|)`` (N, positive = compression), so ``F_i(0)``
  equals the commanded internal force ``f_i``. ``F_i <= 0`` means the leg lost its preload.
* Torque of the legs on the top platform ``tau = sum_i F_i m_i`` (N m, positive about +z).
* Stiffness ``K = -d tau / dq = K_a + K_p`` with ``K_a = -sum_i F_i m_i'`` (eq. 6) and
  ``K_p = k' sum_i m_i^2`` (eq. 8). The paper's load torque is ``Q = -tau``; K is the same.

Everything is SI (m, N, N/m, rad). The ``*_from_mm`` constructors accept the paper's mm and
N/mm at the edge. All per-angle functions broadcast over numpy arrays of ``q`` and forces.

The kernel functions at the bottom take the geometry as plain arrays so that one code path
serves a single module (:class:`ModuleGeometry`) and a chain of N modules
(:class:`ModuleStack`) evaluated in one numpy expression.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GeometryError",
    "AngleRangeError",
    "ModuleGeometry",
    "ModuleStack",
    "LegKinematics",
    "LegForces",
    "Stiffness",
    "MM",
    "N_PER_MM",
    "optimal_center_height",
    "paper_check_module",
]

MM = 1e-3
"""One millimetre in metres."""
N_PER_MM = 1e3
"""One N/mm in N/m."""

_SIDES = np.array([-1.0, 1.0])  # s_1 = -1 (leg A1B1 at -X), s_2 = +1 (leg A2B2 at +X)


class GeometryError(ValueError):
    """A module geometry that is not a valid RAPRPM."""


class AngleRangeError(ValueError):
    """A platform angle outside the range where the module is well defined."""


class LegKinematics(NamedTuple):
    """Leg geometry at angles ``q`` of shape S; leg index is the last axis (size 2).

    Attributes (shapes):
        upper: (*S, 2, 2) upper joint positions r_i in XOY, m (leg, xy).
        lower: (2, 2) lower joint positions b_i, m.
        vector: (*S, 2, 2) leg vectors l_i = r_i - b_i, m.
        length: (*S, 2) |l_i|, m.
        unit: (*S, 2, 2) unit vectors l_i/|l_i|.
        moment_arm: (*S, 2) m_i = (r_i x l_i)_z/|l_i|, m.
        moment_arm_rate: (*S, 2) dm_i/dq, m/rad.
    """

    upper: NDArray[np.float64]
    lower: NDArray[np.float64]
    vector: NDArray[np.float64]
    length: NDArray[np.float64]
    unit: NDArray[np.float64]
    moment_arm: NDArray[np.float64]
    moment_arm_rate: NDArray[np.float64]


class LegForces(NamedTuple):
    """Leg forces at angles q (shape (*S, 2), N; positive = compression).

    Attributes:
        force: F_i(q) = f_i - k'(|l_i(q)| - |l_i(0)|), N.
        preload_lost: (*S, 2) bool, True where F_i <= 0.
    """

    force: NDArray[np.float64]
    preload_lost: NDArray[np.bool_]


class Stiffness(NamedTuple):
    """Torsional stiffness split (N m/rad), each of the broadcast shape of q and f."""

    active: NDArray[np.float64]
    passive: NDArray[np.float64]

    @property
    def total(self) -> NDArray[np.float64]:
        """K = K_a + K_p, N m/rad."""
        return self.active + self.passive


@dataclass(frozen=True)
class ModuleGeometry:
    """Geometry and leg stiffness of one RAPRPM module (SI units).

    Args:
        r_a: centre distance of the upper revolute joints A1, A2 from the axis OB3, m (> 0).
        r_b: centre distance of the lower revolute joints B1, B2, m (> 0).
        l_0: height from the fixed platform to the top platform at q = 0, m (> 0).
        L_c: distance from the rotation centre O to the top platform, m, in [0, l_0].
        leg_stiffness: spring stiffness k' of each elastic leg, N/m (> 0).

    Raises:
        GeometryError: a non-finite or non-positive length or stiffness, or L_c outside
            [0, l_0].
    """

    r_a: float
    r_b: float
    l_0: float
    L_c: float
    leg_stiffness: float
    _rest_length: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("r_a", "r_b", "l_0", "L_c", "leg_stiffness"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise GeometryError(f"{name} must be a number, got {value!r}") from None
            if not np.isfinite(value):
                raise GeometryError(f"{name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        for name in ("r_a", "r_b", "l_0"):
            if getattr(self, name) <= 0.0:
                raise GeometryError(f"{name} must be > 0 m, got {getattr(self, name)} m")
        if self.leg_stiffness <= 0.0:
            raise GeometryError(
                f"leg_stiffness must be > 0 N/m, got {self.leg_stiffness} N/m"
            )
        if not 0.0 <= self.L_c <= self.l_0:
            raise GeometryError(
                f"L_c must lie in [0, l_0] = [0, {self.l_0}] m, got {self.L_c} m"
            )
        object.__setattr__(self, "_rest_length", float(np.hypot(self.r_a - self.r_b, self.l_0)))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_mm(
        cls, r_a: float, r_b: float, l_0: float, L_c: float, leg_stiffness: float
    ) -> ModuleGeometry:
        """Build from the paper's units: lengths in mm, leg stiffness in N/mm."""
        return cls(r_a * MM, r_b * MM, l_0 * MM, L_c * MM, leg_stiffness * N_PER_MM)

    @classmethod
    def with_optimal_center(
        cls, r_a: float, r_b: float, l_0: float, leg_stiffness: float
    ) -> ModuleGeometry:
        """Module whose L_c maximises the active stiffness (paper eq. 20), SI units."""
        return cls(r_a, r_b, l_0, optimal_center_height(r_a, r_b, l_0), leg_stiffness)

    # ------------------------------------------------------------------ basic numbers
    @property
    def rest_leg_length(self) -> float:
        """|l_i(0)| = sqrt((r_a - r_b)^2 + l_0^2), m (same for both legs)."""
        return self._rest_length

    @property
    def angle_limit(self) -> float:
        """q* (rad): the module is well defined for |q| < q*.

        Beyond q* a leg's line passes through the pivot O (its moment arm changes sign), so
        the leg would push the platform the wrong way. With n_2(q) = (b_2 x r_2)_z =
        A sin q + B cos q, A = r_a r_b - (l_0 - L_c) L_c, B = r_b L_c + (l_0 - L_c) r_a > 0,
        the first zero is at q* = atan2(B, |A|); mirror symmetry gives the same for leg 1.
        """
        a, b = _moment_coefficients(self.r_a, self.r_b, self.l_0, self.L_c)
        return float(np.arctan2(b, abs(a)))

    @property
    def no_tuning(self) -> bool:
        """True when internal force cannot tune the stiffness at q = 0 (K_a = 0 for any f).

        The paper's condition (below eq. 19): r_a = r_b with L_c = 0 or L_c = l_0.
        """
        return bool(
            np.isclose(self.r_a, self.r_b, rtol=1e-12, atol=0.0)
            and (np.isclose(self.L_c, 0.0, atol=1e-15) or np.isclose(self.L_c, self.l_0, rtol=1e-12))
        )

    def check_angle(self, q: ArrayLike) -> None:
        """Raise :class:`AngleRangeError` if any |q| >= q* (see :attr:`angle_limit`)."""
        q = np.asarray(q, dtype=float)
        lim = self.angle_limit
        bad = ~(np.abs(q) < lim)
        if np.any(bad):
            worst = q[bad].flat[0] if q.ndim else float(q)
            raise AngleRangeError(
                f"platform angle q = {worst:.6g} rad is outside the module's valid range "
                f"(-{lim:.6g}, {lim:.6g}) rad, where a leg's line would pass through the pivot"
            )

    # ------------------------------------------------------------------ exact model
    def legs(self, q: ArrayLike) -> LegKinematics:
        """Leg kinematics at angles q (rad), eqs. 10-14; see :class:`LegKinematics`."""
        q = np.asarray(q, dtype=float)
        return leg_kinematics(q, self.r_a, self.r_b, self.l_0, self.L_c)

    def leg_forces(self, q: ArrayLike, f1: ArrayLike, f2: ArrayLike | None = None) -> LegForces:
        """Leg forces F_i(q) (N) for commanded internal forces f1, f2 (N); f2 defaults to f1."""
        q = np.asarray(q, dtype=float)
        f = _stack_forces(f1, f2)
        length = self.legs(q).length
        force = leg_force(length, self._rest_length, self.leg_stiffness, f)
        return LegForces(force, force <= 0.0)

    def torque(self, q: ArrayLike, f1: ArrayLike, f2: ArrayLike | None = None) -> NDArray[np.float64]:
        """Exact torque tau(q, f) = sum_i F_i(q) m_i(q) of the legs on the platform, N m."""
        q = np.asarray(q, dtype=float)
        f = _stack_forces(f1, f2)
        tau, _, _, _ = module_torque_and_stiffness(
            q, f, self.r_a, self.r_b, self.l_0, self.L_c, self.leg_stiffness, self._rest_length
        )
        return tau

    def stiffness(self, q: ArrayLike, f1: ArrayLike, f2: ArrayLike | None = None) -> Stiffness:
        """Exact K(q) = -d tau/dq split into K_a = -sum F_i m_i' and K_p = k' sum m_i^2, N m/rad.

        Analytic (no finite differences); eqs. 5-8, 16, 18, 23, 25 with the preload model.
        """
        q = np.asarray(q, dtype=float)
        f = _stack_forces(f1, f2)
        _, k_a, k_p, _ = module_torque_and_stiffness(
            q, f, self.r_a, self.r_b, self.l_0, self.L_c, self.leg_stiffness, self._rest_length
        )
        return Stiffness(k_a, k_p)

    def spring_energy(self, q: ArrayLike, f1: ArrayLike, f2: ArrayLike | None = None) -> NDArray[np.float64]:
        """Potential U(q) = sum_i [k'/2 (|l_i|-|l_i0|)^2 - f_i (|l_i|-|l_i0|)] (J), U(0) = 0.

        Defined so that -dU/dq = tau for constant internal forces f_i.
        """
        q = np.asarray(q, dtype=float)
        f = _stack_forces(f1, f2)
        stretch = self.legs(q).length - self._rest_length
        return np.sum(0.5 * self.leg_stiffness * stretch**2 - f * stretch, axis=-1)

    def balancing_force(self, q: ArrayLike, f1: ArrayLike) -> NDArray[np.float64]:
        """Paper eq. 15: the leg-2 force that balances leg 1's torque, f_2 = -m_1 f_1 / m_2, N."""
        kin = self.legs(q)
        return -kin.moment_arm[..., 0] * np.asarray(f1, dtype=float) / kin.moment_arm[..., 1]

    # ------------------------------------------------------------------ paper closed forms (q = 0)
    def _bracket(self) -> float:
        """The bracket of eqs. 17, 19, 22: -l0^2 Lc^2 + Lc l0 (l0^2 + rb^2 - ra^2) + l0^2 ra (ra - rb) - ra rb (ra - rb)^2, m^4."""
        ra, rb, l0, lc = self.r_a, self.r_b, self.l_0, self.L_c
        return (
            -(l0**2) * lc**2
            + lc * l0 * (l0**2 + rb**2 - ra**2)
            + l0**2 * ra * (ra - rb)
            - ra * rb * (ra - rb) ** 2
        )

    def active_stiffness_leg_closed_form(self, f10: float) -> float:
        """Eq. 17: K_1a at q = 0 for leg internal force f10 (N), N m/rad."""
        return f10 / self._rest_length**3 * self._bracket()

    def active_stiffness_closed_form(self, f10: float) -> float:
        """Eq. 19: K_a = 2 K_1a at q = 0 with f_1 = f_2 = f10 (N), N m/rad."""
        return 2.0 * self.active_stiffness_leg_closed_form(f10)

    def active_stiffness_from_strain(self, c: float) -> float:
        """Eq. 22: K_a at q = 0 in terms of the preload strain c = f10/(k'|l_10|) (eq. 21), N m/rad."""
        return 2.0 * self.leg_stiffness * c / self._rest_length**2 * self._bracket()

    def preload_strain(self, f10: float) -> float:
        """Eq. 21 inverted: c = f10/(k' |l_10|), dimensionless."""
        return f10 / (self.leg_stiffness * self._rest_length)

    def passive_stiffness_leg_closed_form(self) -> float:
        """Eq. 24: K_1p at q = 0, N m/rad."""
        ra, rb, l0, lc = self.r_a, self.r_b, self.l_0, self.L_c
        return self.leg_stiffness * ((l0 - lc) * ra + rb * lc) ** 2 / self._rest_length**2

    def passive_stiffness_closed_form(self) -> float:
        """Eq. 26: K_p = 2 K_1p at q = 0, N m/rad."""
        return 2.0 * self.passive_stiffness_leg_closed_form()

    def total_stiffness_closed_form(self, f10: float) -> float:
        """Eq. 27: K = K_a + K_p at q = 0 with f_1 = f_2 = f10 (N), N m/rad."""
        return self.active_stiffness_closed_form(f10) + self.passive_stiffness_closed_form()

    def stiffness_ratio_closed_form(self, c: float) -> float:
        """Eq. 28: K_a/K_p at q = 0 for L_c at the eq.-20 optimum and preload strain c.

        Uses only r_a, r_b, l_0 (the module's own L_c is ignored: eq. 28 assumes eq. 20).
        """
        ra, rb, l0 = self.r_a, self.r_b, self.l_0
        num = c * (
            l0**4 + ra**4 + 6 * ra**2 * rb**2 + rb**4 + 2 * l0**2 * rb**2 + 2 * l0**2 * ra**2
            - 4 * l0**2 * ra * rb - 4 * ra**3 * rb - 4 * ra * rb**3
        )
        den = (l0 * (ra + rb) + (rb + ra) * (ra - rb) ** 2 / l0) ** 2
        return num / den


def optimal_center_height(r_a: ArrayLike, r_b: ArrayLike, l_0: ArrayLike) -> NDArray[np.float64]:
    """Paper eq. 20: L_c = (r_b - r_a)(r_b + r_a)/(2 l_0) + l_0/2 maximising K_a at q = 0, m.

    K_a (eq. 19) is a concave quadratic in L_c, and this is its vertex. It can fall outside
    [0, l_0] for extreme r_a, r_b; callers building a module should clip or reject it.
    """
    r_a, r_b, l_0 = (np.asarray(v, dtype=float) for v in (r_a, r_b, l_0))
    return (r_b - r_a) * (r_b + r_a) / (2.0 * l_0) + l_0 / 2.0


def paper_check_module() -> ModuleGeometry:
    """The check module of docs/model.md ("One module"): r_a = r_b = 50 mm, l_0 = 288 mm, L_c = 144 mm, k' = 4.1 N/mm."""
    return ModuleGeometry.from_mm(50.0, 50.0, 288.0, 144.0, 4.1)


@dataclass(frozen=True)
class ModuleStack:
    """N module geometries stacked as arrays, for evaluating a whole chain at once.

    Attributes (each shape (N,), SI): r_a, r_b, l_0, L_c, leg_stiffness, rest_leg_length,
    angle_limit.
    """

    modules: tuple[ModuleGeometry, ...]
    r_a: NDArray[np.float64] = field(init=False, repr=False)
    r_b: NDArray[np.float64] = field(init=False, repr=False)
    l_0: NDArray[np.float64] = field(init=False, repr=False)
    L_c: NDArray[np.float64] = field(init=False, repr=False)
    leg_stiffness: NDArray[np.float64] = field(init=False, repr=False)
    rest_leg_length: NDArray[np.float64] = field(init=False, repr=False)
    angle_limit: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        mods = tuple(self.modules)
        if not mods or not all(isinstance(m, ModuleGeometry) for m in mods):
            raise GeometryError("ModuleStack needs at least one ModuleGeometry")
        object.__setattr__(self, "modules", mods)
        for name in ("r_a", "r_b", "l_0", "L_c", "leg_stiffness"):
            arr = np.array([getattr(m, name) for m in mods])
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name, values in (
            ("rest_leg_length", [m.rest_leg_length for m in mods]),
            ("angle_limit", [m.angle_limit for m in mods]),
        ):
            arr = np.array(values)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        # constants of torque_and_leg_force, (N, 2) per leg: with r = R(q) a and the lower joint b,
        # b . r = c P - s Q, (b x r)_z = s P + c Q, |l|^2 = |a|^2 + |b|^2 - 2 b . r
        ax, ay = _SIDES * self.r_a[:, None], self.L_c[:, None] * np.ones(2)
        bx, by = _SIDES * self.r_b[:, None], (self.L_c - self.l_0)[:, None] * np.ones(2)
        k = self.leg_stiffness[:, None] * np.ones(2)
        object.__setattr__(self, "_lean", (
            bx * ax + by * ay, bx * ay - by * ax, ax * ax + ay * ay + bx * bx + by * by,
            k, k * self.rest_leg_length[:, None],
        ))

    def __len__(self) -> int:
        return len(self.modules)

    def torque_and_stiffness(
        self, q: NDArray[np.float64], f: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Exact torques and stiffness of all modules at once.

        Args:
            q: (..., N) module angles, rad.
            f: (..., N, 2) commanded leg internal forces, N.

        Returns:
            tau (..., N) N m; K_a (..., N) and K_p (..., N) N m/rad; leg forces F (..., N, 2) N.
        """
        return module_torque_and_stiffness(
            q, f, self.r_a, self.r_b, self.l_0, self.L_c,
            self.leg_stiffness, self.rest_leg_length[:, None],
        )

    def torque_and_leg_force(
        self, q: NDArray[np.float64], f: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lean path of :meth:`torque_and_stiffness` for a simulator's inner loop.

        The same formulas (tau = sum_i F_i n_i/|l_i|, F_i = f_i - k'(|l_i| - |l_i0|)) without the
        stiffness and the intermediate arrays; |l_i| and n_i from per-leg constants (law of
        cosines), so a call is a dozen numpy operations (same values to ~1e-15 relative).
        q: (N,) rad; f: (N, 2) N. Returns tau (N,) N m and leg forces F (N, 2) N.
        """
        p, q_coef, radius2, k, k_rest = self._lean  # see __post_init__
        c, s = np.cos(q)[:, None], np.sin(q)[:, None]
        length = np.sqrt(radius2 - 2.0 * (c * p - s * q_coef))
        force = f + k_rest - k * length
        tau = np.sum(force * (s * p + c * q_coef) / length, axis=-1)
        return tau, force

    def spring_energy(self, q: NDArray[np.float64], f: NDArray[np.float64]) -> NDArray[np.float64]:
        """Total leg potential (J) summed over modules, for constant forces f (..., N, 2)."""
        kin = leg_kinematics(q, self.r_a, self.r_b, self.l_0, self.L_c)
        stretch = kin.length - self.rest_leg_length[:, None]
        k = self.leg_stiffness[:, None]
        return np.sum(0.5 * k * stretch**2 - f * stretch, axis=(-1, -2))


# ---------------------------------------------------------------------- array kernels
def _stack_forces(f1: ArrayLike, f2: ArrayLike | None) -> NDArray[np.float64]:
    f1 = np.asarray(f1, dtype=float)
    f2 = f1 if f2 is None else np.asarray(f2, dtype=float)
    f1, f2 = np.broadcast_arrays(f1, f2)
    return np.stack([f1, f2], axis=-1)


def _moment_coefficients(r_a, r_b, l_0, L_c):
    """n_2(q) = (b_2 x r_2)_z = A sin q + B cos q; returns (A, B) in m^2."""
    h = l_0 - L_c
    return r_a * r_b - h * L_c, r_b * L_c + h * r_a


def leg_kinematics(q, r_a, r_b, l_0, L_c) -> LegKinematics:
    """Kernel of :meth:`ModuleGeometry.legs`; geometry arrays broadcast against q's last axis.

    With r' = z x r, |l|' = m, n = (b x r)_z, n' = (b x r')_z:
    m = n/|l| and m' = n'/|l| - n^2/|l|^3.
    """
    q = np.asarray(q, dtype=float)
    r_a, r_b, l_0, L_c = (np.asarray(v, dtype=float) for v in (r_a, r_b, l_0, L_c))
    c, s = np.cos(q)[..., None], np.sin(q)[..., None]
    ax = _SIDES * r_a[..., None]  # (.., 2) body-frame x of the upper joints
    ay = L_c[..., None]
    rx = c * ax - s * ay
    ry = s * ax + c * ay
    bx = _SIDES * r_b[..., None]
    by = -(l_0 - L_c)[..., None] * np.ones(2)
    lx, ly = rx - bx, ry - by
    length = np.hypot(lx, ly)
    n = bx * ry - by * rx
    n_rate = bx * rx + by * ry  # (b x (z x r))_z = b . r
    moment_arm = n / length
    moment_arm_rate = n_rate / length - n**2 / length**3
    upper = np.stack([rx, ry], axis=-1)
    lower = np.stack([np.broadcast_to(bx, by.shape), by], axis=-1)
    vector = np.stack([lx, ly], axis=-1)
    unit = vector / length[..., None]
    return LegKinematics(upper, lower, vector, length, unit, moment_arm, moment_arm_rate)


def leg_force(length, rest_length, leg_stiffness, f) -> NDArray[np.float64]:
    """F_i = f_i - k'(|l_i| - |l_i0|), N (compression positive)."""
    return f - leg_stiffness * (length - rest_length)


def module_torque_and_stiffness(q, f, r_a, r_b, l_0, L_c, leg_stiffness, rest_length):
    """tau (N m), K_a, K_p (N m/rad) and leg forces F (N) for angles q and forces f (..., 2).

    ``leg_stiffness`` broadcasts against q (scalar or (N,)); ``rest_length`` against the leg
    axis (scalar or (N, 1)).
    """
    kin = leg_kinematics(q, r_a, r_b, l_0, L_c)
    force = leg_force(kin.length, rest_length, np.asarray(leg_stiffness)[..., None], f)
    tau = np.sum(force * kin.moment_arm, axis=-1)
    k_a = -np.sum(force * kin.moment_arm_rate, axis=-1)
    k_p = leg_stiffness * np.sum(kin.moment_arm**2, axis=-1)
    return tau, k_a, k_p, force

"""One checker for scalar inputs of specs, so every spec words its errors the same way."""

from __future__ import annotations

import math

__all__ = ["checked_number"]


def checked_number(label: str, value: object, *, error: type[ValueError] = ValueError,
                   minimum: float | None = None, strict: bool = False, allow_inf: bool = False) -> float:
    """``value`` as a float, or ``error`` naming ``label``, what was wrong and what is allowed.

    Args:
        label: what the value is, e.g. ``"FishSpec.neck_gap"``.
        value: the input; bools are rejected (``True`` is not a length).
        error: the ValueError subclass to raise.
        minimum: lower bound, or None.
        strict: the bound is exclusive (> minimum) rather than inclusive (>= minimum).
        allow_inf: accept +-inf (NaN never).
    """
    if isinstance(value, bool):
        raise error(f"{label} must be a number, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise error(f"{label} must be a number, got {value!r}") from None
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise error(f"{label} must be finite, got {x}")
    if minimum is not None and (x < minimum or (strict and x == minimum)):
        raise error(f"{label} must be {'>' if strict else '>='} {minimum:g}, got {x}")
    return x

"""The simulator's error type."""

from __future__ import annotations

__all__ = ["SimulationError"]


class SimulationError(RuntimeError):
    """A run that diverged or left the model's valid range.

    Attributes:
        time: simulated time at which it was detected, s.
        module: module number (1-based, 1 nearest the head), or None when the quantity does not
            belong to a module (base pose, drive joint).
        quantity: what went wrong, e.g. ``"angle"``, ``"leg 2 force"``, ``"state (non-finite)"``.
        value: the offending value.
    """

    def __init__(self, time: float, module: int | None, quantity: str, value: float, detail: str = "") -> None:
        self.time = float(time)
        self.module = module
        self.quantity = quantity
        self.value = float(value)
        where = f"module {module}" if module is not None else "the fish"
        msg = f"simulation stopped at t = {self.time:.6g} s: {where} {quantity} = {self.value:.6g}"
        super().__init__(msg + (f" ({detail})" if detail else ""))

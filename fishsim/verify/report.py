"""One check's result and the Markdown report of a verification run."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from fishsim.atomic import write_bytes

__all__ = ["CheckResult", "Status", "write_report", "write_atomic"]

Status = Literal["pass", "fail", "skip"]


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one independent check.

    Attributes:
        name: short title.
        reference: what the model is compared with (the independent side and its source).
        quantity: what is measured, with its unit or "relative".
        error: the measured error (NaN when skipped).
        tolerance: the largest error that passes.
        status: "pass" (error <= tolerance), "fail", or "skip" (the check could not run, e.g. an
            optional dependency is missing: never counted as a pass).
        detail: one line of context (numbers behind the error, or why it was skipped).
        figure: file name of the check's figure inside the report folder, or None.
        seconds: wall time of the check, s.
    """

    name: str
    reference: str
    quantity: str
    error: float
    tolerance: float
    status: Status
    detail: str = ""
    figure: str | None = None
    seconds: float = 0.0

    @classmethod
    def judged(cls, name: str, reference: str, quantity: str, error: float, tolerance: float,
               detail: str = "", figure: str | None = None) -> CheckResult:
        """A result whose status is decided by ``error <= tolerance`` (a NaN error fails)."""
        ok = math.isfinite(error) and error <= tolerance
        return cls(name, reference, quantity, float(error), float(tolerance), "pass" if ok else "fail", detail, figure)

    @classmethod
    def skipped(cls, name: str, reference: str, quantity: str, tolerance: float, why: str) -> CheckResult:
        """A check that could not run; ``why`` says what is missing and how to get it."""
        return cls(name, reference, quantity, math.nan, float(tolerance), "skip", why)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, renamed into place
    (:func:`fishsim.atomic.write_bytes`, how every fishsim output is written)."""
    write_bytes(path, data)


def _number(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.3g}"


def write_report(results: list[CheckResult], out: Path, *, quick: bool, title: str = "fishsim verify") -> Path:
    """Write ``out/report.md`` (a summary table, then one section per check with its figure).

    Returns:
        The report's path.
    """
    counts = {s: sum(1 for r in results if r.status == s) for s in ("pass", "fail", "skip")}
    lines = [f"# {title}{' (quick)' if quick else ''}", "",
             f"{counts['pass']} passed, {counts['fail']} failed, {counts['skip']} skipped "
             f"({sum(r.seconds for r in results):.1f} s). A skipped check did not run and is not a pass.", "",
             "| check | reference | measured error | tolerance | result |", "|---|---|---|---|---|"]
    for r in results:
        cells = [r.name, r.reference, f"{_number(r.error)} ({r.quantity})", _number(r.tolerance),
                 f"**{r.status.upper()}**"]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    for r in results:
        lines += ["", f"## {r.name}: {r.status.upper()}", "", f"- reference: {r.reference}",
                  f"- measured: {r.quantity} error {_number(r.error)}, tolerance {_number(r.tolerance)}"]
        if r.detail:
            lines.append(f"- {r.detail}")
        lines.append(f"- time: {r.seconds:.2f} s")
        if r.figure:
            lines += ["", f"![{r.name}]({r.figure})"]
    path = out / "report.md"
    write_atomic(path, ("\n".join(lines) + "\n").encode("utf-8"))
    return path

"""Recording files: the check made on a ``.rrd`` path before any run starts, and the
temporary file a recording is written to until it is complete (:mod:`fishsim.atomic`)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["OutputPathError", "check_output_path"]


class OutputPathError(ValueError):
    """An output path for a recording that cannot be written; the message says why."""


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

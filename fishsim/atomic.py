"""Atomic output files: every file fishsim writes goes to a temporary file in the same folder
and is renamed into place (``os.replace``) only once it is complete.

So a command that fails, is interrupted or runs out of disk leaves an existing file exactly
as it was, and a reader never sees half a file. The temporary name is hidden
(``.NAME.XXXXXXXX.SUFFIX``, same suffix so writers that infer the format from it still work,
and no ``*.json``-style glob of the folder picks it up) and is removed when the write fails.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_path", "atomic_open", "write_text", "write_bytes", "temporary_sibling", "commit", "discard",
           "naming"]


def naming(exc: OSError, path: str | os.PathLike[str]) -> OSError:
    """``exc`` itself when it names a file, else the same error naming ``path`` (a write that
    fills the disk raises ENOSPC without a file name; the user needs to know which file)."""
    if exc.filename is not None:
        return exc
    named = type(exc)(exc.errno, exc.strerror or str(exc), str(path))
    named.__cause__ = exc
    return named


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary_sibling(path: str | os.PathLike[str]) -> Path:
    """Create an empty hidden temporary file beside ``path`` and return its path.

    Its permissions are those the final file will have: an existing target's mode, else the
    usual 0o666 less the umask (``mkstemp``'s 0o600 would otherwise survive the rename).

    Raises:
        OSError: the folder does not exist or cannot be written (``filename`` is the folder).
    """
    target = Path(path)
    folder = target.parent
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix or ".tmp", dir=folder)
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, str(folder)) from None
    os.close(fd)
    try:
        mode = target.stat().st_mode & 0o7777 if target.exists() else 0o666 & ~_umask()
        os.chmod(name, mode)
    except OSError:
        pass  # the permissions are cosmetic; the data is what matters
    return Path(name)


def commit(tmp: str | os.PathLike[str], path: str | os.PathLike[str]) -> Path:
    """Rename a finished temporary file onto ``path`` (atomic on one file system)."""
    os.replace(tmp, path)
    return Path(path)


def discard(tmp: str | os.PathLike[str]) -> None:
    """Remove a temporary file that will not be committed (missing is fine)."""
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path to write instead of ``path``; renamed onto ``path`` when the block ends
    without an exception, removed when it raises (``path`` is then untouched).

    Example::

        with atomic_path(out / "speed.png") as tmp:
            fig.savefig(tmp)
    """
    tmp = temporary_sibling(path)
    try:
        yield tmp
    except OSError as exc:
        discard(tmp)
        raise naming(exc, path) from None
    except BaseException:
        discard(tmp)
        raise
    try:
        commit(tmp, path)
    except OSError as exc:
        discard(tmp)
        raise naming(exc, path) from None
    except BaseException:
        discard(tmp)
        raise


@contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """``open(path, mode, **kwargs)`` on a temporary sibling, renamed onto ``path`` once closed
    (mode "w" or "wb"; the data is flushed to disk before the rename)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", encoding=encoding) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)

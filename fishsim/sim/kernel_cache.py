"""Where numba caches fishsim's compiled kernels: one user-level folder per build of the engine.

numba's default cache lives beside the sources (``__pycache__``), so every checkout compiled
the engine again, and a cached caller could keep an edited callee's old machine code (numba
checks a function against its own file only). fishsim's kernels (the files of
:mod:`fishsim.sim.compiled` and :mod:`fishsim.sim.kernels`) are cached instead in

    <root>/kernels-<key>/

where ``<key>`` digests fishsim's version, numba's and llvmlite's versions and the bytes of
every compiled source: a checkout with the same sources reuses the machine code, an edited
source or another numba gets a folder of its own (never stale code). ``<root>`` is, first
found: ``$FISHSIM_CACHE_DIR``; ``$NUMBA_CACHE_DIR/fishsim``; the user's cache folder
(``~/.cache/fishsim`` on Linux, numba's ``appdirs.user_cache_dir``). Where the folder cannot be
written, numba's own locations apply (and :mod:`fishsim.sim.compiled` drops stale in-tree
caches itself).

This plugs a locator into numba's cache (``numba.core.caching.CacheImpl._locator_classes``,
private API): where that API is missing, numba's default applies, as before.
"""

from __future__ import annotations

import hashlib
import os
import sys
from functools import lru_cache
from pathlib import Path

__all__ = ["compiled_sources", "install_cache_locator", "kernel_cache_dir", "kernel_cache_root"]

_SIM = Path(__file__).resolve().parent


def compiled_sources() -> list[Path]:
    """The source files whose functions numba compiles (sorted)."""
    return sorted((_SIM / "compiled").glob("*.py")) + [_SIM / "kernels.py"]


@lru_cache(maxsize=1)
def _key() -> str:
    import llvmlite
    import numba

    try:
        from importlib.metadata import version

        ours = version("fishsim")
    except Exception:  # not installed as a distribution (a bare source tree)
        ours = "source"
    digest = hashlib.sha256()
    for part in (ours, numba.__version__, llvmlite.__version__, sys.implementation.cache_tag):
        digest.update(part.encode() + b"\0")
    for path in compiled_sources():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:20]


def kernel_cache_root() -> Path:
    """The folder that holds every build's kernels: ``$FISHSIM_CACHE_DIR``, else
    ``$NUMBA_CACHE_DIR/fishsim``, else the user's cache folder (the module docstring)."""
    if os.environ.get("FISHSIM_CACHE_DIR"):
        return Path(os.environ["FISHSIM_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "fishsim"
    try:
        from numba.misc.appdirs import user_cache_dir

        return Path(user_cache_dir("fishsim"))
    except Exception:  # pragma: no cover - numba without its appdirs copy
        return Path.home() / ".cache" / "fishsim"


def kernel_cache_dir() -> Path:
    """The folder numba caches this build's kernels in (see the module docstring); read at
    import of :mod:`fishsim.sim.compiled`, so set the environment variables before that."""
    return kernel_cache_root() / f"kernels-{_key()}"


def _is_kernel_source(py_file: str) -> bool:
    try:
        path = Path(py_file).resolve()
    except OSError:
        return False
    return path.parent == _SIM / "compiled" or path == _SIM / "kernels.py"


_INSTALLED = False


def install_cache_locator() -> bool:
    """Make numba cache fishsim's kernels in :func:`kernel_cache_dir` (idempotent; done on import
    of :mod:`fishsim.sim.compiled`, before any kernel is decorated). Returns whether the locator
    is in place (False: numba's cache API differs; its default locations apply)."""
    global _INSTALLED
    if _INSTALLED:
        return True
    try:
        from numba.core import caching

        base = (caching._SourceFileBackedLocatorMixin, caching._CacheLocator)
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in numba 0.6x
        locators = impl._locator_classes
    except (ImportError, AttributeError):
        return False

    class FishsimKernelLocator(*base):
        """numba cache locator for fishsim's kernel sources: :func:`kernel_cache_dir`."""

        def __init__(self, py_func, py_file) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(kernel_cache_dir() / Path(py_file).parent.name)

        def get_cache_path(self) -> str:
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _is_kernel_source(py_file):
                return None
            return super().from_function(py_func, py_file)  # None where the folder is not writable

    locators.insert(0, FishsimKernelLocator)
    _INSTALLED = True
    return True

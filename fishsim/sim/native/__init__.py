"""fishsim's C engine: the batch loop of :class:`fishsim.sim.batch.BatchSimulator`, and the single
fish's derivative and fused RK4 step (:class:`fishsim.sim.kernels.FishKernel`), in C.

The numba engine (:mod:`fishsim.sim.compiled`) takes 30-60 s to compile on a fresh machine with
2 cores, most of it numba's typing and lowering of about 40 functions. This package holds the
same code in C, one file per pipeline stage beside the numba module it mirrors (``drive.c`` for
``compiled/drive.py``, ..., ``batch.c`` for ``compiled/batch.py``, ``kernels.c`` for
``sim/kernels.py``; ``engine.c`` includes them as one translation unit and exports the entry
points). Every file does the same arithmetic in
the same order as its numba twin, with no fused multiply-adds, so that the two engines agree bit
for bit (``tests/test_native_engine.py``). The C compiler builds it in about a second on first
use, into the user-level kernel cache (:mod:`fishsim.sim.kernel_cache`):

    <root>/native-<key>/libfishsim_engine.so

where ``<key>`` digests the sources, the compiler and its flags, so that an edited source or
another compiler gets a library of its own. The library is written to a temporary name and
renamed into place only after the compiler succeeded and the library loaded and reported this
interface's version (:data:`ABI_VERSION`).

Which engine a :class:`~fishsim.sim.batch.BatchSimulator` uses (:func:`engine_choice`): its
``engine`` argument, else ``$FISHSIM_ENGINE`` (``auto``, ``native`` or ``numba``); ``auto``
takes the C engine where a C compiler is found (``$CC``, Python's own ``CC``, ``cc``, ``gcc``,
``clang``) and numba otherwise; where a compiler is found but fails, "auto" says so once and runs
on numba (an explicit ``native`` raises :class:`NativeEngineError` instead). A single :class:`~fishsim.sim.dynamics.FishDynamics` with the
compiled backend (``backend="numba"``, the default) follows ``$FISHSIM_ENGINE`` the same way for
its derivative and fused RK4 step (``FishKernel.engine``); ``FishKernel.terms`` (diagnostics)
stays numba's.

Threads: the C functions release the GIL (ctypes), so :meth:`NativeLoop.advance_batch` splits the fish of
a batch into contiguous blocks, one per thread; each fish works only on its own rows, so the
results do not depend on the number of threads (bitwise).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import threading
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

__all__ = ["ABI_VERSION", "ENGINES", "NativeEngineError", "NativeLoop", "build", "compiler", "engine_choice",
           "fall_back", "is_built", "library_path", "load", "requested", "sources"]

ABI_VERSION = 3
"""The interface version ``engine.c`` reports (``fs_abi_version``); a library reporting another is refused."""

ENGINES = ("auto", "native", "numba")
"""The values of ``BatchSimulator(engine=...)`` and ``$FISHSIM_ENGINE``."""

FLAGS = ("-O2", "-ffp-contract=off", "-fno-math-errno", "-fPIC", "-shared", "-fvisibility=hidden")
"""Compiler flags: no fused multiply-adds (``-ffp-contract=off``), so that every product and sum
rounds as numba's does; ``-fno-math-errno`` only lets ``sqrt`` be one instruction (the same
result). No ``-march``: the library is the same on every x86-64 or ARM machine."""

BUILD_TIMEOUT_S = 120.0
"""The most the compiler may take before the build is abandoned (it takes about a second)."""

_HERE = Path(__file__).resolve().parent
_LIBRARY = "libfishsim_engine.so"


class NativeEngineError(RuntimeError):
    """The C engine cannot be used here: no C compiler, a failed build, or a library that does not load."""


def sources() -> list[Path]:
    """The engine's C sources (sorted): the stage files, ``engine.c`` and ``common.h``."""
    return sorted(_HERE.glob("*.c")) + sorted(_HERE.glob("*.h"))


@lru_cache(maxsize=1)
def compiler() -> tuple[str, ...] | None:
    """The C compiler command (split into words), first found: ``$CC``, Python's build ``CC``,
    ``cc``, ``gcc``, ``clang``; None where there is none."""
    candidates = [os.environ.get("CC", ""), sysconfig.get_config_var("CC") or "", "cc", "gcc", "clang"]
    for candidate in candidates:
        words = shlex.split(candidate)
        if words and shutil.which(words[0]):
            return (shutil.which(words[0]), *words[1:])
    return None


@lru_cache(maxsize=1)
def _key() -> str:
    cc = compiler()
    digest = hashlib.sha256()
    for part in (str(ABI_VERSION), " ".join(FLAGS), " ".join(cc or ()), sys.platform, os.uname().machine):
        digest.update(part.encode() + b"\0")
    for path in sources():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:20]


def library_path() -> Path:
    """Where this build of the engine lives (see the module docstring)."""
    from fishsim.sim.kernel_cache import kernel_cache_root

    return kernel_cache_root() / f"native-{_key()}" / _LIBRARY


def is_built() -> bool:
    """Whether this build's library is already in the cache (the next :func:`load` takes milliseconds)."""
    return library_path().is_file()


_LOCK = threading.Lock()
_LIB: ctypes.CDLL | None = None


def build() -> Path:
    """Compile the engine into :func:`library_path` (atomically: a temporary file renamed into
    place after the compiler succeeded and the library loaded). Returns the path.

    Raises:
        NativeEngineError: no C compiler, a compiler error (its first lines quoted), a compiler
            that ran past :data:`BUILD_TIMEOUT_S`, or a library that does not load.
    """
    cc = compiler()
    if cc is None:
        raise NativeEngineError("no C compiler found (tried $CC, Python's CC, cc, gcc, clang): install one, or "
                                "set FISHSIM_ENGINE=numba to use the numba engine")
    target = library_path()
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{_LIBRARY}.{os.getpid()}.{threading.get_ident()}.tmp")
    command = [*cc, *FLAGS, "-o", str(temporary), str(_HERE / "engine.c"), "-lm"]
    try:
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise NativeEngineError(f"the C compiler ({cc[0]}) ran past {BUILD_TIMEOUT_S:.0f} s building the "
                                    f"engine; set FISHSIM_ENGINE=numba to use the numba engine") from None
        except OSError as exc:
            raise NativeEngineError(f"the C compiler ({cc[0]}) could not be started: {exc}") from None
        if done.returncode != 0:
            first = "\n".join((done.stderr or done.stdout).strip().splitlines()[:8])
            raise NativeEngineError(f"the C compiler ({cc[0]}) failed to build the engine (exit {done.returncode}):"
                                    f"\n{first}")
        _open(temporary)  # loads and reports the right version, or raises
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)
    return target


def _open(path: Path) -> ctypes.CDLL:
    try:
        lib = ctypes.CDLL(str(path))
        version = lib.fs_abi_version
    except (OSError, AttributeError) as exc:
        raise NativeEngineError(f"the engine library {path} does not load: {exc}") from None
    version.restype = ctypes.c_int64
    if version() != ABI_VERSION:
        raise NativeEngineError(f"the engine library {path} reports interface {version()}, not {ABI_VERSION}")
    i64, f64, ptr = ctypes.c_int64, ctypes.c_double, ctypes.c_void_p
    lib.fs_advance_batch.argtypes = [i64, i64, i64, f64, ptr, i64, i64] + [ptr] * 25 + [ptr]
    lib.fs_advance_batch.restype = None
    lib.fs_start.argtypes = [i64, ptr, ptr, ptr, ptr, ptr, ptr, ptr, i64, ptr, ptr, i64, i64, i64, ptr, ptr, i64,
                             ptr, ptr, ptr]
    lib.fs_start.restype = i64
    lib.fs_check_state.argtypes = [f64, ptr, i64, ptr, ptr, i64, ptr, ptr]
    lib.fs_check_state.restype = i64
    lib.fs_physics_table.argtypes = [ptr]
    lib.fs_physics_table.restype = i64
    lib.fs_rk4_table.argtypes = [ptr, f64, i64, i64]
    lib.fs_rk4_table.restype = i64
    return lib


def load() -> ctypes.CDLL:
    """The engine library of this build, built first if the cache lacks it (:func:`build`).

    Raises:
        NativeEngineError: as :func:`build`.
    """
    global _LIB
    if _LIB is not None:
        return _LIB
    with _LOCK:
        if _LIB is None:
            try:
                path = library_path()
                if not path.is_file():
                    path = _announced_build()
                try:
                    _LIB = _open(path)
                except NativeEngineError:  # a damaged cache file: build it again
                    _LIB = _open(build())
            except NativeEngineError as exc:
                global _BUILD_FAILED
                _BUILD_FAILED = str(exc)  # "auto" takes numba from now on in this process
                raise
    return _LIB


_BUILD_FAILED: str | None = None
_FALLBACK_SAID = False


def requested(engine: str | None = None) -> str:
    """What was asked for: ``engine``, else ``$FISHSIM_ENGINE``, else "auto" (not resolved)."""
    return engine if engine is not None else os.environ.get("FISHSIM_ENGINE", "auto")


def fall_back(exc: NativeEngineError) -> None:
    """Say once per process that "auto" runs on numba because the C engine did not build (a C
    compiler was found but failed), with the reason; :func:`engine_choice` then gives numba."""
    global _FALLBACK_SAID, _BUILD_FAILED
    _BUILD_FAILED = _BUILD_FAILED or str(exc)
    if not _FALLBACK_SAID:
        _FALLBACK_SAID = True
        from fishsim.sim import warmup

        warmup.LOG.warning("the C engine could not be built, so fishsim runs on its numba engine, which compiles "
                           "once if it is not cached (30-60 s on 2 cores; FISHSIM_ENGINE=numba chooses it and "
                           "silences this): %s", " ".join(str(exc).split()))


def _announced_build() -> Path:
    """:func:`build`, said once on the ``fishsim.compile`` logger (as numba's compiles are) unless a
    caller says it itself (:func:`fishsim.sim.warmup.quiet_compile_notice`)."""
    import time

    from fishsim.sim import warmup

    say = not warmup.compile_notice_quiet()
    if say:
        warmup.LOG.warning(warmup.compile_message(("batch",), "native"))
    started = time.perf_counter()
    path = build()
    if say:
        warmup.LOG.warning("compiled in %.1f s", time.perf_counter() - started)
    return path


def engine_choice(engine: str | None = None) -> Literal["native", "numba"]:
    """The engine a batch uses: ``engine`` if given, else ``$FISHSIM_ENGINE`` (default ``auto``);
    ``auto`` is ``native`` where a C compiler is found or the library is built, unless its build
    failed in this process (:func:`fall_back`), else ``numba``.

    Raises:
        ValueError: a value other than :data:`ENGINES`.
    """
    chosen = requested(engine)
    if chosen not in ENGINES:
        source = "engine" if engine is not None else "FISHSIM_ENGINE"
        raise ValueError(f"{source} must be one of {', '.join(ENGINES)}, got {chosen!r}")
    if chosen == "auto":
        if _LIB is not None:
            return "native"
        return "native" if _BUILD_FAILED is None and (compiler() is not None or is_built()) else "numba"
    return chosen  # type: ignore[return-value]


# ---------------------------------------------------------------- entry points (numba's signatures)
def _forget_after_fork() -> None:
    """In a forked child (a sweep's pool worker) the parent's threads do not exist: start afresh
    (the library itself stays mapped and loaded)."""
    global _POOL, _LOCK
    _POOL = None
    _LOCK = threading.Lock()


_POOL: ThreadPoolExecutor | None = None
os.register_at_fork(after_in_child=_forget_after_fork)


def _pool(workers: int) -> ThreadPoolExecutor:
    global _POOL
    with _LOCK:
        if _POOL is None or _POOL._max_workers < workers:
            _POOL = ThreadPoolExecutor(max_workers=max(workers, os.cpu_count() or 1),
                                       thread_name_prefix="fishsim-engine")
        return _POOL


class NativeLoop:
    """The C engine's entry points for one :class:`~fishsim.sim.batch.BatchSimulator`, under the
    names and with the arguments of the numba functions they mirror
    (``fishsim.sim.compiled.batch.advance_batch_serial`` etc.).

    The addresses of the batch's arrays are cached while the same array objects come back (an
    address costs about a microsecond to read; an env calls once per control period), so every
    array must stay C-contiguous and alive while it is in use, as the batch's own arrays are.

    The library is loaded (built if need be) on the first call, not here: the caller announces
    a build first (:func:`fishsim.sim.warmup.ensure_compiled`).

    Raises (on the first call):
        NativeEngineError: as :func:`load`.
    """

    _N_ARRAYS = 26  # advance_batch's array arguments: end_step, then active .. scratch

    def __init__(self) -> None:
        self._arrays: list[np.ndarray | None] = [None] * self._N_ARRAYS
        self._addresses = [0] * self._N_ARRAYS
        self._dims = np.zeros(5, dtype=np.int64)
        self._dims_address = self._dims.ctypes.data

    def _pointers(self, arrays: tuple[np.ndarray, ...]) -> list[int]:
        cached, addresses = self._arrays, self._addresses
        for i, a in enumerate(arrays):
            if a is not cached[i]:
                if not (isinstance(a, np.ndarray) and a.flags.c_contiguous):
                    raise ValueError(f"the C engine needs C-contiguous numpy arrays (argument {i} is not)")
                cached[i] = a
                addresses[i] = a.ctypes.data
        return addresses

    def _call(self, args: tuple) -> tuple[list[int], int]:
        """The arrays' addresses and the batch size, with the dims (nb, P, Q, R, W) set."""
        active, x, buf, profile, knot_t, records = args[5], args[6], args[10], args[16], args[19], args[27]
        if active.dtype != np.bool_ or x.dtype != np.float64 or records.dtype != np.float64:
            raise TypeError("the C engine needs the batch's own arrays (bool active, float64 states and records)")
        pointers = self._pointers(args[2:3] + args[5:])  # end_step, then active .. scratch
        dims = self._dims
        dims[0], dims[1], dims[2] = buf.shape[1], profile.shape[2], knot_t.shape[1]
        dims[3], dims[4] = records.shape[1], records.shape[2]
        return pointers, x.shape[0]

    def _run(self, k_begin: int, k_end: int, args: tuple, pointers: list[int]) -> None:
        load().fs_advance_batch(k_begin, k_end, int(args[0]), float(args[1]), pointers[0], int(bool(args[3])),
                                   int(args[4]), *pointers[1:], self._dims_address)

    def advance_batch_serial(self, *args) -> None:
        """Every active fish in turn on the calling thread."""
        pointers, K = self._call(args)
        self._run(0, K, args, pointers)

    def advance_batch(self, *args, threads: int | None = None) -> None:
        """The fish in contiguous blocks, one per thread (``threads``, default ``os.cpu_count()``);
        bitwise the same as the serial loop."""
        pointers, K = self._call(args)
        workers = max(1, min(K, threads or os.cpu_count() or 1))
        if workers == 1:
            self._run(0, K, args, pointers)
            return
        bounds = np.linspace(0, K, workers + 1).round().astype(int)
        futures = [_pool(workers).submit(self._run, int(a), int(b), args, pointers)
                   for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        for future in futures:
            future.result()

    def _start(self, settle: int, x, xdot_scratch, meta, ints, floats, buf, boff, dkind, drive_f, profile, n_prof,
               skind, knot_t, knot_f, n_knots, bank, scratch, bad) -> int:
        arrays = (x, xdot_scratch, meta, ints, floats, buf, boff, drive_f, profile, knot_t, knot_f, bank, scratch, bad)
        if not all(a.flags.c_contiguous for a in arrays):
            raise ValueError("the C engine needs C-contiguous numpy arrays")
        d = [a.ctypes.data for a in arrays]
        return int(load().fs_start(settle, d[0], d[1], d[2], d[3], d[4], d[5], d[6], int(dkind), d[7], d[8],
                                      profile.shape[1], int(n_prof), int(skind), d[9], d[10], int(n_knots), d[11],
                                      d[12], d[13]))

    def initial_state(self, *args) -> int:
        """The forces settled on the command at 0 (admitted by the drivers), then
        :meth:`apply_start`. Returns the refused-command code (0 if fine)."""
        return self._start(1, *args)

    def apply_start(self, *args) -> int:
        """What is prescribed at 0 and an abrupt exact drive's start impulse (``FishDynamics.apply_start``).
        Returns the refused-command code (0 if fine)."""
        return self._start(0, *args)

    def check_state(self, t, x, module_index, angle_limit, state_i, state_f) -> bool:
        """``Simulator.check_state``: False (and the status set) for a non-finite entry or a
        module outside its valid angle range."""
        arrays = (x, module_index, angle_limit, state_i, state_f)
        if not all(a.flags.c_contiguous for a in arrays):
            raise ValueError("the C engine needs C-contiguous numpy arrays")
        return bool(load().fs_check_state(float(t), x.ctypes.data, x.shape[0], module_index.ctypes.data,
                                             angle_limit.ctypes.data, module_index.shape[0], state_i.ctypes.data,
                                             state_f.ctypes.data))

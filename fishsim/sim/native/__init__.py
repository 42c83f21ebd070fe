"""fishsim's C engine: the batch loop of :class:`fishsim.sim.batch.BatchSimulator` in C.

The numba engine (:mod:`fishsim.sim.compiled`) takes 30-60 s to compile on a fresh machine with
2 cores, most of it numba's typing and lowering of about 40 functions. This package holds the
same loop in C, one file per pipeline stage beside the numba module it mirrors (``drive.c`` for
``compiled/drive.py``, ..., ``batch.c`` for ``compiled/batch.py``; ``engine.c`` includes them
as one translation unit and exports the entry points). Every file does the same arithmetic in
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
``clang``) and numba otherwise. The derivative and RK4 kernels of a single
:class:`~fishsim.sim.dynamics.FishDynamics` (``backend="numba"``) stay numba's.

Threads: the C functions release the GIL (ctypes), so :func:`advance_batch` splits the fish of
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

__all__ = ["ABI_VERSION", "ENGINES", "NativeEngineError", "advance_batch", "advance_batch_serial", "apply_start",
           "build", "check_state", "compiler", "engine_choice", "initial_state", "is_built", "library_path", "load"]

ABI_VERSION = 1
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
            path = library_path()
            if not path.is_file():
                path = build()
            try:
                _LIB = _open(path)
            except NativeEngineError:  # a damaged cache file: build it again
                _LIB = _open(build())
    return _LIB


def engine_choice(engine: str | None = None) -> Literal["native", "numba"]:
    """The engine a batch uses: ``engine`` if given, else ``$FISHSIM_ENGINE`` (default ``auto``);
    ``auto`` is ``native`` where a C compiler is found or the library is built, else ``numba``.

    Raises:
        ValueError: a value other than :data:`ENGINES`.
    """
    chosen = engine if engine is not None else os.environ.get("FISHSIM_ENGINE", "auto")
    if chosen not in ENGINES:
        source = "engine" if engine is not None else "FISHSIM_ENGINE"
        raise ValueError(f"{source} must be one of {', '.join(ENGINES)}, got {chosen!r}")
    if chosen == "auto":
        return "native" if (_LIB is not None or compiler() is not None or is_built()) else "numba"
    return chosen  # type: ignore[return-value]


# ---------------------------------------------------------------- entry points (numba's signatures)
def _data(array: np.ndarray) -> int:
    return array.ctypes.data


def _check(arrays: tuple[np.ndarray, ...]) -> None:
    for a in arrays:
        if not a.flags.c_contiguous:
            raise ValueError("the C engine needs C-contiguous arrays")


def _advance(k_begin, k_end, n_steps, dt, end_step, final_record, record_every, active, x, meta, ints, floats, buf,
             boff, module_index, angle_limit, dkind, drive_f, profile, n_prof, skind, knot_t, knot_f, n_knots, bank,
             state_i, state_f, first_loss, acc, records, work, scratch, dims) -> None:
    load().fs_advance_batch(
        k_begin, k_end, n_steps, dt, _data(end_step), int(final_record), record_every, _data(active), _data(x),
        _data(meta), _data(ints), _data(floats), _data(buf), _data(boff), _data(module_index), _data(angle_limit),
        _data(dkind), _data(drive_f), _data(profile), _data(n_prof), _data(skind), _data(knot_t), _data(knot_f),
        _data(n_knots), _data(bank), _data(state_i), _data(state_f), _data(first_loss), _data(acc), _data(records),
        _data(work), _data(scratch), _data(dims))


def _prepare(args: tuple) -> tuple:
    """Check the batch arrays (types, contiguity) and append the dims array (nb, P, Q, R, W)."""
    (n_steps, dt, end_step, final_record, record_every, active, x, meta, ints, floats, buf, boff, module_index,
     angle_limit, dkind, drive_f, profile, n_prof, skind, knot_t, knot_f, n_knots, bank, state_i, state_f,
     first_loss, acc, records, work, scratch) = args
    arrays = args[2:3] + args[5:]
    _check(arrays)
    if active.dtype != np.bool_ or records.dtype != np.float64 or x.dtype != np.float64:
        raise TypeError("the C engine needs the batch's own arrays (bool active, float64 states and records)")
    dims = np.array([buf.shape[1], profile.shape[2], knot_t.shape[1], records.shape[1], records.shape[2]],
                    dtype=np.int64)
    return (int(n_steps), float(dt), end_step, final_record, int(record_every), *args[5:], dims)


def advance_batch_serial(*args) -> None:
    """``fishsim.sim.compiled.batch.advance_batch_serial`` in C (the same arguments): every
    active fish in turn on the calling thread."""
    prepared = _prepare(args)
    _advance(0, args[6].shape[0], *prepared)


_POOL: ThreadPoolExecutor | None = None


def _forget_after_fork() -> None:
    """In a forked child (a sweep's pool worker) the parent's threads do not exist: start afresh
    (the library itself stays mapped and loaded)."""
    global _POOL, _LOCK
    _POOL = None
    _LOCK = threading.Lock()


os.register_at_fork(after_in_child=_forget_after_fork)


def advance_batch(*args, threads: int | None = None) -> None:
    """``fishsim.sim.compiled.batch.advance_batch`` in C: the fish in contiguous blocks, one per
    thread (``threads``, default ``os.cpu_count()``); bitwise the same as the serial loop."""
    global _POOL
    prepared = _prepare(args)
    K = args[6].shape[0]
    workers = max(1, min(K, threads or os.cpu_count() or 1))
    if workers == 1:
        _advance(0, K, *prepared)
        return
    with _LOCK:
        if _POOL is None or _POOL._max_workers < workers:
            _POOL = ThreadPoolExecutor(max_workers=max(workers, os.cpu_count() or 1),
                                       thread_name_prefix="fishsim-engine")
    bounds = np.linspace(0, K, workers + 1).round().astype(int)
    futures = [_POOL.submit(_advance, int(a), int(b), *prepared) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    for future in futures:
        future.result()


def _start(settle: int, x, xdot_scratch, meta, ints, floats, buf, boff, dkind, drive_f, profile, n_prof, skind,
           knot_t, knot_f, n_knots, bank, scratch, bad) -> int:
    _check((x, xdot_scratch, meta, ints, floats, buf, boff, drive_f, profile, knot_t, knot_f, bank, scratch, bad))
    return int(load().fs_start(settle, _data(x), _data(xdot_scratch), _data(meta), _data(ints), _data(floats),
                               _data(buf), _data(boff), int(dkind), _data(drive_f), _data(profile), profile.shape[1],
                               int(n_prof), int(skind), _data(knot_t), _data(knot_f), int(n_knots), _data(bank),
                               _data(scratch), _data(bad)))


def initial_state(*args) -> int:
    """``fishsim.sim.compiled.batch.initial_state`` in C (the same arguments): the forces settled
    on the command at 0, then :func:`apply_start`. Returns the refused-command code (0 if fine)."""
    return _start(1, *args)


def apply_start(*args) -> int:
    """``fishsim.sim.compiled.integrator.apply_start`` in C (the same arguments): what is
    prescribed at 0 and an abrupt exact drive's start impulse. Returns the refused-command code."""
    return _start(0, *args)


def check_state(t, x, module_index, angle_limit, state_i, state_f) -> bool:
    """``fishsim.sim.compiled.batch.check_state`` in C (the same arguments)."""
    _check((x, module_index, angle_limit, state_i, state_f))
    return bool(load().fs_check_state(float(t), _data(x), x.shape[0], _data(module_index), _data(angle_limit),
                                      module_index.shape[0], _data(state_i), _data(state_f)))

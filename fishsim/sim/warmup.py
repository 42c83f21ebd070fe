"""Compile (or load from numba's cache) the kernels ahead of the first real run, and say so.

The compiled engine has three independent entry points, each compiled on its first use only
(lazily: a run compiles what it calls, nothing else):

* ``"batch"``: the batch loop's serial entry points (``advance_batch_serial``, ``initial_state``,
  ``check_state`` of :mod:`fishsim.sim.compiled.batch`), which ``Simulator.run``, the sweeps
  and the envs' single fish call; it contains the derivative;
* ``"derivative"``: ``FishDynamics.derivative`` on the numba backend (``fish_physics_packed``);
* ``"rk4"``: the fused RK4 step ``FishDynamics.rk4_step`` (``rk4_packed``).

The parallel batch loop (``BatchSimulator`` with several fish and threads) compiles on its
first use too; it is not listed: only what a run needs is compiled.

A kernel's compile is announced once, as one compile, on the ``fishsim.compile`` logger (level
WARNING, so that a script without logging set up prints it on stderr, as the CLI does; silence
it with ``logging.getLogger("fishsim.compile").setLevel(logging.ERROR)``), then how long it
took: the batch loop by :func:`ensure_compiled` where a ``BatchSimulator`` is built (its three
entry points as one), the others where numba's event API (``numba.core.event``) reports a
compile (not a cache load) of a fishsim entry point called from Python.

Kept apart from :mod:`fishsim.sim.kernels` because it builds a fish through
:class:`fishsim.sim.dynamics.FishDynamics`, which itself imports the kernel module: the two stay
free of each other's imports.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator, Sequence

__all__ = ["KERNELS", "compile_kernels", "compile_message", "ensure_compiled", "install_compile_notice", "kernels_cached",
           "quiet_compile_notice"]

KERNELS = ("batch", "derivative", "rk4")
"""The compiled entry points by name (see the module docstring)."""

ENV_KERNELS = ("derivative", "rk4")
"""What a single env steps with: ``FishDynamics.evaluate`` and ``Simulator.advance``'s fused RK4
(its vector env runs the batch loop)."""

LOG = logging.getLogger("fishsim.compile")

_NUMBA_MESSAGE = ("compiling the simulation kernel (numba; once per machine and fishsim version, 10-60 s on 2 "
                  "cores; later runs load it from the cache)...")
_NATIVE_MESSAGE = ("compiling the simulation kernel (C; once per machine and fishsim version, about a second; later "
                   "runs load it from the cache)...")


def compile_message(kernels: Sequence[str] = ("batch",), engine: str | None = None) -> str:
    """The line said before compiling ``kernels``: the C engine's build (about a second; it holds
    every kernel) where the C engine runs (:func:`fishsim.sim.native.engine_choice`), numba's
    otherwise (10-60 s on 2 cores: the derivative alone about 15 s, the batch loop 30-60 s)."""
    from fishsim.sim import native

    _check_names(kernels)
    if native.engine_choice(engine) == "native":
        return _NATIVE_MESSAGE
    return _NUMBA_MESSAGE


def _check_names(kernels: Sequence[str]) -> tuple[str, ...]:
    names = (kernels,) if isinstance(kernels, str) else tuple(kernels)
    unknown = [k for k in names if k not in KERNELS]
    if unknown:
        raise ValueError(f"unknown kernel {unknown[0]!r}: the kernels are {', '.join(KERNELS)}")
    return names


def compile_kernels(kernels: Sequence[str] = ("batch",), engine: str | None = None) -> dict[str, float]:
    """Compile (or load from numba's cache) the named kernels (:data:`KERNELS`) on a tiny fish,
    now and without a word (the caller asked for it; :func:`ensure_compiled` says it). The batch
    loop is the one of ``engine`` (:func:`fishsim.sim.native.engine_choice`): the C engine's
    build, or numba's compile.

    Returns:
        the wall time of each, s, in the order given (a cache load takes well under a second).

    Raises:
        ValueError: a name that is not one of :data:`KERNELS`.
    """
    from fishsim.sim import native

    names = _check_names(kernels)
    chosen = native.engine_choice(engine)
    _READY.update(_ready_key(name, chosen) for name in names)  # the BatchSimulator below needs no ensure_compiled
    times: dict[str, float] = {}
    with quiet_compile_notice():  # the caller asked for it: it is not announced
        for name in names:
            try:
                times[name] = _compile_one(name, chosen)
            except native.NativeEngineError as exc:
                _READY.difference_update(_ready_key(n, chosen) for n in names)  # not ready: it failed
                if native.requested(engine) != "auto":
                    raise
                native.fall_back(exc)  # said once; numba's kernels instead
                chosen = "numba"
                _READY.update(_ready_key(n, chosen) for n in names)
                times[name] = _compile_one(name, chosen)
    return times


def _ready_key(name: str, engine: str) -> str:
    return f"{name}:{engine}"


def _compile_one(name: str, engine: str = "numba") -> float:
    """Run the named kernel once on a tiny fish (compiling or loading it); wall time, s."""
    from fishsim.body import default_fish
    from fishsim.hydro import FluidSpec
    from fishsim.sim import BatchSimulator, Simulator
    from fishsim.sim.dynamics import FishDynamics

    t0 = time.perf_counter()
    if engine == "native":
        from fishsim.sim import native

        native.load()  # the build (every kernel is in the one library); the entry points need nothing more
    elif name == "batch":
        # Simulator.run starts from its own x0; a sweep's batch settles its initial state in
        # compiled code (initial_state): both paths, 3 steps each
        x0 = FishDynamics(default_fish(1), fluid=FluidSpec(), backend="numba").initial_state()
        batch = BatchSimulator(default_fish(1), fluid=FluidSpec(), drives=[None], forces=[55.0], dt=1e-3, threads=1,
                               engine="numba")
        batch.run(3e-3, x0=x0[None])
        BatchSimulator(default_fish(1), drives=[None], forces=[55.0], dt=1e-3, threads=1, engine="numba").run(3e-3)
    else:
        dyn = FishDynamics(default_fish(1), fluid=FluidSpec(), backend="numba")
        dyn._kernel.engine = "numba"  # numba's kernel, whatever FISHSIM_ENGINE says
        x = dyn.initial_state()
        if name == "derivative":
            dyn.derivative(0.0, x)
        else:
            dyn.rk4_step(0.0, x, 1e-3)  # the fused step
    return time.perf_counter() - t0


def _entry_points(name: str) -> tuple:
    from fishsim.sim.compiled import batch
    from fishsim.sim.compiled.physics import fish_physics_packed
    from fishsim.sim.kernels import rk4_packed

    return {"batch": (batch.advance_batch_serial, batch.initial_state, batch.check_state),
            "derivative": (fish_physics_packed,), "rk4": (rk4_packed,)}[name]


def kernels_cached(kernels: Sequence[str] = ("batch",), engine: str | None = None) -> bool | None:
    """Whether numba's cache holds machine code for this source of the named kernels
    (:data:`KERNELS`; default the batch loop that ``Simulator.run`` and the sweeps call, so that
    a run starts in well under a second); False when the first run will compile (tens of
    seconds), None when it cannot tell (a numba whose cache layout differs).

    Reads numba's on-disk index (``Dispatcher._cache``; numba drops entries whose source
    changed), or, on the C engine (``engine``, see :func:`fishsim.sim.native.engine_choice`),
    whether its library, which holds every kernel, is built; compiles nothing.
    """
    from fishsim.sim import native

    names = _check_names(kernels)
    if native.engine_choice(engine) == "native":  # one library holds every kernel
        return native.is_built()
    try:
        entry_points = [d for name in names for d in _entry_points(name)]
        return all(bool(d._cache._cache_file._load_index()) for d in entry_points)
    except Exception:  # private numba API: unknown rather than wrong
        return None


class _CompileNotice:
    """numba ``numba:compile`` listener: each compile of a fishsim entry point from Python is
    announced once, then its duration; the callees compiled inside it are part of it. (numba
    compiles under its global lock, so the events of one process come one at a time.)"""

    def __init__(self) -> None:
        self.depth = 0  # nesting of the compile events now open
        self.timing: float | None = None  # start of the announced compile, while it runs
        self.quiet = 0  # > 0: a caller says it itself (quiet_compile_notice)

    def on_start(self, event) -> None:
        self.depth += 1
        if self.depth != 1 or self.quiet:
            return
        dispatcher = event.data.get("dispatcher") if event.data else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
        if module.startswith("fishsim."):
            self.timing = time.perf_counter()
            LOG.warning(_NUMBA_MESSAGE)  # the one wording of compile_message

    def on_end(self, event) -> None:
        self.depth -= 1
        if self.depth == 0 and self.timing is not None:
            LOG.warning("compiled in %.1f s", time.perf_counter() - self.timing)
            self.timing = None


_READY: set[str] = set()


def compile_notice_quiet() -> bool:
    """Whether a caller says compiles itself now (inside :func:`quiet_compile_notice`)."""
    return _NOTICE is not None and _NOTICE.quiet > 0


def ensure_compiled(kernel: str, engine: str | None = None) -> None:
    """Before a kernel's first use in this process: if the cache lacks it, say so once on the
    ``fishsim.compile`` logger, compile it (:func:`compile_kernels`) and say how long it took.
    The library calls this where a run starts (``BatchSimulator`` for the batch loop), so that
    its several entry points are one announced compile; a warm cache costs one index read.
    ``engine``: the batch loop's (:func:`fishsim.sim.native.engine_choice`)."""
    from fishsim.sim import native

    chosen = native.engine_choice(engine)
    key = _ready_key(kernel, chosen)
    if key in _READY:
        return
    _READY.add(key)  # first: compile_kernels itself builds a BatchSimulator
    if kernels_cached([kernel], chosen) is not False:
        return
    install_compile_notice()
    say = _NOTICE is None or not _NOTICE.quiet  # quiet: the caller says it itself (the CLI)
    if say:
        LOG.warning(compile_message([kernel], chosen))
    seconds = compile_kernels([kernel], engine)[kernel]  # the request: "auto" may fall back to numba there
    if say:
            LOG.warning("compiled in %.1f s", seconds)


_NOTICE: _CompileNotice | None = None


def install_compile_notice() -> None:
    """Register the once-per-process compile announcement (idempotent; done on import of
    :mod:`fishsim.sim.compiled`). Without numba's event API it does nothing."""
    global _NOTICE
    if _NOTICE is not None:
        return
    try:
        from numba.core import event
    except ImportError:  # pragma: no cover - an old numba
        return
    notice = _CompileNotice()

    class _Listener(event.Listener):
        def on_start(self, ev) -> None:
            notice.on_start(ev)

        def on_end(self, ev) -> None:
            notice.on_end(ev)

    event.register("numba:compile", _Listener())
    _NOTICE = notice


@contextlib.contextmanager
def quiet_compile_notice() -> Iterator[None]:
    """Within this block a compile is not announced on the logger (a caller that says so itself,
    as the CLI does)."""
    install_compile_notice()
    if _NOTICE is None:  # pragma: no cover
        yield
        return
    _NOTICE.quiet += 1
    try:
        yield
    finally:
        _NOTICE.quiet -= 1

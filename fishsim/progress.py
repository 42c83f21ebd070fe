"""What a user sees while a command works: tqdm progress bars and the one-time kernel compile.

Every command a user waits on for more than a few seconds (``fishsim run``, ``evaluate``,
``train``, ``verify``, ``damped-modes``, ``python -m envs.report`` and ``envs.task_spread``)
shows a :func:`progress_bar` on stderr, so its stdout (tables, JSON) stays clean. The bar is
drawn only when stderr is a terminal: logs, pipes and tests get no bar characters.
:func:`compile_kernels_announced` says in one line when the first use on a machine builds the
kernel (about a second on the C engine, 30-60 s on numba's on 2 cores) instead of leaving the bar
at 0 that long.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["progress_bar", "episode_ticker", "compile_kernels_announced"]


def progress_bar(total: float | None, desc: str, unit: str, *, enabled: bool = True, **kwargs: Any):
    """A ``tqdm`` bar on stderr (as ``fishsim run`` shows): ``total`` units of ``unit``, labelled
    ``desc``; off when stderr is not a terminal or ``enabled`` is False (a command's ``--quiet`` or
    ``--no-progress``). Extra keyword arguments go to tqdm. Use it as a context manager."""
    from tqdm import tqdm

    options = {"dynamic_ncols": True, "mininterval": 0.5, **kwargs}
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=None if enabled else True, **options)


def episode_ticker(bar) -> Callable[..., None]:
    """The ``progress`` callback the evaluation loops call after each episode (with the policy's
    name first, then whatever else they pass): one step of ``bar``, the name beside it."""
    def tick(name: str, *_: Any) -> None:
        bar.set_postfix_str(name, refresh=False)
        bar.update()

    return tick


def compile_kernels_announced(say: Callable[[str], None] | None = None,
                              kernels: Sequence[str] = ("batch",)) -> float | None:
    """Compile the named kernels (:data:`fishsim.sim.warmup.KERNELS`) now if the cache does not
    hold them (the C engine's library or numba's machine code), saying so: the batch loop for runs, sweeps and vector envs,
    :data:`fishsim.sim.warmup.ENV_KERNELS` for commands that step single envs.

    ``say`` gets one line before and one after (default: print to stderr); nothing is said and
    nothing compiled when the cache is warm, numba is missing or ``FISHSIM_BACKEND=numpy``.
    Returns the compile time, s, or None when nothing was compiled.
    """
    if os.environ.get("FISHSIM_BACKEND", "auto") == "numpy":
        return None
    try:
        from fishsim.sim import warmup
    except ImportError:  # numba not installed: the numpy path needs no compiling
        return None
    if warmup.kernels_cached(kernels) is not False:
        return None
    if say is None:
        def say(line: str) -> None:
            print(line, file=sys.stderr, flush=True)
    say(warmup.compile_message(kernels))
    started = time.perf_counter()
    warmup.compile_kernels(kernels)  # not announced again by the library's logger (compile_kernels is quiet)
    seconds = time.perf_counter() - started
    say(f"compiled in {seconds:.1f} s")
    return seconds

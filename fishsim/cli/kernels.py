"""The one-time compile step of the simulation kernel, said out loud.

The first run on a machine compiles the numba kernels (up to a minute or two on 2 cores);
without a word the progress bar would sit at 0 that long. Commands that simulate call :func:`compile_kernel_once` first:
when numba's cache is cold it says so in one line, compiles in this process (workers then load
the cached code) and says how long it took; when the cache is warm it says nothing.
"""

from __future__ import annotations

import os
import time

import click


def compile_kernel_once() -> None:
    """Compile the kernel now if numba's cache does not hold it, saying so on stderr."""
    if os.environ.get("FISHSIM_BACKEND", "auto") == "numpy":
        return
    try:
        from fishsim.sim.warmup import compile_kernels, kernels_cached
    except ImportError:  # numba not installed: the numpy path needs no compiling
        return
    if kernels_cached() is not False:
        return
    click.echo("compiling the simulation kernel (numba; once per machine, up to a minute or two; later runs load it "
               "from the cache)...", err=True)
    started = time.perf_counter()
    compile_kernels()
    _run_a_few_steps()  # the batch engine's entry points, which Simulator.run and the sweeps call
    click.echo(f"compiled in {time.perf_counter() - started:.1f} s", err=True)


def _run_a_few_steps() -> None:
    from fishsim.body import default_fish
    from fishsim.sim import Simulator

    Simulator(default_fish(1), forces=55.0, dt=1e-3).run(3e-3, record_every=1)

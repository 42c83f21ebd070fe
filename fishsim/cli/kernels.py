"""The one-time compile step of the simulation kernel, said out loud.

The first run on a machine compiles the numba kernel for 10-20 s; without a word the progress
bar would sit at 0 that long. Commands that simulate call :func:`compile_kernel_once` first:
when numba's cache is cold it says so in one line, compiles in this process (workers then load
the cached code) and says how long it took; when the cache is warm it says nothing.
"""

from __future__ import annotations

import os

import click


def compile_kernel_once() -> None:
    """Compile the kernel now if numba's cache does not hold it, saying so on stderr."""
    if os.environ.get("FISHSIM_BACKEND", "auto") == "numpy":
        return
    try:
        from fishsim.sim.kernels import compile_kernels, kernels_cached
    except ImportError:  # numba not installed: the numpy path needs no compiling
        return
    if kernels_cached() is not False:
        return
    click.echo("compiling the simulation kernel (numba; once per machine, about 10-20 s; later runs load it "
               "from the cache)...", err=True)
    seconds = compile_kernels()
    click.echo(f"compiled in {seconds:.1f} s", err=True)

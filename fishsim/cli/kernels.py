"""The one-time compile step of the simulation kernel, said out loud.

The first run on a machine builds the kernel: the C engine in about a second, numba's in 30-60 s
on 2 cores (:mod:`fishsim.sim.native`); without a word the progress bar would sit at 0 that
long. Commands that simulate call :func:`compile_kernel_once` first: when the cache lacks the
batch loop (what every run and sweep calls) it says so in one line, builds it in this process
(pool workers forked after it inherit it) and says how long it took; when the cache is warm it says nothing (:func:`fishsim.progress.compile_kernels_announced`).
"""

from __future__ import annotations

from collections.abc import Sequence

import click

from fishsim.progress import compile_kernels_announced


def compile_kernel_once(kernels: Sequence[str] = ("batch",)) -> None:
    """Compile ``kernels`` (default the batch loop) now if the cache does not hold them, saying
    so on stderr."""
    compile_kernels_announced(lambda line: click.echo(line, err=True), kernels)

"""The C engine's build, cache and choice (fishsim.sim.native); its numbers against numba's are
tests/test_native_engine.py.

The library is built by the C compiler into the user-level kernel cache under a key of its
sources, compiler and flags, renamed into place only after the compiler succeeded and the library
loaded; a missing or failing compiler is one clear error, and "auto" then falls back to numba."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fishsim.sim import native


def test_engine_choice_reads_the_argument_then_the_environment(monkeypatch) -> None:
    monkeypatch.setenv("FISHSIM_ENGINE", "numba")
    assert native.engine_choice() == "numba"
    assert native.engine_choice("native") == "native"
    monkeypatch.setenv("FISHSIM_ENGINE", "fortran")
    with pytest.raises(ValueError, match=r"FISHSIM_ENGINE must be one of auto, native, numba, got 'fortran'"):
        native.engine_choice()
    with pytest.raises(ValueError, match=r"engine must be one of auto, native, numba, got 'c'"):
        native.engine_choice("c")


def test_auto_falls_back_to_numba_without_a_compiler(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FISHSIM_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FISHSIM_ENGINE", raising=False)
    monkeypatch.setattr(native, "compiler", lambda: None)
    monkeypatch.setattr(native, "_LIB", None)
    assert native.engine_choice() == "numba"
    with pytest.raises(native.NativeEngineError, match="no C compiler found .* FISHSIM_ENGINE=numba"):
        native.build()
    assert not list(tmp_path.rglob("*.so"))


def test_a_failing_compiler_leaves_no_library_and_says_why(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FISHSIM_CACHE_DIR", str(tmp_path))
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'engine.c:1: error: out of ink' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr(native, "compiler", lambda: (str(fake),))
    native._key.cache_clear()
    try:
        with pytest.raises(native.NativeEngineError, match=r"failed to build the engine \(exit 3\):\nengine.c:1: "
                                                           r"error: out of ink"):
            native.build()
        assert not native.library_path().exists()
        assert not [p for p in native.library_path().parent.iterdir() if p.name.endswith(".tmp")]
    finally:
        native._key.cache_clear()


def test_the_library_key_changes_with_any_source_byte(monkeypatch, tmp_path: Path) -> None:
    before = native.library_path()
    sources = native.sources()
    assert {p.name for p in sources} >= {"engine.c", "common.h", "physics.c", "batch.c", "integrator.c"}
    edited = tmp_path / sources[0].name
    edited.write_bytes(sources[0].read_bytes() + b"\n/* edited */\n")
    monkeypatch.setattr(native, "sources", lambda: [edited, *sources[1:]])
    native._key.cache_clear()
    try:
        assert native.library_path() != before
        assert native.library_path().parent.parent == before.parent.parent  # the same cache root
    finally:
        monkeypatch.undo()
        native._key.cache_clear()
    assert native.library_path() == before


@pytest.mark.skipif(native.compiler() is None, reason="no C compiler on this machine")
def test_a_fresh_cache_builds_once_and_a_damaged_library_is_rebuilt(tmp_path: Path) -> None:
    """In a fresh cache the first batch builds the library (announced once, about a second); a
    truncated library file in the cache is built again instead of failing."""
    script = ("from fishsim.body import default_fish\nfrom fishsim.sim import BatchSimulator\n"
              "b = BatchSimulator(default_fish(1), drives=[None], forces=[55.0], dt=1e-3, engine='native')\n"
              "print(b.engine, b.run(3e-3).ok.all())\n")
    env = dict(os.environ, FISHSIM_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("FISHSIM_ENGINE", None)
    first = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["native", "True"]
    assert first.stderr.count("compiling the simulation kernel (C;") == 1, first.stderr
    libraries = list((tmp_path / "cache").rglob("libfishsim_engine.so"))
    assert len(libraries) == 1 and libraries[0].parent.name.startswith("native-")
    libraries[0].write_bytes(libraries[0].read_bytes()[:100])  # damaged
    second = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert second.stdout.split() == ["native", "True"]
    assert libraries[0].stat().st_size > 1000


def test_auto_falls_back_to_numba_when_the_compiler_fails(tmp_path: Path) -> None:
    """A C compiler that exists but fails: "auto" says so once (with the compiler's reason) and
    runs on numba; an explicit engine="native" is refused with the compiler's words."""
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'cc1: fatal error: out of ink' >&2\nexit 1\n")
    fake.chmod(0o755)
    script = ("from fishsim.body import default_fish\nfrom fishsim.sim import BatchSimulator, native\n"
              "b = BatchSimulator(default_fish(1), drives=[None], forces=[55.0], dt=1e-3)\n"
              "print(b.engine, b.run(3e-3).ok.all())\n"
              "try:\n"
              "    BatchSimulator(default_fish(1), drives=[None], forces=[55.0], dt=1e-3, engine='native')\n"
              "except native.NativeEngineError as exc:\n"
              "    print('refused:', str(exc).splitlines()[0])\n")
    env = dict(os.environ, CC=str(fake))
    env.pop("FISHSIM_ENGINE", None)
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "numba True"
    assert lines[1] == f"refused: the C compiler ({fake}) failed to build the engine (exit 1):"
    assert done.stderr.count("the C engine could not be built, so fishsim runs on its numba engine") == 1
    assert "cc1: fatal error: out of ink" in done.stderr
    # the single fish first: its kernel falls back on its first call, said once, numba's numbers
    script = ("import numpy as np\nfrom fishsim.body import default_fish\nfrom fishsim.hydro import FluidSpec\n"
              "from fishsim.sim.dynamics import FishDynamics\n"
              "dyn = FishDynamics(default_fish(2), fluid=FluidSpec(), forces=50.0, backend='numba')\n"
              "x = dyn.initial_state()\nprint(dyn._kernel.engine, np.isfinite(dyn.rk4_step(0.0, x, 1e-3)).all(),\n"
              "      dyn._kernel.engine, np.isfinite(dyn.derivative(0.0, x)).all())\n")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["native", "True", "numba", "True"]
    assert done.stderr.count("the C engine could not be built, so fishsim runs on its numba engine") == 1

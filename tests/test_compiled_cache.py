"""Where the kernels' machine code is cached, and that a compile is said.

numba's cache re-validates a function against its own file only: a cached caller would keep
an edited callee's old machine code. fishsim caches its kernels in a user-level folder keyed by
every compiled source (fishsim.sim.kernel_cache), so an edit goes to a new folder; where that
locator cannot be installed, fishsim.sim.compiled drops every in-tree cache of the engine when
any compiled source changed (checked here on a copy of the layout, not the real caches)."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

from fishsim.sim import kernel_cache
from fishsim.sim.compiled import _drop_stale_caches


def test_an_edited_source_drops_every_engine_cache(tmp_path: Path) -> None:
    package = tmp_path / "sim" / "compiled"
    (package / "__pycache__").mkdir(parents=True)
    (tmp_path / "sim" / "__pycache__").mkdir()
    (package / "batch.py").write_text("# loop\n")
    (tmp_path / "sim" / "kernels.py").write_text("# kernel v1\n")
    _drop_stale_caches(package)  # first import: writes the stamp
    caches = [package / "__pycache__" / "batch.advance-1.py311.nbi",
              tmp_path / "sim" / "__pycache__" / "kernels.rk4-2.py311.nbc"]
    for c in caches:
        c.write_text("machine code")
    _drop_stale_caches(package)  # nothing changed: the caches stay
    assert all(c.exists() for c in caches)
    (tmp_path / "sim" / "kernels.py").write_text("# kernel v2\n")  # a callee edited
    _drop_stale_caches(package)
    assert not any(c.exists() for c in caches)
    assert (package / "__pycache__" / "fishsim_compiled_sources.sha256").exists()


def test_the_kernels_cache_in_the_keyed_user_folder() -> None:
    """Every compiled entry point caches under kernel_cache_dir(), whose name carries the key."""
    from fishsim.sim.compiled import batch, physics
    from fishsim.sim.kernels import rk4_packed

    assert kernel_cache.install_cache_locator()
    folder = kernel_cache.kernel_cache_dir()
    assert folder.name.startswith("kernels-") and len(folder.name) == len("kernels-") + 20
    for dispatcher in (batch.advance_batch_serial, batch.advance_batch, physics.fish_physics_packed, rk4_packed):
        assert Path(dispatcher._cache._cache_path).parent == folder


def test_the_cache_key_changes_with_any_compiled_source(monkeypatch, tmp_path: Path) -> None:
    """An edited callee (a byte of any compiled source) gives another folder: no stale code."""
    before = kernel_cache._key()
    sources = kernel_cache.compiled_sources()
    assert len(sources) >= 10 and all(p.exists() for p in sources)
    edited = tmp_path / sources[0].name
    edited.write_bytes(sources[0].read_bytes() + b"\n# edited\n")
    monkeypatch.setattr(kernel_cache, "compiled_sources", lambda: [edited, *sources[1:]])
    kernel_cache._key.cache_clear()
    try:
        assert kernel_cache._key() != before
    finally:
        monkeypatch.undo()
        kernel_cache._key.cache_clear()
    assert kernel_cache._key() == before


def test_the_cache_root_follows_the_environment(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FISHSIM_CACHE_DIR", str(tmp_path / "a"))
    assert kernel_cache.kernel_cache_dir().parent == tmp_path / "a"
    monkeypatch.delenv("FISHSIM_CACHE_DIR")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "b"))
    assert kernel_cache.kernel_cache_dir().parent == tmp_path / "b" / "fishsim"


def test_ensure_compiled_says_a_compile_once(monkeypatch, caplog) -> None:
    """The Python API announces a cold cache once, on the fishsim.compile logger, then the time;
    a warm cache (or a second use in the process) says nothing."""
    from fishsim.sim import warmup

    compiled: list[list[str]] = []
    monkeypatch.setattr(warmup, "_READY", set())
    monkeypatch.setattr(warmup, "kernels_cached", lambda kernels, engine=None: False)
    monkeypatch.setattr(warmup, "compile_kernels", lambda kernels, engine=None: compiled.append(list(kernels)) or {"batch": 1.25})
    with caplog.at_level(logging.WARNING, logger="fishsim.compile"):
        warmup.ensure_compiled("batch")
        warmup.ensure_compiled("batch")
    messages = [r.getMessage() for r in caplog.records if r.name == "fishsim.compile"]
    assert compiled == [["batch"]]
    assert len(messages) == 2 and messages[0].startswith("compiling the simulation kernel")
    assert messages[1] == "compiled in 1.2 s"
    caplog.clear()
    monkeypatch.setattr(warmup, "_READY", set())
    monkeypatch.setattr(warmup, "kernels_cached", lambda kernels, engine=None: True)
    with caplog.at_level(logging.WARNING, logger="fishsim.compile"):
        warmup.ensure_compiled("batch")
    assert not [r for r in caplog.records if r.name == "fishsim.compile"]


def test_the_python_api_announces_a_real_compile_on_stderr(tmp_path: Path) -> None:
    """In a fresh cache, a plain script's first Simulator.run prints the line once on stderr
    (no logging set up) and its duration; a second process on the same cache prints nothing.
    The CLI says it itself, once (tests/test_readme_flow.py)."""
    script = ("from fishsim.body import default_fish\nfrom fishsim.sim import Simulator\n"
              "for _ in range(2):\n"
              "    Simulator(default_fish(1), forces=55.0, dt=1e-3).run(3e-3, record_every=1)\n")
    env = dict(os.environ, FISHSIM_CACHE_DIR=str(tmp_path / "cache"))
    first = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("compiling the simulation kernel") == 1 and first.stderr.count("compiled in ") == 1
    second = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0 and "compil" not in second.stderr, second.stderr

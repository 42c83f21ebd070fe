"""numba's cache re-validates a function against its own file only: a cached caller would keep
an edited callee's old machine code. fishsim.sim.compiled drops every cache of the engine when
any compiled source changed (checked here on a copy of the layout, not the real caches)."""

from __future__ import annotations

from pathlib import Path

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

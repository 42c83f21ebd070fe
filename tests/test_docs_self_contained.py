"""Issue 10, item 5: the model is documented inside the repository (docs/model.md, linked from
the README) and nothing in the repository points outside it. Fails on main (the README sent
readers to ../shared/DESIGN.md, docstrings to shared/DESIGN.md and /tmp/interfaces.md)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# a path that leaves the repository: the shared design folder, a parent directory, /tmp or /work
OUTSIDE = re.compile(r"(shared/DESIGN|\.\./shared|(?<![\w.])\.\./|(?<![\w])/tmp/|(?<![\w])/work/)")


def _tracked_text_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    files = [ROOT / f for f in out.splitlines()]
    return [f for f in files if f.suffix in {".py", ".md", ".toml", ".txt", ".cfg", ".yml", ".yaml", ""} and f.is_file()]


def test_nothing_points_outside_the_repository() -> None:
    hits = []
    for path in _tracked_text_files():
        if path == Path(__file__):
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
            if OUTSIDE.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "paths outside the repository:\n" + "\n".join(hits)


def test_model_doc_covers_the_model_and_the_readme_links_it() -> None:
    doc = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    for heading in ("Conventions and units", "The body", "One module", "Internal forces", "Hydrodynamics",
                    "The drive", "Equations of motion", "The integrator", "Modes, resonance and matching"):
        assert re.search(rf"^## {re.escape(heading)}", doc, re.MULTILINE), heading
    for term in ("F_i(q) = f_i - k' (|l_i(q)| - |l_i(0)|)", "K_a = -sum_i F_i m_i'(q)", "K_p = k' sum_i m_i(q)^2",
                 "Newman", "Hoerner", "Lighthill 1971", "JFM 9:305", "Fossen", "RK4", "8.64 N m/rad"):
        assert term in doc, term
    assert "(docs/model.md)" in (ROOT / "README.md").read_text(encoding="utf-8")

"""The documentation site builds strictly (a broken link, page or API reference fails), and the README stays a
short, self-contained entry point."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_docs_build_strict(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                       cwd=ROOT, capture_output=True, text=True, timeout=600,
                       env={"PATH": "/usr/bin:/bin", "NO_MKDOCS_2_WARNING": "1", "HOME": str(tmp_path)})
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "rl" / "index.html").read_text().count("AORLDTD3") > 0  # API reference built


def test_readme_is_short_and_self_contained() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text) <= 12_000, len(text)
    assert "../shared" not in text
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):  # every relative link resolves in the repository
        if not target.startswith(("http://", "https://")):
            assert (ROOT / target).exists(), target
    for page in (ROOT / "docs").rglob("*.md"):
        assert "../shared" not in page.read_text(), page


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_every_python_example_in_the_readme_and_docs_runs(capsys) -> None:  # type: ignore[no-untyped-def]
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    blocks = [(p, b) for p in pages for b in _python_blocks(p)]
    assert len(blocks) >= 2
    for page, code in blocks:
        try:
            exec(compile(code, f"{page.name}:python-block", "exec"), {"__name__": "__docs_example__"})
        except Exception as exc:  # name the page in the failure
            raise AssertionError(f"example in {page.relative_to(ROOT)} failed: {exc!r}\n{code}") from exc


def test_wheel_holds_every_module_and_data_file(tmp_path: Path) -> None:
    """``pip install .`` installs what the package needs: every module (a folder without ``__init__.py`` would be
    left out), the pack/set-up/plan YAML and the console page, with an SPDX licence expression."""
    import zipfile

    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(tmp_path), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = tmp_path.glob("visuomotor-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    src = ROOT / "src"
    wanted = {str(p.relative_to(src)) for p in (src / "visuomotor").rglob("*")
              if p.is_file() and p.suffix in (".py", ".yaml", ".html") and "__pycache__" not in p.parts}
    assert wanted - names == set()
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("METADATA"))).decode()
    assert "License-Expression: BSD-3-Clause" in meta

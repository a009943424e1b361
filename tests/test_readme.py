"""Every Python example of the README runs as written: each ```python block on its own, in a fresh namespace and
an empty working folder (a block must not need names from another, nor files a reader does not have)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def python_blocks(text: str) -> list[str]:
    """The bodies of the ```python fences of a markdown text, in order."""
    return _BLOCK.findall(text)


def test_readme_has_python_examples():
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) >= 3
    assert not any("..." in b for b in blocks), "an example leaves code out for the reader to guess"


@pytest.mark.parametrize("index", range(len(python_blocks(README.read_text(encoding="utf-8")))))
def test_readme_example_runs(index: int, tmp_path: Path, monkeypatch):
    source = python_blocks(README.read_text(encoding="utf-8"))[index]
    monkeypatch.chdir(tmp_path)
    exec(compile(source, f"README.md, python example {index + 1}", "exec"), {"__name__": "__readme__"})

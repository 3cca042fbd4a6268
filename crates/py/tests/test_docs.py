"""The Python blocks of README.md and docs/*.md run as written, each in a fresh namespace
and a temporary working directory, so the documented examples cannot rot. A block fenced as
```python notest is skipped; the README's and docs/python.md's blocks must all run."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# Every page here must have Python blocks that run.
REQUIRED = [ROOT / "README.md", ROOT / "docs" / "python.md"]

FENCE = re.compile(r"^```python([^\n]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def python_blocks(page: Path):
    """``(line, code, skipped)`` for every ```python block of ``page``."""
    text = page.read_text(encoding="utf-8")
    for match in FENCE.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        yield line, match.group(2), "notest" in match.group(1).split()


def name(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


BLOCKS = [
    pytest.param(
        name(page), line, code,
        id=f"{name(page)}:{line}",
        marks=[pytest.mark.skip(reason="fenced as python notest")] if skipped else [],
    )
    for page in PAGES
    for line, code, skipped in python_blocks(page)
]


def test_the_pages_have_python_blocks_that_run():
    for page in REQUIRED:
        blocks = list(python_blocks(page))
        assert blocks, f"{name(page)} has no ```python block"
        skipped = [line for line, _, notest in blocks if notest]
        assert not skipped, f"{name(page)}: blocks at lines {skipped} are fenced notest"


@pytest.mark.parametrize("page, line, code", BLOCKS)
def test_block_runs(page, line, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # Pad with blank lines so that a traceback's line numbers are the page's.
    source = "\n" * line + code
    exec(compile(source, f"{page}", "exec"), {"__name__": "__docs__"})

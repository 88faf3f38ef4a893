"""What the documentation promises a newcomer, read from the files: a README of at most 200 lines
with no dates in it, and code whose comments and docstrings say what and why, not when (no dates
and no issue numbers in cosim/)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WHEN = re.compile(r"20[0-9]{2}-[0-9]{2}-[0-9]{2}|issue [0-9]+")


def test_the_readme_is_short_and_undated():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert not re.findall(r"20[0-9]{2}-[0-9]{2}-[0-9]{2}", text)


def test_the_code_names_no_date_and_no_issue():
    found = [f"{path.relative_to(ROOT)}:{n}" for path in sorted((ROOT / "cosim").rglob("*"))
             if path.suffix in (".py", ".c", ".h", ".json", ".md") and path.is_file()
             for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1) if WHEN.search(line)]
    assert not found, found

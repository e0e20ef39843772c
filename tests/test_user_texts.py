"""User-facing texts of the package (docstrings, messages, shipped scenarios, README)
say what is missing or what to do, never which project issue tracks it."""

from __future__ import annotations

import re
from pathlib import Path

import railvib

PACKAGE = Path(railvib.__file__).parent
README = PACKAGE.parents[1] / "README.md"

# "issue 4", "issues 3 and 6", "Issue #12", "(the ... of the issue)"; not "issued".
ISSUE_REFERENCE = re.compile(r"\bissues?\b(?!d)", re.IGNORECASE)
ISSUE_NUMBER = re.compile(r"\bissues?\s*(?:#|no\.?\s*)?\d+|\(#\d+\)|\bgh-\d+", re.IGNORECASE)


def _texts():
    files = [p for ext in ("*.py", "*.pyi", "*.toml", "*.md") for p in PACKAGE.rglob(ext)]
    if README.is_file():
        files.append(README)
    assert len(files) > 20
    for path in sorted(files):
        yield path, path.read_text(encoding="utf-8")


def test_patterns_find_what_they_must():
    assert ISSUE_NUMBER.search("not implemented yet (issue 4)")
    assert ISSUE_NUMBER.search("see Issue #12") and ISSUE_NUMBER.search("fixed in (#7)")
    assert ISSUE_REFERENCE.search("the reference load of the issue")
    assert not ISSUE_REFERENCE.search("a warning is issued when")


def test_no_user_facing_text_refers_to_an_issue():
    found = []
    for path, text in _texts():
        for n, line in enumerate(text.splitlines(), 1):
            if ISSUE_NUMBER.search(line) or ISSUE_REFERENCE.search(line):
                found.append(f"{path.relative_to(PACKAGE.parents[1])}:{n}: {line.strip()}")
    assert not found, "texts that refer to project issues:\n" + "\n".join(found)

"""The docs' runnable snippets run: every ```python block of docs/*.md
right after a `<!-- runs in tests/python/test_docs_snippets.py -->` line, each
in a fresh namespace (its own asserts are its checks)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MARK = "<!-- runs in tests/python/test_docs_snippets.py -->"


def _snippets() -> list[tuple[str, str]]:
    out = []
    for doc in sorted((ROOT / "docs").glob("*.md")):
        text = doc.read_text()
        for i, m in enumerate(re.finditer(re.escape(MARK) + r"\n```python\n(.*?)```", text, re.S)):
            out.append((f"{doc.name}#{i + 1}", m.group(1)))
    return out


SNIPPETS = _snippets()


def test_the_marked_snippets_are_found():
    marks = sum(p.read_text().count(MARK) for p in (ROOT / "docs").glob("*.md"))
    assert marks >= 2 and len(SNIPPETS) == marks  # every mark is followed by a block


@pytest.mark.parametrize("name,code", SNIPPETS, ids=[n for n, _ in SNIPPETS])
def test_snippet_runs(name, code, tmp_path, monkeypatch):
    pytest.importorskip("numpy")
    if "gymnasium" in code:
        pytest.importorskip("gymnasium")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, name, "exec"), {"__name__": "__snippet__"})

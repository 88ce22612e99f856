"""The result tables in docs/ are what the code prints: `docs/tables.py
--check` regenerates each one from the excav binary and fails on a
difference (so a change that moves a documented number must regenerate the
docs: `python3 docs/tables.py`)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import _find_binary

ROOT = Path(__file__).resolve().parents[2]


def test_documented_tables_match_the_code() -> None:
    exe = _find_binary()
    assert exe is not None, "no excav binary: cargo build --release -p excav-cli"
    p = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "tables.py"), "--check", "--bin", str(exe)],
        capture_output=True, text=True, timeout=600,
    )
    assert p.returncode == 0, p.stdout + p.stderr

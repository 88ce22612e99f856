"""Shared fixtures of the Python suite: a short dig, the CLI binary, a headless matplotlib."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from pathlib import Path
from typing import Iterator, List

import pytest

import excav

ROOT = Path(__file__).resolve().parents[2]

try:  # plots render off-screen in tests
    import matplotlib

    matplotlib.use("Agg")
except ImportError:
    pass

# A short paper-moving dig: enters the soil at once, 3 s of path and 0.5 s of hold.
SHORT = {"path.duration": 3, "path.hold": 0.5}


@pytest.fixture
def short() -> excav.Scenario:
    """paper-moving with a 3 s path and a 0.5 s hold (3,500 control steps)."""
    return excav.Scenario.builtin("paper-moving").with_(SHORT)


def _find_binary() -> Path | None:
    env = os.environ.get("EXCAV_BIN")
    if env:
        return Path(env)
    for p in (ROOT / "target" / "release" / "excav", ROOT / "target" / "debug" / "excav"):
        if p.is_file():
            return p
    return None


@pytest.fixture(scope="session")
def excav_bin() -> Path:
    """The CLI binary (tests/all.sh builds it), for byte-for-byte comparisons."""
    p = _find_binary()
    if p is None:
        pytest.skip("no excav binary: run `cargo build --release -p excav-cli` or set EXCAV_BIN")
    return p


@pytest.fixture(scope="session")
def cli(excav_bin: Path):
    """Runs the CLI, failing the test on a non-zero exit."""

    def run(*args: str) -> str:
        p = subprocess.run(
            [str(excav_bin), *args], capture_output=True, text=True, timeout=600
        )
        assert p.returncode == 0, p.stderr
        return p.stdout

    return run


def short_sets() -> List[str]:
    """The CLI's --set arguments of the `short` fixture."""
    out: List[str] = []
    for k, v in SHORT.items():
        out += ["--set", f"{k}={v}"]
    return out


@pytest.fixture
def sigint_default() -> Iterator[None]:
    """Python's own SIGINT handler (KeyboardInterrupt) for the test, whatever
    this process inherited: where SIGINT is ignored (a background job) a test
    that sends it would otherwise wait for ever."""
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.fixture
def sigint_soon(sigint_default):
    """Sends this process SIGINT from another thread in 0.3 s (Python's own
    handler installed); the returned dict gets the monotonic time it was
    sent under "t"."""
    import time

    fired: dict = {}

    def interrupt():
        time.sleep(0.3)
        fired["t"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt, daemon=True).start()
    return fired


"""Hardening of the Python API: a Simulator shared by threads, the end of a
failed run, column indices of any size, validated timeouts, summaries of
sweeps where nothing succeeded, sweep CSVs streamed and resumed, and Ctrl-C
on an executor."""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Dict, List

import pytest

import excav
from conftest import short_sets


def sigint_in(seconds: float) -> Dict[str, float]:
    """Sends this process SIGINT from another thread after `seconds`; the
    returned dict gets the monotonic time it was sent under "t"."""
    fired: Dict[str, float] = {}

    def interrupt() -> None:
        time.sleep(seconds)
        fired["t"] = time.monotonic()
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt, daemon=True).start()
    return fired


def test_a_simulator_used_by_two_threads_at_once_raises_a_clear_error(short: Any) -> None:
    sim = excav.Simulator(short.with_({"path.duration": 1e4}), controller="pd")
    started = threading.Event()
    errors: List[BaseException] = []

    def long_step() -> None:
        started.set()
        try:
            sim.step(2_000_000)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    t = threading.Thread(target=long_step)
    t.start()
    started.wait()
    time.sleep(0.2)  # the other thread is inside step(), the GIL released
    with pytest.raises(excav.ExcavError, match="in use by another thread") as info:
        sim.step()
    assert info.value.status == "busy"
    with pytest.raises(excav.ExcavError, match="another thread"):
        _ = sim.t
    t.join()
    assert not errors, errors
    # Once the other thread is done, the simulator is usable again and whole.
    assert sim.step_index == 2_000_000
    sim.step()
    assert sim.step_index == 2_000_001


def test_finished_is_true_after_a_failure(short: Any) -> None:
    sim = excav.Simulator(short, controller="external")
    with pytest.raises(excav.SimulationError) as info:
        sim.step(3000, tau=[5e4, -5e4, 5e4])
    assert info.value.status in ("diverged", "unreachable")
    assert sim.finished
    assert sim.metrics["status"] == info.value.status
    with pytest.raises(excav.SimulationError):
        sim.step()
    sim.reset()
    assert not sim.finished


@pytest.mark.parametrize("index", [2**63, 2**64 + 5, -(2**63) - 1, -(2**80), 10**30])
def test_column_indices_out_of_range_raise_index_error_for_any_int(short: Any, index: int) -> None:
    col = excav.simulate(short, every=100)["t_s"]
    with pytest.raises(IndexError, match="out of range"):
        col[index]
    assert col[-1] == col[len(col) - 1]


@pytest.mark.parametrize("timeout", [0, -1.0, float("nan"), float("inf"), True, "5"])
def test_timeouts_are_validated(short: Any, timeout: Any) -> None:
    with cf.ThreadPoolExecutor(1) as ex:
        with pytest.raises(excav.ParameterError, match="timeout"):
            excav.sweep(short, samples=2, executor=ex, timeout=timeout)


def test_a_summary_with_no_successful_sample_raises_instead_of_zero_statistics(short: Any) -> None:
    r = excav.sweep(short, samples=3, vary={"soil.k_x": -5.0}, controllers="pd,compliance")
    assert list(r["pd.status"]) == ["invalid"] * 3
    with pytest.raises(excav.ExcavError, match="no sample succeeded for pd") as info:
        r.summary()
    assert info.value.status == "failed"


def test_a_word_or_vector_key_with_a_numeric_distribution_is_refused_before_any_run(
    short: Any,
) -> None:
    with pytest.raises(excav.ParameterError, match="word key"):
        excav.sweep(short, samples=2, vary=["control.controller=uniform(0,1)"])
    with pytest.raises(excav.ParameterError, match="vector"):
        excav.sweep(short, samples=2, vary=["arm.link_mass=*uniform(0.9,1.1)"])
    with pytest.raises(excav.ParameterError, match="bogus"):
        excav.sweep(short, samples=2, vary=["soil.model=choice(ratchet,bogus)"])


class Stop(Exception):
    """Raised by a progress callback to interrupt a sweep at a known point."""


def stop_after(n: int) -> Any:
    def progress(done: int, total: int) -> None:
        if done >= n and done < total:
            raise Stop(f"stopped after {done}")

    return progress


def test_a_local_sweep_csv_streams_and_resumes_to_the_same_bytes(tmp_path: Path) -> None:
    # Full-length digs: long enough (about a second) for the progress
    # callback, called every 0.2 s, to stop the sweep part way.
    sc = excav.Scenario.builtin("paper-moving")
    ref = excav.sweep(sc, samples=96, seed=3, threads=2)
    ref.write_csv(tmp_path / "ref.csv")
    p = tmp_path / "s.csv"
    with pytest.raises(Stop) as info:
        excav.sweep(sc, samples=96, seed=3, threads=2, csv=p, progress=stop_after(1))
    assert any("resume=True" in n for n in getattr(info.value, "__notes__", []))
    assert not p.exists()
    partial = tmp_path / "s.csv.partial"
    assert partial.exists() and (tmp_path / "s.csv.partial.meta").exists()
    rows = partial.read_text().count("\n")
    assert 1 + 2 * 1 <= rows < 1 + 2 * 96, rows
    # Another sweep's partial file is refused, naming the difference.
    with pytest.raises(excav.ParameterError, match="seed") as bad:
        excav.sweep(sc, samples=96, seed=4, csv=p, resume=True)
    assert bad.value.key == "resume"
    back = excav.sweep(sc, samples=96, seed=3, threads=2, csv=p, resume=True)
    assert back == ref
    assert p.read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert sorted(x.name for x in tmp_path.iterdir()) == [
        "ref.csv",
        "ref.csv.meta",
        "s.csv",
        "s.csv.meta",
    ]
    with pytest.raises(excav.ParameterError, match="resume"):
        excav.sweep(sc, samples=96, seed=3, resume=True)


def test_a_local_sweep_csv_equals_the_cli_bytes(
    short: Any, tmp_path: Path, excav_bin: Path
) -> None:
    p = tmp_path / "py.csv"
    excav.sweep(short, samples=10, seed=2, csv=p)
    cli = tmp_path / "cli.csv"
    subprocess.run(
        [str(excav_bin), "sweep", "--samples", "10", "--seed", "2", "--csv", str(cli), "-q"]
        + short_sets(),
        check=True,
        stdout=subprocess.DEVNULL,
    )
    assert p.read_bytes() == cli.read_bytes()


def test_a_sharded_sweep_csv_resumes_on_an_executor(short: Any, tmp_path: Path) -> None:
    ref = excav.sweep(short, samples=40, seed=5)
    p = tmp_path / "s.csv"
    with cf.ThreadPoolExecutor(2) as ex:
        with pytest.raises(Stop):
            excav.sweep(short, samples=40, seed=5, executor=ex, shards=8, csv=p,
                        progress=stop_after(10))
        assert (tmp_path / "s.csv.partial").exists()
        back = excav.sweep(short, samples=40, seed=5, executor=ex, shards=3, csv=p, resume=True)
    assert back == ref
    ref.write_csv(tmp_path / "ref.csv")
    assert p.read_bytes() == (tmp_path / "ref.csv").read_bytes()


def test_ctrl_c_stops_a_sweep_on_a_thread_pool_within_a_second(
    short: Any, sigint_default: None
) -> None:
    ex = cf.ThreadPoolExecutor(2)
    fired = sigint_in(0.5)
    with pytest.raises(KeyboardInterrupt):
        excav.sweep(short, samples=1_000_000, executor=ex, shards=4)
    late = time.monotonic() - fired["t"]
    assert late < 1.0, f"KeyboardInterrupt came {late:.2f} s after SIGINT"
    # The running shards stop too: the pool shuts down at once.
    t0 = time.monotonic()
    ex.shutdown(wait=True)
    assert time.monotonic() - t0 < 1.0


def test_a_recovered_mcap_opens_in_the_python_reader_summary_and_all(
    tmp_path: Path, excav_bin: Path
) -> None:
    reader = pytest.importorskip("mcap.reader")
    subprocess.run(
        [str(excav_bin), "run", "--mcap", "whole.mcap", "--mcap-every", "10"] + short_sets(),
        cwd=tmp_path,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    whole = (tmp_path / "whole.mcap").read_bytes()
    # What a kill leaves: the file cut in the middle of a chunk, no summary.
    (tmp_path / "cut.mcap.partial").write_bytes(whole[: len(whole) * 2 // 3])
    out = subprocess.run(
        [str(excav_bin), "mcap", "recover", "cut.mcap.partial", "cut.mcap"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    with open(tmp_path / "cut.mcap", "rb") as f:
        r = reader.make_reader(f)
        summary = r.get_summary()
        assert summary is not None and summary.statistics is not None
        n = summary.statistics.message_count
        assert 0 < n == sum(1 for _ in r.iter_messages())
    assert f"recovered {n} messages" in out
    with open(tmp_path / "whole.mcap", "rb") as f:
        total = reader.make_reader(f).get_summary().statistics.message_count
    assert n < total

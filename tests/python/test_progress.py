"""sweep(..., progress=...): a callable sees (done, total) rise to the end, on
the calling thread; True draws ProgressBar; bad values are refused."""

from __future__ import annotations

import concurrent.futures as cf
import io
import threading

import pytest

import excav


def _vary():
    return {"soil.k_x": excav.Uniform(800, 1600)}


def test_local_progress_counts_up_to_the_total_on_the_calling_thread(short):
    calls = []
    me = threading.get_ident()

    def cb(done, total):
        assert threading.get_ident() == me
        calls.append((done, total))

    res = excav.sweep(short, vary=_vary(), samples=12, seed=3, progress=cb)
    assert calls and calls[-1] == (12, 12)
    assert all(t == 12 for _, t in calls)
    done = [d for d, _ in calls]
    assert done == sorted(done) and len(set(done)) == len(done)  # rises, never repeats
    assert res == excav.sweep(short, vary=_vary(), samples=12, seed=3)


def test_executor_progress_counts_shards(short):
    calls = []
    with cf.ThreadPoolExecutor(2) as ex:
        res = excav.sweep(short, vary=_vary(), samples=9, seed=3, executor=ex, shards=3,
                          progress=lambda d, t: calls.append((d, t)))
    assert calls == [(3, 9), (6, 9), (9, 9)]
    assert res == excav.sweep(short, vary=_vary(), samples=9, seed=3)


def test_an_exception_in_the_callback_stops_the_sweep(short):
    class Stop(Exception):
        pass

    def cb(done, total):
        raise Stop

    with pytest.raises(Stop):
        excav.sweep(short, vary=_vary(), samples=4, seed=3, progress=cb)


@pytest.mark.parametrize("bad", [1, "yes", 0.5, [1]])
def test_bad_progress_values_are_refused(short, bad):
    with pytest.raises(excav.ParameterError, match="progress"):
        excav.sweep(short, samples=2, progress=bad)


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_redraws_in_place_on_a_terminal_and_prints_lines_elsewhere():
    tty = _Tty()
    bar = excav.ProgressBar(tty)
    for d in range(0, 11):
        bar(d, 10)
    out = tty.getvalue()
    assert out.startswith("\r[") and out.endswith("ETA 0 s \n")
    assert "\r[" + "#" * 30 + "] 100% 10/10 samples" in out
    assert out.count("\n") == 1  # one line, redrawn, ended at the end
    log = io.StringIO()
    bar = excav.ProgressBar(log, period=3600.0)
    for d in range(0, 11):
        bar(d, 10)
    lines = log.getvalue().splitlines()
    # The first call and the last: a line each, no carriage returns.
    assert len(lines) == 2 and "\r" not in log.getvalue()
    assert lines[0].startswith("progress:   0% 0/10 samples") and "ETA ?" in lines[0]
    assert lines[1].startswith("progress: 100% 10/10 samples") and "ETA 0 s" in lines[1]

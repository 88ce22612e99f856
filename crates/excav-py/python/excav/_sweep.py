"""``excav.sweep``: Monte Carlo soil sweeps, here or on any executor."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import sys
import time
from typing import Any, Callable, List, Optional, Sequence, TextIO, Tuple, Union, cast

from . import _excav
from ._dist import VaryArg, vary_specs
from ._shards import _run_shard

__all__ = ["ProgressBar", "sweep"]

ScenarioArg = Union["_excav.Scenario", str, Any]


def _controllers(controllers: Union[str, Sequence[str]]) -> List[str]:
    if isinstance(controllers, str):
        names = [c.strip() for c in controllers.split(",")]
    else:
        names = list(controllers)
    for c in names:
        if not isinstance(c, str):
            raise TypeError(f"controllers: expected names (str), got {type(c).__name__}")
    return names


def _int(name: str, v: Any, lo: int, hi: Optional[int] = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int) and not hasattr(v, "__index__"):
        raise _excav.ParameterError(f"{name}: expected an integer, got {v!r}")
    n = int(v.__index__())
    if n < lo or (hi is not None and n > hi):
        rng = f">= {lo}" if hi is None else f"in {lo}..{hi}"
        raise _excav.ParameterError(f"{name}: expected an integer {rng}, got {n}")
    return n


def _workers(executor: cf.Executor) -> Optional[int]:
    """The executor's worker count, where it says (thread/process pools, Dask)."""
    n = getattr(executor, "_max_workers", None)
    if isinstance(n, int) and n > 0:
        return n
    client = getattr(executor, "_client", None)
    if client is not None:
        try:
            return max(1, int(sum(client.nthreads().values())))
        except Exception:  # noqa: BLE001 - any failure: fall back to the default
            return None
    return None


def _bounds(samples: int, shards: int) -> List[Tuple[int, int]]:
    shards = max(1, min(shards, samples))
    cuts = [samples * i // shards for i in range(shards + 1)]
    return [(a, b) for a, b in zip(cuts, cuts[1:]) if b > a]


def _lanes(lanes: Union[int, str], isa: str = "auto") -> str:
    """``lanes`` and ``isa`` as the core reads them: "WIDTH:ISA", the width
    "auto" or a number and the instruction set "auto" or a name (both
    checked there)."""
    if isinstance(lanes, bool) or not isinstance(lanes, (int, str)) or ":" in str(lanes):
        raise _excav.ParameterError(
            f"lanes: expected \"auto\" or one of 1, 2, 4, 8, 16, got {lanes!r}"
        )
    if not isinstance(isa, str) or ":" in isa:
        raise _excav.ParameterError(
            f"isa: expected \"auto\" or an instruction set name such as \"sse2\", got {isa!r}"
        )
    return f"{lanes}:{isa}"


class ProgressBar:
    """A progress display for ``sweep(..., progress=True)``, with no
    dependency: ``bar(done, total)`` redraws one line in place (a
    carriage return) on a terminal or in Jupyter, and prints a line every
    ``period`` seconds elsewhere (a log file); the count, share, rate and ETA."""

    def __init__(self, stream: Optional[TextIO] = None, period: float = 5.0) -> None:
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.inplace = bool(isatty and isatty()) or "ipykernel" in sys.modules
        self.period = 0.1 if self.inplace else period
        self.start = time.monotonic()
        self.last = -math.inf

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - self.last < self.period:
            return
        self.last = now
        el = now - self.start
        rate = done / el if el > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.inf
        frac = done / total if total else 1.0
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        status = f"{100 * frac:3.0f}% {done}/{total} samples  {rate:.1f}/s  ETA {eta_s}"
        if self.inplace:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r[{bar:<30}] {status} " + ("\n" if done >= total else ""))
        else:
            self.stream.write(f"progress: {status}  (elapsed {el:.0f} s)\n")
        self.stream.flush()


def _timeout(timeout: Any) -> Optional[float]:
    """``timeout`` in seconds (a finite number > 0), or None to wait."""
    if timeout is None:
        return None
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)):
        raise _excav.ParameterError(
            f"timeout: expected None or a number of seconds > 0, got {timeout!r}"
        )
    t = float(timeout)
    if not (math.isfinite(t) and t > 0):
        raise _excav.ParameterError(
            f"timeout: expected None or a finite number of seconds > 0, got {timeout!r}"
        )
    return t


def _csv_path(csv: Any, resume: Any) -> Optional[str]:
    """``csv`` as a path string (or None), checked with ``resume``."""
    if not isinstance(resume, bool):
        raise _excav.ParameterError(f"resume: expected True or False, got {resume!r}")
    if csv is None:
        if resume:
            raise _excav.ParameterError(
                "resume: resume=True continues the partial file of csv=PATH: give the same csv"
            )
        return None
    if not isinstance(csv, (str, os.PathLike)):
        raise TypeError(f"csv: expected a path (str or os.PathLike), got {type(csv).__name__}")
    return os.fspath(csv)


def _progress(progress: Any) -> Optional[Callable[[int, int], Any]]:
    """``progress`` as a callable (done, total), or None."""
    if progress is None or progress is False:
        return None
    if progress is True:
        return ProgressBar()
    if callable(progress):
        return cast(Callable[[int, int], Any], progress)
    raise _excav.ParameterError(
        f"progress: expected True, False, None or a callable (done, total), got {progress!r}"
    )


def sweep(
    scenario: ScenarioArg = "paper-moving",
    *,
    vary: VaryArg = None,
    samples: int = 200,
    seed: int = 1,
    controllers: Union[str, Sequence[str]] = ("pd", "compliance"),
    threads: Optional[int] = None,
    lanes: Union[int, str] = "auto",
    isa: str = "auto",
    executor: Optional[cf.Executor] = None,
    shards: Optional[int] = None,
    timeout: Optional[float] = None,
    progress: Union[bool, Callable[[int, int], Any], None] = None,
    csv: Union[str, "os.PathLike[str]", None] = None,
    resume: bool = False,
) -> "_excav.SweepResult":
    """Runs every controller on the same random soils and returns a SweepResult.

    - ``scenario``: a Scenario, a built-in name or a scenario file.
    - ``vary``: ``{key: distribution}`` (a Distribution such as
      ``Uniform(800, 1600)`` or ``Scale(Uniform(0.7, 1.3))``, a CLI text such as
      ``"*uniform(0.7,1.3)"``, or a number), or a list of the CLI's
      ``KEY=DIST`` strings; None: every soil K, B, M and S_dist coefficient
      × uniform(0.7, 1.3) (the CLI's default).
    - ``samples``, ``seed``: sample i depends only on (scenario, vary, seed, i).
    - ``controllers``: names, the first is the baseline of ``summary()["paired"]``.
    - ``threads``: worker threads here (default: every core); with an
      executor, threads per shard (default 1).
    - ``lanes``: digs stepped in lockstep on each thread, one per SIMD lane:
      ``"auto"`` (one register's worth on the widest instruction set the
      CPU has), or 1 (the scalar loop), 2, 4, 8 or 16. Digs the lane kernel
      does not cover run one at a time; the result is the same for any value.
    - ``isa``: the lane kernel's instruction set, ``"auto"`` (the widest the
      CPU has) or one it runs: ``"sse2"`` (the x86-64 baseline), ``"avx2"``,
      ``"avx512"``; ``lanes="auto"`` is then one register of it. For timing
      the kernels side by side: the result is the same for any value.
    - ``executor``: any ``concurrent.futures.Executor`` (thread or process
      pool, ``dask.distributed.Client.get_executor()``, ``excav.executors.RayExecutor()``): the
      sweep is cut into ``shards`` index ranges (default 4 per worker, or 8)
      run by ``excav._shards._run_shard`` and merged in index order — equal to
      the local sweep for any executor and shard count.
    - ``timeout``: seconds to wait for the whole sweep on an executor
      (``concurrent.futures.TimeoutError`` after it); None waits.

    - ``progress``: True shows a bar on stderr (on a terminal or in Jupyter;
      a line every 5 s elsewhere; see ``ProgressBar``), or a callable,
      called with (samples done, total) from the calling thread as the count
      moves (at most every 0.2 s locally; as each shard ends on an
      executor) and once at the end. An exception it raises stops the sweep.
    - ``csv``: a path: the rows of ``excav sweep --csv`` (the same bytes) are
      streamed in sample order to ``PATH.partial``, handed to the OS every
      2 s, and renamed ``PATH`` (with ``PATH.meta``) when the sweep is
      complete. An interrupted or killed sweep keeps ``PATH.partial``.
    - ``resume``: with ``csv``, continue the interrupted sweep of ``PATH``
      from the last complete sample of ``PATH.partial``; the same arguments
      are required (a partial file written by another sweep is refused, with
      the difference), and the result and the file equal an uninterrupted
      sweep's.

    Ctrl-C interrupts a sweep within about a second (KeyboardInterrupt), here
    or on an executor: the shards not yet started are cancelled, those
    running in this process's threads stop, and with ``csv`` the rows so far
    stay in ``PATH.partial`` (the exception's note says so).
    """
    specs = vary_specs(vary)
    names = _controllers(controllers)
    timeout = _timeout(timeout)
    csv_path = _csv_path(csv, resume)
    samples = _int("samples", samples, 1)
    seed = _int("seed", seed, 0, 2**64 - 1)
    if threads is not None:
        threads = _int("threads", threads, 1, 1024)
    lanes = _lanes(lanes, isa)
    report = _progress(progress)
    if executor is None:
        if shards is not None:
            raise _excav.ParameterError("shards: only with an executor")
        return _excav._sweep_local(
            scenario, specs, names, samples, seed, threads, lanes, report, csv_path, resume
        )
    if not isinstance(executor, cf.Executor) and not hasattr(executor, "submit"):
        raise TypeError(f"executor: expected a concurrent.futures.Executor, got {type(executor).__name__}")
    text, canonical = _excav._sweep_plan(scenario, specs, names, samples, seed)
    if shards is None:
        w = _workers(executor)
        shards = 4 * w if w else 8
    shards = _int("shards", shards, 1)
    per_shard = threads or 1
    parts: List[Any] = []
    first = 0
    stream = None
    if csv_path is not None:
        stream, earlier = _excav._sweep_csv_open(
            text, canonical, names, samples, seed, csv_path, resume
        )
        parts.append(earlier)
        first = len(earlier)
    token = _excav._sweep_token()
    futures: List["cf.Future[Any]"] = []
    try:
        for a, b in _bounds(samples - first, shards):
            futures.append(
                executor.submit(
                    _run_shard,
                    text,
                    canonical,
                    names,
                    samples,
                    seed,
                    first + a,
                    first + b,
                    per_shard,
                    lanes,
                    token,
                )
            )
        deadline = None if timeout is None else time.monotonic() + timeout
        done = first
        for f in futures:
            parts.append(_wait(f, deadline))
            if stream is not None:
                stream.push(parts[-1])
            if report is not None:
                done += len(parts[-1])
                report(done, samples)
    except BaseException as e:
        for f in futures:
            f.cancel()
        # Shards already running in this process's threads stop too.
        _excav._cancel_sweep(token)
        if stream is not None:
            kept = stream.interrupt()
            if kept is not None:
                e.add_note(
                    f"the rows so far are in {kept}: the same excav.sweep(...) call "
                    "with resume=True continues"
                )
        raise
    if stream is not None:
        stream.finish(
            f"excav.sweep(scenario, samples={samples}, seed={seed}, csv={csv_path!r}, executor=...)"
        )
    return _excav._sweep_merge(text, canonical, names, samples, seed, parts)


#: How often a sweep waiting on an executor looks for Ctrl-C and its deadline, s.
_POLL = 0.1


def _wait(f: "cf.Future[Any]", deadline: Optional[float]) -> Any:
    """``f.result()``, waking every ``_POLL`` seconds so that Ctrl-C (a
    KeyboardInterrupt raised by Python's handler between waits) and the
    deadline are seen promptly whatever the executor's future does."""
    while True:
        left = None if deadline is None else deadline - time.monotonic()
        if left is not None and left <= 0:
            return f.result(timeout=0)
        try:
            return f.result(timeout=_POLL if left is None else min(_POLL, left))
        except cf.TimeoutError:
            if f.done():
                raise
            continue

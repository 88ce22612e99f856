"""Executors for ``excav.sweep(..., executor=...)`` beyond the standard library's.

``concurrent.futures`` pools and Dask's ``client.get_executor()`` work as they
are. Ray has no ``concurrent.futures.Executor``, so this module gives one:

>>> import ray, excav                                  # doctest: +SKIP
>>> from excav.executors import RayExecutor            # doctest: +SKIP
>>> ray.init()  # or ray.init(address="auto") on a cluster   # doctest: +SKIP
>>> res = excav.sweep(sc, samples=100_000, executor=RayExecutor(), shards=400)  # doctest: +SKIP

ray is optional: it is imported when a ``RayExecutor`` is made.
"""

from __future__ import annotations

import concurrent.futures as cf
import inspect
import threading
from typing import Any, Callable, Dict, Optional, Set

__all__ = ["RayExecutor"]


def _call(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """fn(*args, **kwargs), as a Ray task for a callable that is not a function."""
    return fn(*args, **kwargs)


class RayExecutor(cf.Executor):
    """A ``concurrent.futures.Executor`` that runs each call as a Ray task.

    ``submit(fn, *args)`` wraps ``fn`` with ``ray.remote`` (once per
    function, with ``remote_options`` such as ``num_cpus=1``, the default)
    and returns the task's ``ObjectRef.future()``. Ray must be initialised
    (``ray.init(...)``) before the first ``submit``. ``max_workers`` is the
    cluster's CPU count over each task's ``num_cpus``, which ``excav.sweep``
    reads to choose its shard count. ``shutdown(cancel_futures=True)`` (and a
    sweep's timeout or Ctrl-C, which cancel their futures) cancels the Ray
    tasks still pending.
    """

    def __init__(self, **remote_options: Any) -> None:
        import ray  # optional dependency; ImportError here names it

        self._ray = ray
        self._options: Dict[str, Any] = {"num_cpus": 1, **remote_options}
        self._remote: Dict[Callable[..., Any], Any] = {}
        # The tasks not yet done (a done one is dropped, so that its result
        # is not pinned in Ray's object store for the executor's lifetime).
        self._pending: Set[Any] = set()
        self._lock = threading.Lock()
        self._shut = False

    @property
    def _max_workers(self) -> Optional[int]:
        """Tasks that fit at once (None before ``ray.init``)."""
        if not self._ray.is_initialized():
            return None
        cpus = float(self._ray.cluster_resources().get("CPU", 0))
        per = float(self._options.get("num_cpus", 1)) or 1.0
        return max(1, int(cpus // per)) if cpus > 0 else None

    max_workers = _max_workers

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> "cf.Future[Any]":
        with self._lock:
            if self._shut:
                raise RuntimeError("cannot submit after shutdown")
            if not inspect.isfunction(fn):
                # ray.remote takes Python functions only: a builtin, a
                # partial or a callable object travels as an argument.
                fn, args = _call, (fn, *args)
            remote = self._remote.get(fn)
            if remote is None:
                remote = self._ray.remote(**self._options)(fn)
                self._remote[fn] = remote
            ref = remote.remote(*args, **kwargs)
            self._pending.add(ref)
        fut = ref.future()
        ray = self._ray

        def on_done(f: "cf.Future[Any]") -> None:
            with self._lock:
                self._pending.discard(ref)
            if f.cancelled():  # a cancelled future: stop the task too
                try:
                    ray.cancel(ref)
                except Exception:  # noqa: BLE001 - the task may be done already
                    pass

        fut.add_done_callback(on_done)
        return fut

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            self._shut = True
            refs, self._pending = list(self._pending), set()
        if cancel_futures:
            for ref in refs:
                try:
                    self._ray.cancel(ref)
                except Exception:  # noqa: BLE001 - finished tasks cannot be cancelled
                    pass
        elif wait and refs:
            self._ray.wait(refs, num_returns=len(refs))

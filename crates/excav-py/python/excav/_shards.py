"""The unit of work of a distributed sweep: one shard of sample indices.

``_run_shard`` is a module-level function, so executors (process pools,
Dask, Ray) pickle it by reference; its arguments and its return value are
plain data (str, lists, ints, floats), never an excav object. ``excav`` must
be installed on the workers.
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Tuple, Union

from . import _excav

__all__ = ["_run_shard"]

Drawn = List[Union[float, str]]
RunOut = Tuple[Optional[List[float]], str, Optional[str]]
Sample = Tuple[int, Drawn, List[RunOut]]


def _run_shard(
    scenario_text: str,
    vary_specs: Sequence[str],
    controllers: Sequence[str],
    samples: int,
    seed: int,
    start: int,
    end: int,
    threads: int = 1,
    lanes: str = "auto",
    token: Optional[int] = None,
) -> List[Sample]:
    """Runs samples ``start..end`` of the sweep (scenario text, ``KEY=DIST``
    specs, controller names, total samples, seed) on ``threads`` threads of
    ``lanes`` digs in lockstep ("auto" or a width, optionally ":ISA", the
    lane kernel's instruction set). ``token`` names the
    sweep, whose caller stops the shards running in its own process with
    ``_excav._cancel_sweep(token)`` (elsewhere it has no effect).

    Returns, per sample, ``(index, drawn values, [(metrics or None, status,
    error message or None) per controller])``; metrics are the values of
    ``excav.METRICS`` followed by ``t_end``.
    """
    return _excav._sweep_shard(
        scenario_text,
        list(vary_specs),
        list(controllers),
        samples,
        seed,
        start,
        end,
        threads,
        lanes,
        token,
    )

"""Sweeps on other people's executors equal the local sweep exactly.

A sweep is cut into shards of sample indices, each run by the module-level
``excav._shards._run_shard`` (plain data in and out), and merged in index
order. Sample i depends only on (scenario, vary, seed, i), so the result
must be identical — every drawn value and metric, bit for bit, and the CSV
bytes — for a thread pool, a process pool (real pickling), Dask with
processes=False (a module fixture) and processes=True, any shard count, and
a Ray-style adapter that only implements ``submit``. Every wait has a
timeout (a result that cannot be serialised would otherwise hang Dask).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from pathlib import Path

import pytest

import excav
from excav._shards import _run_shard

TIMEOUT = 300.0
SAMPLES = 64
SEED = 2024


def _vary():
    return {
        "soil.k_x": excav.Uniform(800, 1600),
        "soil.b_x": excav.Scale(excav.Uniform(0.7, 1.3)),
        "soil.k_y": excav.Scale(excav.LogNormal(0.0, 0.1)),
    }


@pytest.fixture(scope="module")
def short_sc() -> excav.Scenario:
    return excav.Scenario.builtin("paper-moving").with_({"path.duration": 3, "path.hold": 0.5})


@pytest.fixture(scope="module")
def local(short_sc) -> excav.SweepResult:
    return excav.sweep(short_sc, vary=_vary(), samples=SAMPLES, seed=SEED)


def _csv(res: excav.SweepResult, tmp_path: Path, name: str) -> bytes:
    p = tmp_path / f"{name}.csv"
    res.write_csv(p)
    return p.read_bytes()


def _assert_same(res: excav.SweepResult, local: excav.SweepResult, tmp_path: Path) -> None:
    assert res == local
    for name in local.columns:
        a, b = list(res[name]), list(local[name])
        assert len(a) == len(b) and all(x == y or (x != x and y != y) for x, y in zip(a, b)), name
    assert _csv(res, tmp_path, "ours") == _csv(local, tmp_path, "local")


def test_shard_function_returns_plain_data(short_sc):
    import pickle

    text, specs = excav._excav._sweep_plan(short_sc, None, ["pd"], 4, 1)
    out = _run_shard(text, specs, ["pd"], 4, 1, 1, 3)
    assert [s[0] for s in out] == [1, 2]
    index, drawn, runs = out[0]
    assert all(isinstance(v, float) for v in drawn)
    metrics, status, err = runs[0]
    assert status == "ok" and err is None and len(metrics) == len(excav.METRICS) + 1
    assert pickle.loads(pickle.dumps(out)) == out


@pytest.mark.parametrize("shards", [None, 1, 3, 7, SAMPLES])
def test_thread_pool_equals_local(short_sc, local, tmp_path, shards):
    with cf.ThreadPoolExecutor(2) as ex:
        res = excav.sweep(
            short_sc, vary=_vary(), samples=SAMPLES, seed=SEED, executor=ex, shards=shards, timeout=TIMEOUT
        )
    _assert_same(res, local, tmp_path)


def test_process_pool_equals_local(short_sc, local, tmp_path):
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(2, mp_context=ctx) as ex:
        res = excav.sweep(
            short_sc, vary=_vary(), samples=SAMPLES, seed=SEED, executor=ex, shards=5, timeout=TIMEOUT
        )
    _assert_same(res, local, tmp_path)


class SubmitOnly(cf.Executor):
    """The shape of the Ray adapter in docs/python.md: only `submit`, futures from elsewhere."""

    def __init__(self):
        self.calls = 0

    def submit(self, fn, /, *args, **kwargs):
        self.calls += 1
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001
            f.set_exception(e)
        return f


def test_any_executor_with_submit_equals_local(short_sc, local, tmp_path):
    ex = SubmitOnly()
    res = excav.sweep(short_sc, vary=_vary(), samples=SAMPLES, seed=SEED, executor=ex, timeout=TIMEOUT)
    assert ex.calls == 8  # the default: 8 shards when the executor does not say its workers
    _assert_same(res, local, tmp_path)


def test_bad_input_fails_before_anything_is_submitted(short_sc):
    ex = SubmitOnly()
    with pytest.raises(excav.ParameterError, match="soil.kx"):
        excav.sweep(short_sc, vary={"soil.kx": excav.Uniform(1, 2)}, samples=4, executor=ex)
    with pytest.raises(excav.ParameterError, match="shards"):
        excav.sweep(short_sc, samples=4, executor=ex, shards=0)
    with pytest.raises(excav.ParameterError, match="shards"):
        excav.sweep(short_sc, samples=4, shards=2)
    assert ex.calls == 0


class Never(cf.Executor):
    """An executor whose futures never complete."""

    def __init__(self):
        self.futures = []

    def submit(self, fn, /, *args, **kwargs):
        f: cf.Future = cf.Future()
        self.futures.append(f)
        return f


def test_timeout_cancels_the_shards(short_sc):
    ex = Never()
    with pytest.raises(cf.TimeoutError):
        excav.sweep(short_sc, samples=4, executor=ex, shards=2, timeout=0.2)
    assert len(ex.futures) == 2 and all(f.cancelled() for f in ex.futures)


# --------------------------------------------------------------------------- Dask

@pytest.fixture(scope="module")
def distributed():
    return pytest.importorskip("distributed", reason="dask.distributed is not installed")


@pytest.fixture(scope="module")
def dask_client(distributed):
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_dask_in_process_equals_local(short_sc, local, tmp_path, dask_client):
    ex = dask_client.get_executor()
    assert isinstance(ex, cf.Executor)
    res = excav.sweep(short_sc, vary=_vary(), samples=SAMPLES, seed=SEED, executor=ex, timeout=TIMEOUT)
    _assert_same(res, local, tmp_path)
    res3 = excav.sweep(
        short_sc, vary=_vary(), samples=SAMPLES, seed=SEED, executor=ex, shards=3, timeout=TIMEOUT
    )
    assert res3 == local


def test_dask_worker_processes_equal_local(short_sc, local, tmp_path, distributed):
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster, distributed.Client(cluster) as client:
        res = excav.sweep(
            short_sc,
            vary=_vary(),
            samples=SAMPLES,
            seed=SEED,
            executor=client.get_executor(),
            timeout=TIMEOUT,
        )
        # A failing shard's exception crosses back with its type (it pickles).
        fut = client.get_executor().submit(
            _run_shard, "soil.kx = 1\n", [], ["pd"], 2, 1, 0, 2
        )
        with pytest.raises(excav.ParameterError, match="soil.k_x"):
            fut.result(timeout=TIMEOUT)
    _assert_same(res, local, tmp_path)


# --------------------------------------------------------------------------- Ray

@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray", reason="ray is not installed")
    # A local Ray of 2 worker CPUs, quiet (no dashboard, no worker log relay).
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def test_ray_executor_on_two_workers_equals_local(short_sc, local, tmp_path, ray_local):
    from excav.executors import RayExecutor

    ex = RayExecutor()
    assert isinstance(ex, cf.Executor) and ex.max_workers == 2
    res = excav.sweep(short_sc, vary=_vary(), samples=SAMPLES, seed=SEED, executor=ex, timeout=TIMEOUT)
    _assert_same(res, local, tmp_path)
    # The shards ran in Ray's worker processes, not in this one.
    pids = ex.submit(os.getpid).result(timeout=TIMEOUT)
    assert pids != os.getpid()
    # A failing shard's exception crosses back with its type (it pickles).
    fut = ex.submit(_run_shard, "soil.kx = 1\n", [], ["pd"], 2, 1, 0, 2)
    with pytest.raises(excav.ParameterError, match="soil.k_x"):
        fut.result(timeout=TIMEOUT)
    ex.shutdown()
    with pytest.raises(RuntimeError, match="shutdown"):
        ex.submit(os.getpid)

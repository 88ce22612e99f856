"""Run.to_pandas and SweepResult.to_pandas (pandas optional), and the paired
section of SweepResult.summary(), which ranks only lower-is-better metrics."""

from __future__ import annotations

import math
import sys

import pytest

import excav

pd = pytest.importorskip("pandas")
np = pytest.importorskip("numpy")


def test_run_to_pandas_holds_every_column_exactly(short):
    run = excav.simulate(short, controller="compliance", every=7)
    df = run.to_pandas()
    assert list(df.columns) == run.columns and len(df) == len(run)
    assert df.index.name == "record"
    for c in run.columns:
        assert np.array_equal(df[c].to_numpy(), np.asarray(run[c])), c
    # The frame owns its values: the run can go.
    first = float(df["tip_y"].iloc[0])
    del run
    assert df["tip_y"].iloc[0] == first


def test_sweep_to_pandas_holds_drawn_values_metrics_and_statuses(short):
    # A τ_f far below the stability bound makes every compliance run fail.
    res = excav.sweep(
        short.with_(control__compliance__tau_f=0.005),
        vary={"soil.k_x": excav.Uniform(800, 1600), "soil.setpoint": excav.Choice(["fixed", "moving"])},
        samples=5,
        seed=2,
    )
    df = res.to_pandas()
    assert list(df.columns) == res.columns and len(df) == 5 and df.index.name == "sample"
    assert np.array_equal(df["soil.k_x"].to_numpy(), np.asarray(res["soil.k_x"]))
    assert list(df["soil.setpoint"]) == res["soil.setpoint"]
    assert np.array_equal(df["pd.max_depth_err"].to_numpy(), np.asarray(res["pd.max_depth_err"]))
    assert list(df["pd.status"]) == ["ok"] * 5
    failed = df["compliance.status"] != "ok"
    assert failed.all(), list(df["compliance.status"])
    assert df.loc[failed, "compliance.max_depth_err"].isna().all()
    assert df["compliance.error"].str.len().gt(0).all()


def test_to_pandas_without_pandas_says_how_to_get_it(short, monkeypatch):
    run = excav.simulate(short, controller="pd", every=100)
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now fails
    with pytest.raises(ImportError, match=r"Run.to_pandas needs pandas.*pip install pandas"):
        run.to_pandas()


def test_paired_summary_ranks_only_lower_is_better_metrics(short):
    res = excav.sweep(short, vary={"soil.k_x": excav.Uniform(800, 1600)}, samples=4, seed=1,
                      controllers=["pd", "compliance", "adaptive"])
    s = res.summary()
    lower = ["max_depth_err", "rms_depth_err", "final_x_err", "peak_force_x", "peak_force_y",
             "time_saturated", "blocked_time"]
    assert s["paired_metrics"] == lower
    for c in ("compliance", "adaptive"):
        assert list(s["paired"][c]) == lower
        assert "compliance_y" not in s["paired"][c] and "failures" not in s["paired"][c]
        p = s["paired"][c]["max_depth_err"]
        base, it = res["pd", "max_depth_err"], res[c, "max_depth_err"]
        assert p["share_better"] == sum(b < a for a, b in zip(base, it)) / 4
        diffs = sorted(a - b for a, b in zip(base, it))
        assert math.isclose(p["median_improvement"], (diffs[1] + diffs[2]) / 2)
    assert set(s["stats"]["pd"]) == set(excav.METRICS)

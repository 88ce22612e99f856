"""excav.plot: the paper's figures (camera-ready: single-column, SI units on
every axis, legends clear of the data), plots from a CSV without
re-simulating, and the sweep figure (integer count ticks, every controller
paired with the reference)."""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import excav
from conftest import _find_binary

mpl = pytest.importorskip("matplotlib")
mpl.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

UNIT = re.compile(r"\[(m|s|N|m/N|cm)\]$")


def _check_camera_ready(fig) -> None:
    """One axes at single-column width; both labels end in an SI unit; the
    legend (if any) lies outside the axes, so it covers no data."""
    w, _ = fig.get_size_inches()
    assert w == pytest.approx(excav.plot.COLUMN_WIDTH)
    (ax,) = fig.axes
    assert UNIT.search(ax.get_xlabel()), ax.get_xlabel()
    assert UNIT.search(ax.get_ylabel()), ax.get_ylabel()
    assert ax.get_legend() is None  # moved to the figure
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    box = ax.get_window_extent(r)
    for leg in fig.legends:
        lb = leg.get_window_extent(r)
        assert lb.y0 >= box.y1 - 1, (lb, box)  # above the plot area
        assert lb.x0 >= -1 and lb.x1 <= fig.bbox.x1 + 1  # inside the figure


def test_paper_figures_in_every_format(tmp_path):
    stems = [f[0] for f in excav.plot.PAPER_FIGURES]
    assert [s[:5] for s in stems[:10]] == [f"fig{n:02d}" for n in range(9, 19)]
    for fmt in ("pdf", "svg", "png"):
        paths = excav.plot.paper_figures(tmp_path / fmt, format=fmt, every=50)
        assert [p.name for p in paths] == [f"{s}.{fmt}" for s in stems]
        for p in paths:
            assert p.stat().st_size > 2000, p
    head = (tmp_path / "pdf" / "fig09_fixed_pd_path.pdf").read_bytes()[:5]
    assert head == b"%PDF-"
    assert (tmp_path / "png" / "fig14_moving_pd_force.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ET.parse(tmp_path / "svg" / "fig16_moving_compliance_accommodation.svg")  # well-formed
    with pytest.raises(ValueError, match="format"):
        excav.plot.paper_figures(tmp_path, format="jpg")
    with pytest.raises(ValueError, match="every"):
        excav.plot.paper_figures(tmp_path, every=0)


@pytest.mark.parametrize("what", ["path", "depth", "force", "accommodation", "beta"])
def test_each_paper_figure_is_camera_ready(short, what):
    runs = {c: excav.simulate(short, controller=c, every=10) for c in ("pd", "compliance")}
    fig = excav.plot.paper_figure(what, runs)
    _check_camera_ready(fig)
    plt.close(fig)
    with pytest.raises(ValueError, match="what"):
        excav.plot.paper_figure("torque", runs)


def test_a_run_csv_plots_without_resimulating(short, tmp_path):
    run = excav.simulate(short, controller="compliance", every=5)
    run.write_csv(tmp_path / "c.csv")
    back = excav.plot.from_csv(tmp_path / "c.csv")
    assert back.controller == "compliance" and back.columns == run.columns
    for c in ("t_s", "tip_y", "x_f", "f_x"):
        assert list(back[c]) == list(run[c]), c
    fig = excav.plot.paper_figure("accommodation", back)
    # The drawn line is the CSV's data.
    line = fig.axes[0].get_lines()[0]
    assert list(line.get_ydata()) == list(run["x_f"])
    plt.close(fig)
    excav.plot.run_figure(back)
    plt.close("all")
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="t_s"):
        excav.plot.from_csv(tmp_path / "bad.csv")


def test_paper_csv_dir_output_redraws_the_figures(tmp_path):
    exe = _find_binary()
    if exe is None:
        pytest.skip("no excav binary")
    d = tmp_path / "csv"
    p = subprocess.run([str(exe), "paper", "--csv-dir", str(d), "--every", "50"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    paths = excav.plot.paper_figures(tmp_path / "fig", format="png", csv_dir=d)
    assert len(paths) == len(excav.plot.PAPER_FIGURES)
    # The moving/PD path drawn from the CSV is the CLI's data.
    back = excav.plot.from_csv(d / "paper-moving-pd.csv")
    assert back.controller == "pd" and len(back["t_s"]) == 70_000 // 50 + 1


def test_sweep_figure_pairs_every_controller_with_the_reference(short):
    res = excav.sweep(short, samples=5, seed=1, controllers=["pd", "compliance", "adaptive"])
    fig = excav.plot.sweep_figure(res)
    w, h = fig.get_size_inches()
    assert w == pytest.approx(7.0) and h < 9.7  # fits a page
    visible = [a for a in fig.axes if a.get_visible()]
    assert len(visible) == 3 + 2
    scatters = visible[3:]
    assert [a.get_ylabel().split(":")[0] for a in scatters] == ["compliance", "adaptive"]
    assert all(a.get_xlabel().startswith("pd: max depth error [cm]") for a in scatters)
    fig.canvas.draw()
    for a in visible[:3]:  # histogram counts on integer ticks
        ticks = a.get_yticks()
        assert all(float(t).is_integer() for t in ticks), ticks
        # Readable names, not the metric keys.
        assert a.get_ylabel() == "samples" and a.get_xlabel().split(" [")[0] not in excav.METRICS
    plt.close(fig)


def test_path_error_draws_the_normal_error_and_the_lag():
    run = excav.simulate(excav.Scenario.builtin("dig-cycle").with_({"path.time_scale": 0.1}),
                         controller="pd", every=20)
    ax = excav.plot.path_error({"pd": run})
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels[:2] == ["pd normal", "pd lag"]
    normal = ax.get_lines()[0].get_ydata()
    assert list(normal) == list(run["normal_err"])
    plt.close(ax.figure)

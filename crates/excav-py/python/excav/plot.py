"""Plots of runs (the paper's figures) and sweeps, with matplotlib.

matplotlib is imported only when a plot is drawn; without it these functions
raise ImportError saying how to install it (``pip install matplotlib``).
Every function takes an optional ``ax`` (a matplotlib Axes) and returns the
Axes it drew on; the ``*_figure`` functions return a Figure.

For a Run (Figs. 9-18 of the paper): ``tip_path`` (y vs x with the desired
path), ``tip_force`` (F_c vs t), ``accommodation`` (x_f, y_f vs t), ``beta``
(β vs t) and ``run_figure`` (all four); ``path_error`` (the errors normal
to and along any path vs t, for waypoint and file paths). Pass several runs as a dict
``{label: run}`` to overlay them (e.g. PD against compliance).

``paper_figures(out_dir, format)`` redraws the paper's result figures (Figs.
9-18, fixed and moving set point) camera-ready at single-column width;
``paper_figure(what, runs)`` draws one; ``from_csv(path)`` reads any run CSV
excav wrote (``excav paper --csv-dir``) back for these functions, without
re-simulating.

For a SweepResult: ``histogram`` (a metric per controller), ``paired_scatter``
(a controller against the baseline on the same soils) and ``sweep_figure``
(histograms, and every controller paired with the first).
"""

from __future__ import annotations

import collections.abc as _abc
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from . import _excav

if TYPE_CHECKING:
    from ._excav import Run, SweepResult

__all__ = [
    "PAPER_FIGURES",
    "CsvRun",
    "from_csv",
    "paper_figure",
    "paper_figures",
    "depth_error",
    "path_error",
    "tip_path",
    "tip_force",
    "accommodation",
    "beta",
    "run_figure",
    "histogram",
    "paired_scatter",
    "sweep_figure",
]

#: A run to plot: a Run, or a CSV read back with ``from_csv``.
RunLike = Union["Run", "CsvRun"]
#: One run, or several by label.
Runs = Union[RunLike, Mapping[str, RunLike]]

# Units and scale for metric axes.
_UNITS: Dict[str, Tuple[str, float]] = {
    "max_depth_err": ("cm", 100.0),
    "rms_depth_err": ("cm", 100.0),
    "final_x_err": ("cm", 100.0),
    "peak_force_x": ("N", 1.0),
    "peak_force_y": ("N", 1.0),
    "failures": ("", 1.0),
    "max_x_f": ("cm", 100.0),
    "max_y_f": ("cm", 100.0),
    "joint_work": ("J", 1.0),
    "compliance_x": ("m/N", 1.0),
    "compliance_y": ("m/N", 1.0),
    "time_saturated": ("s", 1.0),
    "blocked_time": ("s", 1.0),
    "max_normal_err": ("cm", 100.0),
    "rms_normal_err": ("cm", 100.0),
    "max_lag": ("cm", 100.0),
    "rms_lag": ("cm", 100.0),
}


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - exercised without matplotlib
        raise ImportError(
            "excav.plot needs matplotlib: pip install matplotlib"
        ) from e
    return plt


def _axes(ax: Any) -> Any:
    if ax is not None:
        return ax
    return _pyplot().subplots()[1]


def _runs(runs: Runs) -> Dict[str, RunLike]:
    if isinstance(runs, CsvRun):
        return {runs.controller: runs}
    if isinstance(runs, Mapping):
        return dict(runs)
    return {runs.controller: runs}


# Readable names of the metrics, for axis labels and titles.
_NAMES: Dict[str, str] = {
    "max_depth_err": "max depth error",
    "rms_depth_err": "RMS depth error",
    "final_x_err": "final x error",
    "peak_force_x": "peak |F_x|",
    "peak_force_y": "peak |F_y|",
    "failures": "soil failures",
    "max_x_f": "max |x_f|",
    "max_y_f": "max |y_f|",
    "joint_work": "joint work",
    "compliance_x": "apparent compliance C_x",
    "compliance_y": "apparent compliance C_y",
    "time_saturated": "time saturated",
    "rock_breakouts": "rock breakouts",
    "blocked_time": "time blocked",
    "max_normal_err": "max error normal to the path",
    "rms_normal_err": "RMS error normal to the path",
    "max_lag": "max lag along the path",
    "rms_lag": "RMS lag along the path",
}


def _label(name: str) -> str:
    unit, _ = _UNITS.get(name, ("", 1.0))
    text = _NAMES.get(name, name)
    return f"{text} [{unit}]" if unit else text


def tip_path(runs: Runs, *, ax: Any = None, desired: bool = True) -> Any:
    """Tip path y vs x (m) with the desired path (Figs. 9, 13, 15)."""
    ax = _axes(ax)
    items = _runs(runs)
    for label, r in items.items():
        ax.plot(r["tip_x"], r["tip_y"], label=f"tip ({label})")
    if desired and items:
        r = next(iter(items.values()))
        ax.plot(r["tip_x_des"], r["tip_y_des"], "k--", label="desired")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Tip path")
    ax.invert_xaxis()
    ax.legend()
    return ax


def _pair(runs: Runs, ax: Any, cols: Tuple[str, str], names: Tuple[str, str], ylabel: str, title: str) -> Any:
    """Two columns of each run against time on one axes."""
    ax = _axes(ax)
    for label, r in _runs(runs).items():
        for col, name in zip(cols, names):
            ax.plot(r["t_s"], r[col], label=f"{name} ({label})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    return ax


def tip_force(runs: Runs, *, ax: Any = None) -> Any:
    """Measured tip force F_c,x and F_c,y (N, bucket on soil) vs time (Figs. 12, 14, 17)."""
    return _pair(runs, ax, ("f_x", "f_y"), ("F_x", "F_y"), "tip force [N]", "Tip force")


def accommodation(runs: Runs, *, ax: Any = None) -> Any:
    """Position accommodation x_f and y_f (m) vs time (Figs. 10, 16)."""
    return _pair(runs, ax, ("x_f", "y_f"), ("x_f", "y_f"), "accommodation [m]", "Position accommodation")


def beta(runs: Runs, *, ax: Any = None) -> Any:
    """The nonlinear gain β_x, β_y (m/N) vs time (Fig. 18)."""
    return _pair(runs, ax, ("beta_x", "beta_y"), ("beta_x", "beta_y"), "beta [m/N]", "Nonlinear compliance gain")


def run_figure(runs: Runs, *, title: Optional[str] = None) -> Any:
    """A 2×2 Figure: tip path, tip force, accommodation, β."""
    plt = _pyplot()
    fig, axs = plt.subplots(2, 2, figsize=(12, 8), layout="constrained")
    tip_path(runs, ax=axs[0][0])
    tip_force(runs, ax=axs[0][1])
    accommodation(runs, ax=axs[1][0])
    beta(runs, ax=axs[1][1])
    if title:
        fig.suptitle(title)
    return fig


def depth_error(runs: Runs, *, ax: Any = None) -> Any:
    """Depth error y_tip − y_des (m, positive: shallower) vs time (Figs. 9,
    11, 13 and 15 as an error)."""
    ax = _axes(ax)
    for label, r in _runs(runs).items():
        ax.plot(r["t_s"], r["depth_err"], label=label)
    ax.axhline(0.0, color="k", linewidth=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("depth error [m]")
    ax.set_title("Depth error")
    ax.legend()
    return ax


def path_error(runs: Runs, *, ax: Any = None) -> Any:
    """Tracking error normal to the path (solid; m, positive: above it) and
    lag along it (dashed; m, positive: trailing) vs time: the depth error of
    any path (on a level trench the normal error is the depth error)."""
    ax = _axes(ax)
    for label, r in _runs(runs).items():
        (line,) = ax.plot(r["t_s"], r["normal_err"], label=f"{label} normal")
        ax.plot(r["t_s"], r["lag"], linestyle="--", color=line.get_color(), label=f"{label} lag")
    ax.axhline(0.0, color="k", linewidth=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("error [m]")
    ax.set_title("Error normal to and along the path")
    ax.legend()
    return ax


def _finite_scaled(col: Any, scale: float) -> List[float]:
    return [v * scale for v in col if v == v]


def _integer_ticks(axis: Any) -> None:
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True))


def histogram(
    result: "SweepResult",
    metric: str = "max_depth_err",
    *,
    ax: Any = None,
    bins: int = 30,
) -> Any:
    """Histogram of ``metric`` per controller over the samples (failed runs
    left out), counts on integer ticks."""
    ax = _axes(ax)
    _, scale = _UNITS.get(metric, ("", 1.0))
    data = {c: _finite_scaled(result[c, metric], scale) for c in result.controllers}
    every = [v for vs in data.values() for v in vs]
    edges: Any = bins
    if every and max(every) > min(every):  # common bins, so the bars compare
        lo, hi = min(every), max(every)
        edges = [lo + (hi - lo) * i / bins for i in range(bins + 1)]
    for c, vs in data.items():
        ax.hist(vs, bins=edges, alpha=0.5, label=c)
    _integer_ticks(ax.yaxis)
    ax.set_xlabel(_label(metric))
    ax.set_ylabel("samples")
    ax.set_title(f"{_NAMES.get(metric, metric)}, {len(result)} soils")
    ax.legend()
    return ax


def paired_scatter(
    result: "SweepResult",
    metric: str = "max_depth_err",
    *,
    controller: Optional[str] = None,
    ax: Any = None,
) -> Any:
    """``metric`` of ``controller`` (default: the second) against the baseline
    (the first) on the same soils, with the line y = x: points below it are
    soils where ``controller`` does better."""
    ax = _axes(ax)
    ctrls = result.controllers
    if len(ctrls) < 2:
        raise ValueError("paired_scatter needs a sweep of two or more controllers")
    other = controller or ctrls[1]
    if other not in ctrls[1:]:
        raise ValueError(f"controller: expected one of {ctrls[1:]}, got {other!r}")
    base = ctrls[0]
    _, scale = _UNITS.get(metric, ("", 1.0))
    xs, ys = [], []
    for a, b in zip(result[base, metric], result[other, metric]):
        if a == a and b == b:
            xs.append(a * scale)
            ys.append(b * scale)
    ax.scatter(xs, ys, s=8, alpha=0.6, label="a soil")
    if xs:
        lo, hi = min(xs + ys), max(xs + ys)
        ax.plot([lo, hi], [lo, hi], "k--", linewidth=1, label="y = x (equal)")
        ax.legend()
    if metric == "failures":
        _integer_ticks(ax.xaxis)
        _integer_ticks(ax.yaxis)
    ax.set_xlabel(f"{base}: {_label(metric)}")
    ax.set_ylabel(f"{other}: {_label(metric)}")
    ax.set_title(f"{other} against {base}, same soils")
    return ax


def sweep_figure(
    result: "SweepResult",
    metrics: Sequence[str] = ("max_depth_err", "rms_depth_err", "peak_force_x"),
    *,
    width: float = 7.0,
) -> Any:
    """A page-wide Figure (``width`` inches, 7 by default): a histogram per
    metric, then, for every controller after the first, its paired scatter
    against the first (the reference) on the first metric. Three panels to a
    row."""
    plt = _pyplot()
    others = result.controllers[1:]
    n = len(metrics) + len(others)
    cols = min(3, n)
    rows = -(-n // cols)
    fig, axs = plt.subplots(
        rows, cols, figsize=(width, width / cols * 0.9 * rows), layout="constrained", squeeze=False
    )
    flat = [a for row in axs for a in row]
    for ax, m in zip(flat, metrics):
        histogram(result, m, ax=ax)
    for ax, c in zip(flat[len(metrics):], others):
        paired_scatter(result, metrics[0], controller=c, ax=ax)
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig


class CsvRun(_abc.Mapping):  # type: ignore[type-arg]
    """A run read back from a CSV that excav wrote (``excav run --csv``,
    ``excav paper --csv-dir``, ``Run.write_csv``): its columns by name (numpy
    arrays when numpy is there, else lists of floats), ``columns``,
    ``controller`` and ``scenario_text`` from the ``.meta`` sidecar when it is
    beside the file (read as a scenario, as ``--scenario FILE.meta`` does). Every plot function takes it where it takes a Run."""

    def __init__(self, path: Union[str, "os.PathLike[str]"]) -> None:
        import csv

        self.path = Path(path)
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows:
            raise ValueError(f"{self.path}: empty, not an excav CSV")
        header, body = rows[0], rows[1:]
        if "t_s" not in header:
            raise ValueError(f"{self.path}: no t_s column, not an excav run CSV (header {header[:4]}...)")
        try:
            cols = [[float(r[i]) for r in body] for i in range(len(header))]
        except (ValueError, IndexError) as e:
            raise ValueError(f"{self.path}: a row is not {len(header)} numbers: {e}") from None
        try:
            import numpy as np

            self._cols: Dict[str, Any] = {h: np.asarray(c) for h, c in zip(header, cols)}
        except ImportError:  # pragma: no cover - numpy comes with matplotlib
            self._cols = dict(zip(header, cols))
        self.columns: List[str] = header
        meta = Path(str(self.path) + ".meta")
        self.scenario_text: Optional[str] = None
        self.controller = self.path.stem
        if meta.exists():
            self.scenario_text = meta.read_text()
            self.controller = str(_excav.Scenario.from_file(meta).get("control.controller"))

    def __getitem__(self, name: str) -> Any:
        try:
            return self._cols[name]
        except KeyError:
            raise KeyError(f"no column {name!r} in {self.path}") from None

    def __iter__(self) -> Any:
        return iter(self.columns)

    def __len__(self) -> int:
        return len(self.columns)

    def __repr__(self) -> str:
        n = len(self._cols["t_s"])
        return f"<excav.plot.CsvRun {self.path.name} controller={self.controller} rows={n}>"


def from_csv(path: Union[str, "os.PathLike[str]"]) -> CsvRun:
    """A run CSV read back for plotting, without re-simulating: e.g.
    ``plot.run_figure(plot.from_csv("paper-csv/paper-moving-pd.csv"))``."""
    return CsvRun(path)


# --------------------------------------------------------------------------- the paper's figures

#: The paper's result figures: (file stem, set point, controllers, what, caption).
PAPER_FIGURES: List[Tuple[str, str, Tuple[str, ...], str, str]] = [
    ("fig09_fixed_pd_path", "fixed", ("pd",), "path", "Path of bucket using PD control (fixed set point)"),
    ("fig10_fixed_compliance_accommodation", "fixed", ("compliance",), "accommodation",
     "Change in path due to nonlinear compliance control (fixed set point)"),
    ("fig11_fixed_compliance_path", "fixed", ("compliance",), "path",
     "Path of bucket using nonlinear compliance control (fixed set point)"),
    ("fig12_fixed_compliance_beta", "fixed", ("compliance",), "beta",
     "Proportional compliance gain β (fixed set point)"),
    ("fig13_moving_pd_path", "moving", ("pd",), "path", "Path of bucket using PD control (moving set point)"),
    ("fig14_moving_pd_force", "moving", ("pd",), "force", "Tip force F_c, PD control (moving set point)"),
    ("fig15_moving_compliance_path", "moving", ("compliance",), "path",
     "Path of bucket under compliance control (moving set point)"),
    ("fig16_moving_compliance_accommodation", "moving", ("compliance",), "accommodation",
     "Change in desired path due to compliance control (moving set point)"),
    ("fig17_moving_compliance_force", "moving", ("compliance",), "force",
     "Tip force F_c, compliance control (moving set point)"),
    ("fig18_moving_compliance_beta", "moving", ("compliance",), "beta",
     "Proportional compliance gain β (moving set point)"),
    ("depth_error_fixed", "fixed", ("pd", "compliance"), "depth", "Depth error, PD and compliance (fixed set point)"),
    ("depth_error_moving", "moving", ("pd", "compliance"), "depth",
     "Depth error, PD and compliance (moving set point)"),
]

#: Single-column width of a journal page, inches.
COLUMN_WIDTH = 3.5


def _paper_axes(plt: Any) -> Tuple[Any, Any]:
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.6), layout="constrained")
    return fig, ax


def _legend_above(fig: Any, ax: Any) -> None:
    """The axes' legend moved above the plot area, clear of the data."""
    leg = ax.get_legend()
    if leg is None:
        return
    handles, labels = ax.get_legend_handles_labels()
    leg.remove()
    # As many columns as fit the figure's width (at most 3).
    for ncols in range(min(len(labels), 3), 0, -1):
        legend = fig.legend(handles, labels, loc="outside upper center", ncols=ncols, frameon=False)
        fig.canvas.draw()
        box = legend.get_window_extent(fig.canvas.get_renderer())
        if ncols == 1 or (box.x0 >= 0 and box.x1 <= fig.bbox.x1):
            return
        legend.remove()


def paper_figure(what: str, runs: Runs) -> Any:
    """One figure of the paper's kind for ``runs`` (a Run, a ``from_csv``
    run, or ``{label: run}``): ``what`` is "path" (tip path y vs x against the
    desired path), "depth" (depth error vs t), "force" (F_c,x and F_c,y vs t),
    "accommodation" (x_f, y_f vs t) or "beta" (β_x, β_y vs t); single-column
    size, SI units on both axes, the legend above the plot."""
    plt = _pyplot()
    draw = {"path": tip_path, "depth": depth_error, "force": tip_force,
            "accommodation": accommodation, "beta": beta}
    if what not in draw:
        raise ValueError(f"what: expected one of {sorted(draw)}, got {what!r}")
    with plt.rc_context({"font.size": 8, "axes.titlesize": 8, "legend.fontsize": 7,
                         "lines.linewidth": 1.0}):
        fig, ax = _paper_axes(plt)
        draw[what](runs, ax=ax)
        ax.set_title("")
        _legend_above(fig, ax)
    return fig


def paper_figures(
    out_dir: Union[str, "os.PathLike[str]"],
    format: str = "pdf",
    *,
    every: int = 10,
    csv_dir: Union[str, "os.PathLike[str]", None] = None,
    dpi: int = 300,
) -> List[Path]:
    """Redraws the paper's result figures (Figs. 9–18) for the fixed and the
    moving set point, and the depth error of PD and compliance for each, as
    ``out_dir/<stem>.<format>`` (``format``: "pdf", "svg" or "png" at
    ``dpi``); returns the paths, in ``PAPER_FIGURES`` order.

    The digs are simulated (``paper-fixed``, ``paper-moving``; PD and
    compliance; a record every ``every`` control steps), or read from the
    CSVs of ``excav paper --csv-dir DIR`` with ``csv_dir=DIR`` (no
    re-simulation)."""
    plt = _pyplot()
    if format not in ("pdf", "svg", "png"):
        raise ValueError(f"format: expected \"pdf\", \"svg\" or \"png\", got {format!r}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every: expected an integer >= 1, got {every!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs: Dict[Tuple[str, str], Any] = {}

    def run(setpoint: str, controller: str) -> Any:
        key = (setpoint, controller)
        if key not in runs:
            name = f"paper-{setpoint}"
            if csv_dir is not None:
                runs[key] = from_csv(Path(csv_dir) / f"{name}-{controller}.csv")
            else:
                runs[key] = _excav.simulate(_excav.Scenario.builtin(name), controller=controller, every=every)
        return runs[key]

    paths = []
    for stem, setpoint, controllers, what, _caption in PAPER_FIGURES:
        items = {c: run(setpoint, c) for c in controllers}
        fig = paper_figure(what, items)
        path = out / f"{stem}.{format}"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths

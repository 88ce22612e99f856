"""excav: a high-performance robotic-excavation simulator (Rust core).

A planar 3-link digging arm, a "spring on a ratchet" soil, and PD, nonlinear
compliance and adaptive compliance controllers, after Richardson-Little and
Damaren (J. Aerospace Eng. 21(1), 2008). SI units and radians throughout.

>>> import excav
>>> sc = excav.Scenario.builtin("paper-moving").with_(path__duration=3, path__hold=0.5)
>>> run = excav.simulate(sc, controller="compliance")
>>> run.metrics["status"]
'ok'

- ``Scenario``: parameters by dotted key, the CLI's text format and built-ins.
- ``simulate(scenario, *, controller, every)`` → ``Run``: columns by name
  (zero-copy, ``numpy.asarray(run["tip_y"])``), metrics, ``write_csv``, ``write_mcap``.
- ``Simulator``: step a dig, or drive it with your own torques (``controller="external"``);
  ``get_state()`` / ``set_state()`` and ``copy.copy`` go back to or branch from any step.
- ``Batch(scenario, n, ...)``: n digs stepped together (lockstep lanes, every
  core), the lanes' state as live numpy arrays; your torques or accommodation.
- ``excav.gym`` (the ``excav[gym]`` extra, imported on its own): the Gymnasium
  environment ``excav/Dig-v0`` and its native vector env on a ``Batch``.
- ``sweep(...)`` → ``SweepResult``: Monte Carlo over soils, locally or on any
  ``concurrent.futures`` executor, with ``Uniform``, ``Normal``, ``LogNormal``,
  ``Choice``, ``Const`` and ``Scale``.
- ``Arm``: forward and inverse kinematics, Jacobian, M, C, G.
- ``plot``: the paper's figures for a run, histograms for a sweep (matplotlib).
- ``executors.RayExecutor``: sweeps on Ray.
- ``Run.to_pandas()``, ``SweepResult.to_pandas()``: DataFrames.

numpy, matplotlib, pandas, dask and ray are optional.
"""

from collections.abc import Mapping as _Mapping
from collections.abc import Sequence as _Sequence

from . import plot
from ._dist import (
    Choice,
    Const,
    Distribution,
    LogNormal,
    Normal,
    Scale,
    Uniform,
    default_vary,
    parse_vary,
)
from ._excav import (
    COLUMNS,
    METRICS,
    Arm,
    Batch,
    Column,
    ExcavError,
    ParameterError,
    Run,
    Scenario,
    SimulationError,
    Simulator,
    SimulatorState,
    StepState,
    SweepResult,
    __version__,
    builtin_scenarios,
    simulate,
)
from ._sweep import ProgressBar, sweep

_Sequence.register(Column)
_Mapping.register(StepState)

__all__ = [
    "__version__",
    "COLUMNS",
    "METRICS",
    "Arm",
    "Batch",
    "Choice",
    "Column",
    "Const",
    "Distribution",
    "ExcavError",
    "LogNormal",
    "Normal",
    "ParameterError",
    "ProgressBar",
    "Run",
    "Scale",
    "Scenario",
    "SimulationError",
    "Simulator",
    "SimulatorState",
    "StepState",
    "SweepResult",
    "Uniform",
    "builtin_scenarios",
    "default_vary",
    "parse_vary",
    "plot",
    "simulate",
    "sweep",
]

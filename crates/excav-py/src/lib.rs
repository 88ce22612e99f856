//! Python bindings of excav: the native module `excav._excav`.
//!
//! A thin layer over excav-core: each class wraps one core value; a method
//! converts its arguments to owned Rust values, calls the core with the GIL
//! released, and converts back. No physics lives here. The Python package
//! (`python/excav`) re-exports this module and adds the sweep front end
//! (distributions, executors) and the plots.
//!
//! - [`scenario`]: `Scenario` (keys, text format, built-ins).
//! - [`sim`]: `simulate` → `Run` (columns, metrics, CSV/MCAP), `Simulator` (stepping).
//! - [`sweep`]: Monte Carlo sweeps, local or by shards, → `SweepResult`.
//! - [`batch`]: `Batch`, n digs stepped together, with live numpy views.
//! - [`arm`]: `Arm` (kinematics, M, C, G).
//! - [`column`]: `Column`, zero-copy float columns (`__array_interface__`).
//! - [`errors`]: `ExcavError`, `ParameterError`, `SimulationError`.

pub mod arm;
pub mod batch;
pub mod column;
pub mod convert;
pub mod errors;
pub mod scenario;
pub mod sim;
pub mod sweep;

use pyo3::prelude::*;

/// The native module `excav._excav`.
#[pymodule]
mod _excav {
    use super::*;

    #[pymodule_export]
    use crate::arm::PyArm;
    #[pymodule_export]
    use crate::batch::{BatchView, PyBatch};
    #[pymodule_export]
    use crate::column::{Column, ColumnIter};
    #[pymodule_export]
    use crate::errors::ExcavError;
    #[pymodule_export]
    use crate::scenario::PyScenario;
    #[pymodule_export]
    use crate::sim::{
        _simulator_from_pickle, _state_from_pickle, PySimulator, PySimulatorState, PyStepState,
        Run, simulate,
    };
    #[pymodule_export]
    use crate::sweep::{
        _SweepCsv, _as_scenario, _cancel_sweep, _check_dist, _default_vary, _parse_vary,
        _sweep_csv_open, _sweep_local, _sweep_merge, _sweep_plan, _sweep_shard, _sweep_token,
        SweepResult,
    };

    /// Version, the exception subclasses and the column and metric names.
    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        let py = m.py();
        m.add("__version__", excav_core::VERSION)?;
        m.add("ParameterError", crate::errors::parameter_error(py)?)?;
        m.add("SimulationError", crate::errors::simulation_error(py)?)?;
        m.add("COLUMNS", excav_core::record::COLUMNS.to_vec())?;
        m.add("METRICS", excav_core::Metrics::NAMES.to_vec())?;
        Ok(())
    }

    /// Names of the built-in scenarios.
    #[pyfunction]
    fn builtin_scenarios() -> Vec<&'static str> {
        excav_core::scenario::BUILTINS.iter().map(|b| b.0).collect()
    }
}

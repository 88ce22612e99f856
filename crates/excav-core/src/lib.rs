//! # excav-core
//!
//! The simulator behind excav: a planar 3-link digging arm (Lagrangian
//! dynamics, Eq. 7), integrated by RK4, digging a level trench in a
//! "spring on a ratchet" soil (Eqs. 4–6), under a joint PD controller (Eq. 8)
//! or Seraji's nonlinear compliance by position accommodation (Eqs. 9–13),
//! after Richardson-Little and Damaren, *Position Accommodation and
//! Compliance Control for Robotic Excavation*, J. Aerospace Eng. 21(1), 2008.
//!
//! ```
//! use excav_core::{ControllerKind, Scenario};
//! let mut sc = Scenario::paper_moving();
//! sc.controller = ControllerKind::Pd;
//! sc.path.duration = 1.0; // a short run for the doctest
//! sc.path.hold = 0.0;
//! let mut sim = sc.build().unwrap();
//! let m = sim.run(1, &mut ()).unwrap();
//! assert!(m.max_depth_err < 0.05);
//! ```
//!
//! Modules: [`arm`] (kinematics, M, C, G), [`integrate`] (RK4), [`soil`]
//! (ratchet, set points, Zelenin), [`control`] (PD, compliance, path),
//! [`sim`] (the loop, records, metrics), [`scenario`] (parameters and the
//! key = value format), [`record`] (CSV output shared by CLI and Python).

#![warn(missing_docs)]
// Denied: the one exception is the ISA dispatch in `lanes::dispatch`.
#![deny(unsafe_code)]

pub mod actuator;
pub mod arm;
pub mod batch;
pub mod control;
pub mod error;
pub mod fleet;
pub mod integrate;
pub mod lanes;
pub mod os;
pub mod paper;
pub mod path_file;
pub mod record;
pub mod rng;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod snapshot;
pub mod soil;
pub mod sweep;

pub use arm::{Arm, ArmParams, Elbow};
pub use control::{
    AnyController, Compliance, ComplianceParams, ControlOutput, Controller, ControllerKind,
    LevelTrench, Path, Pd, PdParams, Waypoints,
};
pub use error::{Error, Result};
pub use integrate::{OdeSystem, Rk4};
pub use scenario::{KEYS, PathKind, Scenario, Sizing, Substeps};
pub use sim::{Metrics, Recorder, SimConfig, Simulator, StepRecord};
pub use soil::{RatchetSoil, Setpoint, SoilEvent, SoilModel, SoilParams, Zelenin};

/// The excav version (the workspace version).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

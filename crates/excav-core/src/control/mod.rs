//! Controllers: the joint PD position controller (Eq. 8), Seraji's nonlinear
//! compliance by position accommodation (Eqs. 9–13), and the desired path.
//!
//! A controller maps (time, measured joint state, measured tip force, desired
//! motion) to joint torques; it is stepped once per control period and its
//! torque is held (zero-order hold) over the plant substeps.

pub mod adaptive;
pub mod compliance;
pub(crate) mod exp;
pub mod pd;
pub mod trajectory;

use crate::arm::{Arm, Elbow, IkSolution, Trig};
use crate::error::Result;
use crate::lanes::Real;
use nalgebra::{Vector2, Vector3};

pub use adaptive::{Adaptive, AdaptiveParams};
pub use compliance::{Compliance, ComplianceParams, ForceFilter};
pub use pd::{Pd, PdParams};
pub use trajectory::{Knot, LevelTrench, Path, PathPoint, Waypoints};

/// Which controller closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// Joint PD tracking the desired path (Eq. 8).
    Pd,
    /// Nonlinear compliance by position accommodation around the PD (Eqs. 9–13).
    Compliance,
    /// Adaptive compliance (Seraji 1998): gains adapted so Δx = C_d F̂ whatever the soil.
    Adaptive,
    /// Torques supplied from outside each step (Python agents); the PD gains are unused.
    External,
}

impl ControllerKind {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pd => "pd",
            ControllerKind::Compliance => "compliance",
            ControllerKind::Adaptive => "adaptive",
            ControllerKind::External => "external",
        }
    }

    /// Parses a controller name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "pd" => Some(ControllerKind::Pd),
            "compliance" => Some(ControllerKind::Compliance),
            "adaptive" => Some(ControllerKind::Adaptive),
            "external" => Some(ControllerKind::External),
            _ => None,
        }
    }

    /// The names [`ControllerKind::parse`] accepts for closed-loop runs.
    pub const CHOICES: &'static str = "pd | compliance | adaptive | external";
}

/// The desired motion at one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Desired {
    /// Desired tip position, m.
    pub tip: Vector2<f64>,
    /// Desired tip velocity, m/s.
    pub tip_vel: Vector2<f64>,
    /// Desired bucket absolute angle, rad.
    pub bucket_angle: f64,
    /// Desired bucket angular rate, rad/s.
    pub bucket_rate: f64,
    /// (sin, cos) of the desired bucket angle.
    pub bucket_sin_cos: (f64, f64),
    /// Desired joint angles from IK, rad; NaN for a controller that does not
    /// read them ([`Controller::tracks_desired_angles`]).
    pub q: Vector3<f64>,
    /// The IK solution of the desired point (sines and cosines; the PD takes
    /// its angle errors from it, [`IkSolution::angle_errors`]).
    pub ik: IkSolution,
    /// Desired joint rates θ̇_des = J_task⁻¹ (ẋ_d, ẏ_d, φ̇_d), rad/s.
    pub qd: Vector3<f64>,
}

/// What a controller reads at one control step.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Time, s.
    pub t: f64,
    /// Control step index.
    pub step: u64,
    /// Measured joint angles, rad.
    pub q: Vector3<f64>,
    /// Measured joint rates, rad/s.
    pub qd: Vector3<f64>,
    /// Sines and cosines of the measured absolute angles φ = Tθ (as the
    /// plant evaluated them; for the PD's angle errors).
    pub trig: &'a Trig,
    /// Measured tip force F_c (bucket on soil), N.
    pub force: Vector2<f64>,
    /// Desired motion.
    pub desired: &'a Desired,
    /// The arm model (for IK and gravity compensation).
    pub arm: &'a Arm,
    /// IK elbow branch.
    pub elbow: Elbow,
    /// An accommodation (x_f, y_f) added to the controller's own, m (from
    /// outside, e.g. a learned compliance; zero: none). See [`with_offset`].
    pub offset: Vector2<f64>,
}

/// The accommodation `xf` with the outside `offset` added, per axis where
/// the offset is nonzero (so a zero offset leaves every bit of `xf`), m.
#[inline(always)]
pub fn with_offset<T: Real>(xf: [T; 2], offset: &[T; 2]) -> [T; 2] {
    let zero = T::splat(0.0);
    crate::lanes::each(|a| T::select(offset[a].eq(zero), xf[a], xf[a] + offset[a]))
}

/// What a controller produces at one control step (its command and internals).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Joint torques to hold over the control period, N·m.
    pub tau: Vector3<f64>,
    /// Commanded joint angles θ_c, rad.
    pub q_cmd: Vector3<f64>,
    /// Commanded tip point x_c = x_d − x_f, m.
    pub tip_cmd: Vector2<f64>,
    /// Position accommodation (x_f, y_f), m.
    pub accommodation: Vector2<f64>,
    /// Filtered force F̂, N.
    pub fhat: Vector2<f64>,
    /// Nonlinear gain β(F̂) per axis, m/N (nonlinear compliance only).
    pub beta: Vector2<f64>,
    /// Adapted (d [m], k_p [−], k_v [s]) per axis (adaptive compliance only).
    pub gains: [Vector2<f64>; 3],
}

/// A feedback controller stepped once per control period.
pub trait Controller {
    /// Computes this step's command from `input` into `out`; fails only if a
    /// commanded point leaves the workspace.
    fn update(&mut self, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<()>;
    /// Returns the controller to its initial internal state.
    fn reset(&mut self);
    /// Whether it reads the desired joint angles [`Desired::q`], which cost
    /// the loop two atan2 per step (the built-in controllers take their
    /// angle errors from [`Desired::ik`] or the IK of their own commanded
    /// point instead; only `External` records them).
    fn tracks_desired_angles(&self) -> bool {
        true
    }
}

/// Every built-in controller, dispatched statically.
// A simulator holds exactly one controller, inline: boxing the large variants
// would only add an indirection to the control step.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum AnyController {
    /// Joint PD.
    Pd(Pd),
    /// Nonlinear compliance around a PD.
    Compliance(Compliance),
    /// Adaptive compliance around a PD.
    Adaptive(Adaptive),
    /// Torques set from outside with [`AnyController::set_external_torque`].
    External(Vector3<f64>),
}

impl AnyController {
    /// Sets the torque an `External` controller applies next, N·m (no effect on others).
    pub fn set_external_torque(&mut self, tau: Vector3<f64>) {
        if let AnyController::External(t) = self {
            *t = tau;
        }
    }

    /// Which kind this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            AnyController::Pd(_) => ControllerKind::Pd,
            AnyController::Compliance(_) => ControllerKind::Compliance,
            AnyController::Adaptive(_) => ControllerKind::Adaptive,
            AnyController::External(_) => ControllerKind::External,
        }
    }
}

impl Controller for AnyController {
    #[inline]
    fn update(&mut self, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<()> {
        match self {
            AnyController::Pd(c) => c.update(input, out),
            AnyController::Compliance(c) => c.update(input, out),
            AnyController::Adaptive(c) => c.update(input, out),
            AnyController::External(tau) => {
                out.tau = *tau;
                out.q_cmd = input.desired.q;
                out.tip_cmd = input.desired.tip;
                Ok(())
            }
        }
    }

    fn reset(&mut self) {
        match self {
            AnyController::Pd(c) => c.reset(),
            AnyController::Compliance(c) => c.reset(),
            AnyController::Adaptive(c) => c.reset(),
            AnyController::External(tau) => *tau = Vector3::zeros(),
        }
    }

    fn tracks_desired_angles(&self) -> bool {
        match self {
            AnyController::Pd(c) => c.tracks_desired_angles(),
            AnyController::Compliance(c) => c.tracks_desired_angles(),
            AnyController::Adaptive(c) => c.tracks_desired_angles(),
            AnyController::External(_) => true,
        }
    }
}

crate::snapshot::persist!(Desired {
    tip,
    tip_vel,
    bucket_angle,
    bucket_rate,
    bucket_sin_cos,
    q,
    ik,
    qd
});
crate::snapshot::persist!(ControlOutput {
    tau,
    q_cmd,
    tip_cmd,
    accommodation,
    fhat,
    beta,
    gains
});

/// The controller's internals (filters, adaptation, an external torque);
/// its gains are the scenario's.
impl crate::snapshot::Persist for AnyController {
    fn save(&self, out: &mut Vec<u64>) {
        match self {
            AnyController::Pd(_) => {}
            AnyController::Compliance(c) => c.filter.save(out),
            AnyController::Adaptive(a) => {
                a.filter.save(out);
                a.state.save(out);
            }
            AnyController::External(tau) => tau.save(out),
        }
    }
    fn load(&mut self, w: &mut crate::snapshot::Words<'_>) -> crate::error::Result<()> {
        match self {
            AnyController::Pd(_) => Ok(()),
            AnyController::Compliance(c) => c.filter.load(w),
            AnyController::Adaptive(a) => {
                a.filter.load(w)?;
                a.state.load(w)
            }
            AnyController::External(tau) => tau.load(w),
        }
    }
}

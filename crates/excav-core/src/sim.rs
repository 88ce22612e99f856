//! The closed loop: arm + soil plant integrated by RK4, a controller at the
//! control rate, records handed to a caller-owned sink, and the run metrics.
//!
//! # Timing (docs/conventions.md)
//!
//! `dt` is the control period; the plant is integrated with `substeps` RK4
//! steps of `h = dt/substeps` per period with τ held (zero-order hold). The
//! soil force is evaluated in every RK4 stage (ratchet on the stage velocity);
//! set-point resets and soil entry happen after each plant substep.
//!
//! At control step k the measured force is F_c = M_s ρ̈ + F_BK at the state
//! x_k, with ρ̈ from the dynamics at x_k under the torque held from step k−1
//! (τ_{−1} = 0): this breaks the algebraic loop through the inertial term.
//! The controller then computes τ_k from (t_k, x_k, F_c), and the record of
//! step k holds x_k, F_c, τ_k and the command.
//!
//! # Plant (Eqs. 4, 7)
//!
//! `(M + Jᵀ M_s J) θ̈ = τ − Cθ̇ − G − Jᵀ (M_s J̇θ̇ + F_BK)` while in soil
//! (see [`crate::arm::accel_phi`]); on entry into the soil the carried mass
//! starts at rest: `(M + Jᵀ M_s J) θ̇⁺ = M θ̇⁻` (conservation of generalised
//! momentum in a plastic impact).

use crate::actuator::ActuatorParams;
use crate::arm::{Accel, AccelInv, Arm, ArmCoeffs, Elbow, Trig, absolute, effective_tip_mass};
use crate::control::trajectory::path_errors;
use crate::control::{
    AnyController, ControlInput, ControlOutput, Controller, Desired, ForceFilter, Path, PathPoint,
};
use crate::error::{Error, Result};
use crate::integrate::{Derivative, rk4_amplification, rk4_finish};
use crate::lanes::{Mask, Real};
use crate::sensor::{Sensor, SensorParams};
use crate::soil::{RatchetSoil, SoilEvent, SoilForce, SoilModel};
use nalgebra::{Matrix2x3, SVector, Vector2, Vector3};

/// Plant substeps between direct evaluations of the state's sines and
/// cosines; in between they follow by [`Trig::shifted`], each shift within
/// about an ulp, so the drift stays below 16 ulp (≈ 2e-15) — far under the
/// RK4 truncation error.
pub const TRIG_REFRESH: u32 = 16;

/// A joint rate beyond which the state counts as diverged, rad/s.
pub const DIVERGED_JOINT_RATE: f64 = 1.0e3;

/// Plant state [θ; θ̇].
pub type State = SVector<f64, 6>;

/// Timing of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Control period dt, s; default 0.001.
    pub dt: f64,
    /// Plant RK4 substeps per control period; default 1.
    pub substeps: u32,
    /// Number of control periods in the run (70 s at 1 ms: 70,000).
    pub n_steps: u64,
    /// End of the path phase (the desired path moves until then), s; default 60.
    pub path_duration: f64,
    /// IK elbow branch; default up.
    pub elbow: Elbow,
    /// Time constant of the force filter behind the apparent-compliance
    /// metric (`control.compliance.tau_f`), s; default 0.1.
    pub metric_tau_f: f64,
    /// Joint actuators (saturation, lag, friction); ideal by default.
    pub actuator: ActuatorParams,
    /// Wrist force sensor; ideal by default.
    pub sensor: SensorParams,
}

impl SimConfig {
    /// The last time inside the path phase of the metrics, s: the path's
    /// duration, with a margin of 1e-9 dt for the rounding of k·dt.
    pub(crate) fn path_end(&self) -> f64 {
        self.path_duration + 1e-9 * self.dt
    }
}

/// One control step as the loop hands it out (the columns of docs/conventions.md "Names").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepRecord {
    /// Control step index k.
    pub step: u64,
    /// Time t_k, s.
    pub t: f64,
    /// Joint angles, rad.
    pub q: Vector3<f64>,
    /// Joint rates, rad/s.
    pub qd: Vector3<f64>,
    /// Torque held over this control period, N·m.
    pub tau: Vector3<f64>,
    /// Actual tip, m.
    pub tip: Vector2<f64>,
    /// Desired tip, m.
    pub tip_des: Vector2<f64>,
    /// Commanded tip (x_c, y_c), m.
    pub tip_cmd: Vector2<f64>,
    /// Measured F_c (bucket on soil, carried-soil inertia included), N.
    pub force: Vector2<f64>,
    /// What the wrist sensor reports of F_c (noise, bias, bandwidth, rate), N;
    /// what the controller reads. Equal to `force` for the ideal sensor.
    pub force_sensor: Vector2<f64>,
    /// The ratcheted spring–damper part F_BK of F_c (the soil's sawtooth), N.
    pub force_bk: Vector2<f64>,
    /// Soil set point ρ_env, m.
    pub env: Vector2<f64>,
    /// Depth error e = y_tip − y_des, m (positive: shallower than desired).
    pub depth_err: f64,
    /// Desired bucket absolute angle φ3, rad.
    pub bucket_des: f64,
    /// Tracking error normal to the path, m (positive: above it; on a level
    /// trench, the depth error; see [`crate::control::trajectory::path_errors`]).
    pub normal_err: f64,
    /// Lag along the path, m (positive: the tip trails the desired point).
    pub lag: f64,
    /// Controller internals: accommodation, filtered force, β.
    pub ctrl: ControlOutput,
    /// Whether the tip is in soil.
    pub in_soil: bool,
    /// Soil failures so far.
    pub failures: u32,
}

/// A sink for step records (CSV writers, in-memory columns, plots).
pub trait Recorder {
    /// Receives one record.
    fn record(&mut self, r: &StepRecord);
    /// Receives the terrain before a record whenever its carved surface has
    /// changed (only from [`Simulator::run`], and only if the terrain carves).
    fn terrain(&mut self, _terrain: &crate::soil::Terrain) {}
}

impl Recorder for () {
    #[inline]
    fn record(&mut self, _: &StepRecord) {}
}

impl<F: FnMut(&StepRecord)> Recorder for F {
    #[inline]
    fn record(&mut self, r: &StepRecord) {
        self(r)
    }
}

/// The metrics of a run (docs/conventions.md "Metrics of a run").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// Max |e| over the path phase, m.
    pub max_depth_err: f64,
    /// RMS of e over the path phase, m.
    pub rms_depth_err: f64,
    /// |x_tip − x_des| at the end of the run, m.
    pub final_x_err: f64,
    /// Max |F_c,x| over the run, N.
    pub peak_force_x: f64,
    /// Max |F_c,y| over the run, N.
    pub peak_force_y: f64,
    /// Number of set-point resets.
    pub failures: u32,
    /// Max |x_f|, m.
    pub max_accommodation_x: f64,
    /// Max |y_f|, m.
    pub max_accommodation_y: f64,
    /// ∫ τ·θ̇ dt over the run, J.
    pub joint_work: f64,
    /// Apparent compliance along x over the path phase: the least-squares
    /// slope of Δx = x_d − x against F̂ (F_c filtered with τ_f), m/N.
    pub compliance_x: f64,
    /// Apparent compliance along y (as for x), m/N.
    pub compliance_y: f64,
    /// Time during which a joint torque command was saturated, s.
    pub time_saturated: f64,
    /// Rocks broken out.
    pub rock_breakouts: u32,
    /// Time spent pushing against an impassable rock, s.
    pub blocked_time: f64,
    /// Time reached, s.
    pub t_end: f64,
    /// Max |normal error| over the path phase (the depth error generalised
    /// to any path: on a level trench, `max_depth_err`), m.
    pub max_normal_err: f64,
    /// RMS of the normal error over the path phase, m.
    pub rms_normal_err: f64,
    /// Max |lag along the path| over the path phase, m.
    pub max_lag: f64,
    /// RMS of the lag along the path over the path phase, m.
    pub rms_lag: f64,
}

impl Metrics {
    /// Metric names, in the order of [`Metrics::values`] (units in the names' docs above).
    pub const NAMES: [&'static str; 18] = [
        "max_depth_err",
        "rms_depth_err",
        "final_x_err",
        "peak_force_x",
        "peak_force_y",
        "failures",
        "max_x_f",
        "max_y_f",
        "joint_work",
        "compliance_x",
        "compliance_y",
        "time_saturated",
        "rock_breakouts",
        "blocked_time",
        "max_normal_err",
        "rms_normal_err",
        "max_lag",
        "rms_lag",
    ];

    /// The metrics where lower is better whatever the controller (tracking
    /// errors, peak forces, time saturated or blocked), the ones a paired
    /// comparison ranks; the others are signed (`compliance_*`) or not a
    /// quality (failures, accommodation, work, breakouts).
    pub const LOWER_IS_BETTER: [&'static str; 7] = [
        "max_depth_err",
        "rms_depth_err",
        "final_x_err",
        "peak_force_x",
        "peak_force_y",
        "time_saturated",
        "blocked_time",
    ];

    /// Metric values in the order of [`Metrics::NAMES`].
    pub fn values(&self) -> [f64; 18] {
        [
            self.max_depth_err,
            self.rms_depth_err,
            self.final_x_err,
            self.peak_force_x,
            self.peak_force_y,
            self.failures as f64,
            self.max_accommodation_x,
            self.max_accommodation_y,
            self.joint_work,
            self.compliance_x,
            self.compliance_y,
            self.time_saturated,
            f64::from(self.rock_breakouts),
            self.blocked_time,
            self.max_normal_err,
            self.rms_normal_err,
            self.max_lag,
            self.rms_lag,
        ]
    }
}

#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MetricsAcc<T = f64> {
    pub(crate) max_e: T,
    pub(crate) sum_e2: T,
    /// Steps of the path phase (an integer in an f64).
    pub(crate) n_e: T,
    pub(crate) final_x: T,
    pub(crate) peak: [T; 2],
    pub(crate) max_xf: [T; 2],
    pub(crate) work: T,
    pub(crate) t: T,
    /// Σ Δ·F̂ and Σ F̂² per axis over the path phase.
    pub(crate) sum_df: [T; 2],
    pub(crate) sum_ff: [T; 2],
    pub(crate) sat: T,
    pub(crate) blocked: T,
    /// Max |normal error| and Σ normal error² over the path phase.
    pub(crate) max_n: T,
    pub(crate) sum_n2: T,
    /// Max |lag| and Σ lag² over the path phase.
    pub(crate) max_lag: T,
    pub(crate) sum_lag2: T,
}

impl<T: Real> MetricsAcc<T> {
    /// The sums after observing a step at time `t` (s; `in_path`: within
    /// the path phase): desired tip `pos` and tip `tip` (m), the errors
    /// normal to and along the path `normal`, `lag` (m), filtered force
    /// `fhat` and force `force` (N), accommodation `xf` (m), per lane.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn observe(
        &mut self,
        t: T,
        in_path: T::Mask,
        pos: &[T; 2],
        tip: &[T; 2],
        (normal, lag): (T, T),
        fhat: &[T; 2],
        force: &[T; 2],
        xf: &[T; 2],
    ) {
        let a = self;
        let depth_err = tip[1] - pos[1];
        a.max_e = T::select(in_path, a.max_e.max(depth_err.abs()), a.max_e);
        a.sum_e2 = T::select(in_path, a.sum_e2 + depth_err * depth_err, a.sum_e2);
        // The path errors weighed by 1 in the path phase, 0 after it (the
        // maxima and sums are >= 0, so a 0 changes neither): one select; the
        // maxima by a compare (the errors are finite), which vectorises.
        let w = T::select(in_path, T::splat(1.0), T::splat(0.0));
        let (normal, lag) = ((w * normal).abs(), (w * lag).abs());
        a.max_n = T::select(normal.gt(a.max_n), normal, a.max_n);
        a.sum_n2 += normal * normal;
        a.max_lag = T::select(lag.gt(a.max_lag), lag, a.max_lag);
        a.sum_lag2 += lag * lag;
        a.n_e = T::select(in_path, a.n_e + T::splat(1.0), a.n_e);
        for k in 0..2 {
            let dev = pos[k] - tip[k];
            a.sum_df[k] = T::select(in_path, a.sum_df[k] + dev * fhat[k], a.sum_df[k]);
            a.sum_ff[k] = T::select(in_path, a.sum_ff[k] + fhat[k] * fhat[k], a.sum_ff[k]);
            a.peak[k] = a.peak[k].max(force[k].abs());
            a.max_xf[k] = a.max_xf[k].max(xf[k].abs());
        }
        a.final_x = (tip[0] - pos[0]).abs();
        a.t = t;
    }

    /// Lane `i`'s sums.
    pub(crate) fn lane(&self, i: usize) -> MetricsAcc {
        let v2 = |x: &[T; 2]| [x[0].lane(i), x[1].lane(i)];
        MetricsAcc {
            max_e: self.max_e.lane(i),
            sum_e2: self.sum_e2.lane(i),
            n_e: self.n_e.lane(i),
            final_x: self.final_x.lane(i),
            peak: v2(&self.peak),
            max_xf: v2(&self.max_xf),
            work: self.work.lane(i),
            t: self.t.lane(i),
            sum_df: v2(&self.sum_df),
            sum_ff: v2(&self.sum_ff),
            sat: self.sat.lane(i),
            blocked: self.blocked.lane(i),
            max_n: self.max_n.lane(i),
            sum_n2: self.sum_n2.lane(i),
            max_lag: self.max_lag.lane(i),
            sum_lag2: self.sum_lag2.lane(i),
        }
    }

    /// Sets lane `i` to the sums `a`.
    pub(crate) fn set_lane(&mut self, i: usize, a: &MetricsAcc) {
        let set2 = |x: &mut [T; 2], v: [f64; 2]| {
            x[0].set_lane(i, v[0]);
            x[1].set_lane(i, v[1]);
        };
        self.max_e.set_lane(i, a.max_e);
        self.sum_e2.set_lane(i, a.sum_e2);
        self.n_e.set_lane(i, a.n_e);
        self.final_x.set_lane(i, a.final_x);
        set2(&mut self.peak, a.peak);
        set2(&mut self.max_xf, a.max_xf);
        self.work.set_lane(i, a.work);
        self.t.set_lane(i, a.t);
        set2(&mut self.sum_df, a.sum_df);
        set2(&mut self.sum_ff, a.sum_ff);
        self.sat.set_lane(i, a.sat);
        self.blocked.set_lane(i, a.blocked);
        self.max_n.set_lane(i, a.max_n);
        self.sum_n2.set_lane(i, a.sum_n2);
        self.max_lag.set_lane(i, a.max_lag);
        self.sum_lag2.set_lane(i, a.sum_lag2);
    }
}

impl MetricsAcc {
    /// The metrics of a run with these sums and `failures` soil failures,
    /// `rock_breakouts` rocks broken out.
    pub(crate) fn metrics(&self, failures: u32, rock_breakouts: u32) -> Metrics {
        let a = self;
        let rms = |sum: f64| {
            if a.n_e > 0.0 {
                (sum / a.n_e).sqrt()
            } else {
                0.0
            }
        };
        Metrics {
            max_depth_err: a.max_e,
            rms_depth_err: rms(a.sum_e2),
            final_x_err: a.final_x,
            peak_force_x: a.peak[0],
            peak_force_y: a.peak[1],
            failures,
            max_accommodation_x: a.max_xf[0],
            max_accommodation_y: a.max_xf[1],
            joint_work: a.work,
            compliance_x: ratio(a.sum_df[0], a.sum_ff[0]),
            compliance_y: ratio(a.sum_df[1], a.sum_ff[1]),
            time_saturated: a.sat,
            rock_breakouts,
            blocked_time: a.blocked,
            t_end: a.t,
            max_normal_err: a.max_n,
            rms_normal_err: rms(a.sum_n2),
            max_lag: a.max_lag,
            rms_lag: rms(a.sum_lag2),
        }
    }
}

/// num/den, or 0 when den is 0 (no force at all: no compliance to speak of).
fn ratio(num: f64, den: f64) -> f64 {
    if den > 0.0 { num / den } else { 0.0 }
}

/// The plant at one state (Eqs. 4, 7), per lane: the arm evaluation, the
/// soil's ratcheted force and carried mass, and Eq. 7 factored, so that the
/// measured force and the RK4 stage derivative share one factorisation.
#[derive(Debug, Clone, Copy)]
pub struct PlantPoint<T: Real = f64> {
    /// Tip position, m.
    pub tip: [T; 2],
    /// Tip Jacobian with respect to φ, rows (x, y), m/rad.
    jac_phi: [[T; 3]; 2],
    /// J̇θ̇, m/s².
    jdot_qdot: [T; 2],
    /// Sines and cosines of the absolute angles.
    pub trig: Trig<T>,
    /// Ratcheted B+K force of the soil, N.
    f: [T; 2],
    /// Carried soil mass, kg.
    m: [T; 2],
    /// Eq. 7 solved for φ̈.
    eq7: Eq7<T>,
    /// The lanes where Eq. 7 could be solved (false: a numerical breakdown).
    ok: T::Mask,
}

/// Eq. 7 at a plant point: factored (an RK4 stage, one acceleration), or
/// inverted (a simulator state, whose acceleration is wanted twice:
/// [`PlantPoint::at_state`]).
#[derive(Debug, Clone, Copy)]
enum Eq7<T> {
    Factored(Accel<T>),
    Inverted(AccelInv<T>),
}

impl<T: Real> PlantPoint<T> {
    /// The plant at joint rates `qd` and the pose whose trig is `trig`.
    #[inline(always)]
    pub fn new<S: SoilForce<T>>(arm: &ArmCoeffs<T>, soil: &S, trig: Trig<T>, qd: &[T; 3]) -> Self {
        let eval = arm.eval(&trig, qd);
        let f = soil.force(&eval.tip, &eval.tip_vel, &trig);
        let m = soil.carried_mass();
        let (accel, ok) = Accel::factor(&eval, &m, &f);
        PlantPoint {
            tip: eval.tip,
            jac_phi: eval.jac_phi,
            jdot_qdot: eval.jdot_qdot,
            trig,
            f,
            m,
            eq7: Eq7::Factored(accel),
            ok,
        }
    }

    /// The plant at a simulator state, with Eq. 7 inverted: its two
    /// accelerations (under the held torque for F_c and the new command for
    /// stage 1) are then short products, off the chain from the force
    /// through the controller to the next step.
    #[inline(always)]
    pub fn at_state<S: SoilForce<T>>(
        arm: &ArmCoeffs<T>,
        soil: &S,
        trig: Trig<T>,
        qd: &[T; 3],
    ) -> Self {
        let mut p = Self::new(arm, soil, trig, qd);
        if let Eq7::Factored(a) = &p.eq7 {
            p.eq7 = Eq7::Inverted(a.inverted());
        }
        p
    }

    /// φ̈ under the net joint torque `tau`, rad/s² (not to be used in the
    /// lanes where `ok` is false).
    #[inline(always)]
    fn phi_accel(&self, tau: &[T; 3]) -> [T; 3] {
        match &self.eq7 {
            Eq7::Factored(a) => a.phi_accel(tau),
            Eq7::Inverted(i) => i.phi_accel(tau),
        }
    }

    /// dx/dt = [θ̇; θ̈] under the net joint torque `tau` (NaN in the lanes
    /// of a numerical breakdown).
    #[inline(always)]
    pub fn derivative(&self, tau: &[T; 3], qd: &[T; 3]) -> [T; 6] {
        let p = self.phi_accel(tau);
        let nan = T::splat(f64::NAN);
        let d = [p[0], p[1] - p[0], p[2] - p[1]];
        let qdd: [T; 3] = crate::lanes::each(|k| T::select(self.ok, d[k], nan));
        [qd[0], qd[1], qd[2], qdd[0], qdd[1], qdd[2]]
    }

    /// The measured F_c = M_s ρ̈ + F_BK under the net torque `tau` (Eq. 4)
    /// and F_BK alone, N, and the lanes where they could be computed (false:
    /// a numerical breakdown with soil carried).
    #[inline(always)]
    pub fn measured_force(&self, tau: &[T; 3]) -> ([T; 2], [T; 2], T::Mask) {
        let zero = T::splat(0.0);
        let massless = self.m[0].eq(zero) & self.m[1].eq(zero);
        if massless.all() {
            return (self.f, self.f, T::Mask::splat(true));
        }
        let pdd = self.phi_accel(tau);
        let j = &self.jac_phi;
        let acc: [T; 2] = crate::lanes::each(|r| {
            j[r][0] * pdd[0] + j[r][1] * pdd[1] + j[r][2] * pdd[2] + self.jdot_qdot[r]
        });
        let fc =
            crate::lanes::each(|r| T::select(massless, self.f[r], self.m[r] * acc[r] + self.f[r]));
        (fc, self.f, massless | self.ok)
    }
}

/// The net joint torque over a plant substep, per lane, N·m.
pub trait StageTorque<T: Real> {
    /// The torque at time `t` (s) and joint rates `qd` (rad/s).
    fn at(&self, t: T, qd: &[T; 3]) -> [T; 3];
}

/// The held command itself (ideal actuators).
#[derive(Debug, Clone, Copy)]
pub struct HeldTorque<T>(pub [T; 3]);

impl<T: Real> StageTorque<T> for HeldTorque<T> {
    #[inline(always)]
    fn at(&self, _t: T, _qd: &[T; 3]) -> [T; 3] {
        self.0
    }
}

/// A scalar dig's actuators: the held command, or through the actuator
/// model (saturation, lag, friction).
struct Actuated<'a> {
    /// Applied motor torque at the start of the control period, N·m.
    tau0: Vector3<f64>,
    /// Held command, N·m.
    cmd: Vector3<f64>,
    /// Start of the control period, s.
    t0: f64,
    act: &'a ActuatorParams,
    /// Whether the actuators are ideal (τ = the held command at every stage).
    ideal: bool,
}

impl StageTorque<f64> for Actuated<'_> {
    #[inline(always)]
    fn at(&self, t: f64, qd: &[f64; 3]) -> [f64; 3] {
        if self.ideal {
            self.cmd.into()
        } else {
            self.act
                .net(&self.tau0, &self.cmd, t - self.t0, &Vector3::from(*qd))
                .into()
        }
    }
}

/// One RK4 substep of length `h` s of the arm + soil plant (Eqs. 4, 7) from
/// time `t` and state `x` = [θ; θ̇] (in place), per lane: stage 1 from the
/// plant at the state, `point`; the later stages' trig by angle sums from
/// it ([`Trig::shifted_or_direct`]), the soil force in every stage, the
/// torque from `tau`. Soil events are not applied (they belong after the
/// substep).
#[inline(always)]
pub fn plant_substep<T: Real, S: SoilForce<T>, A: StageTorque<T>>(
    arm: &ArmCoeffs<T>,
    soil: &S,
    tau: &A,
    point: &PlantPoint<T>,
    t: T,
    h: T,
    x: &mut [T; 6],
) {
    let q0 = [x[0], x[1], x[2]];
    let phi0 = absolute_lanes(&q0);
    let qd = [x[3], x[4], x[5]];
    let k1 = point.derivative(&tau.at(t, &qd), &qd);
    let mut f = Stages {
        arm,
        soil,
        tau,
        trig0: &point.trig,
        phi0,
    };
    rk4_finish(&mut f, t, h, x, &k1);
}

/// The plant's RK4 stages 2–4 (see [`plant_substep`]).
struct Stages<'a, T: Real, S, A> {
    arm: &'a ArmCoeffs<T>,
    soil: &'a S,
    tau: &'a A,
    /// The trig and absolute angles at the start of the substep.
    trig0: &'a Trig<T>,
    phi0: [T; 3],
}

impl<T: Real, S: SoilForce<T>, A: StageTorque<T>> Derivative<T, 6> for Stages<'_, T, S, A> {
    #[inline(always)]
    fn at(&mut self, t: T, x: &[T; 6]) -> [T; 6] {
        let q = [x[0], x[1], x[2]];
        let qd = [x[3], x[4], x[5]];
        let phi = absolute_lanes(&q);
        let d = crate::lanes::each(|k| phi[k] - self.phi0[k]);
        let trig = self.trig0.shifted_or_direct(&d, &q);
        PlantPoint::new(self.arm, self.soil, trig, &qd).derivative(&self.tau.at(t, &qd), &qd)
    }
}

/// φ = Tθ per lane (absolute link angles from joint angles).
#[inline(always)]
fn absolute_lanes<T: Real>(q: &[T; 3]) -> [T; 3] {
    [q[0], q[0] + q[1], q[0] + q[1] + q[2]]
}

/// One RK4 step of the arm + soil plant (Eqs. 4, 7) of length `h` s under the
/// held torque `tau`, in place on `x` (soil events are not applied: they
/// belong after the step). For benchmarks and custom loops.
pub fn plant_rk4_step<S: SoilModel>(
    arm: &Arm,
    soil: &S,
    tau: &Vector3<f64>,
    x: &mut State,
    h: f64,
) {
    let mut xa: [f64; 6] = (*x).into();
    let q = [xa[0], xa[1], xa[2]];
    let qd = [xa[3], xa[4], xa[5]];
    let point = PlantPoint::new(arm.coeffs(), soil, Trig::of(&q), &qd);
    plant_substep(
        arm.coeffs(),
        soil,
        &HeldTorque((*tau).into()),
        &point,
        0.0,
        h,
        &mut xa,
    );
    *x = xa.into();
}

/// The measured tip force F_c = M_s ρ̈ + F_BK at (θ, θ̇) under torque `tau`
/// (Eq. 4), and its ratcheted spring–damper part F_BK alone, N; `None` on a
/// numerical breakdown.
pub fn measured_force<S: SoilModel>(
    arm: &Arm,
    soil: &S,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
    tau: &Vector3<f64>,
) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let p = PlantPoint::new(arm.coeffs(), soil, Trig::new(q), &(*qd).into());
    let (fc, fbk, ok) = p.measured_force(&(*tau).into());
    ok.then(|| (Vector2::from(fc), Vector2::from(fbk)))
}

/// Joint rates after the tip picks up the carried mass `m_add` at rest (a
/// plastic impact): (M + Jᵀ M_s J) θ̇⁺ = M θ̇⁻.
pub fn entry_impact(
    arm: &Arm,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
    m_add: &Vector2<f64>,
) -> Vector3<f64> {
    mass_change_impact(arm, q, qd, &Vector2::zeros(), m_add)
}

/// Joint rates after the carried mass grows from `m_before` to `m_after`
/// (kg per axis) with the new soil at rest (a plastic impact, generalised
/// momentum conserved): (M + JᵀM_aJ) θ̇⁺ = (M + JᵀM_bJ) θ̇⁻.
pub fn mass_change_impact(
    arm: &Arm,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
    m_before: &Vector2<f64>,
    m_after: &Vector2<f64>,
) -> Vector3<f64> {
    let m = arm.mass_matrix(q);
    let j = arm.jacobian(q);
    let with = |ms: &Vector2<f64>| m + j.transpose() * nalgebra::Matrix2::from_diagonal(ms) * j;
    let p = with(m_before) * qd;
    crate::arm::solve_spd3(&with(m_after), &p).unwrap_or(*qd)
}

/// The stiffest soil–arm mode check: the continuous modes m_eff s² + B s + K
/// along each tip axis (m_eff including the carried soil mass, at each pose
/// in `poses`) must lie in RK4's stability region at plant step `h`.
///
/// Returns `Ok(())` or the description of the first unstable mode.
pub fn check_plant_step(
    arm: &Arm,
    soil: &RatchetSoil,
    act: &ActuatorParams,
    poses: &[Vector3<f64>],
    h: f64,
) -> std::result::Result<(), String> {
    let (k, b, m_min) = soil.stability_bounds();
    let ms = nalgebra::Matrix2::from_diagonal(&m_min);
    for q in poses {
        let j: Matrix2x3<f64> = arm.jacobian(q);
        let m = arm.mass_matrix(q) + j.transpose() * ms * j;
        // Joint friction: a real mode −(b + c/ω_s)/M_ii per joint.
        for i in 0..3 {
            let damp = act.viscous[i] + act.coulomb[i] / act.coulomb_speed;
            let lambda = -damp / m[(i, i)];
            if damp > 0.0 && rk4_amplification(lambda * h, 0.0) > 1.0 {
                return Err(format!(
                    "joint {} friction ((b + c/omega_s)/M_ii = {:.0} 1/s)",
                    i + 1,
                    -lambda
                ));
            }
        }
        let meff = effective_tip_mass(&m, &j);
        for i in 0..2 {
            let (mi, bi, ki) = (meff[i], b[i], k[i]);
            if !mi.is_finite() {
                continue;
            }
            let disc = bi * bi - 4.0 * mi * ki;
            let roots = if disc >= 0.0 {
                let r = disc.sqrt();
                [((-bi + r) / (2.0 * mi), 0.0), ((-bi - r) / (2.0 * mi), 0.0)]
            } else {
                let w = (-disc).sqrt() / (2.0 * mi);
                [(-bi / (2.0 * mi), w), (-bi / (2.0 * mi), -w)]
            };
            for (re, im) in roots {
                if rk4_amplification(re * h, im * h) > 1.0 {
                    let axis = ["x", "y"][i];
                    return Err(format!(
                        "soil {axis} (B/m_eff = {:.0} 1/s, K/m_eff = {:.0} 1/s^2, m_eff = {mi:.3} kg)",
                        bi / mi,
                        ki / mi
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The closed-loop simulator.
#[derive(Debug, Clone)]
pub struct Simulator {
    pub(crate) arm: Arm,
    pub(crate) soil: RatchetSoil,
    pub(crate) ctrl: AnyController,
    pub(crate) path: Path,
    pub(crate) cfg: SimConfig,
    pub(crate) x: State,
    pub(crate) x0: State,
    pub(crate) tau_prev: Vector3<f64>,
    pub(crate) k: u64,
    pub(crate) desired: Desired,
    /// The record of the current step; its `ctrl` is the controller's output.
    pub(crate) rec: StepRecord,
    pub(crate) acc: MetricsAcc,
    pub(crate) metric_filter: ForceFilter,
    pub(crate) sensor: Sensor,
    /// Applied motor torque now (the end of the last period), N·m.
    pub(crate) tau_applied: Vector3<f64>,
    /// Whether this step's command was saturated.
    pub(crate) saturated: bool,
    /// The plant at the current state (shared by the measured force and the
    /// first RK4 stage of the next period).
    pub(crate) point: PlantPoint,
    /// Substeps since the state's trig was last evaluated directly (the
    /// others shift it by angle sums, see [`TRIG_REFRESH`]).
    pub(crate) trig_shifts: u32,
    /// Whether the actuators are ideal.
    pub(crate) ideal_actuator: bool,
    /// (sin, cos) of the path's bucket angle (of a trench, its fixed one;
    /// of waypoints, the last desired one, with that angle in `phi_of_sc`).
    pub(crate) phi_sc: (f64, f64),
    /// The bucket angle whose (sin, cos) `phi_sc` holds, rad.
    pub(crate) phi_of_sc: f64,
    /// An accommodation from outside, added to the controller's, m
    /// ([`Simulator::set_accommodation_offset`]).
    pub(crate) offset: Vector2<f64>,
}

impl Simulator {
    /// Assembles a simulator starting at rest at `q0` and observes step 0.
    ///
    /// Inputs are expected to be validated (see [`crate::Scenario::build`]);
    /// this fails only if step 0 itself cannot be evaluated.
    pub fn new(
        arm: Arm,
        soil: RatchetSoil,
        ctrl: AnyController,
        path: impl Into<Path>,
        cfg: SimConfig,
        q0: Vector3<f64>,
    ) -> Result<Self> {
        let path = path.into();
        let phi0 = path.eval(0.0).bucket_angle;
        let mut x0 = State::zeros();
        x0.fixed_rows_mut::<3>(0).copy_from(&q0);
        let point = PlantPoint::at_state(arm.coeffs(), &soil, Trig::new(&q0), &[0.0; 3]);
        let mut sim = Simulator {
            arm,
            soil,
            ctrl,
            path,
            cfg,
            x: x0,
            x0,
            tau_prev: Vector3::zeros(),
            k: 0,
            desired: Desired::default(),
            rec: StepRecord::default(),
            acc: MetricsAcc::default(),
            metric_filter: ForceFilter::new(cfg.metric_tau_f, cfg.dt),
            sensor: Sensor::new(cfg.sensor, cfg.dt),
            tau_applied: Vector3::zeros(),
            saturated: false,
            point,
            trig_shifts: 0,
            ideal_actuator: cfg.actuator == ActuatorParams::default(),
            phi_sc: phi0.sin_cos(),
            phi_of_sc: phi0,
            offset: Vector2::zeros(),
        };
        sim.reset()?;
        Ok(sim)
    }

    /// Restarts the run from its initial state.
    pub fn reset(&mut self) -> Result<()> {
        self.x = self.x0;
        self.k = 0;
        self.tau_prev = Vector3::zeros();
        self.acc = MetricsAcc::default();
        self.metric_filter.reset();
        self.sensor.reset();
        self.tau_applied = Vector3::zeros();
        self.saturated = false;
        self.offset = Vector2::zeros();
        // No desired point yet: NaN compares unequal, so step 0 solves its IK.
        self.desired.tip = Vector2::repeat(f64::NAN);
        self.ctrl.reset();
        let tip = self.arm.tip(&self.q());
        self.soil.reset(&tip);
        self.trig_shifts = 0;
        self.point = PlantPoint::at_state(
            self.arm.coeffs(),
            &self.soil,
            Trig::new(&self.q()),
            &self.qd().into(),
        );
        self.observe()
    }

    /// Joint angles now, rad.
    #[inline]
    pub fn q(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(0).into_owned()
    }

    /// Joint rates now, rad/s.
    #[inline]
    pub fn qd(&self) -> Vector3<f64> {
        self.x.fixed_rows::<3>(3).into_owned()
    }

    /// Time now, s.
    #[inline]
    pub fn time(&self) -> f64 {
        self.k as f64 * self.cfg.dt
    }

    /// Control steps taken so far.
    #[inline]
    pub fn step_index(&self) -> u64 {
        self.k
    }

    /// Timing configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// The arm model.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The soil model and its state.
    pub fn soil(&self) -> &RatchetSoil {
        &self.soil
    }

    /// The controller.
    pub fn controller_mut(&mut self) -> &mut AnyController {
        &mut self.ctrl
    }

    /// With the `external` controller: the torque (N·m) held over the next
    /// control period and every later one until set again (replacing the
    /// one in the current record), clamped by the actuators' limits. Returns
    /// false (and changes nothing) for any other controller or a non-finite torque.
    pub fn set_external_torque(&mut self, tau: Vector3<f64>) -> bool {
        if !matches!(self.ctrl, AnyController::External(_)) || !tau.iter().all(|v| v.is_finite()) {
            return false;
        }
        // The controller holds the torque asked for; the actuator's limits
        // clamp it at every command, as they do a built-in controller's.
        self.ctrl.set_external_torque(tau);
        let (tau, hit) = self.cfg.actuator.saturate(&tau);
        self.saturated = hit;
        self.rec.tau = tau;
        self.rec.ctrl.tau = tau;
        true
    }

    /// With a built-in controller: an accommodation (x_f, y_f), m, added to
    /// the controller's own from the next command on (the torque of the
    /// current period is already computed), so the PD tracks x_d − x_f −
    /// `offset` (Eq. 12); it stays until set again, and `reset` clears it.
    /// Returns false (and changes nothing) for `external` or a non-finite value.
    pub fn set_accommodation_offset(&mut self, offset: Vector2<f64>) -> bool {
        if matches!(self.ctrl, AnyController::External(_)) || !offset.iter().all(|v| v.is_finite())
        {
            return false;
        }
        self.offset = offset;
        true
    }

    /// The accommodation from outside now ([`Simulator::set_accommodation_offset`]), m.
    pub fn accommodation_offset(&self) -> Vector2<f64> {
        self.offset
    }

    /// The desired path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True once all `n_steps` control periods are integrated.
    #[inline]
    pub fn is_finished(&self) -> bool {
        self.k >= self.cfg.n_steps
    }

    /// The record of the current step (state, measured force, command).
    #[inline]
    pub fn record(&self) -> &StepRecord {
        &self.rec
    }

    /// Metrics of the run so far.
    pub fn metrics(&self) -> Metrics {
        self.acc
            .metrics(self.soil.failures(), self.soil.rock_breakouts())
    }

    /// The desired motion at the path point `p` now (the tip at `p.pos` m
    /// moving at `p.vel` m/s, the bucket at `p.bucket_angle` rad turning at
    /// `p.bucket_rate` rad/s), into `self.desired`; the same point as the
    /// last step's (a hold) keeps its IK. Fails if the point is out of reach.
    pub(crate) fn update_desired(&mut self, p: &PathPoint) -> Result<()> {
        let (pos, vel, phi) = (&p.pos, &p.vel, p.bucket_angle);
        let tracks = self.ctrl.tracks_desired_angles();
        let same = self.desired.tip == *pos
            && self.desired.tip_vel == *vel
            && self.desired.bucket_angle == phi
            && self.desired.bucket_rate == p.bucket_rate
            && (!tracks || !self.desired.q[0].is_nan());
        if !same {
            if phi != self.phi_of_sc {
                (self.phi_sc, self.phi_of_sc) = (phi.sin_cos(), phi);
            }
            let unreachable = || Error::Unreachable {
                t: self.time(),
                step: self.k,
                x: pos[0],
                y: pos[1],
            };
            let sol = self
                .arm
                .ik_solve(pos[0], pos[1], phi, self.phi_sc, self.cfg.elbow)
                .ok_or_else(unreachable)?;
            let l3 = self.arm.params().link_length[2];
            let qd_des = sol
                .rates_turning((vel[0], vel[1]), p.bucket_rate, l3, self.phi_sc)
                .ok_or_else(unreachable)?;
            self.desired = Desired {
                tip: *pos,
                tip_vel: *vel,
                bucket_angle: phi,
                bucket_rate: p.bucket_rate,
                bucket_sin_cos: self.phi_sc,
                q: if tracks {
                    sol.angles()
                } else {
                    Vector3::repeat(f64::NAN)
                },
                ik: sol,
                qd: qd_des,
            };
        }
        Ok(())
    }

    /// Computes the desired motion, measured force and command at the current
    /// state, fills the record and updates the metrics.
    fn observe(&mut self) -> Result<()> {
        let t = self.time();
        let step = self.k;
        let q = self.q();
        let qd = self.qd();
        let p = self.path.eval(t);
        self.update_desired(&p)?;
        // `self.point` holds the plant at the current state.
        let act = &self.cfg.actuator;
        let tau_net = if !self.ideal_actuator && act.has_friction() {
            self.tau_prev + act.friction(&qd)
        } else {
            self.tau_prev
        };
        let (force, force_bk, ok) = self.point.measured_force(&tau_net.into());
        let (force, force_bk) = (Vector2::from(force), Vector2::from(force_bk));
        if !(ok && force.iter().all(|v| v.is_finite())) {
            return Err(Error::Diverged { t, step });
        }
        let force_sensor = self.sensor.read(t, &force);
        let input = ControlInput {
            t,
            step,
            q,
            qd,
            trig: &self.point.trig,
            force: force_sensor,
            desired: &self.desired,
            arm: &self.arm,
            elbow: self.cfg.elbow,
            offset: self.offset,
        };
        // The controller writes its output straight into the record.
        let out = &mut self.rec.ctrl;
        self.ctrl.update(&input, out)?;
        if !self.ideal_actuator {
            let (tau_sat, hit) = self.cfg.actuator.saturate(&out.tau);
            out.tau = tau_sat;
            self.saturated = hit;
        }
        if !out.tau.iter().all(|v| v.is_finite()) {
            return Err(Error::Diverged { t, step });
        }
        let tip = Vector2::from(self.point.tip);
        let depth_err = tip[1] - p.pos[1];
        let (normal, lag) = path_errors(
            &self.point.tip,
            &p.pos.into(),
            &p.tangent.into(),
            &p.normal.into(),
        );
        let r = &mut self.rec;
        r.step = step;
        r.t = t;
        r.q = q;
        r.qd = qd;
        r.tau = r.ctrl.tau;
        r.tip = tip;
        r.tip_des = p.pos;
        r.tip_cmd = r.ctrl.tip_cmd;
        r.force = force;
        r.force_sensor = force_sensor;
        r.force_bk = force_bk;
        r.env = self.soil.setpoint();
        r.depth_err = depth_err;
        r.bucket_des = p.bucket_angle;
        r.normal_err = normal;
        r.lag = lag;
        r.in_soil = self.soil.in_soil();
        r.failures = self.soil.failures();
        let (fhat, _) = self.metric_filter.update(&force);
        let in_path = t <= self.cfg.path_end();
        self.acc.observe(
            t,
            in_path,
            &p.pos.into(),
            &tip.into(),
            (normal, lag),
            &fhat.into(),
            &force.into(),
            &r.ctrl.accommodation.into(),
        );
        Ok(())
    }

    /// Advances one control period (integrating the plant with the torque of
    /// the current record), then observes the new step. Allocates nothing.
    pub fn step(&mut self) -> Result<&StepRecord> {
        let cmd = self.rec.ctrl.tau;
        let tau0 = self.tau_applied;
        let act = &self.cfg.actuator;
        let n = self.cfg.substeps;
        let h = self.cfg.dt / n as f64;
        let t0 = self.time();
        for s in 0..n {
            let q_before = self.q();
            let elapsed = s as f64 * h;
            let torque = Actuated {
                tau0,
                cmd,
                t0,
                act,
                ideal: self.ideal_actuator,
            };
            let mut x: [f64; 6] = self.x.into();
            plant_substep(
                self.arm.coeffs(),
                &self.soil,
                &torque,
                &self.point,
                t0 + elapsed,
                h,
                &mut x,
            );
            self.x = x.into();
            let q = self.q();
            let qd = self.qd();
            // Finite angles, and rates within the divergence bound (NaN fails too).
            let bound = |v: &f64| v.abs() <= DIVERGED_JOINT_RATE;
            if !(q.iter().all(|v| v.is_finite()) && qd.iter().all(bound)) {
                return Err(Error::Diverged {
                    t: t0 + (s + 1) as f64 * h,
                    step: self.k,
                });
            }
            // ∫ τ·θ̇ dt: with τ held (no motor lag) exactly τ·Δθ; with a lag,
            // the mean of the applied torque over the substep times Δθ.
            let tau_mean = if act.motor_tau > 0.0 {
                (act.applied(&tau0, &cmd, elapsed) + act.applied(&tau0, &cmd, elapsed + h)) * 0.5
            } else {
                cmd
            };
            self.acc.work += tau_mean.dot(&(q - q_before));
            // The new state's trig: by angle sums from the last state's
            // (as the RK4 stages get theirs), evaluated directly every
            // TRIG_REFRESH substeps so rounding cannot accumulate.
            self.trig_shifts += 1;
            let shifted = if self.trig_shifts < TRIG_REFRESH {
                self.point
                    .trig
                    .shifted(&(absolute(&q) - absolute(&q_before)))
            } else {
                None
            };
            let trig = shifted.unwrap_or_else(|| {
                self.trig_shifts = 0;
                Trig::new(&q)
            });
            let tip = self.arm.tip_from(&trig);
            let m_before = self.soil.added_mass();
            let event = self.soil.after_substep(&tip);
            let m_after = self.soil.added_mass();
            // New soil picked up at rest (entry, or a heavier wedge after a
            // failure in another layer): a plastic impact. Lighter: unchanged.
            if event != SoilEvent::None && (m_after[0] > m_before[0] || m_after[1] > m_before[1]) {
                let qd_plus = mass_change_impact(&self.arm, &q, &qd, &m_before, &m_after);
                self.x.fixed_rows_mut::<3>(3).copy_from(&qd_plus);
            }
            self.point =
                PlantPoint::at_state(self.arm.coeffs(), &self.soil, trig, &self.qd().into());
            if self.soil.blocked() {
                self.acc.blocked += h;
            }
        }
        if self.saturated {
            self.acc.sat += self.cfg.dt;
        }
        self.tau_applied = act.applied(&tau0, &cmd, self.cfg.dt);
        self.tau_prev = self.tau_applied;
        self.k += 1;
        self.observe()?;
        Ok(&self.rec)
    }

    /// Runs to the end, handing every `every`-th record (step 0 included) to
    /// `sink`, and returns the metrics. On failure the metrics so far stay
    /// available from [`Simulator::metrics`].
    pub fn run<R: Recorder + ?Sized>(&mut self, every: u64, sink: &mut R) -> Result<Metrics> {
        let never = std::sync::atomic::AtomicBool::new(false);
        Ok(self
            .run_until(every, sink, &never)?
            .expect("a run that cannot be stopped reaches its end"))
    }

    /// [`Simulator::run`] that also stops when `stop` becomes true (polled
    /// every 1,024 steps, well under a millisecond): `Ok(None)` then, with
    /// the metrics so far in [`Simulator::metrics`].
    pub fn run_until<R: Recorder + ?Sized>(
        &mut self,
        every: u64,
        sink: &mut R,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<Option<Metrics>> {
        let every = every.max(1);
        let mut version = u64::MAX;
        let carves = self.soil.terrain().carves();
        let mut emit = |sim: &Self, sink: &mut R| {
            if carves && sim.soil.terrain().version != version {
                version = sim.soil.terrain().version;
                sink.terrain(sim.soil.terrain());
            }
            sink.record(&sim.rec);
        };
        if self.k.is_multiple_of(every) {
            emit(self, sink);
        }
        while !self.is_finished() {
            self.step()?;
            if self.k.is_multiple_of(every) {
                emit(self, sink);
            }
            if self.k.is_multiple_of(1024) && stop.load(std::sync::atomic::Ordering::Relaxed) {
                return Ok(None);
            }
        }
        Ok(Some(self.metrics()))
    }
}

crate::snapshot::persist!(StepRecord {
    step,
    t,
    q,
    qd,
    tau,
    tip,
    tip_des,
    tip_cmd,
    force,
    force_sensor,
    force_bk,
    env,
    depth_err,
    bucket_des,
    normal_err,
    lag,
    ctrl,
    in_soil,
    failures,
});
crate::snapshot::persist!(MetricsAcc {
    max_e,
    sum_e2,
    n_e,
    final_x,
    peak,
    max_xf,
    work,
    t,
    sum_df,
    sum_ff,
    sat,
    blocked,
    max_n,
    sum_n2,
    max_lag,
    sum_lag2,
});

/// The plant point in a saved state: its trig, which the state's angles
/// alone do not give (it is shifted by angle sums between refreshes); the
/// rest is a function of the state, formed again by [`Simulator::load_state`].
impl crate::snapshot::Persist for PlantPoint {
    fn save(&self, out: &mut Vec<u64>) {
        self.trig.s.save(out);
        self.trig.c.save(out);
    }
    fn load(&mut self, w: &mut crate::snapshot::Words<'_>) -> Result<()> {
        self.trig.s.load(w)?;
        self.trig.c.load(w)
    }
}

crate::snapshot::persist!(Simulator {
    x,
    tau_prev,
    k,
    desired,
    rec,
    acc,
    metric_filter,
    sensor,
    tau_applied,
    saturated,
    point,
    trig_shifts,
    soil,
    ctrl,
    offset,
    phi_sc,
    phi_of_sc,
});

/// The first word of a saved state: "excavst" and a layout version.
const STATE_MAGIC: u64 = u64::from_le_bytes(*b"excavst\x03");

impl Simulator {
    /// Everything stepping changes, as words ([`crate::snapshot`]): read
    /// back by [`Simulator::load_state`] into a simulator of the same
    /// scenario, it steps on to exactly the numbers this one steps to.
    pub fn save_state(&self) -> Vec<u64> {
        let mut out = vec![STATE_MAGIC];
        crate::snapshot::Persist::save(self, &mut out);
        out
    }

    /// Reads a state written by [`Simulator::save_state`] of a simulator of
    /// this scenario. A state that does not fit (another layout, scenario or
    /// controller; cut short; too long) is an error and leaves this
    /// simulator as it was.
    pub fn load_state(&mut self, words: &[u64]) -> Result<()> {
        use crate::snapshot::{Persist, Words, mismatch};
        let mut next = self.clone();
        let mut w = Words::new(words);
        if w.word()? != STATE_MAGIC {
            return Err(mismatch());
        }
        next.load(&mut w)?;
        if !w.is_empty() || next.k > next.cfg.n_steps {
            return Err(mismatch());
        }
        // The rest of the plant point is a function of the state read (the
        // arm, the soil, the trig and the rates), as `step` forms it.
        next.point = PlantPoint::at_state(
            next.arm.coeffs(),
            &next.soil,
            next.point.trig,
            &next.qd().into(),
        );
        *self = next;
        Ok(())
    }
}

//! The lockstep batch engine: W digs stepped together, one per SIMD lane.
//!
//! A lane is loaded from a built scalar [`Simulator`] (its step 0 already
//! observed), so setting a dig up stays one implementation; from then on
//! the lanes run the closed loop of [`Simulator::step`] with the same
//! generic physics ([`plant_substep`], [`PlantPoint`], the IK, the PD and
//! the compliance laws, the path), every data-dependent branch a per-lane
//! selection. A lane that finishes, fails or diverges is retired with its
//! metrics (or error) and refilled from the job queue while the others go
//! on. Lane i equals the scalar simulator of the same dig to the bit.
//!
//! The lane kernel covers the homogeneous ratchet soil over flat ground
//! (fixed or moving set point), the one-pass trench, ideal sensors,
//! actuators with torque limits at most, and the `pd`, `compliance`,
//! `adaptive` and `external` controllers without gravity compensation, with
//! an accommodation from outside ([`lane_kernel_covers`]); everything else
//! (layers, rock, random field, carving, FEE, multi-pass, waypoint and file
//! paths, sensor models, motor lag and joint friction, gravity compensation)
//! runs through the scalar path.

use crate::actuator::saturate;
use crate::arm::{Arm, ArmCoeffs, Trig};
use crate::control::adaptive::{AdaptiveLaw, AdaptiveState};
use crate::control::compliance::{accommodation, filter_step};
use crate::control::pd::{command_errors, pd_torque};
use crate::control::trajectory::{TRENCH_NORMAL, path_errors, trench_point, trench_tangent};
use crate::control::{AnyController, ControllerKind, with_offset};
use crate::error::{Error, Result};
use crate::lanes::{Isa, LaneKernel, LaneMask, Lanes, Mask, Real, dispatch, each, rare};
use crate::sim::{
    DIVERGED_JOINT_RATE, HeldTorque, Metrics, MetricsAcc, PlantPoint, Simulator, StepRecord,
    TRIG_REFRESH, mass_change_impact, plant_substep,
};
use crate::soil::{FlatSoil, Setpoint, fails};
use nalgebra::{Vector2, Vector3};

/// Whether the lane kernel covers this simulator (otherwise it runs on the
/// scalar path): see the module docs.
pub fn lane_kernel_covers(sim: &Simulator) -> bool {
    let gravity_comp = match &sim.ctrl {
        AnyController::Pd(p) => p.gravity_comp,
        AnyController::Compliance(c) => c.pd.gravity_comp,
        AnyController::Adaptive(a) => a.pd.gravity_comp,
        AnyController::External(_) => false,
    };
    !gravity_comp
        && sim.soil.is_flat_homogeneous()
        && sim.cfg.actuator.is_lane_kernel()
        && sim.sensor.is_ideal()
        && sim.path.single_trench().is_some()
}

/// Where a batch takes its digs from and hands its results to.
pub trait Jobs {
    /// The next dig (an id and its built simulator at step 0), if any.
    fn next(&mut self) -> Option<(usize, Simulator)>;
    /// The outcome of dig `id`: its metrics, or why it failed.
    fn done(&mut self, id: usize, result: Result<Metrics>);
}

/// Runs every job of `jobs` to its end, `lanes` digs at a time in lockstep
/// (1, 2, 4, 8 or 16; another count runs 1 at a time), compiled for `isa`.
/// All jobs must have the controller `kind` and `substeps` plant substeps
/// and be covered by the lane kernel ([`lane_kernel_covers`]).
pub fn run_batch<J: Jobs>(
    isa: Isa,
    lanes: usize,
    kind: ControllerKind,
    substeps: u32,
    jobs: &mut J,
) {
    let k = Kernel {
        jobs,
        kind,
        substeps,
    };
    match lanes {
        16 => dispatch::<16, _>(isa, k),
        8 => dispatch::<8, _>(isa, k),
        4 => dispatch::<4, _>(isa, k),
        2 => dispatch::<2, _>(isa, k),
        _ => dispatch::<1, _>(isa, k),
    }
}

/// `store(slot, j)` for each running lane j of a group's `window` of an
/// integer view column, when the view is kept (`on`); `ALL`: every lane runs.
#[inline(always)]
fn put_int_lanes<A, const ALL: bool>(
    on: bool,
    column: &[A],
    window: std::ops::Range<usize>,
    running: u32,
    store: impl Fn(&A, usize),
) {
    if on {
        for (j, d) in column[window].iter().enumerate() {
            if ALL || running & (1 << j) != 0 {
                store(d, j);
            }
        }
    }
}

/// The batch run as a lane kernel.
struct Kernel<'a, J> {
    jobs: &'a mut J,
    kind: ControllerKind,
    substeps: u32,
}

impl<J: Jobs> LaneKernel for Kernel<'_, J> {
    type Output = ();
    #[inline(always)]
    fn run<const W: usize>(self) {
        let mut b = Batch::<W>::new(self.kind, self.substeps);
        let mut live = 0;
        for i in 0..W {
            if b.refill(i, self.jobs) {
                live += 1;
            }
        }
        while live > 0 {
            b.step();
            if !b.any_ended() {
                continue;
            }
            for i in 0..W {
                let Some(id) = b.job[i] else { continue };
                let out = if let Some(e) = b.err[i].take() {
                    Some(Err(e))
                } else if b.k.lane(i) >= b.n_steps.lane(i) {
                    Some(Ok(b.metrics(i)))
                } else {
                    None
                };
                if let Some(r) = out {
                    self.jobs.done(id, r);
                    if !b.refill(i, self.jobs) {
                        live -= 1;
                    }
                }
            }
        }
    }
}

/// W digs in lockstep: per-lane parameters and state, structure of arrays.
// Hot first, in about the order a step reads them (the accommodation of
// a compliance controller comes before the PD's command, so its fields sit
// between the path and the gains), then what a step does not read. Between
// the calls of a fleet stepped a period a call, the batch is streamed from
// memory.
#[repr(C)]
pub struct Batch<const W: usize> {
    kind: ControllerKind,
    substeps: u32,
    /// Whether some lane's offset is nonzero.
    has_offset: bool,
    /// Whether some lane has failed since its lanes were last retired.
    failed: bool,
    // What every step reads: the held command, time, state, arm, soil,
    // the end-of-step point and the path.
    cmd: [Lanes<W>; 3],
    h: Lanes<W>,
    /// Control step k (an integer in an f64).
    k: Lanes<W>,
    dt: Lanes<W>,
    n_steps: Lanes<W>,
    x: [Lanes<W>; 6],
    arm: ArmCoeffs<Lanes<W>>,
    soil: FlatSoil<Lanes<W>>,
    point: PlantPoint<Lanes<W>>,
    shifts: Lanes<W>,
    /// 1 for the moving set point, 0 for the fixed one.
    moving: Lanes<W>,
    s_slope: Lanes<W>,
    s_offset: Lanes<W>,
    failures: Lanes<W>,
    /// 1 where this step's command was saturated.
    saturated: Lanes<W>,
    tau_prev: [Lanes<W>; 3],
    start: [Lanes<W>; 2],
    end_x: Lanes<W>,
    duration: Lanes<W>,
    phi_sc: [Lanes<W>; 2],
    phi: Lanes<W>,
    elbow: Lanes<W>,
    // Each controller's own: compliance, adaptive, external, and the
    // accommodation from outside.
    alpha: [Lanes<W>; 2],
    beta0: [Lanes<W>; 2],
    beta1: [Lanes<W>; 2],
    beta2: [Lanes<W>; 2],
    decay: Lanes<W>,
    rate_gain: Lanes<W>,
    fhat: [Lanes<W>; 2],
    r_beta: [Lanes<W>; 2],
    /// The adaptive law, per lane.
    law: AdaptiveLaw<Lanes<W>>,
    adapt: AdaptiveState<Lanes<W>>,
    /// The torque an `external` controller holds (before the limits), N·m.
    ext: [Lanes<W>; 3],
    /// The accommodation from outside, m ([`Batch::set_offset`]).
    offset: [Lanes<W>; 2],
    // The PD's gains and limits, the metric filter, the metrics and the
    // record of the step.
    kp: [Lanes<W>; 3],
    kd: [Lanes<W>; 3],
    /// Joint torque limits (0: none), N·m.
    limit: [Lanes<W>; 3],
    m_decay: Lanes<W>,
    m_rate_gain: Lanes<W>,
    m_fhat: [Lanes<W>; 2],
    path_end: Lanes<W>,
    acc: MetricsAcc<Lanes<W>>,
    r_tip_des: [Lanes<W>; 2],
    r_tip_cmd: [Lanes<W>; 2],
    r_q_cmd: [Lanes<W>; 3],
    r_force: [Lanes<W>; 2],
    r_force_bk: [Lanes<W>; 2],
    r_xf: [Lanes<W>; 2],
    r_depth_err: Lanes<W>,
    // Not read by a step.
    /// Each lane's arm (for the plastic impact, a rare per-lane path).
    arms: [Arm; W],
    /// The job in each lane (None: idle).
    job: [Option<usize>; W],
    /// A lane's failure during the current step (the first only).
    err: [Option<Error>; W],
    /// The lanes never loaded, a bit each (see [`Batch::load`]).
    fresh: u32,
}

impl<const W: usize> Batch<W> {
    /// An empty batch for controller `kind` at `substeps` plant substeps.
    pub fn new(kind: ControllerKind, substeps: u32) -> Self {
        let z = Lanes::<W>::default();
        let arm = Arm::default();
        let sim_point = PlantPoint::at_state(
            &ArmCoeffs::from_fn(|_| *arm.coeffs()),
            &FlatSoil::<Lanes<W>>::default(),
            Trig::of(&[z; 3]),
            &[z; 3],
        );
        Batch {
            kind,
            substeps,
            job: [None; W],
            err: std::array::from_fn(|_| None),
            fresh: if W >= 32 { u32::MAX } else { (1u32 << W) - 1 },
            failed: false,
            arms: [arm; W],
            arm: ArmCoeffs::from_fn(|_| *arm.coeffs()),
            soil: FlatSoil::default(),
            s_slope: z,
            s_offset: z,
            moving: z,
            start: [z; 2],
            end_x: z,
            duration: Lanes::splat(1.0),
            phi: z,
            phi_sc: [z; 2],
            elbow: Lanes::splat(-1.0),
            path_end: z,
            dt: Lanes::splat(1e-3),
            h: Lanes::splat(1e-3),
            n_steps: Lanes::splat(f64::INFINITY),
            kp: [z; 3],
            kd: [z; 3],
            limit: [z; 3],
            ext: [z; 3],
            offset: [z; 2],
            has_offset: false,
            alpha: [z; 2],
            beta0: [z; 2],
            beta1: [z; 2],
            beta2: [z; 2],
            decay: z,
            rate_gain: z,
            law: AdaptiveLaw::default(),
            m_decay: z,
            m_rate_gain: z,
            x: [z; 6],
            k: z,
            cmd: [z; 3],
            tau_prev: [z; 3],
            saturated: z,
            point: sim_point,
            shifts: z,
            fhat: [z; 2],
            adapt: AdaptiveState::default(),
            m_fhat: [z; 2],
            failures: z,
            acc: MetricsAcc::default(),
            r_tip_des: [z; 2],
            r_tip_cmd: [z; 2],
            r_q_cmd: [z; 3],
            r_force: [z; 2],
            r_force_bk: [z; 2],
            r_xf: [z; 2],
            r_beta: [z; 2],
            r_depth_err: z,
        }
    }

    /// Whether a lane is running a dig.
    pub fn is_busy(&self, i: usize) -> bool {
        self.job[i].is_some()
    }

    /// Whether some lane may have ended (failed, or reached its last step)
    /// since this was last asked: the cheap test before [`Batch::has_ended`].
    #[inline(always)]
    pub fn any_ended(&mut self) -> bool {
        // Idle lanes have an infinite step count: none of them ends.
        let ended = self.failed || self.k.ge(self.n_steps).any();
        self.failed = false;
        ended
    }

    /// Whether busy lane `i` has failed or reached its last step.
    pub fn has_ended(&self, i: usize) -> bool {
        self.job[i].is_some() && (self.err[i].is_some() || self.k.lane(i) >= self.n_steps.lane(i))
    }

    /// Lane `i`'s failure, taken out (None: it has not failed).
    pub fn take_error(&mut self, i: usize) -> Option<Error> {
        self.err[i].take()
    }

    /// Makes lane `i` idle (it steps on, unread, as a copy of the others' work).
    pub fn idle(&mut self, i: usize) {
        self.job[i] = None;
        self.err[i] = None;
        self.n_steps.set_lane(i, f64::INFINITY);
    }

    /// Loads lane `i` from the next job of `jobs`; false (the lane idles, a
    /// copy of the others' work) when there is none.
    fn refill<J: Jobs>(&mut self, i: usize, jobs: &mut J) -> bool {
        while let Some((id, sim)) = jobs.next() {
            if sim.is_finished() {
                jobs.done(id, Ok(sim.metrics()));
                continue;
            }
            self.load(i, id, &sim);
            return true;
        }
        self.idle(i);
        false
    }

    /// Puts the simulator `sim` (covered by the lane kernel, of this batch's
    /// controller and substeps, at any step) into lane `i` as job `id`.
    pub fn load(&mut self, i: usize, id: usize, sim: &Simulator) {
        self.fresh &= !(1 << i);
        // The lanes never loaded become idle copies of this dig: left at
        // `new`'s zeros (no arm, no path) they would fail every check of
        // the step and send the batch down every rare path, every step
        // (one dig in four lanes ran 4x a full batch's instructions).
        let fresh = std::mem::take(&mut self.fresh);
        for j in (0..W).filter(|j| fresh & (1 << j) != 0) {
            self.load(j, id, sim);
            self.idle(j);
        }
        debug_assert!(lane_kernel_covers(sim) && sim.ctrl.kind() == self.kind);
        debug_assert_eq!(sim.cfg.substeps, self.substeps);
        let set = |l: &mut Lanes<W>, v: f64| l.set_lane(i, v);
        let set2 = |l: &mut [Lanes<W>; 2], v: [f64; 2]| {
            l[0].set_lane(i, v[0]);
            l[1].set_lane(i, v[1]);
        };
        let set3 = |l: &mut [Lanes<W>; 3], v: [f64; 3]| {
            for k in 0..3 {
                l[k].set_lane(i, v[k]);
            }
        };
        self.job[i] = Some(id);
        self.err[i] = None;
        self.arms[i] = sim.arm;
        let c = sim.arm.coeffs();
        for r in 0..3 {
            set3(&mut self.arm.a[r], c.a[r]);
        }
        set3(&mut self.arm.gb, c.gb);
        set3(&mut self.arm.l, c.l);
        set(&mut self.arm.inv_2l1l2, c.inv_2l1l2);
        let s = &sim.soil;
        set2(&mut self.soil.k, s.k.into());
        set2(&mut self.soil.b, s.b.into());
        set2(&mut self.soil.m, s.m.into());
        set2(&mut self.soil.env, s.env.into());
        set(&mut self.soil.ground_y, s.params.ground_y);
        set(&mut self.soil.in_soil, if s.in_soil { 1.0 } else { 0.0 });
        set(&mut self.s_slope, s.params.s_dist_slope);
        set(&mut self.s_offset, s.params.s_dist_offset);
        set(
            &mut self.moving,
            if s.params.setpoint == Setpoint::Moving {
                1.0
            } else {
                0.0
            },
        );
        set(&mut self.failures, f64::from(s.failures));
        if let Some(p) = sim.path.single_trench() {
            set2(&mut self.start, p.start.into());
            set(&mut self.end_x, p.end_x);
            set(&mut self.duration, p.duration);
            set(&mut self.phi, p.bucket_angle);
        }
        set2(&mut self.phi_sc, [sim.phi_sc.0, sim.phi_sc.1]);
        let cfg = &sim.cfg;
        set(&mut self.elbow, cfg.elbow.sign());
        set(&mut self.path_end, cfg.path_end());
        set(&mut self.dt, cfg.dt);
        set(&mut self.h, cfg.dt / cfg.substeps as f64);
        set(&mut self.n_steps, cfg.n_steps as f64);
        set(&mut self.m_decay, sim.metric_filter.decay);
        set(&mut self.m_rate_gain, sim.metric_filter.rate_gain);
        set2(&mut self.m_fhat, sim.metric_filter.fhat.into());
        let pd = match &sim.ctrl {
            AnyController::Pd(p) => Some(p),
            AnyController::Compliance(c) => {
                set2(&mut self.alpha, c.alpha.into());
                set2(&mut self.beta0, c.beta0.into());
                set2(&mut self.beta1, c.beta1.into());
                set2(&mut self.beta2, c.beta2.into());
                set(&mut self.decay, c.filter.decay);
                set(&mut self.rate_gain, c.filter.rate_gain);
                set2(&mut self.fhat, c.filter.fhat.into());
                Some(&c.pd)
            }
            AnyController::Adaptive(a) => {
                set(&mut self.decay, a.filter.decay);
                set(&mut self.rate_gain, a.filter.rate_gain);
                set2(&mut self.fhat, a.filter.fhat.into());
                self.law.set_lane(i, &a.law);
                self.adapt.set_lane(i, &a.state);
                Some(&a.pd)
            }
            AnyController::External(tau) => {
                set3(&mut self.ext, (*tau).into());
                None
            }
        };
        set2(&mut self.offset, sim.offset.into());
        self.has_offset = self.offset_nonzero();
        set3(&mut self.limit, cfg.actuator.torque_limit);
        set(&mut self.saturated, if sim.saturated { 1.0 } else { 0.0 });
        if let Some(pd) = pd {
            set3(&mut self.kp, pd.kp.into());
            set3(&mut self.kd, pd.kd.into());
        }
        let x: [f64; 6] = sim.x.into();
        for (l, v) in self.x.iter_mut().zip(x) {
            l.set_lane(i, v);
        }
        set(&mut self.k, sim.k as f64);
        set3(&mut self.cmd, sim.rec.ctrl.tau.into());
        set3(&mut self.tau_prev, sim.tau_prev.into());
        set(&mut self.shifts, f64::from(sim.trig_shifts));
        self.acc.set_lane(i, &sim.acc);
        let r = &sim.rec;
        set2(&mut self.r_tip_des, r.tip_des.into());
        set2(&mut self.r_tip_cmd, r.tip_cmd.into());
        set3(&mut self.r_q_cmd, r.ctrl.q_cmd.into());
        set2(&mut self.r_force, r.force.into());
        set2(&mut self.r_force_bk, r.force_bk.into());
        set2(&mut self.r_xf, r.ctrl.accommodation.into());
        set2(&mut self.r_beta, r.ctrl.beta.into());
        set(&mut self.r_depth_err, r.depth_err);
        // The plant at every lane's state again: the other lanes' values
        // come out the same bits, lane i gets the new dig's.
        let mut trig = self.point.trig;
        for k in 0..3 {
            trig.s[k].set_lane(i, sim.point.trig.s[k]);
            trig.c[k].set_lane(i, sim.point.trig.c[k]);
        }
        let qd = [self.x[3], self.x[4], self.x[5]];
        self.point = PlantPoint::at_state(&self.arm, &self.soil, trig, &qd);
    }

    /// Whether some lane's accommodation offset is nonzero.
    fn offset_nonzero(&self) -> bool {
        let zero = Lanes::<W>::splat(0.0);
        !(self.offset[0].eq(zero) & self.offset[1].eq(zero)).all()
    }

    /// The lanes `running` (a bit a lane) as a mask.
    fn lanes_of(running: u32) -> <Lanes<W> as Real>::Mask {
        LaneMask::from_bools(std::array::from_fn(|j| running >> j & 1 != 0))
    }

    /// The `external` torques of the lanes `running` (a bit a lane; N·m,
    /// finite; `tau[k][j]` is joint k of lane j), held from this period on
    /// and clamped by the limits: [`Simulator::set_external_torque`].
    pub fn set_torques(&mut self, running: u32, tau: &[[f64; W]; 3]) {
        debug_assert_eq!(self.kind, ControllerKind::External);
        let m = Self::lanes_of(running);
        let ext = each(|k| Real::select(m, Lanes(tau[k]), self.ext[k]));
        let (sat, hit) = saturate(&self.limit, &ext);
        self.ext = ext;
        self.cmd = each(|k| Real::select(m, sat[k], self.cmd[k]));
        let (one, zero) = (Lanes::splat(1.0), Lanes::splat(0.0));
        self.saturated = Real::select(m & hit, one, Real::select(m, zero, self.saturated));
    }

    /// The accommodations from outside of the lanes `running` (a bit a
    /// lane; m, finite; `offset[k][j]` is axis k of lane j), from their
    /// next command on: [`Simulator::set_accommodation_offset`].
    pub fn set_offsets(&mut self, running: u32, offset: &[[f64; W]; 2]) {
        debug_assert_ne!(self.kind, ControllerKind::External);
        let m = Self::lanes_of(running);
        self.offset = each(|k| Real::select(m, Lanes(offset[k]), self.offset[k]));
        self.has_offset = self.offset_nonzero();
    }

    /// Control steps lane `i` has taken.
    pub fn step_index(&self, i: usize) -> u64 {
        self.k.lane(i) as u64
    }

    /// Lane `i`'s dig so far into `sim`, a simulator of the same scenario
    /// (the one [`Batch::load`]ed, at any step): `sim` then steps on to the
    /// bits the lane steps to. The lane is left as it was.
    pub fn unload(&self, i: usize, sim: &mut Simulator) {
        let v2 = |x: &[Lanes<W>; 2]| Vector2::new(x[0].lane(i), x[1].lane(i));
        let v3 = |x: &[Lanes<W>; 3]| Vector3::new(x[0].lane(i), x[1].lane(i), x[2].lane(i));
        let x: [f64; 6] = std::array::from_fn(|k| self.x[k].lane(i));
        sim.x = x.into();
        sim.k = self.k.lane(i) as u64;
        // Ideal actuators (the lane kernel's): the applied torque is the command.
        sim.tau_prev = v3(&self.tau_prev);
        sim.tau_applied = sim.tau_prev;
        sim.saturated = self.saturated.lane(i) > 0.0;
        sim.trig_shifts = self.shifts.lane(i) as u32;
        sim.soil.env = v2(&self.soil.env);
        sim.soil.in_soil = self.soil.in_soil.lane(i) > 0.0;
        sim.soil.failures = self.failures.lane(i) as u32;
        sim.metric_filter.fhat = v2(&self.m_fhat);
        match &mut sim.ctrl {
            AnyController::Pd(_) => {}
            AnyController::Compliance(c) => c.filter.fhat = v2(&self.fhat),
            AnyController::Adaptive(a) => {
                a.filter.fhat = v2(&self.fhat);
                a.state = self.adapt.lane(i);
            }
            AnyController::External(tau) => *tau = v3(&self.ext),
        }
        sim.offset = v2(&self.offset);
        sim.acc = self.acc.lane(i);
        sim.rec = self.record(i);
        let mut trig = sim.point.trig;
        for k in 0..3 {
            trig.s[k] = self.point.trig.s[k].lane(i);
            trig.c[k] = self.point.trig.c[k].lane(i);
        }
        sim.point = PlantPoint::at_state(sim.arm.coeffs(), &sim.soil, trig, &sim.qd().into());
        // The desired motion as the scalar loop holds it (a function of the
        // path point; a lane that failed out of reach keeps none).
        let p = sim.path.eval(sim.time());
        sim.desired.tip = Vector2::repeat(f64::NAN);
        let _ = sim.update_desired(&p);
    }

    /// The errors normal to and along the trench ([`path_errors`]) of the
    /// tip now from the desired point `pos`, m.
    #[inline(always)]
    fn path_errors(&self, pos: &[Lanes<W>; 2]) -> (Lanes<W>, Lanes<W>) {
        let up = TRENCH_NORMAL.map(Lanes::<W>::splat);
        let u = trench_tangent(self.start[0], self.end_x);
        path_errors(&self.point.tip, pos, &u, &up)
    }

    /// The metrics of lane `i` so far.
    pub fn metrics(&self, i: usize) -> Metrics {
        self.acc.lane(i).metrics(self.failures.lane(i) as u32, 0)
    }

    /// The record of lane `i`'s current step (as [`Simulator::record`]).
    pub fn record(&self, i: usize) -> StepRecord {
        let (normal, lag) = self.path_errors(&self.r_tip_des);
        let v2 = |x: &[Lanes<W>; 2]| Vector2::new(x[0].lane(i), x[1].lane(i));
        let v3 = |x: &[Lanes<W>; 3]| Vector3::new(x[0].lane(i), x[1].lane(i), x[2].lane(i));
        let x = &self.x;
        let mut r = StepRecord {
            step: self.k.lane(i) as u64,
            t: self.k.lane(i) * self.dt.lane(i),
            q: Vector3::new(x[0].lane(i), x[1].lane(i), x[2].lane(i)),
            qd: Vector3::new(x[3].lane(i), x[4].lane(i), x[5].lane(i)),
            tau: v3(&self.cmd),
            tip: v2(&self.point.tip),
            tip_des: v2(&self.r_tip_des),
            tip_cmd: v2(&self.r_tip_cmd),
            force: v2(&self.r_force),
            force_sensor: v2(&self.r_force),
            force_bk: v2(&self.r_force_bk),
            env: v2(&self.soil.env),
            depth_err: self.r_depth_err.lane(i),
            bucket_des: self.phi.lane(i),
            normal_err: normal.lane(i),
            lag: lag.lane(i),
            in_soil: self.soil.in_soil.lane(i) > 0.0,
            failures: self.failures.lane(i) as u32,
            ..StepRecord::default()
        };
        r.ctrl.tau = r.tau;
        r.ctrl.q_cmd = v3(&self.r_q_cmd);
        r.ctrl.tip_cmd = r.tip_cmd;
        r.ctrl.accommodation = v2(&self.r_xf);
        match self.kind {
            ControllerKind::Compliance => {
                r.ctrl.fhat = v2(&self.fhat);
                r.ctrl.beta = v2(&self.r_beta);
            }
            ControllerKind::Adaptive => {
                r.ctrl.fhat = v2(&self.fhat);
                r.ctrl.gains = self.adapt.gains.map(|g| v2(&g));
            }
            _ => {}
        }
        r
    }

    /// The current step of the lanes `running` (a bit a lane) into lanes
    /// `first..first + W` of `views`: the values of [`Batch::record`] that
    /// the views of `which` show ([`crate::fleet::View`] bits), written straight
    /// from the lanes (a fleet writes them after every call, so a call of one
    /// step pays for them every step: the common case of every lane running
    /// is written without a test a lane).
    #[inline(always)]
    pub fn write_views(&self, first: usize, running: u32, views: &crate::fleet::Views, which: u32) {
        if running == (1u32 << W) - 1 {
            self.put_views::<true>(first, running, views, which);
        } else {
            self.put_views::<false>(first, running, views, which);
        }
    }

    /// [`Batch::write_views`]; `ALL`: every lane runs.
    #[inline(always)]
    fn put_views<const ALL: bool>(
        &self,
        first: usize,
        running: u32,
        views: &crate::fleet::Views,
        which: u32,
    ) {
        use crate::fleet::View;
        use std::sync::atomic::Ordering::Relaxed;
        let n = views.n;
        let put = |v: View, col: &crate::fleet::F64s, x: &[Lanes<W>]| {
            if which & v.bit() != 0 {
                for (k, x) in x.iter().enumerate() {
                    col.put_lanes::<W, ALL>(k * n + first, &x.0, running);
                }
            }
        };
        put(View::Q, &views.q, &self.x[..3]);
        put(View::Qd, &views.qd, &self.x[3..]);
        put(View::Tau, &views.tau, &self.cmd);
        put(View::Tip, &views.tip, &self.point.tip);
        put(View::TipDes, &views.tip_des, &self.r_tip_des);
        put(View::TipCmd, &views.tip_cmd, &self.r_tip_cmd);
        put(View::Force, &views.force, &self.r_force);
        put(View::ForceSensor, &views.force_sensor, &self.r_force);
        put(View::Setpoint, &views.setpoint, &self.soil.env);
        put(View::Accommodation, &views.accommodation, &self.r_xf);
        put(View::T, &views.t, &[self.k * self.dt]);
        put(View::DepthErr, &views.depth_err, &[self.r_depth_err]);
        // The integer columns over the group's window, checked once a
        // column (W long when every lane runs).
        let window = first..if ALL { first + W } else { (first + W).min(n) };
        let on = |v: View| which & v.bit() != 0;
        put_int_lanes::<_, ALL>(
            on(View::Step),
            &views.step,
            window.clone(),
            running,
            |d, j| d.store(self.k.0[j] as u64, Relaxed),
        );
        put_int_lanes::<_, ALL>(
            on(View::InSoil),
            &views.in_soil,
            window.clone(),
            running,
            |d, j| d.store(u8::from(self.soil.in_soil.0[j] > 0.0), Relaxed),
        );
        put_int_lanes::<_, ALL>(
            on(View::Failures),
            &views.failures,
            window,
            running,
            |d, j| d.store(self.failures.0[j] as u32, Relaxed),
        );
    }

    /// Records the first failure of each lane in `fail` (busy lanes only).
    #[inline(always)]
    fn fail(&mut self, fail: <Lanes<W> as Real>::Mask, e: impl Fn(usize) -> Error) {
        if fail.any() {
            self.record_failures(fail, e);
        }
    }

    /// The rare path of [`Batch::fail`], out of line: building the errors
    /// inline would convert every lane's time and step on every step.
    #[cold]
    #[inline(never)]
    fn record_failures(&mut self, fail: <Lanes<W> as Real>::Mask, e: impl Fn(usize) -> Error) {
        for i in 0..W {
            if fail.lane(i) && self.job[i].is_some() && self.err[i].is_none() {
                self.err[i] = Some(e(i));
                self.failed = true;
            }
        }
    }

    /// Advances every lane one control period, then observes the new step:
    /// [`Simulator::step`], lane by lane.
    #[inline(always)]
    pub fn step(&mut self) {
        let c = Lanes::<W>::splat;
        let cmd = self.cmd;
        let h = self.h;
        let t0 = self.k * self.dt;
        let step = self.k;
        for s in 0..self.substeps {
            let q_before = [self.x[0], self.x[1], self.x[2]];
            let elapsed = c(s as f64) * h;
            plant_substep(
                &self.arm,
                &self.soil,
                &HeldTorque(cmd),
                &self.point,
                t0 + elapsed,
                h,
                &mut self.x,
            );
            let x = self.x;
            let q = [x[0], x[1], x[2]];
            let qd = [x[3], x[4], x[5]];
            // Finite angles, and rates within the divergence bound (NaN fails too).
            let bound = |v: Lanes<W>| v.abs().le(c(DIVERGED_JOINT_RATE));
            let ok = q[0].is_finite()
                & q[1].is_finite()
                & q[2].is_finite()
                & bound(qd[0])
                & bound(qd[1])
                & bound(qd[2]);
            let t_fail = t0 + c((s + 1) as f64) * h;
            self.fail(!ok, |i| Error::Diverged {
                t: t_fail.lane(i),
                step: step.lane(i) as u64,
            });
            // ∫ τ·θ̇ dt with τ held: τ·Δθ (a dot product as nalgebra sums it).
            let d: [Lanes<W>; 3] = each(|k| q[k] - q_before[k]);
            self.acc.work += cmd[0] * d[0] + cmd[1] * d[1] + cmd[2] * d[2];
            // The new state's trig by angle sums, directly every TRIG_REFRESH.
            self.shifts += c(1.0);
            let abs = |q: &[Lanes<W>; 3]| [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
            let (pa, pb) = (abs(&q), abs(&q_before));
            let (shifted, shift_ok) = self.point.trig.shift(&each(|k| pa[k] - pb[k]));
            let keep = self.shifts.lt(c(f64::from(TRIG_REFRESH))) & shift_ok;
            let trig = rare(!keep.all(), shifted, |t| {
                Trig::select(keep, &t, &Trig::of(&q))
            });
            self.shifts = Real::select(keep, self.shifts, c(0.0));
            let tip = self.arm.tip(&trig);
            // Soil events after the substep (RatchetSoil::after_substep on
            // the homogeneous soil over flat ground).
            let soil = &mut self.soil;
            let below = tip[1].lt(soil.ground_y);
            let inside = soil.in_soil.gt(c(0.0));
            let enter = !inside & below;
            let leave = inside & !below;
            let depth = (soil.ground_y - tip[1]).max(c(0.0));
            let fail = inside
                & below
                & self.moving.gt(c(0.0))
                & fails(soil.env[0], tip[0], depth, self.s_slope, self.s_offset);
            let reset = enter | fail;
            soil.env = each(|a| Real::select(reset, tip[a], soil.env[a]));
            soil.in_soil = Real::select(enter, c(1.0), Real::select(leave, c(0.0), soil.in_soil));
            self.failures = Real::select(fail, self.failures + c(1.0), self.failures);
            // Entry picks up the carried mass at rest: a plastic impact.
            let zero = c(0.0);
            let heavier = enter & (soil.m[0].gt(zero) | soil.m[1].gt(zero));
            if heavier.any() {
                for i in 0..W {
                    if heavier.lane(i) {
                        let lane3 = |v: &[Lanes<W>; 3]| {
                            Vector3::new(v[0].lane(i), v[1].lane(i), v[2].lane(i))
                        };
                        let m = Vector2::new(soil.m[0].lane(i), soil.m[1].lane(i));
                        let qd_plus = mass_change_impact(
                            &self.arms[i],
                            &lane3(&q),
                            &lane3(&qd),
                            &Vector2::zeros(),
                            &m,
                        );
                        for k in 0..3 {
                            self.x[3 + k].set_lane(i, qd_plus[k]);
                        }
                    }
                }
            }
            let qd = [self.x[3], self.x[4], self.x[5]];
            self.point = PlantPoint::at_state(&self.arm, &self.soil, trig, &qd);
        }
        let saturated = self.saturated.gt(c(0.0));
        self.acc.sat = Real::select(saturated, self.acc.sat + self.dt, self.acc.sat);
        self.tau_prev = cmd;
        self.k += c(1.0);
        self.observe();
    }

    /// The desired motion, measured force and command at the current state,
    /// the record and the metrics ([`Simulator`]'s `observe`, lane by lane).
    #[inline(always)]
    fn observe(&mut self) {
        let c = Lanes::<W>::splat;
        let t = self.k * self.dt;
        let step = self.k;
        let x = self.x;
        let q = [x[0], x[1], x[2]];
        let qd = [x[3], x[4], x[5]];
        let (pos, vel) = trench_point(&self.start, self.end_x, self.duration, t);
        let l3 = self.arm.l[2];
        let (sp, cp) = (self.phi_sc[0], self.phi_sc[1]);
        let (sol, reach) =
            self.arm
                .ik_wrist(pos[0] - l3 * cp, pos[1] - l3 * sp, self.phi, self.elbow);
        let (qd_des, rates_ok) = sol.rates_lanes(vel[0], vel[1]);
        self.fail(!(reach & rates_ok), |i| Error::Unreachable {
            t: t.lane(i),
            step: step.lane(i) as u64,
            x: pos[0].lane(i),
            y: pos[1].lane(i),
        });
        let (force, force_bk, ok) = self.point.measured_force(&self.tau_prev);
        let finite = force[0].is_finite() & force[1].is_finite();
        self.fail(!(ok & finite), |i| Error::Diverged {
            t: t.lane(i),
            step: step.lane(i) as u64,
        });
        let trig = self.point.trig;
        // The accommodation x_f of the compliance controllers (Eqs. 11, 13;
        // the adaptive law), none for the PD.
        let xf = match self.kind {
            ControllerKind::Compliance => {
                let rate = filter_step(self.decay, self.rate_gain, &mut self.fhat, &force);
                each(|a| {
                    let (x_f, beta) = accommodation(
                        self.alpha[a],
                        self.beta0[a],
                        self.beta1[a],
                        self.beta2[a],
                        self.fhat[a],
                        rate[a],
                    );
                    self.r_beta[a] = beta;
                    x_f
                })
            }
            ControllerKind::Adaptive => {
                filter_step(self.decay, self.rate_gain, &mut self.fhat, &force);
                let tip = self.arm.tip(&Trig::of(&q));
                let dev = [pos[0] - tip[0], pos[1] - tip[1]];
                self.law.step(&mut self.adapt, &self.fhat, &dev)
            }
            _ => [c(0.0); 2],
        };
        // An accommodation from outside (none for `external`).
        let xf = if self.has_offset {
            with_offset(xf, &self.offset)
        } else {
            xf
        };
        let (tau, q_cmd, tip_cmd) = if self.kind == ControllerKind::External {
            // The held torque; θ_c is the desired angles (as recorded by
            // the scalar loop), the command point the desired one.
            (self.ext, sol.lane_angles(), pos)
        } else {
            let (q_cmd, e, tip_cmd) = self.command(&sol, &pos, &xf, &q, &trig, t, step);
            (
                pd_torque(&self.kp, &self.kd, &e, &qd_des, &qd),
                q_cmd,
                tip_cmd,
            )
        };
        let (tau, hit) = saturate(&self.limit, &tau);
        self.saturated = Real::select(hit, c(1.0), c(0.0));
        let finite = tau[0].is_finite() & tau[1].is_finite() & tau[2].is_finite();
        self.fail(!finite, |i| Error::Diverged {
            t: t.lane(i),
            step: step.lane(i) as u64,
        });
        let tip = self.point.tip;
        let depth_err = tip[1] - pos[1];
        let errors = self.path_errors(&pos);
        filter_step(self.m_decay, self.m_rate_gain, &mut self.m_fhat, &force);
        let in_path = t.le(self.path_end);
        self.acc
            .observe(t, in_path, &pos, &tip, errors, &self.m_fhat, &force, &xf);
        self.cmd = tau;
        self.r_tip_des = pos;
        self.r_tip_cmd = tip_cmd;
        self.r_q_cmd = q_cmd;
        self.r_force = force;
        self.r_force_bk = force_bk;
        self.r_xf = xf;
        self.r_depth_err = depth_err;
    }

    /// The PD's command at the desired IK `sol` (point `pos`) with the
    /// accommodation `xf`: θ_c, the angle errors and the command point
    /// (Eq. 12; the PD without an offset tracks `sol` itself).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn command(
        &mut self,
        sol: &crate::arm::IkSolution<Lanes<W>>,
        pos: &[Lanes<W>; 2],
        xf: &[Lanes<W>; 2],
        q: &[Lanes<W>; 3],
        trig: &Trig<Lanes<W>>,
        t: Lanes<W>,
        step: Lanes<W>,
    ) -> ([Lanes<W>; 3], [Lanes<W>; 3], [Lanes<W>; 2]) {
        if self.kind == ControllerKind::Pd && !self.has_offset {
            let (q_cmd, e) = command_errors(sol, q, trig);
            return (q_cmd, e, *pos);
        }
        // Position accommodation (Eq. 12): the PD tracks x_c = x_d − x_f.
        let tip_cmd = [pos[0] - xf[0], pos[1] - xf[1]];
        let (wx, wy) = sol.wrist();
        let (sol_c, reach_c) = self
            .arm
            .ik_wrist(wx - xf[0], wy - xf[1], self.phi, self.elbow);
        self.fail(!reach_c, |i| Error::Unreachable {
            t: t.lane(i),
            step: step.lane(i) as u64,
            x: tip_cmd[0].lane(i),
            y: tip_cmd[1].lane(i),
        });
        let (q_cmd, e) = command_errors(&sol_c, q, trig);
        (q_cmd, e, tip_cmd)
    }
}

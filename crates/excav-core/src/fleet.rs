//! A fleet: n digs held between calls and stepped from outside (a policy
//! in the loop), on the lockstep batch engine ([`crate::batch`]) and every
//! core.
//!
//! Lanes are grouped W at a time (W the batch width); a group's digs that
//! the lane kernel covers run in its [`Batch`], the others one at a time on
//! the scalar path, and each lane keeps a [`Simulator`] of its own: the
//! scalar path steps it, the lanes load from it and unload into it when the
//! lane ends or its state is asked for. So lane i of a fleet is the scalar
//! simulator of the same dig, given the same inputs, to the bit.
//!
//! After every call the lanes' current step is in [`Views`]: one column
//! per quantity and component, lane-major within a column (the `(n, 3)`
//! view of `q` is `q[k * n + i]`), as atomics so the worker threads write
//! their lanes in place; a reader (numpy, through the Python glue) sees
//! them between calls. A fleet keeps current the views asked for
//! ([`Fleet::keep_views`]; all, unless told otherwise): a caller stepping one
//! period a call pays for the views it reads only.

use crate::batch::{Batch, lane_kernel_covers};
use crate::control::ControllerKind;
use crate::error::{Error, Result};
use crate::lanes::{Isa, LaneKernel, dispatch};
use crate::sim::{Metrics, Simulator, StepRecord};
use nalgebra::{Vector2, Vector3};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// Where a lane stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Status {
    /// Stepping.
    Running = 0,
    /// Every control period integrated.
    Done = 1,
    /// Ended by a failure ([`Fleet::failure`]).
    Failed = 2,
}

/// A column of f64 values (stored as their bits).
pub struct F64s(Box<[AtomicU64]>);

impl F64s {
    fn new(n: usize) -> Self {
        F64s((0..n).map(|_| AtomicU64::new(0)).collect())
    }
    /// Sets values `at..at + W` to `v` (a batch's lanes) where `running`
    /// has lane j's bit; `ALL`: every lane runs (and all W exist). Lanes
    /// past the end of the column are idle.
    #[inline(always)]
    pub(crate) fn put_lanes<const W: usize, const ALL: bool>(
        &self,
        at: usize,
        v: &[f64; W],
        running: u32,
    ) {
        if ALL {
            let dst: &[AtomicU64; W] = self.0[at..at + W].try_into().expect("W lanes");
            for j in 0..W {
                dst[j].store(v[j].to_bits(), Ordering::Relaxed);
            }
        } else {
            let dst = &self.0[at..(at + W).min(self.0.len())];
            for (j, d) in dst.iter().enumerate() {
                if running & (1 << j) != 0 {
                    d.store(v[j].to_bits(), Ordering::Relaxed);
                }
            }
        }
    }
    /// Values `at..at + W` of the column of `n` values that holds value
    /// `at` (0 past the column's end: a last group's idle lanes).
    #[inline]
    fn lanes<const W: usize>(&self, at: usize, n: usize) -> [f64; W] {
        let end = (at / n + 1) * n;
        std::array::from_fn(|j| if at + j < end { self.get(at + j) } else { 0.0 })
    }

    /// Sets value `i`.
    #[inline]
    pub fn set(&self, i: usize, v: f64) {
        self.0[i].store(v.to_bits(), Ordering::Relaxed);
    }
    /// Value `i`.
    pub fn get(&self, i: usize) -> f64 {
        f64::from_bits(self.0[i].load(Ordering::Relaxed))
    }
    /// The address of value 0 (the values are contiguous f64s).
    pub fn as_ptr(&self) -> *const f64 {
        self.0.as_ptr().cast()
    }
}

/// A column of [`Views`] that a fleet can keep current after every call or
/// not ([`Fleet::keep_views`]); the status is always current.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum View {
    /// [`Views::t`].
    T,
    /// [`Views::step`].
    Step,
    /// [`Views::q`].
    Q,
    /// [`Views::qd`].
    Qd,
    /// [`Views::tau`].
    Tau,
    /// [`Views::tip`].
    Tip,
    /// [`Views::tip_des`].
    TipDes,
    /// [`Views::tip_cmd`].
    TipCmd,
    /// [`Views::force`].
    Force,
    /// [`Views::force_sensor`].
    ForceSensor,
    /// [`Views::setpoint`].
    Setpoint,
    /// [`Views::accommodation`].
    Accommodation,
    /// [`Views::depth_err`].
    DepthErr,
    /// [`Views::in_soil`].
    InSoil,
    /// [`Views::failures`].
    Failures,
}

impl View {
    /// Every view.
    pub const ALL: [View; 15] = [
        View::T,
        View::Step,
        View::Q,
        View::Qd,
        View::Tau,
        View::Tip,
        View::TipDes,
        View::TipCmd,
        View::Force,
        View::ForceSensor,
        View::Setpoint,
        View::Accommodation,
        View::DepthErr,
        View::InSoil,
        View::Failures,
    ];

    /// Its bit in a set of views.
    pub(crate) const fn bit(self) -> u32 {
        1 << self as u8
    }

    /// The set of `views`, a bit each.
    fn bits(views: &[View]) -> u32 {
        views.iter().fold(0, |m, v| m | v.bit())
    }
}

/// The lanes' current step: every column is lane-major (value `k * n + i`
/// is component k of lane i).
pub struct Views {
    /// Lanes.
    pub n: usize,
    /// The views kept current after every call ([`View::bit`]s).
    kept: AtomicU32,
    /// Time, s (n).
    pub t: F64s,
    /// Control steps taken (n).
    pub step: Box<[AtomicU64]>,
    /// Joint angles, rad (3n).
    pub q: F64s,
    /// Joint rates, rad/s (3n).
    pub qd: F64s,
    /// Torque held over the coming period, N·m (3n).
    pub tau: F64s,
    /// Tip, m (2n).
    pub tip: F64s,
    /// Desired tip, m (2n).
    pub tip_des: F64s,
    /// Commanded tip, m (2n).
    pub tip_cmd: F64s,
    /// Measured force F_c, N (2n).
    pub force: F64s,
    /// The sensor's reading of it, N (2n).
    pub force_sensor: F64s,
    /// Soil set point, m (2n).
    pub setpoint: F64s,
    /// Accommodation (x_f, y_f), m (2n).
    pub accommodation: F64s,
    /// Depth error, m (n).
    pub depth_err: F64s,
    /// Whether the tip is in soil (n; 0 or 1).
    pub in_soil: Box<[AtomicU8]>,
    /// Soil failures so far (n).
    pub failures: Box<[AtomicU32]>,
    /// [`Status`] (n).
    pub status: Box<[AtomicU8]>,
}

impl Views {
    fn new(n: usize) -> Self {
        let bytes = || (0..n).map(|_| AtomicU8::new(0)).collect();
        Views {
            n,
            kept: AtomicU32::new(View::bits(&View::ALL)),
            t: F64s::new(n),
            step: (0..n).map(|_| AtomicU64::new(0)).collect(),
            q: F64s::new(3 * n),
            qd: F64s::new(3 * n),
            tau: F64s::new(3 * n),
            tip: F64s::new(2 * n),
            tip_des: F64s::new(2 * n),
            tip_cmd: F64s::new(2 * n),
            force: F64s::new(2 * n),
            force_sensor: F64s::new(2 * n),
            setpoint: F64s::new(2 * n),
            accommodation: F64s::new(2 * n),
            depth_err: F64s::new(n),
            in_soil: bytes(),
            failures: (0..n).map(|_| AtomicU32::new(0)).collect(),
            status: bytes(),
        }
    }

    /// Lane `i`'s step from its record (a lane in a batch writes its own,
    /// the same values: [`Batch::write_views`]).
    fn write(&self, i: usize, r: &StepRecord) {
        self.write_some(i, r, u32::MAX);
    }

    /// The views of `which` ([`View::bit`]s) of lane `i` from its record.
    fn write_some(&self, i: usize, r: &StepRecord, which: u32) {
        let n = self.n;
        let has = |v: View| which & v.bit() != 0;
        let v2 = |v: View, c: &F64s, x: &Vector2<f64>| {
            if has(v) {
                (0..2).for_each(|k| c.set(k * n + i, x[k]));
            }
        };
        let v3 = |v: View, c: &F64s, x: &Vector3<f64>| {
            if has(v) {
                (0..3).for_each(|k| c.set(k * n + i, x[k]));
            }
        };
        if has(View::T) {
            self.t.set(i, r.t);
        }
        if has(View::Step) {
            self.step[i].store(r.step, Ordering::Relaxed);
        }
        v3(View::Q, &self.q, &r.q);
        v3(View::Qd, &self.qd, &r.qd);
        v3(View::Tau, &self.tau, &r.tau);
        v2(View::Tip, &self.tip, &r.tip);
        v2(View::TipDes, &self.tip_des, &r.tip_des);
        v2(View::TipCmd, &self.tip_cmd, &r.tip_cmd);
        v2(View::Force, &self.force, &r.force);
        v2(View::ForceSensor, &self.force_sensor, &r.force_sensor);
        v2(View::Setpoint, &self.setpoint, &r.env);
        v2(
            View::Accommodation,
            &self.accommodation,
            &r.ctrl.accommodation,
        );
        if has(View::DepthErr) {
            self.depth_err.set(i, r.depth_err);
        }
        if has(View::InSoil) {
            self.in_soil[i].store(u8::from(r.in_soil), Ordering::Relaxed);
        }
        if has(View::Failures) {
            self.failures[i].store(r.failures, Ordering::Relaxed);
        }
    }

    /// The address of view `v`'s first value (its values are contiguous,
    /// lane-major; f64, u64 for the step, u8 for in-soil, u32 for failures).
    pub fn address(&self, v: View) -> usize {
        match v {
            View::T => self.t.as_ptr() as usize,
            View::Step => self.step.as_ptr() as usize,
            View::Q => self.q.as_ptr() as usize,
            View::Qd => self.qd.as_ptr() as usize,
            View::Tau => self.tau.as_ptr() as usize,
            View::Tip => self.tip.as_ptr() as usize,
            View::TipDes => self.tip_des.as_ptr() as usize,
            View::TipCmd => self.tip_cmd.as_ptr() as usize,
            View::Force => self.force.as_ptr() as usize,
            View::ForceSensor => self.force_sensor.as_ptr() as usize,
            View::Setpoint => self.setpoint.as_ptr() as usize,
            View::Accommodation => self.accommodation.as_ptr() as usize,
            View::DepthErr => self.depth_err.as_ptr() as usize,
            View::InSoil => self.in_soil.as_ptr() as usize,
            View::Failures => self.failures.as_ptr() as usize,
        }
    }

    /// The address of the status column's first value (u8, n).
    pub fn status_address(&self) -> usize {
        self.status.as_ptr() as usize
    }

    /// The views kept current after every call, as [`View::bit`]s.
    #[inline]
    pub(crate) fn kept(&self) -> u32 {
        self.kept.load(Ordering::Relaxed)
    }

    /// Whether `v` is kept current after every call.
    pub fn is_kept(&self, v: View) -> bool {
        self.kept() & v.bit() != 0
    }

    fn set_status(&self, i: usize, s: Status) {
        self.status[i].store(s as u8, Ordering::Relaxed);
    }

    /// Lane `i`'s status.
    pub fn status(&self, i: usize) -> Status {
        match self.status[i].load(Ordering::Relaxed) {
            0 => Status::Running,
            1 => Status::Done,
            _ => Status::Failed,
        }
    }
}

/// What a call gives every lane, lane-major as [`Views`] (None: unchanged).
#[derive(Clone, Copy, Default)]
pub struct Inputs<'a> {
    /// `external` torques, N·m (3n).
    pub tau: Option<&'a [f64]>,
    /// Accommodations from outside, m (2n).
    pub accommodation: Option<&'a [f64]>,
}

/// Which inputs a call gives ([`Fleet::step_given`]): their values are in
/// [`Fleet::inputs`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Given {
    /// `external` torques.
    pub tau: bool,
    /// Accommodations from outside.
    pub accommodation: bool,
}

/// The columns a call's inputs are written in, lane-major as [`Views`]
/// ([`Fleet::step_given`] reads those it is told are given).
pub struct InputColumns {
    /// `external` torques, N·m (3n).
    pub tau: F64s,
    /// Accommodations from outside, m (2n).
    pub accommodation: F64s,
}

/// A call's inputs as the threads read them.
#[derive(Clone, Copy)]
struct Read<'a> {
    tau: Option<&'a F64s>,
    accommodation: Option<&'a F64s>,
}

/// How a lane is stepped now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// In its group's batch (its simulator is stale).
    Lane,
    /// Its simulator, on the scalar path.
    Scalar,
    /// Ended: its simulator holds the end.
    Parked,
}

/// One lane of a group.
struct Slot {
    /// The fleet's index of the lane.
    lane: usize,
    /// Boxed: the slots stay small and hot, the simulators cold.
    sim: Box<Simulator>,
    failure: Option<Error>,
    mode: Mode,
}

/// A batch of one of the widths.
enum AnyBatch {
    W2(Box<Batch<2>>),
    W4(Box<Batch<4>>),
    W8(Box<Batch<8>>),
    W16(Box<Batch<16>>),
}

/// `$body` with `$b` the batch of `$any`, whatever its width.
macro_rules! with_batch {
    ($any:expr, $b:ident => $body:expr) => {
        match $any {
            AnyBatch::W2($b) => $body,
            AnyBatch::W4($b) => $body,
            AnyBatch::W8($b) => $body,
            AnyBatch::W16($b) => $body,
        }
    };
}

/// W lanes: a batch for those the lane kernel covers, and each lane's own
/// simulator.
struct Group {
    batch: Option<AnyBatch>,
    /// The batch's controller and plant substeps.
    kind: ControllerKind,
    substeps: u32,
    slots: Vec<Slot>,
    /// The slots in [`Mode::Lane`], a bit each (a call reads these two, not
    /// the slots, while no lane changes mode).
    lanes: u32,
    /// Whether a slot is in [`Mode::Scalar`].
    scalars: bool,
    /// The fleet's index of slot 0 (slot j is lane `first + j`).
    first: usize,
}

/// `k` control periods of a group's batch, compiled for the dispatch's
/// instruction set; lanes that end are parked in their slots.
struct StepLanes<'a, const V: usize> {
    batch: &'a mut Batch<V>,
    slots: &'a mut [Slot],
    k: u64,
    views: &'a Views,
}

impl<const V: usize> LaneKernel for StepLanes<'_, V> {
    /// Whether a lane ended.
    type Output = bool;
    #[inline(always)]
    fn run<const W: usize>(self) -> bool {
        let b = self.batch;
        let mut ended = false;
        for _ in 0..self.k {
            b.step();
            if !b.any_ended() {
                continue;
            }
            ended = true;
            for (i, s) in self.slots.iter_mut().enumerate() {
                if s.mode == Mode::Lane && b.has_ended(i) {
                    b.unload(i, &mut s.sim);
                    match b.take_error(i) {
                        Some(e) => {
                            // Its views keep the end of the last call it completed
                            // (as on the scalar path: every number there is real);
                            // those not kept show it at the failure, as its state does.
                            self.views
                                .write_some(s.lane, s.sim.record(), !self.views.kept());
                            s.failure = Some(e);
                            self.views.set_status(s.lane, Status::Failed);
                        }
                        None => {
                            self.views.write(s.lane, &b.record(i));
                            self.views.set_status(s.lane, Status::Done);
                        }
                    }
                    s.mode = Mode::Parked;
                    b.idle(i);
                }
            }
            if self.slots.iter().all(|s| s.mode != Mode::Lane) {
                break;
            }
        }
        ended
    }
}

impl Group {
    /// [`Group::lanes`] and [`Group::scalars`] from the slots' modes.
    fn remask(&mut self) {
        self.lanes = self
            .slots
            .iter()
            .enumerate()
            .fold(0, |m, (j, s)| m | u32::from(s.mode == Mode::Lane) << j);
        self.scalars = self.slots.iter().any(|s| s.mode == Mode::Scalar);
    }

    /// Whether `sim` runs in this group's batch.
    fn fits(&self, sim: &Simulator) -> bool {
        self.batch.is_some()
            && lane_kernel_covers(sim)
            && sim.ctrl.kind() == self.kind
            && sim.cfg.substeps == self.substeps
    }

    /// Puts slot `j` where its simulator runs (its batch lane, the scalar
    /// path, or parked if it has ended) and shows it in `views`.
    fn place(&mut self, j: usize, views: &Views) {
        let fits = self.fits(&self.slots[j].sim);
        let s = &mut self.slots[j];
        let ended = s.failure.is_some() || s.sim.is_finished();
        s.mode = if ended {
            Mode::Parked
        } else if fits {
            Mode::Lane
        } else {
            Mode::Scalar
        };
        if let Some(b) = &mut self.batch {
            with_batch!(b, b => if s.mode == Mode::Lane {
                b.load(j, s.lane, &s.sim);
            } else {
                b.idle(j);
            });
        }
        views.write(s.lane, s.sim.record());
        views.set_status(
            s.lane,
            match (&s.failure, ended) {
                (Some(_), _) => Status::Failed,
                (None, true) => Status::Done,
                (None, false) => Status::Running,
            },
        );
        self.remask();
    }

    /// Slot `j`'s simulator as it stands now (unloaded from the batch if it
    /// runs there) and its failure.
    fn current(&self, j: usize) -> (Simulator, Option<Error>) {
        let s = &self.slots[j];
        let mut sim = (*s.sim).clone();
        if s.mode == Mode::Lane
            && let Some(b) = &self.batch
        {
            with_batch!(b, b => b.unload(j, &mut sim));
        }
        (sim, s.failure.clone())
    }

    /// Slot `j`'s metrics so far.
    fn metrics(&self, j: usize) -> Metrics {
        let s = &self.slots[j];
        match (&self.batch, s.mode) {
            (Some(b), Mode::Lane) => with_batch!(b, b => b.metrics(j)),
            _ => s.sim.metrics(),
        }
    }

    /// Gives the running lanes this call's inputs.
    fn apply(&mut self, inputs: Read<'_>, n: usize) {
        if inputs.tau.is_none() && inputs.accommodation.is_none() {
            return;
        }
        let (first, lanes) = (self.first, self.lanes);
        if let Some(b) = &mut self.batch
            && lanes != 0
        {
            with_batch!(b, b => {
                if let Some(t) = inputs.tau {
                    b.set_torques(lanes, &std::array::from_fn(|k| t.lanes(k * n + first, n)));
                }
                if let Some(a) = inputs.accommodation {
                    b.set_offsets(lanes, &std::array::from_fn(|k| a.lanes(k * n + first, n)));
                }
            });
        }
        if self.scalars {
            for s in self.slots.iter_mut().filter(|s| s.mode == Mode::Scalar) {
                let i = s.lane;
                if let Some(t) = inputs.tau {
                    s.sim.set_external_torque(Vector3::new(
                        t.get(i),
                        t.get(n + i),
                        t.get(2 * n + i),
                    ));
                }
                if let Some(a) = inputs.accommodation {
                    s.sim
                        .set_accommodation_offset(Vector2::new(a.get(i), a.get(n + i)));
                }
            }
        }
    }

    /// `k` control periods of every running lane (fewer for a lane that
    /// ends), then the views of the lanes still running.
    fn step(&mut self, isa: Isa, k: u64, inputs: Read<'_>, views: &Views) {
        if self.lanes == 0 && !self.scalars {
            return;
        }
        self.apply(inputs, views.n);
        if let Some(b) = &mut self.batch
            && self.lanes != 0
        {
            // The kernel is a function of its own (inlined into a loop over
            // the groups it ran 10-30 % slower).
            let slots = &mut self.slots[..];
            if with_batch!(b, b => run_lanes(isa, b, slots, k, views)) {
                self.remask();
            }
        }
        if self.scalars {
            self.step_scalars(k, views);
            self.remask();
        }
        // Tested here, not in the call: a bare `step()` loop keeps no view
        // and so skips the call (its entry saves registers for the writes).
        let kept = views.kept();
        if kept != 0 {
            self.refresh_views(views, kept);
        }
    }

    /// `k` control periods of the lanes on the scalar path.
    fn step_scalars(&mut self, k: u64, views: &Views) {
        for s in &mut self.slots {
            if s.mode != Mode::Scalar {
                continue;
            }
            for _ in 0..k {
                if s.sim.is_finished() {
                    break;
                }
                if let Err(e) = s.sim.step() {
                    s.failure = Some(e);
                    break;
                }
            }
            if s.failure.is_some() {
                views.set_status(s.lane, Status::Failed);
                s.mode = Mode::Parked;
            } else {
                views.write(s.lane, s.sim.record());
                if s.sim.is_finished() {
                    views.set_status(s.lane, Status::Done);
                    s.mode = Mode::Parked;
                }
            }
        }
    }

    /// Writes the views of `which` ([`View::bit`]s) of the lanes running in
    /// the batch.
    fn refresh_views(&self, views: &Views, which: u32) {
        if let Some(b) = &self.batch
            && self.lanes != 0
        {
            with_batch!(b, b => b.write_views(self.first, self.lanes, views, which));
        }
    }
}

/// [`StepLanes`] of a batch of width `V`, dispatched for `isa`: whether a
/// lane ended.
fn run_lanes<const V: usize>(
    isa: Isa,
    batch: &mut Batch<V>,
    slots: &mut [Slot],
    k: u64,
    views: &Views,
) -> bool {
    dispatch::<V, _>(
        isa,
        StepLanes {
            batch,
            slots,
            k,
            views,
        },
    )
}

/// A call the workers share: which one (a generation) and its inputs.
#[derive(Clone, Copy, Default)]
struct Call {
    generation: u64,
    k: u64,
    /// Whether `tau` / `accommodation` are given (their values are in
    /// [`Shared::inputs`]).
    tau: bool,
    accommodation: bool,
    shutdown: bool,
    /// Workers asleep on [`Shared::wake`] (a call wakes them only if any:
    /// a wake is a system call).
    sleepers: usize,
}

/// What the fleet's threads share.
struct Shared {
    isa: Isa,
    /// The groups, in blocks of [`Shared::block`] neighbours (the last may
    /// be short): a thread claims, locks and steps a block at a time.
    blocks: Vec<Mutex<Vec<Group>>>,
    /// Groups a block.
    block: usize,
    views: Views,
    /// The call's inputs.
    inputs: InputColumns,
    call: Mutex<Call>,
    wake: Condvar,
    /// The call's generation, readable without the lock (workers spin on it).
    generation: AtomicU64,
    /// Thread t's share of the blocks is `shares[t]..shares[t + 1]` (the
    /// same every call, so a lane's memory stays in one core's cache).
    shares: Vec<usize>,
    /// The next block of each share to claim: the generation in the high
    /// 32 bits, the block in the low. A thread takes its own share first,
    /// then what is left of the others'.
    next: Vec<AtomicU64>,
    /// Blocks of the current call not yet stepped.
    left: AtomicUsize,
    /// Whether a group's step panicked (a bug; the fleet is then unusable).
    panicked: AtomicBool,
}

/// The fewest groups a thread of a fleet steps (32 lanes at AVX2).
const MIN_SHARE: usize = 8;

/// How long an idle worker spins for the next call before it sleeps: a
/// policy stepping one control period a call comes back well within it.
const SPIN: std::time::Duration = std::time::Duration::from_micros(200);

impl Shared {
    fn lock(&self, b: usize) -> MutexGuard<'_, Vec<Group>> {
        // A panic inside a group's step is reported by the step; the lock's
        // data is whole (a lane is changed only between its steps).
        self.blocks[b].lock().unwrap_or_else(|p| p.into_inner())
    }

    /// `f` of group `g`, its block locked.
    fn group<R>(&self, g: usize, f: impl FnOnce(&mut Group) -> R) -> R {
        f(&mut self.lock(g / self.block)[g % self.block])
    }

    /// Every group in turn.
    fn each_group(&self, mut f: impl FnMut(&mut Group)) {
        for b in 0..self.blocks.len() {
            self.lock(b).iter_mut().for_each(&mut f);
        }
    }

    /// Steps the blocks of call `c` this thread claims, one at a time (a
    /// block is neighbours: the lanes' columns are shared, and threads
    /// writing interleaved groups would fight over the same cache lines).
    fn work(&self, c: &Call, me: usize) {
        let inputs = Read {
            tau: c.tau.then_some(&self.inputs.tau),
            accommodation: c.accommodation.then_some(&self.inputs.accommodation),
        };
        let tag = c.generation << 32;
        let shares = self.next.len();
        for t in (0..shares).map(|d| (me + d) % shares) {
            let (next, end_of_share) = (&self.next[t], self.shares[t + 1] as u64);
            loop {
                let v = next.load(Ordering::Acquire);
                if v & !0xffff_ffff != tag || (v & 0xffff_ffff) >= end_of_share {
                    break;
                }
                if next
                    .compare_exchange(v, v + 1, Ordering::AcqRel, Ordering::Relaxed)
                    .is_err()
                {
                    continue;
                }
                // A panic must not leave the call waiting for this block: it
                // is reported by the caller, after every block is counted.
                let stepped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    for g in self.lock((v & 0xffff_ffff) as usize).iter_mut() {
                        g.step(self.isa, c.k, inputs, &self.views);
                    }
                }));
                if stepped.is_err() {
                    self.panicked.store(true, Ordering::Release);
                }
                self.left.fetch_sub(1, Ordering::AcqRel);
            }
        }
    }

    /// A worker thread: waits for a call, steps what it claims, again.
    fn worker(&self, me: usize) {
        let mut seen = 0;
        loop {
            let start = std::time::Instant::now();
            while self.generation.load(Ordering::Acquire) == seen && start.elapsed() < SPIN {
                std::hint::spin_loop();
            }
            let c = {
                let mut call = self.call.lock().unwrap_or_else(|p| p.into_inner());
                while call.generation == seen && !call.shutdown {
                    call.sleepers += 1;
                    call = self.wake.wait(call).unwrap_or_else(|p| p.into_inner());
                    call.sleepers -= 1;
                }
                *call
            };
            if c.shutdown {
                return;
            }
            seen = c.generation;
            self.work(&c, me);
        }
    }
}

/// n digs held between calls, stepped in lockstep batches on `threads`
/// threads (the caller's and `threads - 1` workers).
pub struct Fleet {
    shared: Arc<Shared>,
    workers: Vec<std::thread::JoinHandle<()>>,
    /// Each lane's (group, slot).
    place: Vec<(usize, usize)>,
    width: usize,
}

impl Fleet {
    /// The fleet of the built simulators `sims` (lane i is `sims[i]`, at
    /// any step), `width` lanes a batch (1: the scalar path for all)
    /// compiled for `isa`, on `threads` threads.
    pub fn new(sims: Vec<Simulator>, width: usize, isa: Isa, threads: usize) -> Result<Fleet> {
        let n = sims.len();
        if n == 0 {
            return Err(Error::invalid("n", 0, "an integer >= 1"));
        }
        let width = if [2, 4, 8, 16].contains(&width) {
            width
        } else {
            1
        };
        let views = Views::new(n);
        let mut groups = Vec::new();
        let mut place = Vec::with_capacity(n);
        let mut sims = sims.into_iter().enumerate().peekable();
        // Scalar-only fleets still group lanes, for the threads to share.
        let per_group = if width > 1 { width } else { 8 };
        while sims.peek().is_some() {
            let slots: Vec<Slot> = sims
                .by_ref()
                .take(per_group)
                .map(|(lane, sim)| Slot {
                    lane,
                    sim: Box::new(sim),
                    failure: None,
                    mode: Mode::Parked,
                })
                .collect();
            let slots_first = slots[0].lane;
            let first = slots
                .iter()
                .find(|s| width > 1 && lane_kernel_covers(&s.sim))
                .map(|s| (s.sim.ctrl.kind(), s.sim.cfg.substeps));
            let (kind, substeps) = first.unwrap_or((ControllerKind::Pd, 1));
            let batch = first.map(|_| match width {
                2 => AnyBatch::W2(Box::new(Batch::new(kind, substeps))),
                4 => AnyBatch::W4(Box::new(Batch::new(kind, substeps))),
                8 => AnyBatch::W8(Box::new(Batch::new(kind, substeps))),
                _ => AnyBatch::W16(Box::new(Batch::new(kind, substeps))),
            });
            let mut g = Group {
                batch,
                kind,
                substeps,
                slots,
                lanes: 0,
                scalars: false,
                first: slots_first,
            };
            for j in 0..g.slots.len() {
                place.push((groups.len(), j));
                g.place(j, &views);
            }
            groups.push(g);
        }
        // A thread steps at least MIN_SHARE groups: a worker woken for less
        // costs more than it saves.
        let threads = threads.clamp(1, groups.len().div_ceil(MIN_SHARE).max(1));
        // Eight blocks a share: neighbours together, and some to steal.
        let block = groups.len().div_ceil(8 * threads).max(1);
        let mut blocks = Vec::new();
        let mut groups = groups.into_iter().peekable();
        while groups.peek().is_some() {
            blocks.push(Mutex::new(groups.by_ref().take(block).collect()));
        }
        let blocks_len = blocks.len();
        let shared = Arc::new(Shared {
            isa,
            blocks,
            block,
            views,
            inputs: InputColumns {
                tau: F64s::new(3 * n),
                accommodation: F64s::new(2 * n),
            },
            call: Mutex::new(Call::default()),
            wake: Condvar::new(),
            generation: AtomicU64::new(0),
            shares: (0..=threads).map(|t| t * blocks_len / threads).collect(),
            next: (0..threads).map(|_| AtomicU64::new(0)).collect(),
            left: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
        });
        let workers = (1..threads)
            .map(|t| {
                let s = Arc::clone(&shared);
                std::thread::Builder::new()
                    .name("excav-fleet".into())
                    .spawn(move || s.worker(t))
                    .map_err(|e| Error::Io {
                        path: "threads".into(),
                        message: format!("cannot start a fleet thread: {e}"),
                    })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Fleet {
            shared,
            workers,
            place,
            width,
        })
    }

    /// Lanes.
    pub fn len(&self) -> usize {
        self.place.len()
    }

    /// Always false: a fleet has a lane at least.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Digs a batch steps in lockstep (1: the scalar path).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Threads stepping the fleet (the caller's included).
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// How many lanes run in a batch now (the others on the scalar path or ended).
    pub fn batched(&self) -> usize {
        let mut lanes = 0;
        self.shared
            .each_group(|g| lanes += g.lanes.count_ones() as usize);
        lanes
    }

    /// Keeps `views` current after every call, besides those kept already
    /// (a view kept anew is written now from every lane's current step).
    /// A new fleet keeps every view.
    pub fn keep_views(&self, views: &[View]) {
        let s = &*self.shared;
        let add = View::bits(views);
        let before = s.views.kept.fetch_or(add, Ordering::Relaxed);
        if before | add != before {
            s.each_group(|g| g.refresh_views(&s.views, add & !before));
        }
    }

    /// Stops keeping `views` current after every call (a lane on the scalar
    /// path, or ended, has every view current still); [`Fleet::keep_views`]
    /// brings one back.
    pub fn drop_views(&self, views: &[View]) {
        let drop = View::bits(views);
        self.shared.views.kept.fetch_and(!drop, Ordering::Relaxed);
    }

    /// Keeps only the status current after a call: a caller that reads few
    /// views pays for those only ([`Fleet::keep_views`] brings one back). A
    /// lane on the scalar path, or ended, has every view current still.
    pub fn keep_no_views(&self) {
        self.drop_views(&View::ALL);
    }

    /// The lanes' current step.
    pub fn views(&self) -> &Views {
        &self.shared.views
    }

    /// A handle that keeps the views alive (for arrays over them).
    pub fn views_owner(&self) -> Arc<dyn std::any::Any + Send + Sync> {
        self.shared.clone()
    }

    /// `k` control periods of every running lane (a lane that ends stops
    /// there), with `inputs` given to every running lane first; `stop`
    /// is polled between chunks of the work (each well under a second).
    /// Returns false if `stop` cut it short; an error for inputs of the
    /// wrong length, or if a thread panicked (a bug: the lanes are then not
    /// to be trusted).
    pub fn step(&self, k: u64, inputs: &Inputs<'_>, stop: impl FnMut() -> bool) -> Result<bool> {
        let n = self.len();
        let columns = self.inputs();
        for (name, given, column, len) in [
            ("tau", inputs.tau, &columns.tau, 3 * n),
            (
                "accommodation",
                inputs.accommodation,
                &columns.accommodation,
                2 * n,
            ),
        ] {
            if let Some(v) = given {
                if v.len() != len {
                    return Err(Error::invalid(
                        name,
                        v.len(),
                        &format!("{len} values (lane-major)"),
                    ));
                }
                v.iter().enumerate().for_each(|(i, &v)| column.set(i, v));
            }
        }
        let given = Given {
            tau: inputs.tau.is_some(),
            accommodation: inputs.accommodation.is_some(),
        };
        self.step_given(k, given, stop)
    }

    /// The columns a call's inputs are written in, for
    /// [`Fleet::step_given`] (a caller with its own input arrays writes
    /// them there in one pass, instead of [`Fleet::step`]'s copy).
    pub fn inputs(&self) -> &InputColumns {
        &self.shared.inputs
    }

    /// [`Fleet::step`] with the inputs `given` already written in
    /// [`Fleet::inputs`].
    pub fn step_given(&self, k: u64, given: Given, mut stop: impl FnMut() -> bool) -> Result<bool> {
        let s = &*self.shared;
        let n = self.len();
        // Chunks of about a million dig-steps (~0.1 s on one core).
        let chunk = ((1u64 << 20) / n as u64).max(1);
        let mut left = k;
        let mut first = true;
        while left > 0 {
            let c = left.min(chunk);
            self.call(c, first && given.tau, first && given.accommodation);
            first = false;
            left -= c;
            if s.panicked.load(Ordering::Acquire) {
                return Err(Error::invalid(
                    "fleet",
                    "a panic",
                    "no panics (an internal error: please report it)",
                ));
            }
            if left > 0 && stop() {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// One call of `k` periods on every thread.
    fn call(&self, k: u64, tau: bool, accommodation: bool) {
        let s = &*self.shared;
        let c = {
            let mut call = s.call.lock().unwrap_or_else(|p| p.into_inner());
            call.generation += 1;
            call.k = k;
            call.tau = tau;
            call.accommodation = accommodation;
            s.left.store(s.blocks.len(), Ordering::Release);
            for (next, first) in s.next.iter().zip(&s.shares) {
                next.store(call.generation << 32 | *first as u64, Ordering::Release);
            }
            s.generation.store(call.generation, Ordering::Release);
            *call
        };
        if c.sleepers > 0 {
            s.wake.notify_all();
        }
        s.work(&c, 0);
        let start = std::time::Instant::now();
        while s.left.load(Ordering::Acquire) > 0 {
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }

    /// Lane `i`'s simulator as it stands and its failure.
    pub fn state(&self, i: usize) -> (Simulator, Option<Error>) {
        let (g, j) = self.place[i];
        self.shared.group(g, |g| g.current(j))
    }

    /// Puts lane `i` in the state of `sim` (a simulator of its scenario)
    /// with `failure`.
    pub fn set_state(&self, i: usize, sim: Simulator, failure: Option<Error>) {
        let (g, j) = self.place[i];
        let views = &self.shared.views;
        self.shared.group(g, |g| {
            *g.slots[j].sim = sim;
            g.slots[j].failure = failure;
            g.place(j, views);
        });
    }

    /// Lane `i`'s failure, if it failed.
    pub fn failure(&self, i: usize) -> Option<Error> {
        let (g, j) = self.place[i];
        self.shared.group(g, |g| g.slots[j].failure.clone())
    }

    /// Lane `i`'s metrics so far.
    pub fn metrics(&self, i: usize) -> Metrics {
        let (g, j) = self.place[i];
        self.shared.group(g, |g| g.metrics(j))
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        let s = &*self.shared;
        s.call.lock().unwrap_or_else(|p| p.into_inner()).shutdown = true;
        s.wake.notify_all();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

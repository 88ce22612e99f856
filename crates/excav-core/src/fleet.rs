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
//! them between calls.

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
    /// Sets value `i`.
    #[inline]
    pub(crate) fn set(&self, i: usize, v: f64) {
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

/// The lanes' current step: every column is lane-major (value `k * n + i`
/// is component k of lane i).
pub struct Views {
    /// Lanes.
    pub n: usize,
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
        let n = self.n;
        let v2 = |c: &F64s, v: &Vector2<f64>| (0..2).for_each(|k| c.set(k * n + i, v[k]));
        let v3 = |c: &F64s, v: &Vector3<f64>| (0..3).for_each(|k| c.set(k * n + i, v[k]));
        self.t.set(i, r.t);
        self.step[i].store(r.step, Ordering::Relaxed);
        v3(&self.q, &r.q);
        v3(&self.qd, &r.qd);
        v3(&self.tau, &r.tau);
        v2(&self.tip, &r.tip);
        v2(&self.tip_des, &r.tip_des);
        v2(&self.tip_cmd, &r.tip_cmd);
        v2(&self.force, &r.force);
        v2(&self.force_sensor, &r.force_sensor);
        v2(&self.setpoint, &r.env);
        v2(&self.accommodation, &r.ctrl.accommodation);
        self.depth_err.set(i, r.depth_err);
        self.in_soil[i].store(u8::from(r.in_soil), Ordering::Relaxed);
        self.failures[i].store(r.failures, Ordering::Relaxed);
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

/// A call's inputs as the threads read them.
#[derive(Clone, Copy)]
struct Given<'a> {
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
    type Output = ();
    #[inline(always)]
    fn run<const W: usize>(self) {
        let b = self.batch;
        for _ in 0..self.k {
            b.step();
            if !b.any_ended() {
                continue;
            }
            for (i, s) in self.slots.iter_mut().enumerate() {
                if s.mode == Mode::Lane && b.has_ended(i) {
                    b.unload(i, &mut s.sim);
                    match b.take_error(i) {
                        Some(e) => {
                            // Its views keep the end of the last call it completed
                            // (as on the scalar path: every number there is real).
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
    }
}

impl Group {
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
    fn apply(&mut self, inputs: Given<'_>, n: usize) {
        if inputs.tau.is_none() && inputs.accommodation.is_none() {
            return;
        }
        let tau = |i: usize| {
            inputs
                .tau
                .map(|t| [t.get(i), t.get(n + i), t.get(2 * n + i)])
        };
        let off = |i: usize| inputs.accommodation.map(|a| [a.get(i), a.get(n + i)]);
        let slots = &mut self.slots;
        if let Some(b) = &mut self.batch {
            with_batch!(b, b => {
                for (j, s) in slots.iter().enumerate().filter(|(_, s)| s.mode == Mode::Lane) {
                    if let Some(tau) = tau(s.lane) {
                        b.set_torque(j, tau);
                    }
                    if let Some(off) = off(s.lane) {
                        b.set_offset(j, off);
                    }
                }
            });
        }
        for s in slots.iter_mut().filter(|s| s.mode == Mode::Scalar) {
            if let Some(tau) = tau(s.lane) {
                s.sim.set_external_torque(tau.into());
            }
            if let Some(off) = off(s.lane) {
                s.sim.set_accommodation_offset(off.into());
            }
        }
    }

    /// `k` control periods of every running lane (fewer for a lane that
    /// ends), then the views of the lanes still running.
    fn step(&mut self, isa: Isa, k: u64, inputs: Given<'_>, views: &Views) {
        self.apply(inputs, views.n);
        if let Some(b) = &mut self.batch
            && self.slots.iter().any(|s| s.mode == Mode::Lane)
        {
            let slots = &mut self.slots[..];
            with_batch!(b, b => run_lanes(isa, b, slots, k, views));
        }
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
        if let Some(b) = &self.batch {
            // A group's lanes are consecutive: slot j is lane first + j.
            let first = self.slots[0].lane;
            with_batch!(b, b => {
                let running = self.slots.iter().enumerate().fold(0, |m, (j, s)| {
                    m | u32::from(s.mode == Mode::Lane) << j
                });
                if running != 0 {
                    b.write_views(first, running, views);
                }
            });
        }
    }
}

/// [`StepLanes`] of a batch of width `V`, dispatched for `isa`.
fn run_lanes<const V: usize>(
    isa: Isa,
    batch: &mut Batch<V>,
    slots: &mut [Slot],
    k: u64,
    views: &Views,
) {
    dispatch::<V, _>(
        isa,
        StepLanes {
            batch,
            slots,
            k,
            views,
        },
    );
}

/// A call the workers share: which one (a generation) and its inputs.
#[derive(Clone, Copy, Default)]
struct Call {
    generation: u64,
    k: u64,
    /// Whether `tau` / `accommodation` are given (their values are in
    /// [`Shared::tau`] and [`Shared::accommodation`]).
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
    groups: Vec<Mutex<Group>>,
    views: Views,
    /// The call's inputs, lane-major (f64 bits).
    tau: F64s,
    accommodation: F64s,
    call: Mutex<Call>,
    wake: Condvar,
    /// The call's generation, readable without the lock (workers spin on it).
    generation: AtomicU64,
    /// Thread t's share of the groups is `shares[t]..shares[t + 1]` (the
    /// same every call, so a lane's memory stays in one core's cache).
    shares: Vec<usize>,
    /// The next group of each share to claim: the generation in the high
    /// 32 bits, the group in the low. A thread takes its own share first,
    /// then what is left of the others'.
    next: Vec<AtomicU64>,
    /// Groups of the current call not yet stepped.
    left: AtomicUsize,
    /// Whether a group's step panicked (a bug; the fleet is then unusable).
    panicked: AtomicBool,
    /// Groups a thread claims at once.
    block: usize,
}

/// The fewest groups a thread of a fleet steps (32 lanes at AVX2).
const MIN_SHARE: usize = 8;

/// How long an idle worker spins for the next call before it sleeps: a
/// policy stepping one control period a call comes back well within it.
const SPIN: std::time::Duration = std::time::Duration::from_micros(200);

impl Shared {
    fn lock(&self, g: usize) -> MutexGuard<'_, Group> {
        // A panic inside a group's step is reported by the step; the lock's
        // data is whole (a lane is changed only between its steps).
        self.groups[g].lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Steps the groups of call `c` this thread claims, a block of
    /// neighbours at a time (the lanes' columns are shared: threads writing
    /// interleaved groups would fight over the same cache lines).
    fn work(&self, c: &Call, me: usize) {
        let block = self.block as u64;
        let inputs = Given {
            tau: c.tau.then_some(&self.tau),
            accommodation: c.accommodation.then_some(&self.accommodation),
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
                let first = v & 0xffff_ffff;
                let end = (first + block).min(end_of_share);
                if next
                    .compare_exchange(v, tag | end, Ordering::AcqRel, Ordering::Relaxed)
                    .is_err()
                {
                    continue;
                }
                for g in first as usize..end as usize {
                    // A panic must not leave the call waiting for this group:
                    // it is reported by the caller, after every group is counted.
                    let stepped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        self.lock(g).step(self.isa, c.k, inputs, &self.views)
                    }));
                    if stepped.is_err() {
                        self.panicked.store(true, Ordering::Release);
                    }
                }
                self.left
                    .fetch_sub((end - first) as usize, Ordering::AcqRel);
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
            };
            for j in 0..g.slots.len() {
                place.push((groups.len(), j));
                g.place(j, &views);
            }
            groups.push(Mutex::new(g));
        }
        // A thread steps at least MIN_SHARE groups: a worker woken for less
        // costs more than it saves.
        let threads = threads.clamp(1, groups.len().div_ceil(MIN_SHARE).max(1));
        let groups_len = groups.len();
        let shared = Arc::new(Shared {
            isa,
            groups,
            views,
            tau: F64s::new(3 * n),
            accommodation: F64s::new(2 * n),
            call: Mutex::new(Call::default()),
            wake: Condvar::new(),
            generation: AtomicU64::new(0),
            shares: (0..=threads).map(|t| t * groups_len / threads).collect(),
            next: (0..threads).map(|_| AtomicU64::new(0)).collect(),
            left: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            // Eight blocks a share: neighbours together, and some to steal.
            block: groups_len.div_ceil(8 * threads).max(1),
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
        (0..self.shared.groups.len())
            .map(|g| {
                let g = self.shared.lock(g);
                g.slots.iter().filter(|s| s.mode == Mode::Lane).count()
            })
            .sum()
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
    pub fn step(
        &self,
        k: u64,
        inputs: &Inputs<'_>,
        mut stop: impl FnMut() -> bool,
    ) -> Result<bool> {
        let s = &*self.shared;
        let n = self.len();
        for (name, given, len) in [
            ("tau", inputs.tau, 3 * n),
            ("accommodation", inputs.accommodation, 2 * n),
        ] {
            if let Some(v) = given
                && v.len() != len
            {
                return Err(Error::invalid(
                    name,
                    v.len(),
                    &format!("{len} values (lane-major)"),
                ));
            }
        }
        if let Some(t) = inputs.tau {
            (0..3 * n).for_each(|i| s.tau.set(i, t[i]));
        }
        if let Some(a) = inputs.accommodation {
            (0..2 * n).for_each(|i| s.accommodation.set(i, a[i]));
        }
        // Chunks of about a million dig-steps (~0.1 s on one core).
        let chunk = ((1u64 << 20) / n as u64).max(1);
        let mut left = k;
        let mut first = true;
        while left > 0 {
            let c = left.min(chunk);
            self.call(
                c,
                first && inputs.tau.is_some(),
                first && inputs.accommodation.is_some(),
            );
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
            s.left.store(s.groups.len(), Ordering::Release);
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
        self.shared.lock(g).current(j)
    }

    /// Puts lane `i` in the state of `sim` (a simulator of its scenario)
    /// with `failure`.
    pub fn set_state(&self, i: usize, sim: Simulator, failure: Option<Error>) {
        let (g, j) = self.place[i];
        let mut g = self.shared.lock(g);
        *g.slots[j].sim = sim;
        g.slots[j].failure = failure;
        g.place(j, &self.shared.views);
    }

    /// Lane `i`'s failure, if it failed.
    pub fn failure(&self, i: usize) -> Option<Error> {
        let (g, j) = self.place[i];
        self.shared.lock(g).slots[j].failure.clone()
    }

    /// Lane `i`'s metrics so far.
    pub fn metrics(&self, i: usize) -> Metrics {
        let (g, j) = self.place[i];
        self.shared.lock(g).metrics(j)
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

//! Criterion benchmarks of excav (issue "Performance"): arm dynamics, one RK4
//! plant step with soil, one closed-loop `Simulator::step` per controller, a
//! whole 70 s paper-moving run per controller (also recording every step's
//! columns, the Rust side of `excav.simulate`), and sweep throughput at 1 and
//! 2 threads. Inputs are seeded. `cargo bench` measures; `cargo bench -- --test`
//! runs each once (what CI does: it checks they build and run, times nothing).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use excav::sim::{State, plant_rk4_step};
use excav::sweep::{SweepSpec, default_vary};
use excav::{Arm, ControllerKind, RatchetSoil, Scenario, SoilParams};
use nalgebra::{Vector2, Vector3};
use std::hint::black_box;
use std::sync::atomic::AtomicBool;

/// A seeded state near the paper's start pose.
fn state(seed: u64) -> (Vector3<f64>, Vector3<f64>) {
    let mut z = seed;
    let mut u = move || {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut v = z;
        v = (v ^ (v >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        v = (v ^ (v >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((v ^ (v >> 31)) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let q = Vector3::new(1.1 + 0.1 * u(), -2.09 + 0.1 * u(), -0.57 + 0.1 * u());
    let qd = Vector3::new(u(), u(), u()) * 0.1;
    (q, qd)
}

fn dynamics(c: &mut Criterion) {
    let arm = Arm::default();
    let (q, qd) = state(1);
    let tau = Vector3::new(10.0, 5.0, 0.5);
    let mut g = c.benchmark_group("dynamics");
    g.bench_function("mass_matrix", |b| b.iter(|| arm.mass_matrix(black_box(&q))));
    g.bench_function("coriolis", |b| {
        b.iter(|| arm.coriolis(black_box(&q), black_box(&qd)))
    });
    g.bench_function("gravity", |b| b.iter(|| arm.gravity(black_box(&q))));
    g.bench_function("forward_dynamics", |b| {
        b.iter(|| arm.forward_dynamics(black_box(&q), black_box(&qd), &tau, &Vector2::zeros()))
    });
    g.finish();
}

fn rk4_step(c: &mut Criterion) {
    let arm = Arm::default();
    let (q, qd) = state(2);
    let soil = RatchetSoil::try_new(
        SoilParams::paper_moving(),
        &(arm.tip(&q) + Vector2::new(0.02, 0.01)),
    )
    .unwrap();
    let tau = Vector3::new(10.0, 5.0, 0.5);
    let mut x0 = State::zeros();
    x0.fixed_rows_mut::<3>(0).copy_from(&q);
    x0.fixed_rows_mut::<3>(3).copy_from(&qd);
    c.bench_function("rk4/arm_with_soil", |b| {
        b.iter(|| {
            let mut x = x0;
            plant_rk4_step(&arm, &soil, &tau, &mut x, 1e-3);
            black_box(x)
        })
    });
}

const CONTROLLERS: [ControllerKind; 3] = [
    ControllerKind::Pd,
    ControllerKind::Compliance,
    ControllerKind::Adaptive,
];

fn closed_loop_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("closed_loop_step");
    for kind in CONTROLLERS {
        let mut sc = Scenario::paper_moving();
        sc.controller = kind;
        let mut sim = sc.build().unwrap();
        // Start mid-dig, with the soil loaded.
        for _ in 0..25_000 {
            sim.step().unwrap();
        }
        g.bench_function(kind.name(), |b| {
            b.iter(|| {
                if sim.is_finished() {
                    sim.reset().unwrap();
                }
                black_box(sim.step().unwrap().tip)
            })
        });
    }
    g.finish();
}

fn paper_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_moving_70s");
    g.sample_size(10);
    for kind in CONTROLLERS {
        let mut sc = Scenario::paper_moving();
        sc.controller = kind;
        g.bench_function(kind.name(), |b| {
            b.iter(|| black_box(sc.build().unwrap().run(u64::MAX, &mut ()).unwrap()))
        });
    }
    g.finish();
}

/// The Rust side of `excav.simulate(..., every=1)`: the same 70 s run with
/// every step's 39 columns written into a column-major block (what the Python
/// binding returns), so the binding's own overhead is the difference.
fn paper_run_columns(c: &mut Criterion) {
    use excav::record::ColumnBlock;
    let mut g = c.benchmark_group("paper_moving_70s_columns");
    g.sample_size(10);
    for kind in [ControllerKind::Pd, ControllerKind::Compliance] {
        let mut sc = Scenario::paper_moving();
        sc.controller = kind;
        g.bench_function(kind.name(), |b| {
            b.iter(|| {
                let mut sim = sc.build().unwrap();
                let mut cols = ColumnBlock::try_new(sim.config().n_steps as usize + 1).unwrap();
                sim.run(1, &mut cols).unwrap();
                black_box(cols.finish())
            })
        });
    }
    g.finish();
}

fn sweep(c: &mut Criterion) {
    let mut g = c.benchmark_group("sweep_runs");
    g.sample_size(10);
    let samples = 8;
    let spec = SweepSpec {
        base: Scenario::paper_moving(),
        controllers: vec![ControllerKind::Pd, ControllerKind::Compliance],
        vary: default_vary(),
        samples,
        seed: 1,
        range: (0, samples),
    };
    g.throughput(Throughput::Elements(samples * 2));
    for threads in [1usize, 2] {
        g.bench_with_input(BenchmarkId::new("threads", threads), &threads, |b, &t| {
            b.iter(|| {
                let cancel = AtomicBool::new(false);
                let mut n = 0;
                spec.run(t, &cancel, |_| n += 1);
                black_box(n)
            })
        });
    }
    g.finish();
}

/// The plant's RK4 substep (arm + ratchet soil, the generic
/// `plant_substep`) on one dig at a time (`f64`) and on W digs in lockstep
/// at each width and instruction set, amortised per dig-substep. Each
/// iteration runs `PLANT_STEPS` substeps of every lane from a loaded
/// mid-dig state of the paper's moving soil.
fn lanes_plant(c: &mut Criterion) {
    use excav::arm::{ArmCoeffs, Trig};
    use excav::lanes::{Isa, LaneKernel, Lanes, Real, dispatch};
    use excav::sim::{HeldTorque, PlantPoint, plant_substep};
    use excav::soil::FlatSoil;
    const PLANT_STEPS: usize = 200;
    let arm = Arm::default();
    let (q, qd) = state(3);
    let soil = RatchetSoil::try_new(
        SoilParams::paper_moving(),
        &(arm.tip(&q) + Vector2::new(0.02, 0.01)),
    )
    .unwrap();
    let tau = [10.0, 5.0, 0.5];
    let x0 = [q[0], q[1], q[2], qd[0], qd[1], qd[2]];
    /// PLANT_STEPS substeps of W copies of the dig (slightly different rates).
    #[derive(Clone, Copy)]
    struct Run<'a> {
        arm: &'a Arm,
        soil: &'a RatchetSoil,
        tau: [f64; 3],
        x0: [f64; 6],
    }
    impl LaneKernel for Run<'_> {
        type Output = f64;
        #[inline(always)]
        fn run<const W: usize>(self) -> f64 {
            let coef = ArmCoeffs::<Lanes<W>>::from_fn(|_| *self.arm.coeffs());
            let soil = FlatSoil::<Lanes<W>>::from_fn(|_| self.soil.clone());
            let tau = HeldTorque(self.tau.map(Lanes::splat));
            let mut x: [Lanes<W>; 6] =
                std::array::from_fn(|k| Lanes::from_fn(|i| self.x0[k] * (1.0 + 1e-3 * i as f64)));
            let h = Lanes::splat(1e-3);
            for _ in 0..PLANT_STEPS {
                let trig = Trig::of(&[x[0], x[1], x[2]]);
                let p = PlantPoint::at_state(&coef, &soil, trig, &[x[3], x[4], x[5]]);
                plant_substep(&coef, &soil, &tau, &p, h, h, &mut x);
            }
            x[0].lane(W - 1)
        }
    }
    let run = Run {
        arm: &arm,
        soil: &soil,
        tau,
        x0,
    };
    let mut g = c.benchmark_group("lanes_plant_substep");
    g.throughput(Throughput::Elements(PLANT_STEPS as u64));
    g.bench_function("scalar", |b| {
        b.iter(|| {
            let mut x = black_box(x0);
            for _ in 0..PLANT_STEPS {
                let trig = Trig::of(&[x[0], x[1], x[2]]);
                let p = PlantPoint::at_state(arm.coeffs(), &soil, trig, &[x[3], x[4], x[5]]);
                plant_substep(
                    arm.coeffs(),
                    &soil,
                    &HeldTorque(tau),
                    &p,
                    1e-3,
                    1e-3,
                    &mut x,
                );
            }
            black_box(x)
        })
    });
    for isa in Isa::ALL.into_iter().filter(|i| i.available()) {
        for w in [2usize, 4, 8] {
            g.throughput(Throughput::Elements((PLANT_STEPS * w) as u64));
            let id = BenchmarkId::new(isa.name(), w);
            g.bench_function(id, |b| {
                b.iter(|| match w {
                    2 => black_box(dispatch::<2, _>(isa, black_box(run))),
                    4 => black_box(dispatch::<4, _>(isa, black_box(run))),
                    _ => black_box(dispatch::<8, _>(isa, black_box(run))),
                })
            });
        }
    }
    g.finish();
}

/// The closed-loop step (`Simulator::step` and the batch engine's
/// `Batch::step`), amortised per dig-step: one dig at a time, and W digs in
/// lockstep at each width and instruction set, `BATCH_STEPS` steps an
/// iteration from a loaded mid-dig state of the paper's moving soil (each
/// lane's soil stiffness a little different).
fn batch_step(c: &mut Criterion) {
    use excav::batch::Batch;
    use excav::lanes::{Isa, LaneKernel, dispatch};
    use std::any::Any;
    const BATCH_STEPS: usize = 100;
    const WARM: usize = 25_000;
    fn sims(kind: ControllerKind, n: usize) -> Vec<excav::Simulator> {
        (0..n)
            .map(|i| {
                let mut sc = Scenario::paper_moving();
                sc.controller = kind;
                sc.soil.k[0] *= 1.0 + 0.01 * i as f64;
                sc.build().unwrap()
            })
            .collect()
    }
    /// BATCH_STEPS steps of a batch of any width (found by downcasting).
    struct Steps<'a>(&'a mut dyn Any);
    impl LaneKernel for Steps<'_> {
        type Output = ();
        #[inline(always)]
        fn run<const W: usize>(self) {
            let b = self.0.downcast_mut::<Batch<W>>().unwrap();
            for _ in 0..BATCH_STEPS {
                b.step();
            }
        }
    }
    fn widths<const W: usize>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        kind: ControllerKind,
    ) {
        for isa in Isa::ALL.into_iter().filter(|i| i.available()) {
            let mut b = Batch::<W>::new(kind, 1);
            for (i, sim) in sims(kind, W).iter().enumerate() {
                b.load(i, i, sim);
            }
            for _ in 0..WARM / BATCH_STEPS {
                dispatch::<W, _>(isa, Steps(&mut b));
            }
            g.throughput(Throughput::Elements((BATCH_STEPS * W) as u64));
            let id = BenchmarkId::new(format!("{}/{}", kind.name(), isa.name()), W);
            g.bench_function(id, |bch| {
                bch.iter(|| {
                    dispatch::<W, _>(isa, Steps(&mut b));
                    if !(0..W).all(|i| b.is_busy(i) && b.record(i).step < 69_000) {
                        for (i, sim) in sims(kind, W).iter().enumerate() {
                            b.load(i, i, sim);
                        }
                    }
                })
            });
        }
    }
    let mut g = c.benchmark_group("batch_step");
    for kind in CONTROLLERS {
        let mut sim = sims(kind, 1).remove(0);
        for _ in 0..WARM {
            sim.step().unwrap();
        }
        g.throughput(Throughput::Elements(BATCH_STEPS as u64));
        g.bench_function(
            BenchmarkId::new(format!("{}/scalar", kind.name()), 1),
            |bch| {
                bch.iter(|| {
                    for _ in 0..BATCH_STEPS {
                        if sim.is_finished() {
                            sim.reset().unwrap();
                        }
                        black_box(sim.step().unwrap());
                    }
                })
            },
        );
        widths::<2>(&mut g, kind);
        widths::<4>(&mut g, kind);
        widths::<8>(&mut g, kind);
    }
    g.finish();
}

criterion_group!(
    benches,
    batch_step,
    lanes_plant,
    dynamics,
    rk4_step,
    closed_loop_step,
    paper_run,
    paper_run_columns,
    sweep
);
criterion_main!(benches);

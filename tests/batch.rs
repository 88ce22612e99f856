//! The lockstep batch engine against the scalar simulator: lane i of a
//! batch must be the scalar `Simulator` of the same dig to the bit — every
//! column of every step's record and every metric — for the built-in
//! scenarios the lane kernel covers, both set points, pd, compliance and
//! adaptive,
//! and random per-lane soils, arms, gains, filters, torque limits and paths; at every
//! width and on every instruction set this CPU runs; and lanes that finish
//! at different times are refilled without disturbing the others.

mod common;

use common::SplitMix64;
use excav::batch::{Batch, Jobs, lane_kernel_covers, run_batch};
use excav::lanes::Isa;
use excav::{ControllerKind, Metrics, Result, Scenario, Simulator, StepRecord};

/// Short digs (2 s moving, 0.3 s hold) of random soils, arms and paths.
fn scenarios(n: usize, seed: u64, kind: ControllerKind) -> Vec<Scenario> {
    let mut rng = SplitMix64(seed);
    (0..n)
        .map(|i| {
            let mut sc = common::trench(i, kind);
            let scale = |v: &mut f64, rng: &mut SplitMix64| *v *= rng.range(0.7, 1.3);
            for v in sc
                .soil
                .k
                .iter_mut()
                .chain(&mut sc.soil.b)
                .chain(&mut sc.soil.m)
            {
                scale(v, &mut rng);
            }
            scale(&mut sc.soil.s_dist_slope, &mut rng);
            scale(&mut sc.soil.s_dist_offset, &mut rng);
            scale(&mut sc.arm.gravity, &mut rng);
            scale(&mut sc.arm.link_mass[2], &mut rng);
            scale(&mut sc.pd.kp[0], &mut rng);
            scale(&mut sc.compliance.tau_f, &mut rng);
            sc.path.depth = rng.range(0.1, 0.2);
            // Different lengths, so lanes finish at different steps.
            sc.path.duration = 2.0 + 0.1 * (i % 4) as f64;
            sc.path.hold = 0.3;
            // Torque limits that bind on some digs (saturation per lane).
            if i % 4 == 2 {
                sc.actuator.torque_limit = [60.0, 120.0, 25.0];
            }
            sc
        })
        .collect()
}

fn build(sc: &Scenario) -> Simulator {
    let sim = sc.build().unwrap();
    assert!(lane_kernel_covers(&sim), "{sc:?}");
    sim
}

/// Every record of the scalar dig, and its outcome.
fn scalar(sc: &Scenario) -> (Vec<StepRecord>, Result<Metrics>) {
    let mut sim = build(sc);
    let mut recs = vec![*sim.record()];
    let out = sim.run(1, &mut |r: &StepRecord| recs.push(*r));
    recs.remove(0);
    (recs, out)
}

#[test]
fn every_lane_record_and_metric_is_the_scalar_dig() {
    for kind in [
        ControllerKind::Pd,
        ControllerKind::Compliance,
        ControllerKind::Adaptive,
    ] {
        let scs = scenarios(4, 17, kind);
        let want: Vec<_> = scs.iter().map(scalar).collect();
        let mut b = Batch::<4>::new(kind, 1);
        for (i, sc) in scs.iter().enumerate() {
            b.load(i, i, &build(sc));
        }
        for (i, (recs, _)) in want.iter().enumerate() {
            assert_eq!(b.record(i), recs[0], "{kind:?} lane {i} step 0");
        }
        let steps = want.iter().map(|w| w.0.len()).max().unwrap();
        for k in 1..steps {
            b.step();
            for (i, (recs, out)) in want.iter().enumerate() {
                if k < recs.len() {
                    assert_eq!(b.record(i), recs[k], "{kind:?} lane {i} step {k}");
                }
                if k + 1 == recs.len() {
                    assert_eq!(Ok(b.metrics(i)), out.clone(), "{kind:?} lane {i}");
                }
            }
        }
    }
}

#[test]
fn lanes_never_loaded_step_on_as_idle_copies_of_the_first_dig() {
    // One dig in a batch of 8: the seven other lanes (never loaded) are
    // that dig, idle (they never end), not `new`'s zeros, which would fail
    // every check of the step and take its rare paths every step.
    let sc = &scenarios(1, 5, ControllerKind::Compliance)[0];
    let (recs, out) = scalar(sc);
    let mut b = Batch::<8>::new(ControllerKind::Compliance, 1);
    b.load(2, 0, &build(sc));
    for (k, rec) in recs.iter().enumerate() {
        if k > 0 {
            b.step();
        }
        for i in 0..8 {
            assert_eq!(b.record(i), *rec, "lane {i} step {k}");
            assert_eq!(b.is_busy(i), i == 2, "lane {i}");
        }
    }
    assert_eq!(Ok(b.metrics(2)), out);
    assert!(b.has_ended(2));
}

/// Jobs from a list of scenarios, results by index.
struct List {
    scs: Vec<Scenario>,
    next: usize,
    out: Vec<Option<Result<Metrics>>>,
}

impl Jobs for List {
    fn next(&mut self) -> Option<(usize, Simulator)> {
        let i = self.next;
        self.next += 1;
        self.scs.get(i).map(|sc| (i, build(sc)))
    }
    fn done(&mut self, id: usize, result: Result<Metrics>) {
        assert!(self.out[id].replace(result).is_none(), "job {id} twice");
    }
}

#[test]
fn refilled_batches_give_the_scalar_metrics_at_every_width_and_isa() {
    for kind in [
        ControllerKind::Pd,
        ControllerKind::Compliance,
        ControllerKind::Adaptive,
    ] {
        let scs = scenarios(11, 5, kind);
        let want: Vec<Result<Metrics>> = scs
            .iter()
            .map(|sc| build(sc).run(u64::MAX, &mut ()))
            .collect();
        assert!(want.iter().all(|w| w.is_ok()));
        assert!(
            want.iter()
                .any(|w| w.as_ref().unwrap().time_saturated > 0.0)
        );
        for isa in Isa::ALL {
            for lanes in [1, 2, 4, 8, 16] {
                let mut jobs = List {
                    scs: scs.clone(),
                    next: 0,
                    out: vec![None; scs.len()],
                };
                run_batch(isa, lanes, kind, 1, &mut jobs);
                let got: Vec<Result<Metrics>> = jobs.out.into_iter().map(Option::unwrap).collect();
                assert!(got == want, "{kind:?} {isa:?} x{lanes}");
            }
        }
    }
}

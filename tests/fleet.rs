//! The fleet (digs held between calls, stepped from outside) against the
//! scalar simulator: with the same inputs — `external` torques, or an
//! accommodation from outside on a built-in controller, changing from call
//! to call — lane i's views after every call, its end (done or the same
//! failure) and its metrics are the scalar `Simulator`'s of the same dig
//! to the bit; for lanes in a batch and lanes the kernel does not cover
//! (a sensor model), at several widths and thread counts. A lane's state
//! taken out is the scalar's state word for word, and a state put in steps
//! on as the scalar does. A fleet keeps current only the views asked for.

mod common;

use common::SplitMix64;
use excav::fleet::{Fleet, Inputs, Status, View, Views};
use excav::lanes::Isa;
use excav::{ControllerKind, Error, Scenario, Simulator, StepRecord};
use nalgebra::{Vector2, Vector3};

/// Short digs of random soils; lane 2 has a noisy sensor (the scalar path).
fn scenarios(n: usize, seed: u64, kind: ControllerKind) -> Vec<Scenario> {
    let mut rng = SplitMix64(seed);
    (0..n)
        .map(|i| {
            let mut sc = common::trench(i, kind);
            for v in sc.soil.k.iter_mut().chain(&mut sc.soil.b) {
                *v *= rng.range(0.7, 1.3);
            }
            sc.path.duration = 1.0 + 0.1 * (i % 3) as f64;
            sc.path.hold = 0.2;
            if i % 4 == 3 {
                sc.actuator.torque_limit = [60.0, 120.0, 25.0];
            }
            if i == 2 {
                sc.sensor.noise_std = [2.0, 2.0];
            }
            sc
        })
        .collect()
}

/// This call's inputs for lane i of n: torques for `external` (a PD about
/// the start pose, plus noise; big enough on some lanes to fail), else an
/// accommodation on some calls.
fn inputs(
    kind: ControllerKind,
    rng: &mut SplitMix64,
    views: &Views,
    q0: &[Vector3<f64>],
    call: usize,
) -> (Option<Vec<f64>>, Option<Vec<f64>>) {
    let n = views.n;
    if kind == ControllerKind::External {
        let mut tau = vec![0.0; 3 * n];
        for i in 0..n {
            let wild = if i == 1 && call > 40 { 1e5 } else { 1.0 };
            for k in 0..3 {
                let (q, qd) = (views.q.get(k * n + i), views.qd.get(k * n + i));
                tau[k * n + i] = 400.0 * (q0[i][k] - q) - 40.0 * qd + wild * rng.range(-20.0, 20.0);
            }
        }
        (Some(tau), None)
    } else if call % 3 == 1 {
        let acc = (0..2 * n).map(|_| rng.range(-0.01, 0.01)).collect();
        (None, Some(acc))
    } else if call % 3 == 2 {
        (None, Some(vec![0.0; 2 * n]))
    } else {
        (None, None)
    }
}

fn same_view(views: &Views, i: usize, r: &StepRecord) -> bool {
    let n = views.n;
    let v = |c: &excav::fleet::F64s, k: usize| c.get(k * n + i).to_bits();
    let b2 = |c, x: &Vector2<f64>| (0..2).all(|k| v(c, k) == x[k].to_bits());
    let b3 = |c, x: &Vector3<f64>| (0..3).all(|k| v(c, k) == x[k].to_bits());
    views.t.get(i).to_bits() == r.t.to_bits()
        && views.step[i].load(std::sync::atomic::Ordering::Relaxed) == r.step
        && b3(&views.q, &r.q)
        && b3(&views.qd, &r.qd)
        && b3(&views.tau, &r.tau)
        && b2(&views.tip, &r.tip)
        && b2(&views.tip_des, &r.tip_des)
        && b2(&views.tip_cmd, &r.tip_cmd)
        && b2(&views.force, &r.force)
        && b2(&views.force_sensor, &r.force_sensor)
        && b2(&views.setpoint, &r.env)
        && b2(&views.accommodation, &r.ctrl.accommodation)
        && views.depth_err.get(i).to_bits() == r.depth_err.to_bits()
        && (views.in_soil[i].load(std::sync::atomic::Ordering::Relaxed) == 1) == r.in_soil
        && views.failures[i].load(std::sync::atomic::Ordering::Relaxed) == r.failures
}

/// Steps a fleet and the scalar simulators side by side, `k` periods a call.
fn check(kind: ControllerKind, width: usize, threads: usize, k: u64) {
    // With threads, enough lanes that every thread gets its share.
    let n = if threads > 1 {
        8 * width.max(8) * threads + 3
    } else {
        7
    };
    let scs = scenarios(n, 3 + width as u64, kind);
    let mut sims: Vec<Simulator> = scs.iter().map(|s| s.build().unwrap()).collect();
    let mut ends: Vec<Option<Error>> = vec![None; sims.len()];
    let q0: Vec<Vector3<f64>> = sims.iter().map(|s| s.q()).collect();
    let fleet = Fleet::new(sims.clone(), width, Isa::detect(), threads).unwrap();
    assert_eq!(fleet.threads(), threads);
    if width > 1 {
        assert_eq!(
            fleet.batched(),
            n - 1,
            "every lane but the noisy sensor's in a batch"
        );
    }
    let mut rng = SplitMix64(99);
    let mut call = 0;
    let mut offset_seen = false;
    while (0..sims.len()).any(|i| fleet.views().status(i) == Status::Running) {
        let (tau, acc) = inputs(kind, &mut rng, fleet.views(), &q0, call);
        for (i, sim) in sims.iter_mut().enumerate() {
            if ends[i].is_some() || sim.is_finished() {
                continue;
            }
            let n = q0.len();
            if let Some(t) = &tau {
                sim.set_external_torque(Vector3::new(t[i], t[n + i], t[2 * n + i]));
            }
            if let Some(a) = &acc {
                sim.set_accommodation_offset(Vector2::new(a[i], a[n + i]));
            }
            for _ in 0..k {
                if sim.is_finished() {
                    break;
                }
                if let Err(e) = sim.step() {
                    ends[i] = Some(e);
                    break;
                }
            }
        }
        let given = Inputs {
            tau: tau.as_deref(),
            accommodation: acc.as_deref(),
        };
        let t_before: Vec<f64> = (0..sims.len()).map(|i| fleet.views().t.get(i)).collect();
        assert!(fleet.step(k, &given, || false).unwrap());
        for (i, sim) in sims.iter().enumerate() {
            let status = fleet.views().status(i);
            match &ends[i] {
                Some(e) => {
                    assert_eq!(status, Status::Failed, "lane {i} call {call}");
                    assert_eq!(fleet.failure(i).as_ref(), Some(e), "lane {i}");
                    // Its views keep the end of the last call it completed.
                    assert_eq!(fleet.views().t.get(i), t_before[i], "lane {i}");
                }
                None => {
                    let want = if sim.is_finished() {
                        Status::Done
                    } else {
                        Status::Running
                    };
                    assert_eq!(status, want, "lane {i} call {call}");
                    assert!(
                        same_view(fleet.views(), i, sim.record()),
                        "{kind:?} width {width} lane {i} call {call}: views differ from the scalar"
                    );
                    assert_eq!(fleet.metrics(i), sim.metrics(), "lane {i} call {call}");
                }
            }
            offset_seen |= sim.record().ctrl.accommodation[1] != 0.0
                && sim.record().tip_cmd != sim.record().tip_des;
            if call % 17 == 5 && ends[i].is_none() {
                let (st, failure) = fleet.state(i);
                assert!(failure.is_none());
                assert_eq!(
                    st.save_state(),
                    sim.save_state(),
                    "lane {i} call {call}: state"
                );
            }
        }
        call += 1;
    }
    if kind == ControllerKind::External {
        assert!(ends[1].is_some(), "the wild lane fails: {:?}", ends[1]);
    } else {
        assert!(
            offset_seen,
            "an accommodation from outside moves the command point"
        );
    }
    assert!(call > 10);
}

#[test]
fn lanes_are_the_scalar_digs_with_external_torques() {
    check(ControllerKind::External, 4, 2, 25);
    check(ControllerKind::External, 2, 1, 40);
}

#[test]
fn lanes_are_the_scalar_digs_with_an_accommodation_from_outside() {
    for kind in [
        ControllerKind::Pd,
        ControllerKind::Compliance,
        ControllerKind::Adaptive,
    ] {
        check(kind, 4, 2, 37);
    }
    check(ControllerKind::Compliance, 8, 3, 50);
}

#[test]
fn the_scalar_path_alone_is_the_scalar_dig() {
    check(ControllerKind::Pd, 1, 2, 60);
}

#[test]
fn a_state_put_in_steps_on_as_the_scalar_does() {
    let scs = scenarios(5, 8, ControllerKind::Compliance);
    let sims: Vec<Simulator> = scs.iter().map(|s| s.build().unwrap()).collect();
    let fleet = Fleet::new(sims.clone(), 4, Isa::detect(), 2).unwrap();
    // Lane 0 goes to where a scalar copy of it stands after 300 steps.
    let mut reference = sims[0].clone();
    for _ in 0..300 {
        reference.step().unwrap();
    }
    fleet.set_state(0, reference.clone(), None);
    assert!(same_view(fleet.views(), 0, reference.record()));
    assert!(fleet.step(200, &Inputs::default(), || false).unwrap());
    for _ in 0..200 {
        reference.step().unwrap();
    }
    assert!(same_view(fleet.views(), 0, reference.record()));
    assert_eq!(fleet.state(0).0.save_state(), reference.save_state());
    // A lane put at its end is parked there, done.
    let mut end = sims[1].clone();
    end.run(u64::MAX, &mut ()).unwrap();
    fleet.set_state(1, end.clone(), None);
    assert_eq!(fleet.views().status(1), Status::Done);
    assert!(fleet.step(10, &Inputs::default(), || false).unwrap());
    assert_eq!(fleet.state(1).0.save_state(), end.save_state());
    // A stop asked for between chunks ends the call early.
    let mut asked = 0;
    let long = Fleet::new(vec![sims[2].clone(); 2000], 4, Isa::detect(), 1).unwrap();
    let stopped = long.step(1000, &Inputs::default(), || {
        asked += 1;
        true
    });
    assert!(!stopped.unwrap());
    assert_eq!(asked, 1);
    assert!(long.views().step[0].load(std::sync::atomic::Ordering::Relaxed) < 1000);
}

#[test]
fn a_fleet_keeps_current_only_the_views_asked_for() {
    let kind = ControllerKind::External;
    let scs = scenarios(7, 21, kind);
    let sims: Vec<Simulator> = scs.iter().map(|s| s.build().unwrap()).collect();
    let q0: Vec<Vector3<f64>> = sims.iter().map(|s| s.q()).collect();
    let all = Fleet::new(sims.clone(), 4, Isa::detect(), 1).unwrap();
    let lazy = Fleet::new(sims.clone(), 4, Isa::detect(), 1).unwrap();
    lazy.keep_no_views();
    lazy.keep_views(&[View::Q, View::Qd]);
    assert!(lazy.views().is_kept(View::Q) && !lazy.views().is_kept(View::T));
    let n = sims.len();
    let t0: Vec<f64> = (0..n).map(|i| lazy.views().t.get(i)).collect();
    let (mut rng, mut call) = (SplitMix64(99), 0);
    let mut before_fail = None;
    while lazy.views().status(1) == Status::Running {
        // The same inputs for both (from the kept views, the same in both).
        let (tau, _) = inputs(kind, &mut rng, lazy.views(), &q0, call);
        let given = Inputs {
            tau: tau.as_deref(),
            accommodation: None,
        };
        let q_before: Vec<f64> = (0..3 * n).map(|c| lazy.views().q.get(c)).collect();
        assert!(all.step(3, &given, || false).unwrap());
        assert!(lazy.step(3, &given, || false).unwrap());
        for (i, &t0) in t0.iter().enumerate() {
            for k in 0..3 {
                let c = k * n + i;
                assert_eq!(
                    lazy.views().q.get(c).to_bits(),
                    all.views().q.get(c).to_bits()
                );
                assert_eq!(
                    lazy.views().qd.get(c).to_bits(),
                    all.views().qd.get(c).to_bits()
                );
            }
            let (a, b) = (all.views().status(i), lazy.views().status(i));
            assert_eq!(a, b, "lane {i}: the status is always current");
            // Lanes in a batch leave a view not kept alone; the scalar path
            // (lane 2) writes all.
            if i != 2 && b == Status::Running {
                assert_eq!(lazy.views().t.get(i), t0, "lane {i} call {call}");
            }
        }
        if lazy.views().status(1) == Status::Failed {
            before_fail = Some(q_before);
        }
        call += 1;
    }
    // The failed lane's kept views hold the end of the last call it
    // completed (as in a fleet keeping all); one not kept shows the lane at
    // the failure, as its state does.
    let q_before = before_fail.expect("the wild lane fails");
    assert!(all.views().status(1) == Status::Failed);
    for k in 0..3 {
        assert_eq!(lazy.views().q.get(k * n + 1), q_before[k * n + 1]);
    }
    assert_eq!(
        lazy.views().t.get(1).to_bits(),
        lazy.state(1).0.record().t.to_bits()
    );
    // A view kept anew is written now from every running lane, and stays
    // current.
    lazy.keep_views(&View::ALL);
    let running: Vec<usize> = (0..n)
        .filter(|&i| all.views().status(i) == Status::Running)
        .collect();
    assert!(running.len() > 3);
    for _ in 0..2 {
        for &i in &running {
            assert!(
                same_view(lazy.views(), i, all.state(i).0.record()),
                "lane {i}"
            );
            assert!(
                same_view(all.views(), i, all.state(i).0.record()),
                "lane {i}"
            );
        }
        let tau: Vec<f64> = (0..3 * n).map(|c| all.views().tau.get(c) * 0.5).collect();
        let given = Inputs {
            tau: Some(&tau),
            accommodation: None,
        };
        assert!(all.step(2, &given, || false).unwrap());
        assert!(lazy.step(2, &given, || false).unwrap());
    }
    // A view dropped is left alone by the batch lanes while the others stay
    // current; kept again, it is written now from every running lane.
    lazy.drop_views(&[View::Q]);
    assert!(!lazy.views().is_kept(View::Q) && lazy.views().is_kept(View::Qd));
    let q_dropped: Vec<f64> = (0..3 * n).map(|c| lazy.views().q.get(c)).collect();
    let tau: Vec<f64> = (0..3 * n).map(|c| all.views().tau.get(c)).collect();
    let given = Inputs {
        tau: Some(&tau),
        accommodation: None,
    };
    assert!(all.step(2, &given, || false).unwrap());
    assert!(lazy.step(2, &given, || false).unwrap());
    for &i in running.iter().filter(|&&i| i != 2) {
        assert_eq!(lazy.views().q.get(i), q_dropped[i], "lane {i}: q dropped");
        assert_ne!(
            lazy.views().q.get(i),
            all.views().q.get(i),
            "lane {i} moved"
        );
        assert_eq!(
            lazy.views().qd.get(i).to_bits(),
            all.views().qd.get(i).to_bits(),
            "lane {i}: qd still kept"
        );
    }
    lazy.keep_views(&[View::Q]);
    for &i in &running {
        assert!(
            same_view(lazy.views(), i, all.state(i).0.record()),
            "lane {i}"
        );
    }
}

//! Soil variation and terrain (layers, rocks, random field, carving):
//! the defaults reproduce the state recorded from the build before any of it
//! existed (golden values of the paper-moving dig at t = 70 s) to rounding,
//! and this build's to the last bit; an explicitly configured but neutral profile equals the default;
//! a rock raises the peak force and PD's depth error; the random field is
//! deterministic from its seed with the configured mean and spread; the
//! carved surface never rises and a second pass digs into it.

use excav::soil::profile::{FieldParams, LayerParams};
use excav::soil::{Terrain, random_field};
use excav::{ControllerKind, Recorder, Scenario, StepRecord};

fn last_record(sc: &Scenario) -> StepRecord {
    let mut last = StepRecord::default();
    sc.build()
        .unwrap()
        .run(1, &mut |r: &StepRecord| last = *r)
        .unwrap();
    last
}

/// `got` equals the earlier build's `old` to rounding (1e-12 relative, or
/// 1e-15 absolute for values near zero) and this build's `now` bit for bit.
fn golden(name: &str, got: f64, old: f64, now: f64) {
    let tol = (1e-12 * old.abs()).max(1e-15);
    assert!(
        (got - old).abs() <= tol,
        "{name}: {got:e} vs earlier {old:e}"
    );
    assert_eq!(got.to_bits(), now.to_bits(), "{name}: {got:e} vs {now:e}");
}

#[test]
fn defaults_reproduce_the_earlier_builds() {
    // `old`: recorded with the build before soil variation, sensors and
    // actuators existed; `now`: after the performance work (stage trig by
    // angle sums, one factorisation per state, one-division atan2 and a
    // single atan2 for θ1 in the IK, sech from one exp, the filter rate from
    // F̂_{k−1}, the end-of-step trig by angle sums between direct
    // evaluations; then the PD's angle errors by angle differences, Eq. 7
    // inverted at the end-of-step state, the IK rates with one division, an
    // inlined exp), which moved the dig by rounding only (≤ 1e-13 relative
    // after 70 s).
    let mut sc = Scenario::paper_moving();
    sc.controller = ControllerKind::Pd;
    let r = last_record(&sc);
    golden("q1", r.q[0], 1.4175352799275034, 1.4175352799275038);
    golden("q2", r.q[1], -2.5862150511318447, -2.586215051131845);
    golden("q3", r.q[2], -0.32450582464484173, -0.32450582464484257);
    golden("qd1", r.qd[0], 1.2955486032686516e-7, 1.2955486025741661e-7);
    golden("tip_x", r.tip[0], 0.5595352745139341, 0.5595352745139336);
    golden(
        "tip_y",
        r.tip[1],
        -0.13135416914829956,
        -0.13135416914829956,
    );
    golden("f_x", r.force[0], -42.59129785922312, -42.59129785922215);
    golden("f_y", r.force[1], -18.362257506055887, -18.362257506057382);
    golden("env_x", r.env[0], 0.5950271099541172, 0.5950271099541172);
    assert_eq!(r.failures, 7);
    sc.controller = ControllerKind::Compliance;
    let r = last_record(&sc);
    golden("q1", r.q[0], 1.3386578360203851, 1.3386578360203851);
    golden("tip_y", r.tip[1], -0.1480274572321345, -0.14802745723213437);
    golden("f_x", r.force[0], -64.98693250746453, -64.98693250746422);
    golden(
        "x_f",
        r.ctrl.accommodation[0],
        -0.05634211813354831,
        -0.05634211813354863,
    );
    golden(
        "y_f",
        r.ctrl.accommodation[1],
        0.016571883210102577,
        0.016571883210102827,
    );
}

#[test]
fn a_neutral_profile_equals_the_default() {
    let mut base = Scenario::paper_moving();
    base.path.duration = 20.0;
    base.path.hold = 0.0;
    let default = last_record(&base);
    let mut sc = base.clone();
    // A layer from the surface down with the base soil's own values takes
    // the position-dependent code path with the same numbers.
    sc.profile.layers = 1;
    sc.profile.layer[0] = LayerParams {
        top: 0.0,
        k: base.soil.k,
        b: base.soil.b,
        m: base.soil.m,
        s_dist_slope: base.soil.s_dist_slope,
        s_dist_offset: base.soil.s_dist_offset,
    };
    assert_eq!(last_record(&sc), default);
    // A disabled rock and a zero-spread field are no variation at all.
    let mut sc = base.clone();
    sc.profile.rock.k_scale = 50.0;
    sc.profile.field.seed = 99;
    assert_eq!(last_record(&sc), default);
}

#[test]
fn a_rock_raises_peak_force_and_pd_depth_error() {
    let rock = Scenario::layered_rock();
    let mut layers_only = rock.clone();
    layers_only.profile.rock.enabled = false;
    let run = |sc: &Scenario, c| {
        let mut s = sc.clone();
        s.controller = c;
        s.build().unwrap().run(1000, &mut ()).unwrap()
    };
    let (with, without) = (
        run(&rock, ControllerKind::Pd),
        run(&layers_only, ControllerKind::Pd),
    );
    assert!(
        with.peak_force_x > 1.5 * without.peak_force_x,
        "{with:?}\n{without:?}"
    );
    assert!(with.max_depth_err > 1.15 * without.max_depth_err);
    let homogeneous_pd = run(&Scenario::paper_moving(), ControllerKind::Pd);
    assert!(with.max_depth_err > 1.3 * homogeneous_pd.max_depth_err);
    assert_eq!(with.rock_breakouts, 1);
    // Compliance yields to the rock: depth error below twice the homogeneous dig's.
    let homogeneous = run(&Scenario::paper_moving(), ControllerKind::Compliance);
    let c = run(&rock, ControllerKind::Compliance);
    assert!(c.max_depth_err < 2.0 * homogeneous.max_depth_err);
    // An impassable rock stops the cut and the run reports the blocked time.
    let mut wall = rock.clone();
    wall.profile.rock.breakout_force = 0.0;
    let b = run(&wall, ControllerKind::Pd);
    assert_eq!(b.rock_breakouts, 0);
    assert!(b.blocked_time > 1.0, "blocked {} s", b.blocked_time);
    assert!(b.final_x_err > 0.15);
}

#[test]
fn random_field_is_seeded_with_the_configured_spread() {
    let p = FieldParams {
        std: 0.3,
        length: 0.02,
        seed: 4,
    };
    let a = random_field(&p, 0.0, 200.0);
    let b = random_field(&p, 0.0, 200.0);
    assert_eq!(a, b);
    let c = random_field(&FieldParams { seed: 5, ..p }, 0.0, 200.0);
    assert_ne!(a, c);
    // Over 10,000 correlation lengths the multiplier has mean 1 and std σ.
    let v: Vec<f64> = a.points().map(|p| p.1).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!((mean - 1.0).abs() < 0.02, "mean {mean}");
    assert!((sd - 0.3).abs() < 0.03, "sd {sd}");
    assert!(v.iter().all(|x| *x > 0.0));
    // Correlated over ℓ: the log-field's correlation, averaged over 30 seeds
    // (one realisation of 64 Fourier modes scatters by ~0.1), is
    // exp(−Δx²/2ℓ²) — 0.61 at Δx = ℓ, 0 at 10ℓ.
    let s2 = (1.0f64 + 0.09).ln();
    let corr = |seed: u64, lag: usize| {
        let f = random_field(&FieldParams { seed, ..p }, 0.0, 20.0);
        let g: Vec<f64> = f
            .points()
            .map(|q| (q.1.ln() + 0.5 * s2) / s2.sqrt())
            .collect();
        let m = g.len() - lag;
        (0..m).map(|i| g[i] * g[i + lag]).sum::<f64>() / m as f64
    };
    let mean_corr = |lag| (0..30).map(|s| corr(s, lag)).sum::<f64>() / 30.0;
    let expect = |dx: f64| (-dx * dx / (2.0 * 0.02 * 0.02)).exp();
    assert!(
        (mean_corr(20) - expect(0.02)).abs() < 0.05,
        "{}",
        mean_corr(20)
    );
    assert!(mean_corr(200).abs() < 0.05, "{}", mean_corr(200));
}

/// Records every terrain snapshot the simulator hands out.
struct Snapshots(Vec<Vec<f64>>, Vec<StepRecord>);

impl Recorder for Snapshots {
    fn record(&mut self, r: &StepRecord) {
        self.1.push(*r);
    }
    fn terrain(&mut self, t: &Terrain) {
        self.0.push(t.carved().points().map(|p| p.1).collect());
    }
}

#[test]
fn carved_surface_never_rises_and_the_second_pass_sees_it() {
    let mut sc = Scenario::two_pass();
    sc.controller = ControllerKind::Adaptive;
    let mut snaps = Snapshots(Vec::new(), Vec::new());
    sc.build().unwrap().run(100, &mut snaps).unwrap();
    assert!(snaps.0.len() > 10);
    for w in snaps.0.windows(2) {
        assert!(
            w[1].iter().zip(&w[0]).all(|(b, a)| b <= a),
            "the surface rose"
        );
    }
    // After the first pass (7.5 cm), the surface along the trench is near −0.075.
    let sim = sc.build().unwrap();
    let terrain = sim.soil().terrain().clone();
    let mid = |snap: &Vec<f64>, x: f64| {
        let pts: Vec<(f64, f64)> = terrain.carved().points().collect();
        let i = pts.iter().position(|p| p.0 >= x).unwrap();
        snap[i]
    };
    let t_pass2 = 45.0 + 12.0;
    let before_pass2 = snaps
        .0
        .iter()
        .zip(snaps.1.iter())
        .take_while(|(_, r)| r.t < t_pass2 - 4.0)
        .last()
        .unwrap()
        .0;
    for x in [0.6, 0.75, 0.9] {
        let y = mid(before_pass2, x);
        assert!((y + 0.075).abs() < 0.01, "surface at {x}: {y}");
    }
    // The second pass enters the soil at the carved surface, not at the original ground.
    let entry = snaps
        .1
        .iter()
        .filter(|r| r.t > t_pass2 - 4.0)
        .find(|r| r.in_soil)
        .unwrap();
    assert!(
        entry.tip[1] < -0.06,
        "second-pass entry at y = {}",
        entry.tip[1]
    );
    // And it digs below the first pass.
    let last = snaps.1.last().unwrap();
    assert!(last.tip[1] < -0.12);
}

//! Compliance controllers against closed forms and against the PD they wrap:
//! zero force reproduces PD to the last bit, a constant push makes the command
//! back off along the push and settle at the closed-form accommodation β(F)F,
//! the force filter matches F(1 − e^{−t/τ}) at every sample, β has its limits,
//! and the adaptive controller holds its target compliance over a 16× range of
//! soil stiffness — which a frozen (non-adaptive) version does not.

use excav::arm::Trig;
use excav::control::{
    Adaptive, AdaptiveParams, Compliance, ComplianceParams, ControlInput, ControlOutput,
    Controller, Desired, ForceFilter, PdParams,
};
use excav::{Arm, ControllerKind, Elbow, Scenario};
use nalgebra::Vector2;

fn free_space(controller: ControllerKind) -> Scenario {
    let mut sc = Scenario::paper_moving();
    sc.controller = controller;
    // Ground far below the trench: the tip never touches soil, F ≡ 0.
    sc.soil.ground_y = -5.0;
    sc.path.depth = -4.85; // the same tip path, y = -0.15
    sc.path.duration = 5.0;
    sc.path.hold = 1.0;
    sc
}

#[test]
fn compliance_without_force_equals_pd_bit_for_bit() {
    for kind in [ControllerKind::Compliance, ControllerKind::Adaptive] {
        let mut pd = free_space(ControllerKind::Pd).build().unwrap();
        let mut other = free_space(kind).build().unwrap();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        pd.run(1, &mut |r: &excav::StepRecord| a.push((r.q, r.qd, r.tau)))
            .unwrap();
        other
            .run(1, &mut |r: &excav::StepRecord| b.push((r.q, r.qd, r.tau)))
            .unwrap();
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(
                x == y,
                "{kind:?} differs from PD at step {i}: {x:?} vs {y:?}"
            );
        }
    }
}

/// The controller's input with the arm at rest at the desired pose (`trig`
/// its absolute angles' sines and cosines).
fn input<'a>(
    arm: &'a Arm,
    des: &'a Desired,
    trig: &'a Trig,
    force: Vector2<f64>,
    k: u64,
) -> ControlInput<'a> {
    ControlInput {
        t: k as f64 * 1e-3,
        step: k,
        q: des.q,
        qd: des.qd,
        trig,
        force,
        desired: des,
        arm,
        elbow: Elbow::Up,
        offset: Vector2::zeros(),
    }
}

fn start_desired(arm: &Arm) -> Desired {
    let phi = -std::f64::consts::FRAC_PI_2;
    Desired {
        tip: Vector2::new(1.0, -0.15),
        tip_vel: Vector2::zeros(),
        bucket_angle: phi,
        bucket_rate: 0.0,
        bucket_sin_cos: phi.sin_cos(),
        q: arm.ik(1.0, -0.15, phi, Elbow::Up).unwrap(),
        ik: arm
            .ik_solve(1.0, -0.15, phi, phi.sin_cos(), Elbow::Up)
            .unwrap(),
        qd: Default::default(),
    }
}

#[test]
fn constant_push_backs_off_along_the_push_and_settles() {
    let arm = Arm::default();
    let des = start_desired(&arm);
    let trig = Trig::new(&des.q);
    let p = ComplianceParams::default();
    let mut c = Compliance::new(&PdParams::default(), &p, 1e-3);
    // The bucket pushes the soil toward -x (cutting) and -y (down).
    let f = Vector2::new(-60.0, -8.0);
    let mut out = ControlOutput::default();
    let mut prev_dev = Vector2::zeros();
    for k in 0..5000 {
        c.update(&input(&arm, &des, &trig, f, k), &mut out).unwrap();
        let dev = out.tip_cmd - des.tip;
        // Backs off: the command moves opposite to the push, monotonically, never beyond the limit.
        assert!(dev[0] >= 0.0 && dev[1] >= 0.0, "step {k}: {dev:?}");
        if k > 0 {
            assert!(dev[0] >= prev_dev[0] - 1e-15 && dev[1] >= prev_dev[1] - 1e-15);
        }
        prev_dev = dev;
    }
    // After 50 τ_f the accommodation is the closed form β(F) F (dF̂/dt ≈ 0).
    let s = p.gain_scale;
    for i in 0..2 {
        let beta = (p.beta0[i] - p.beta1[i] / (p.beta2[i] * f[i]).cosh()) * s;
        let expect = -beta * f[i];
        assert!(
            (prev_dev[i] - expect).abs() < 1e-9 * expect.abs().max(1e-3),
            "axis {i}: {} vs {expect}",
            prev_dev[i]
        );
    }
}

#[test]
fn filter_step_response_matches_closed_form() {
    let (tau, dt) = (0.1, 1e-3);
    let mut f = ForceFilter::new(tau, dt);
    let step = Vector2::new(100.0, -40.0);
    for k in 1..=1000 {
        let (fhat, rate) = f.update(&step);
        let t = k as f64 * dt;
        for i in 0..2 {
            let exact = step[i] * (1.0 - (-t / tau).exp());
            assert!((fhat[i] - exact).abs() < 1e-10 * step[i].abs(), "k {k}");
            let exact_rate = step[i] / tau * (-t / tau).exp();
            assert!((rate[i] - exact_rate).abs() < 1e-9 * step[i].abs() / tau);
        }
    }
}

#[test]
fn beta_limits() {
    let p = ComplianceParams::default();
    let c = Compliance::new(&PdParams::default(), &p, 1e-3);
    for i in 0..2 {
        let s = p.gain_scale;
        assert!((c.beta(i, 0.0) - (p.beta0[i] - p.beta1[i]) * s).abs() < 1e-15);
        for f in [1e3, -1e3, 1e6] {
            assert!((c.beta(i, f) - p.beta0[i] * s).abs() < 1e-12, "{f}");
        }
        // β is even in F̂ and increases with |F̂|.
        assert_eq!(c.beta(i, 7.0), c.beta(i, -7.0));
        assert!(c.beta(i, 10.0) > c.beta(i, 5.0));
    }
}

/// Apparent compliance (x_d − x)/F̂ along x of the moving case with every
/// soil K scaled by `scale`, under the adaptive controller.
fn adaptive_compliance(scale: f64, adapt: bool) -> f64 {
    let mut sc = Scenario::paper_moving();
    sc.controller = ControllerKind::Adaptive;
    sc.adaptive.adapt = adapt;
    sc.soil.k[0] *= scale;
    sc.soil.k[1] *= scale;
    sc.build().unwrap().run(1000, &mut ()).unwrap().compliance_x
}

#[test]
fn adaptive_tracks_target_compliance_across_soils_and_frozen_does_not() {
    let target = AdaptiveParams::default().c_d[0];
    let mut frozen_worst: f64 = 0.0;
    for scale in [0.25, 1.0, 4.0] {
        let c = adaptive_compliance(scale, true);
        assert!(
            (c - target).abs() < 0.02 * target,
            "scale {scale}: apparent compliance {c} vs target {target}"
        );
        let f = adaptive_compliance(scale, false);
        frozen_worst = frozen_worst.max((f - target).abs() / target);
    }
    assert!(
        frozen_worst > 0.10,
        "without adaptation the compliance should miss its target (worst {frozen_worst})"
    );
}

#[test]
fn adaptive_gains_stay_bounded() {
    let mut sc = Scenario::paper_moving();
    sc.controller = ControllerKind::Adaptive;
    let p = sc.adaptive;
    let mut sim = sc.build().unwrap();
    sim.run(7, &mut |r: &excav::StepRecord| {
        let [d, kp, kv] = r.ctrl.gains;
        for i in 0..2 {
            assert!(d[i].abs() <= p.xf_max && r.ctrl.accommodation[i].abs() <= p.xf_max);
            assert!((0.0..=p.kp_max).contains(&kp[i]));
            assert!((0.0..=p.kv_max).contains(&kv[i]));
        }
    })
    .unwrap();
    let _ = Adaptive::new(&PdParams::default(), &p, 0.1, 1e-3).gains();
}

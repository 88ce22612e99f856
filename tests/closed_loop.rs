//! End-to-end runs of the closed loop against independent facts: a PD with
//! gravity compensation holds a static pose out of soil (static equilibrium,
//! to rounding); without it the arm settles where K_p e = G(q_d − e), which is
//! K_p⁻¹G(q_d) to first order (G from differences of a potential written here;
//! the first-order residual must shrink 4× when gravity is halved); two plant
//! substeps per 1 ms give the trajectory of one out of soil (RK4 is converged
//! there: agreement to rounding) and the same SPEC metrics in soil (where the
//! trajectories agree to ~1 mm only: along a level dig v_y ≈ 0 with the spring
//! loaded, so the stage-level ratchet of docs/conventions.md switches between stages — the
//! numerical creep docs/conventions.md "Numerics" notes); and
//! the 2 ms control period is refused because the soil's y mode, computed here
//! from M, J and Table 3, leaves RK4's stability region (|R(λh)| > 1), while
//! `sim.substeps = auto` picks the 2 substeps that make it stable; the
//! recorded tip stays the forward kinematics of the recorded q to rounding
//! over a whole dig (the state's trig follows by angle sums between direct
//! evaluations).

mod common;
use common::stability_poly_abs;
use excav::integrate::rk4_amplification;
use excav::{
    AnyController, Arm, ArmParams, ControllerKind, Error, Pd, RatchetSoil, Scenario, SimConfig,
    Simulator, StepRecord, Substeps,
};
use nalgebra::{Matrix2, Vector3};

/// The paper's dig with the ground far below the trench (the tip never
/// touches soil), a static desired path at the paper's start point, PD.
fn free_static(duration: f64) -> Scenario {
    let mut sc = Scenario::paper_moving();
    sc.controller = ControllerKind::Pd;
    sc.soil.ground_y = -5.0;
    sc.path.depth = -4.85; // the trench line stays at y = −0.15
    sc.path.end_x = sc.path.start_x;
    sc.path.duration = duration;
    sc.path.hold = 0.0;
    sc
}

fn run_all(sc: &Scenario) -> Vec<StepRecord> {
    let mut sim = sc.build().unwrap();
    let mut out = vec![*sim.record()];
    while !sim.is_finished() {
        out.push(*sim.step().unwrap());
    }
    out
}

/// Potential energy g Σ m y from the link geometry (rods with COM at l/2,
/// joint point masses at the base and the ends of links 1 and 2).
fn potential(p: &ArmParams, q: &Vector3<f64>) -> f64 {
    let phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
    let mut y_joint = 0.0;
    let mut v = 0.0;
    for (k, angle) in phi.iter().enumerate() {
        let l = p.link_length[k];
        v += p.joint_mass[k] * y_joint;
        v += p.link_mass[k] * (y_joint + 0.5 * l * angle.sin());
        y_joint += l * angle.sin();
    }
    p.gravity * v
}

/// G = ∂V/∂q, fourth-order central differences (ε = 1e-3: error ~1e-11 N·m).
fn gravity(p: &ArmParams, q: &Vector3<f64>) -> Vector3<f64> {
    let h = 1e-3;
    Vector3::from_fn(|i, _| {
        let v = |s: f64| potential(p, &(q + Vector3::ith(i, s)));
        (-v(2.0 * h) + 8.0 * v(h) - 8.0 * v(-h) + v(-2.0 * h)) / (12.0 * h)
    })
}

#[test]
fn gravity_compensated_pd_holds_the_start_pose() {
    for (g_accel, masses) in [(9.81, None), (3.71, Some([3.0, 1.5, 0.8])), (20.0, None)] {
        let mut sc = free_static(3.0);
        sc.pd.gravity_comp = true;
        sc.arm.gravity = g_accel;
        if let Some(m) = masses {
            sc.arm.link_mass = m;
        }
        let recs = run_all(&sc);
        let q0 = recs[0].q;
        assert_eq!(recs[0].qd, Vector3::zeros());
        for r in &recs {
            assert!(!r.in_soil);
            assert!(
                (r.q - q0).amax() < 1e-9 && r.qd.amax() < 1e-9,
                "g = {g_accel}: drifted to q − q0 = {} at t = {}",
                r.q - q0,
                r.t
            );
            // The torque is the weight of the arm, nothing else.
            let g = gravity(&sc.arm, &r.q);
            assert!(
                (r.tau - g).amax() < 1e-7 * (1.0 + g.amax()),
                "τ = {}, G = {g}",
                r.tau
            );
        }
        // Not vacuous: the same run without compensation sags.
        sc.pd.gravity_comp = false;
        let sag = run_all(&sc);
        assert!((sag.last().unwrap().q - q0).amax() > 1e-3);
    }
}

/// Settles the uncompensated PD out of soil and returns (q_d, q_final, max |q̇| at the end).
fn settle(sc: &Scenario) -> (Vector3<f64>, Vector3<f64>, f64) {
    let mut sim = sc.build().unwrap();
    let q_d = sim.record().q; // starts at rest on the (static) desired path
    let mut last = *sim.record();
    while !sim.is_finished() {
        last = *sim.step().unwrap();
    }
    (q_d, last.q, last.qd.amax())
}

#[test]
fn pd_steady_state_error_is_kp_inverse_gravity_to_first_order() {
    let kp = Vector3::from(Scenario::paper_moving().pd.kp);
    let mut residuals = Vec::new();
    for scale in [1.0, 0.5, 0.25] {
        let mut sc = free_static(8.0);
        sc.arm.gravity = 9.81 * scale;
        let (q_d, q_ss, rate) = settle(&sc);
        assert!(rate < 1e-9, "not settled: |q̇| = {rate}");
        let e = q_d - q_ss;
        // Exact equilibrium K_p e = G(q_d − e), solved by fixed-point iteration
        // (a contraction: ‖K_p⁻¹ ∂G‖ ≈ 0.1).
        let mut e_exact = Vector3::zeros();
        for _ in 0..100 {
            e_exact = gravity(&sc.arm, &(q_d - e_exact)).component_div(&kp);
        }
        assert!(
            (e - e_exact).amax() < 1e-8,
            "g × {scale}: e = {e}, equilibrium {e_exact}"
        );
        // First order: e ≈ K_p⁻¹ G(q_d); the residual is the second-order term
        // K_p⁻¹ ∂G e, a small fraction of e.
        let e1 = gravity(&sc.arm, &q_d).component_div(&kp);
        let r = (e - e1).amax();
        assert!(r < 0.15 * e1.amax(), "g × {scale}: e = {e}, K_p⁻¹G = {e1}");
        residuals.push((e1.amax(), r));
    }
    // e1 ∝ g and the residual ∝ g²: halving g halves e1 and quarters r.
    for w in residuals.windows(2) {
        let (a, b) = (w[0], w[1]);
        assert!((a.0 / b.0 - 2.0).abs() < 1e-9);
        let ratio = a.1 / b.1;
        assert!((3.5..=4.5).contains(&ratio), "residuals {residuals:?}");
    }
}

/// Largest tip difference between two runs, m.
fn max_tip_diff(a: &[StepRecord], b: &[StepRecord]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (a, b)| m.max((a.tip - b.tip).amax()))
}

#[test]
fn two_substeps_give_the_one_substep_trajectory_out_of_soil() {
    // Out of soil the closed loop is smooth: RK4's global error at h = 1 ms
    // is O(h⁴), and the runs at 1 ms and 0.5 ms must agree to rounding level
    // (1e-10 m over 20 s leaves a wide margin over the ~1e-14 expected).
    for controller in [ControllerKind::Pd, ControllerKind::Compliance] {
        let mut sc = free_static(20.0);
        sc.controller = controller;
        sc.path.end_x = 0.75; // a moving path, half the paper's trench
        let one = run_all(&sc);
        sc.sim.substeps = Substeps::Fixed(2);
        let two = run_all(&sc);
        let d = max_tip_diff(&one, &two);
        assert!(d < 1e-10, "{controller:?}: tips differ by {d:e} m");
        // The arm did follow the path (sagging under gravity, as PD does).
        let end = one.last().unwrap().tip;
        assert!(
            end[0] < 0.8 && one[0].tip[0] > 0.95,
            "tip went from {} to {end}",
            one[0].tip
        );
    }
}

#[test]
fn two_substeps_give_the_one_substep_metrics_in_soil() {
    // The paper's digs, 70 s each: the metrics docs/conventions.md quotes agree at the
    // resolution it quotes them (depth errors to 0.1 cm, x shortfalls to
    // 1 cm), and the soil fails the same number of times. (The trajectories
    // themselves agree only to ~1 mm: the ratchet creep of docs/conventions.md "Numerics".)
    for base in [Scenario::paper_moving(), Scenario::paper_fixed()] {
        for controller in [ControllerKind::Pd, ControllerKind::Compliance] {
            let mut sc = base.clone();
            sc.controller = controller;
            let m1 = sc.build().unwrap().run(1, &mut ()).unwrap();
            sc.sim.substeps = Substeps::Fixed(2);
            let m2 = sc.build().unwrap().run(1, &mut ()).unwrap();
            let what = format!("{:?}/{controller:?}", sc.soil.setpoint);
            assert_eq!(m1.failures, m2.failures, "{what}");
            assert!(
                (m1.max_depth_err - m2.max_depth_err).abs() < 1e-3,
                "{what}: max depth error {} vs {}",
                m1.max_depth_err,
                m2.max_depth_err
            );
            assert!(
                (m1.final_x_err - m2.final_x_err).abs() < 5e-3,
                "{what}: final x error {} vs {}",
                m1.final_x_err,
                m2.final_x_err
            );
        }
    }
}

/// RK4's stability at step `h` of the soil mode m s² + B s + K (|R(λh)| ≤ 1
/// for both roots λ), with R evaluated here from its series.
fn mode_is_stable(m: f64, b: f64, k: f64, h: f64) -> bool {
    let disc = b * b - 4.0 * m * k;
    let roots = if disc >= 0.0 {
        let r = disc.sqrt();
        [((-b + r) / (2.0 * m), 0.0), ((-b - r) / (2.0 * m), 0.0)]
    } else {
        let w = (-disc).sqrt() / (2.0 * m);
        [(-b / (2.0 * m), w), (-b / (2.0 * m), -w)]
    };
    roots
        .iter()
        .all(|&(re, im)| stability_poly_abs(re * h, im * h) <= 1.0)
}

#[test]
fn coarse_control_period_is_refused_and_auto_substeps_fix_it() {
    let mut sc = Scenario::paper_moving();
    sc.sim.dt = 0.002;
    sc.sim.substeps = Substeps::Fixed(1);

    // The independent reason: the effective tip mass along y, with the carried
    // soil, 1/(J (M + JᵀM_sJ)⁻¹ Jᵀ)_yy at the start and end poses, against
    // B_y and K_y of Table 3.
    let arm = Arm::try_new(sc.arm).unwrap();
    let soil = sc.effective_soil();
    let ms = Matrix2::from_diagonal(&soil.m_eff());
    let phi = sc.path.bucket_angle_deg.to_radians();
    let y = sc.soil.ground_y - sc.path.depth;
    let mut unstable_at_2ms = false;
    for x in [sc.path.start_x, sc.path.end_x] {
        let q = arm.ik(x, y, phi, sc.path.elbow).unwrap();
        let j = arm.jacobian(&q);
        let m = arm.mass_matrix(&q) + j.transpose() * ms * j;
        let minv = m.try_inverse().unwrap();
        let lam = j * minv * j.transpose();
        let m_eff_y = 1.0 / lam[(1, 1)];
        if x == sc.path.start_x {
            // docs/conventions.md "Numerics": ≈ 2.8 kg at the start pose (two figures).
            assert!((m_eff_y - 2.8).abs() < 0.05, "m_eff,y = {m_eff_y} kg");
        }
        let (b, k) = (soil.b_eff()[1], soil.k_eff()[1]);
        assert!(mode_is_stable(m_eff_y, b, k, 0.001), "1 ms must be stable");
        unstable_at_2ms |= !mode_is_stable(m_eff_y, b, k, 0.002);
    }
    assert!(unstable_at_2ms, "the y mode should be unstable at 2 ms");

    match sc.build() {
        Err(Error::UnstableTimeStep {
            h,
            mode,
            stable_substeps,
        }) => {
            assert_eq!(h, 0.002);
            assert_eq!(stable_substeps, 2, "{mode}");
            assert!(mode.contains('y'), "the limiting mode is the y one: {mode}");
        }
        Err(e) => panic!("expected UnstableTimeStep, got {e}"),
        Ok(_) => panic!("dt = 2 ms with one substep was accepted"),
    }

    // The error's advice works: 2 substeps build, and so does auto (choosing 2).
    sc.sim.substeps = Substeps::Fixed(2);
    assert!(sc.build().is_ok());
    sc.sim.substeps = Substeps::Auto;
    let mut sim = sc.build().expect("sim.substeps = auto builds");
    assert_eq!(sim.config().substeps, 2);
    for _ in 0..2500 {
        sim.step().expect("stable with auto substeps");
    }
    // And 1 ms needs no substeps at all.
    let mut sc1 = Scenario::paper_moving();
    sc1.sim.substeps = Substeps::Auto;
    assert_eq!(sc1.build().unwrap().config().substeps, 1);
    // RK4's real-axis limit (≈ −2.785) sits between the two steps: the y
    // damping rate B/m_eff ≈ 1400 1/s gives λh ≈ −1.4 and −2.9.
    assert!(rk4_amplification(-1.4, 0.0) < 1.0 && rk4_amplification(-2.9, 0.0) > 1.0);
}

#[test]
fn refusal_is_warranted_the_unchecked_loop_diverges_at_5ms() {
    // Assemble the loop by hand, past the build-time check, at dt = 5 ms
    // (docs/conventions.md: "at 5 ms it diverges").
    let sc = Scenario::paper_moving();
    let built = sc.build().unwrap();
    let arm = *built.arm();
    let q0 = sc.check_path(&arm).unwrap();
    let soil = RatchetSoil::try_new(sc.effective_soil(), &arm.tip(&q0)).unwrap();
    let dt = 0.005;
    let cfg = SimConfig {
        dt,
        substeps: 1,
        n_steps: (2.0 / dt) as u64,
        ..*built.config()
    };
    let ctrl = AnyController::Pd(Pd::new(&sc.pd));
    let mut sim = Simulator::new(arm, soil, ctrl, sc.trench(), cfg, q0).unwrap();
    let mut diverged = false;
    let mut peak = 0.0_f64;
    while !sim.is_finished() {
        match sim.step() {
            Ok(r) => peak = peak.max(r.force.amax()),
            Err(Error::Diverged { .. }) => {
                diverged = true;
                break;
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert!(
        diverged,
        "expected divergence at 5 ms (peak force {peak} N)"
    );
}

#[test]
fn recorded_tip_is_the_forward_kinematics_of_the_recorded_state() {
    // Between direct evaluations (every TRIG_REFRESH substeps) the state's
    // sines and cosines follow by angle sums; the tip built from them must
    // stay the FK of q to rounding over a whole dig, PD and compliance.
    for controller in [ControllerKind::Pd, ControllerKind::Compliance] {
        let mut sc = Scenario::paper_moving();
        sc.controller = controller;
        let mut sim = sc.build().unwrap();
        let arm = *sim.arm();
        let mut worst: f64 = 0.0;
        sim.run(1, &mut |r: &StepRecord| {
            worst = worst.max((r.tip - arm.tip(&r.q)).amax());
        })
        .unwrap();
        assert!(worst < 4e-15, "{controller:?}: worst {worst:e} m");
    }
}

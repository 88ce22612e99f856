//! The soil (Eqs. 2–6) against physics and the SPEC's rules, not against its
//! own output: passivity (the soil never does positive work on the bucket)
//! of the ratchet over random states and over whole simulated runs; the
//! entry impact only removes energy and conserves generalised momentum
//! (Carnot's theorem recomputed here); the moving set point fails once per
//! S_dist(h) = 0.365 h + 0.00754 of travel (Eq. 6, evaluated here) and jumps
//! to the tip on both axes; the fixed set point never moves; entry sets the
//! set point; no force above ground; Zelenin's P (Eqs. 2–3) recomputed here
//! and SPEC's P ≈ 660 N at 15 cm for a 0.1 m bucket in loose sand.

mod common;
use common::SplitMix64;
use excav::arm::{ArmEval, accel_phi, joint_from_absolute};
use excav::sim::entry_impact;
use excav::soil::ratchet_force;
use excav::{
    Arm, ArmParams, ControllerKind, RatchetSoil, Rk4, Scenario, Setpoint, Sizing, SoilEvent,
    SoilModel, SoilParams, Zelenin,
};
use nalgebra::{Matrix2, SVector, Vector2, Vector3};

impl SplitMix64 {
    /// Uniform in [lo, hi).
    /// A value in [lo, hi), exactly zero one time in `zero_one_in`.
    fn maybe_zero(&mut self, lo: f64, hi: f64, zero_one_in: u64) -> f64 {
        if self.next_u64().is_multiple_of(zero_one_in) {
            0.0
        } else {
            self.range(lo, hi)
        }
    }
}

/// Eq. 6 with Malaguti's constants, as printed in the paper.
fn s_dist(depth: f64) -> f64 {
    0.365 * depth + 0.00754
}

#[test]
fn ratchet_force_is_passive_over_random_states() {
    let mut rng = SplitMix64(0x5011_0001);
    for trial in 0..200_000 {
        let k = Vector2::new(rng.maybe_zero(0.0, 2e4, 10), rng.maybe_zero(0.0, 2e4, 10));
        let b = Vector2::new(rng.maybe_zero(0.0, 1e4, 10), rng.maybe_zero(0.0, 1e4, 10));
        let tip = rng.vec2(-1.0, 1.0);
        let env = tip + rng.vec2(-0.1, 0.1);
        // Exactly zero velocity components one time in five.
        let vel = Vector2::new(rng.maybe_zero(-0.5, 0.5, 5), rng.maybe_zero(-0.5, 0.5, 5));
        let f = ratchet_force(&k, &b, &tip, &vel, &env);
        // −F is the soil's force on the bucket: its power −F·v is never positive,
        // axis by axis.
        for i in 0..2 {
            assert!(
                -f[i] * vel[i] <= 0.0,
                "trial {trial}, axis {i}: F = {f}, v = {vel}"
            );
        }
        assert!(-f.dot(&vel) <= 0.0);
        // Withdrawal from the cutting face.
        if vel[0] > 0.0 {
            assert_eq!(
                f[0], 0.0,
                "trial {trial}: F_x = {} at v_x = {}",
                f[0], vel[0]
            );
        }
        for i in 0..2 {
            let raw = b[i] * vel[i] + k[i] * (tip[i] - env[i]);
            if vel[i] == 0.0 {
                // Strict signs: at rest the spring holds its load.
                assert_eq!(f[i], k[i] * (tip[i] - env[i]), "trial {trial}: held load");
            } else if raw * vel[i] > 0.0 && !(i == 0 && vel[0] > 0.0) {
                // Resisting the motion: Eq. 4 unchanged.
                assert_eq!(f[i], raw, "trial {trial}, axis {i}: resisting force cut");
            } else if raw * vel[i] < 0.0 {
                assert_eq!(
                    f[i], 0.0,
                    "trial {trial}, axis {i}: soil would push the bucket"
                );
            }
        }
    }
}

#[test]
fn soil_model_is_passive_along_random_trajectories() {
    // A tip wandering in and out of the soil (smooth random velocity); the
    // model's events are applied after every step, and the force is sampled
    // at the step and at RK4-like stage states around it.
    let mut rng = SplitMix64(0x5011_0002);
    for (run, setpoint) in [Setpoint::Moving, Setpoint::Fixed, Setpoint::Moving]
        .into_iter()
        .enumerate()
    {
        let params = SoilParams {
            k: [rng.range(0.0, 1e4), rng.range(0.0, 1e4)],
            b: [rng.range(0.0, 5e3), rng.range(0.0, 5e3)],
            m: [rng.range(0.0, 300.0), rng.range(0.0, 10.0)],
            width: rng.range(0.1, 2.0),
            setpoint,
            ground_y: rng.range(-0.5, 0.5),
            ..SoilParams::paper_moving()
        };
        let mut tip = Vector2::new(1.0, params.ground_y - 0.1);
        let mut vel = Vector2::zeros();
        let mut soil = RatchetSoil::try_new(params, &tip).unwrap();
        let dt = 1e-3;
        let mut work = 0.0;
        let (mut entries, mut failures, mut evaluated) = (0, 0, 0);
        for step in 0..100_000_u32 {
            // Velocity: a bounded random walk, pulled back toward the ground.
            vel += rng.vec2(-0.02, 0.02);
            vel[1] -= 0.01 * (tip[1] - (params.ground_y - 0.05));
            vel = vel.map(|v| v.clamp(-0.3, 0.3));
            if step.is_multiple_of(97) {
                vel[0] = 0.0; // exact rests happen in real runs
            }
            for _stage in 0..4 {
                let p = tip + vel * rng.range(0.0, dt);
                let v = vel + rng.vec2(-0.01, 0.01);
                let f = soil.resist_force(&p, &v);
                assert!(
                    f[0] * v[0] >= 0.0 && f[1] * v[1] >= 0.0,
                    "run {run} step {step}: F = {f}, v = {v}"
                );
                if v[0] > 0.0 {
                    assert_eq!(f[0], 0.0);
                }
                if p[1] >= params.ground_y {
                    assert_eq!(f, Vector2::zeros(), "force above ground");
                }
                evaluated += usize::from(f != Vector2::zeros());
            }
            let f = soil.resist_force(&tip, &vel);
            work += f.dot(&vel) * dt;
            tip += vel * dt;
            match soil.after_substep(&tip) {
                SoilEvent::Entered => entries += 1,
                SoilEvent::Failed => failures += 1,
                _ => {}
            }
        }
        assert!(
            work >= 0.0,
            "run {run}: net work of the bucket on the soil {work}"
        );
        assert!(
            evaluated > 1000,
            "run {run}: too few in-soil evaluations ({evaluated})"
        );
        assert!(
            entries > 0,
            "run {run}: the trajectory never re-entered the soil"
        );
        if setpoint == Setpoint::Fixed {
            assert_eq!(failures, 0);
        }
    }
}

#[test]
fn soil_is_passive_over_simulated_digs() {
    // The paper's dig, both set points and both controllers, 10 s each: at
    // every control step the B+K force at the reached state resists the motion.
    for base in [Scenario::paper_moving(), Scenario::paper_fixed()] {
        for controller in [ControllerKind::Pd, ControllerKind::Compliance] {
            let mut sc = base.clone();
            sc.controller = controller;
            sc.path.duration = 10.0;
            sc.path.hold = 0.0;
            sc.path.end_x = 0.9; // the same speed scale as the paper's dig
            let mut sim = sc.build().unwrap();
            let arm = *sim.arm();
            let mut in_soil_steps = 0;
            let mut work = 0.0;
            while !sim.is_finished() {
                let rec = *sim.step().unwrap();
                let v = arm.jacobian(&rec.q) * rec.qd;
                let f = sim.soil().resist_force(&rec.tip, &v);
                assert!(
                    f[0] * v[0] >= 0.0 && f[1] * v[1] >= 0.0,
                    "{controller:?} t = {}: F = {f}, v = {v}",
                    rec.t
                );
                if v[0] > 0.0 {
                    assert_eq!(f[0], 0.0);
                }
                work += f.dot(&v) * sc.sim.dt;
                in_soil_steps += usize::from(rec.in_soil);
            }
            assert!(in_soil_steps > 9_000, "the dig left the soil");
            assert!(work > 0.0, "the bucket did no work on the soil: {work}");
        }
    }
}

#[test]
fn entry_impact_removes_energy_and_conserves_momentum() {
    let mut rng = SplitMix64(0x5011_0003);
    for trial in 0..2000_u32 {
        let arm = if trial.is_multiple_of(2) {
            Arm::default()
        } else {
            Arm::try_new(ArmParams {
                link_mass: [
                    rng.range(0.5, 5.0),
                    rng.range(0.5, 5.0),
                    rng.range(0.1, 1.0),
                ],
                link_length: [
                    rng.range(0.5, 1.5),
                    rng.range(0.5, 1.5),
                    rng.range(0.1, 0.4),
                ],
                ..ArmParams::default()
            })
            .unwrap()
        };
        let q = Vector3::new(
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
            rng.range(-3.0, 3.0),
        );
        let qd = Vector3::new(
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
            rng.range(-2.0, 2.0),
        );
        let m_add = Vector2::new(
            rng.maybe_zero(0.0, 400.0, 10),
            rng.maybe_zero(0.0, 50.0, 10),
        );
        let qd_plus = entry_impact(&arm, &q, &qd, &m_add);
        let m = arm.mass_matrix(&q);
        let j = arm.jacobian(&q);
        let ms = Matrix2::from_diagonal(&m_add);
        let m_tot = m + j.transpose() * ms * j;
        // Before: the carried soil is at rest, the momentum is the arm's alone.
        let p_before = m * qd;
        let p_after = m_tot * qd_plus;
        assert!(
            (p_before - p_after).amax() < 1e-10 * (1.0 + p_before.amax()),
            "trial {trial}: momentum {p_before} → {p_after}"
        );
        let ke_before = 0.5 * qd.dot(&p_before);
        let ke_after = 0.5 * qd_plus.dot(&(m_tot * qd_plus));
        assert!(
            ke_after <= ke_before * (1.0 + 1e-12),
            "trial {trial}: kinetic energy {ke_before} → {ke_after}"
        );
        // Carnot: the loss is ½ΔᵀMΔ + ½ v⁺ᵀ M_s v⁺ (Δ = jump of the joint
        // rates, v⁺ the common velocity of tip and soil after the impact).
        let d = qd - qd_plus;
        let v_plus = j * qd_plus;
        let loss = 0.5 * d.dot(&(m * d)) + 0.5 * v_plus.dot(&(ms * v_plus));
        assert!(
            ((ke_before - ke_after) - loss).abs() < 1e-10 * (1.0 + ke_before),
            "trial {trial}: loss {} vs Carnot {loss}",
            ke_before - ke_after
        );
        if m_add == Vector2::zeros() {
            assert!((qd_plus - qd).amax() < 1e-14 * (1.0 + qd.amax()));
        }
    }
}

#[test]
fn simulator_applies_the_entry_impact_on_entry_from_above() {
    // The trench is set 3 cm above the ground: under PD without gravity
    // compensation the arm sags ~0.1 m and the bucket enters the soil. The
    // entering step is replayed here with a free-arm RK4 step (no soil force in
    // its stages: the tip was out of soil) followed by the plastic impact.
    let mut sc = Scenario::paper_moving();
    sc.controller = ControllerKind::Pd;
    sc.path.depth = -0.03;
    sc.path.end_x = sc.path.start_x;
    sc.path.duration = 2.0;
    sc.path.hold = 0.0;
    let mut sim = sc.build().unwrap();
    assert!(!sim.soil().in_soil());
    let arm = *sim.arm();
    let mut prev = *sim.record();
    let entry = loop {
        let rec = *sim.step().unwrap();
        if rec.in_soil {
            break rec;
        }
        assert!(!sim.is_finished(), "never entered the soil");
        prev = rec;
    };
    // Set point at the entry point, no failure counted.
    assert_eq!(entry.env, entry.tip);
    assert_eq!(entry.failures, 0);
    assert!(entry.tip[1] < 0.0 && prev.tip[1] >= 0.0);
    // Replay: one RK4 step of the free arm under the held torque.
    let mut rhs = |_t: f64, x: &SVector<f64, 6>, dx: &mut SVector<f64, 6>| {
        let q = x.fixed_rows::<3>(0).into_owned();
        let qd = x.fixed_rows::<3>(3).into_owned();
        let mut e = ArmEval::default();
        arm.eval(&q, &qd, &mut e);
        let pdd = accel_phi(&e, &prev.tau, &Vector2::zeros(), &Vector2::zeros()).unwrap();
        dx.fixed_rows_mut::<3>(0).copy_from(&qd);
        dx.fixed_rows_mut::<3>(3)
            .copy_from(&joint_from_absolute(&pdd));
    };
    let mut x = SVector::<f64, 6>::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&prev.q);
    x.fixed_rows_mut::<3>(3).copy_from(&prev.qd);
    Rk4::<6>::new().step(&mut rhs, prev.t, sc.sim.dt, &mut x);
    let q_minus = x.fixed_rows::<3>(0).into_owned();
    let qd_minus = x.fixed_rows::<3>(3).into_owned();
    assert!((q_minus - entry.q).amax() < 1e-12, "positions do not jump");
    let m_add = sim.soil().mass();
    let qd_plus = entry_impact(&arm, &q_minus, &qd_minus, &m_add);
    assert!(
        (qd_plus - entry.qd).amax() < 1e-12,
        "rates after entry {} vs plastic impact {qd_plus}",
        entry.qd
    );
    // And the impact took energy out (the tip was moving down into the soil).
    let ke = |qd: &Vector3<f64>, m_add: &Vector2<f64>| {
        let j = arm.jacobian(&q_minus);
        let m = arm.mass_matrix(&q_minus) + j.transpose() * Matrix2::from_diagonal(m_add) * j;
        0.5 * qd.dot(&(m * qd))
    };
    assert!(ke(&entry.qd, &m_add) < ke(&qd_minus, &Vector2::zeros()));
}

/// Drives a soil with the tip at depth `depth` moving in −x by `dx` per step
/// over `travel`, with `wobble` m of random vertical jitter; returns the
/// failures and checks the set point after each one.
fn drag(params: SoilParams, depth: f64, dx: f64, travel: f64, wobble: f64, seed: u64) -> u32 {
    let mut rng = SplitMix64(seed);
    let y0 = params.ground_y - depth;
    let start = Vector2::new(1.0, y0);
    let mut soil = RatchetSoil::try_new(params, &start).unwrap();
    assert!(soil.in_soil());
    assert_eq!(soil.setpoint(), start);
    let mut env = start;
    let n = (travel / dx).round() as usize;
    let mut failures = 0;
    for k in 1..=n {
        let tip = Vector2::new(1.0 - k as f64 * dx, y0 + rng.range(-wobble, wobble));
        match soil.after_substep(&tip) {
            SoilEvent::Failed => {
                failures += 1;
                // The whole set point jumps to the tip, both axes.
                assert_eq!(soil.setpoint(), tip, "failure {failures}");
                // And only after more than S_dist(h) of travel since the last one.
                let h = params.ground_y - tip[1];
                assert!(env[0] - tip[0] > s_dist(h));
                assert!(env[0] - tip[0] <= s_dist(h) + 2.0 * dx + 0.365 * 2.0 * wobble);
                env = tip;
            }
            SoilEvent::None => {
                assert_eq!(
                    soil.setpoint(),
                    env,
                    "the set point moved without a failure"
                );
            }
            other => panic!("unexpected {other:?} at depth {depth}"),
        }
    }
    assert_eq!(soil.failures(), failures);
    failures
}

#[test]
fn moving_set_point_fails_every_s_dist_of_travel() {
    let travel = 0.5;
    let dx = 1e-5;
    for depth in [0.02, 0.05, 0.1, 0.15, 0.3] {
        let params = SoilParams::paper_moving();
        let n = drag(params, depth, dx, travel, 0.0, 1);
        let expect = (travel / s_dist(depth)).floor() as i64;
        assert!(
            (n as i64 - expect).abs() <= 1,
            "depth {depth}: {n} failures, expected {expect} (S_dist = {})",
            s_dist(depth)
        );
    }
    // With a ground that is not at 0, and the tip wobbling vertically by
    // ±1 mm: the y set point follows the tip at every failure (checked in
    // `drag`), and the count is unchanged to within one.
    let params = SoilParams {
        ground_y: 0.37,
        ..SoilParams::paper_moving()
    };
    let n = drag(params, 0.15, dx, travel, 1e-3, 2);
    let expect = (travel / s_dist(0.15)).floor() as i64;
    assert!(
        (n as i64 - expect).abs() <= 1,
        "{n} failures, expected {expect}"
    );
}

#[test]
fn fixed_set_point_never_moves() {
    let params = SoilParams::paper_fixed();
    assert_eq!(params.setpoint, Setpoint::Fixed);
    let start = Vector2::new(1.0, -0.15);
    let mut soil = RatchetSoil::try_new(params, &start).unwrap();
    let mut rng = SplitMix64(3);
    for k in 1..=50_000 {
        let tip = Vector2::new(1.0 - k as f64 * 1e-5, -0.15 + rng.range(-0.01, 0.01));
        assert_eq!(soil.after_substep(&tip), SoilEvent::None);
        assert_eq!(soil.setpoint(), start);
    }
    assert_eq!(soil.failures(), 0);
}

#[test]
fn entry_from_above_sets_the_set_point() {
    for params in [SoilParams::paper_moving(), SoilParams::paper_fixed()] {
        let ground = params.ground_y;
        let above = Vector2::new(1.0, ground + 0.05);
        let mut soil = RatchetSoil::try_new(params, &above).unwrap();
        assert!(!soil.in_soil());
        assert_eq!(soil.added_mass(), Vector2::zeros());
        // Descend in steps of 1 mm while drifting in x.
        let mut entry = None;
        for k in 1..=100 {
            let tip = Vector2::new(1.0 - 1e-4 * k as f64, above[1] - 1e-3 * k as f64);
            let ev = soil.after_substep(&tip);
            if tip[1] < ground {
                if entry.is_none() {
                    assert_eq!(ev, SoilEvent::Entered, "first point below the ground");
                    entry = Some(tip);
                }
                assert!(soil.in_soil());
                assert_eq!(soil.setpoint(), entry.unwrap(), "ρ_env = ρ at entry");
                assert_eq!(soil.added_mass(), params.m_eff());
            } else {
                assert_eq!(ev, SoilEvent::None);
                assert!(!soil.in_soil());
            }
        }
        // Leave, then re-enter elsewhere: the new entry point is the set point.
        assert_eq!(
            soil.after_substep(&Vector2::new(0.9, ground)),
            SoilEvent::Left
        );
        assert!(!soil.in_soil());
        let again = Vector2::new(0.7, ground - 0.01);
        assert_eq!(soil.after_substep(&again), SoilEvent::Entered);
        assert_eq!(soil.setpoint(), again);
        assert_eq!(soil.failures(), 0);
    }
}

#[test]
fn no_force_above_ground() {
    let mut rng = SplitMix64(0x5011_0004);
    let params = SoilParams {
        ground_y: -0.2,
        ..SoilParams::paper_moving()
    };
    // Out of soil: no force, no carried mass, whatever the motion.
    let mut soil = RatchetSoil::try_new(params, &Vector2::new(1.0, 0.0)).unwrap();
    assert!(!soil.in_soil());
    for _ in 0..10_000 {
        let tip = Vector2::new(rng.range(-2.0, 2.0), rng.range(-1.0, 1.0));
        let vel = rng.vec2(-1.0, 1.0);
        assert_eq!(soil.resist_force(&tip, &vel), Vector2::zeros());
        assert_eq!(soil.added_mass(), Vector2::zeros());
    }
    // In soil (contact mode held within RK4 stages), a stage whose tip is at
    // or above the ground still gets no force.
    soil.reset(&Vector2::new(1.0, -0.21));
    assert!(soil.in_soil());
    for _ in 0..10_000 {
        let tip = Vector2::new(rng.range(-2.0, 2.0), rng.range(-0.2, 1.0));
        let vel = rng.vec2(-1.0, 1.0);
        assert_eq!(soil.resist_force(&tip, &vel), Vector2::zeros(), "tip {tip}");
    }
    // Just below the ground (above the set point, 1 cm deeper) it does resist
    // a push into the soil: B v dominates the uncompressed spring in y.
    let f = soil.resist_force(&Vector2::new(0.9, -0.2 - 1e-9), &Vector2::new(-0.1, -0.1));
    assert!(f[0] < 0.0 && f[1] < 0.0, "{f}");
}

/// Eqs. 2–3: K = 10 C (1 + 2.6 l)(1 + 0.0075 α)(1 + 0.03 s) νμ, P = K h^1.35 (h in cm).
fn zelenin_p(c: f64, l: f64, alpha_deg: f64, s_cm: f64, nu_mu: f64, h_m: f64) -> f64 {
    let k = 10.0 * c * (1.0 + 2.6 * l) * (1.0 + 0.0075 * alpha_deg) * (1.0 + 0.03 * s_cm) * nu_mu;
    k * (100.0 * h_m).powf(1.35)
}

#[test]
fn zelenin_spec_value_and_closed_form() {
    // docs/conventions.md: C = 1, 0.1 m bucket, 15 cm: P ≈ 660 N (two figures: ±5 N).
    let z = Zelenin {
        blows: 1.0,
        width_m: 0.1,
        ..Zelenin::default()
    };
    let p = z.cutting_force(0.15);
    assert!((p - 660.0).abs() < 5.0, "P = {p} N");
    // Table 3's K_x = 1200 N/m gives only ≈ 75 N at S_dist(15 cm) (docs/conventions.md).
    let table = SoilParams::paper_moving().k_eff()[0] * s_dist(0.15);
    assert!(
        (table - 75.0).abs() < 1.0,
        "Table 3 force at S_dist: {table} N"
    );
    // The closed form for random parameters.
    let mut rng = SplitMix64(0x5011_0005);
    for _ in 0..1000 {
        let z = Zelenin {
            blows: rng.range(0.5, 20.0),
            width_m: rng.range(0.05, 2.0),
            tool_angle_deg: rng.range(0.0, 90.0),
            plate_thickness_cm: rng.range(0.0, 3.0),
            nu_mu: rng.range(0.5, 1.0),
        };
        let h = rng.range(0.0, 0.5);
        let expect = zelenin_p(
            z.blows,
            z.width_m,
            z.tool_angle_deg,
            z.plate_thickness_cm,
            z.nu_mu,
            h,
        );
        let p = z.cutting_force(h);
        assert!(
            (p - expect).abs() <= 1e-12 * expect.max(1e-300),
            "P = {p}, expected {expect}"
        );
        assert!((z.k_z() * (100.0 * h).powf(1.35) - expect).abs() <= 1e-12 * expect);
        let s = s_dist(h);
        assert!((z.spring_stiffness(h, s) * s - expect).abs() <= 1e-12 * expect);
    }
    // Above the ground (h ≤ 0) there is nothing to cut.
    assert_eq!(Zelenin::default().cutting_force(0.0), 0.0);
    assert_eq!(Zelenin::default().cutting_force(-0.1), 0.0);
}

#[test]
fn zelenin_sizing_puts_p_at_the_failure_distance() {
    // `soil.sizing = zelenin`: the spring's force at S_dist(path depth) is P
    // for the whole bucket width.
    let mut sc = Scenario::paper_moving();
    sc.sizing = Sizing::Zelenin;
    sc.soil.width = 0.1;
    let soil = sc.effective_soil();
    let h = sc.path.depth;
    let force = soil.k_eff()[0] * s_dist(h);
    let z = sc.zelenin;
    let p = zelenin_p(
        z.blows,
        0.1,
        z.tool_angle_deg,
        z.plate_thickness_cm,
        z.nu_mu,
        h,
    );
    assert!(
        (force - p).abs() < 1e-9 * p,
        "spring force at S_dist {force} N, P = {p} N"
    );
    // K_y and the rest are left as given.
    assert_eq!(soil.k[1], sc.soil.k[1]);
    assert_eq!(soil.b, sc.soil.b);
}

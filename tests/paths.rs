//! Paths beyond the level trench (`path.kind = waypoints | file`): a
//! waypoint path through the trench's own points reproduces the trench's
//! run to the bit; a curved path in free space is tracked within the error
//! the PD gains allow; the soil lets go on exit and takes hold again on
//! re-entry; the FEE's rake follows the bucket; bad paths get clear errors.

use excav::{ControllerKind, Error, PathKind, Scenario, StepRecord};
use nalgebra::{Matrix3, Vector2, Vector3};

/// Every record of a run of `sc` (step 0 included) and its metric bits.
fn run(sc: &Scenario) -> (Vec<StepRecord>, Vec<u64>) {
    let mut sim = sc.build().unwrap();
    let mut recs = vec![*sim.record()];
    let m = sim.run(1, &mut |r: &StepRecord| recs.push(*r)).unwrap();
    (recs, m.values().map(f64::to_bits).to_vec())
}

/// Field-by-field bit equality of two runs' records, naming the first
/// difference.
fn assert_same_runs(a: &(Vec<StepRecord>, Vec<u64>), b: &(Vec<StepRecord>, Vec<u64>), what: &str) {
    assert_eq!(a.0.len(), b.0.len(), "{what}: run lengths");
    for (x, y) in a.0.iter().zip(&b.0) {
        let bits = |r: &StepRecord| excav::record::row_values(r).map(f64::to_bits);
        assert!(
            bits(x) == bits(y),
            "{what}: step {} differs\n{x:?}\n{y:?}",
            x.step
        );
    }
    assert_eq!(a.1, b.1, "{what}: metrics");
}

#[test]
fn a_waypoint_path_through_the_trench_points_reproduces_the_trench_run() {
    for controller in [
        ControllerKind::Pd,
        ControllerKind::Compliance,
        ControllerKind::Adaptive,
    ] {
        // One pass: (1.0, −0.15) to (0.5, −0.15) over 6 s at −90°, hold 1 s.
        let mut trench = Scenario::paper_moving();
        trench.controller = controller;
        trench.set("path.duration", "6").unwrap();
        trench.set("path.hold", "1").unwrap();
        let mut wp = Scenario::paper_moving();
        wp.controller = controller;
        wp.set("path.kind", "waypoints").unwrap();
        wp.set("path.waypoints", "0, 1.0, -0.15, -90, 6, 0.5, -0.15, -90")
            .unwrap();
        wp.set("path.hold", "1").unwrap();
        assert_same_runs(
            &run(&trench),
            &run(&wp),
            &format!("one pass, {controller:?}"),
        );
    }
    // Two passes into a carved surface: cut, lift, back, descend, cut.
    let mut trench = Scenario::two_pass();
    trench.set("path.duration", "5").unwrap();
    trench.set("path.transfer", "3").unwrap();
    trench.set("path.hold", "1").unwrap();
    let mut wp = Scenario::two_pass();
    wp.path = Scenario::paper_moving().path;
    wp.set("path.kind", "waypoints").unwrap();
    wp.set(
        "path.waypoints",
        "0, 1.0, -0.075, -90, 5, 0.5, -0.075, -90, 6, 0.5, 0.05, -90, \
         7, 1.0, 0.05, -90, 8, 1.0, -0.15, -90, 13, 0.5, -0.15, -90",
    )
    .unwrap();
    wp.set("path.hold", "1").unwrap();
    assert_same_runs(&run(&trench), &run(&wp), "two passes");
}

/// A curved path (an arc, the bucket turning 60°) with no soil in reach:
/// the PD's error is the quasi-static deflection its gains allow, J Kp⁻¹ τ
/// with τ = M q̈_d + C q̇_d + G the torque the desired motion needs (q_d and
/// its rates by finite differences of the inverse kinematics, not the
/// simulator's rates), so the tip stays within that bound and near it.
#[test]
fn free_space_tracking_of_a_curved_path_stays_within_the_pd_bound() {
    let dir = std::env::temp_dir().join(format!("excav-paths-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("arc.csv");
    let mut text = String::from("t,x,y,phi_deg\n");
    for i in 0..=100 {
        let s = f64::from(i) / 100.0;
        let a = std::f64::consts::PI * (0.2 + 0.6 * s);
        let phi = -90.0 - 60.0 * s;
        text.push_str(&format!(
            "{},{},{},{}\n",
            0.2 * f64::from(i),
            0.9 + 0.3 * a.cos(),
            0.1 + 0.3 * a.sin(),
            phi
        ));
    }
    std::fs::write(&file, text).unwrap();
    let mut sc = Scenario::paper_moving();
    sc.controller = ControllerKind::Pd;
    sc.set("soil.ground_y", "-5").unwrap();
    sc.set("path.kind", "file").unwrap();
    sc.set("path.file", file.to_str().unwrap()).unwrap();
    sc.set("path.hold", "0").unwrap();
    sc.set("sim.substeps", "auto").unwrap();
    let sim = sc.build().unwrap();
    let arm = *sim.arm();
    let path = sim.path().clone();
    let kp = Matrix3::from_diagonal(&Vector3::from(sc.pd.kp));
    let q_of = |t: f64| {
        let p = path.eval(t);
        arm.ik(p.pos[0], p.pos[1], p.bucket_angle, sc.path.elbow)
            .unwrap()
    };
    let (recs, _) = run(&sc);
    let h = 1e-3;
    let (mut worst, mut bound) = (0.0f64, 0.0f64);
    for r in recs.iter().step_by(50).filter(|r| r.t > 1.0 && r.t < 19.0) {
        let (q0, q1, q2) = (q_of(r.t - h), q_of(r.t), q_of(r.t + h));
        let qd = (q2 - q0) / (2.0 * h);
        let qdd = (q2 - 2.0 * q1 + q0) / (h * h);
        let mut tau = arm.mass_matrix(&q1) * qdd + arm.coriolis(&q1, &qd);
        if !sc.pd.gravity_comp {
            tau += arm.gravity(&q1);
        }
        let predicted = arm.jacobian(&q1) * kp.try_inverse().unwrap() * tau;
        let err = r.tip_des - r.tip;
        worst = worst.max(err.norm());
        bound = bound.max(predicted.norm());
        // Pointwise: the deflection the gains predict, to 15 % of the largest.
        assert!(
            (err - predicted).norm() <= 0.15 * bound.max(1e-4),
            "t {}: error {err:?}, predicted {predicted:?}",
            r.t
        );
    }
    assert!(worst <= 1.15 * bound, "worst {worst} m, bound {bound} m");
    assert!(
        worst >= 0.5 * bound,
        "bound {bound} m far above the error {worst} m"
    );
    assert!(bound > 1e-3, "a bound that tests something: {bound} m");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A path out of the soil and back in: out of it, no force, not in soil; on
/// re-entry the ratchet's spring starts again at the entry point; the FEE
/// too lets go and takes hold.
#[test]
fn the_soil_lets_go_on_exit_and_holds_again_on_re_entry() {
    for model in ["ratchet", "fee"] {
        let mut sc = Scenario::paper_moving();
        sc.controller = ControllerKind::Pd;
        sc.set("soil.model", model).unwrap();
        sc.set("path.kind", "waypoints").unwrap();
        sc.set(
            "path.waypoints",
            "0, 1.0, -0.05, -100, 4, 0.9, -0.05, -100, 8, 0.85, 0.25, -110, \
             11, 0.80, -0.05, -100, 15, 0.70, -0.05, -100",
        )
        .unwrap();
        sc.set("path.hold", "0.5").unwrap();
        sc.set("sim.substeps", "auto").unwrap();
        let (recs, _) = run(&sc);
        let out: Vec<&StepRecord> = recs.iter().filter(|r| r.tip[1] > 0.01).collect();
        assert!(!out.is_empty(), "{model}: the tip left the soil");
        for r in &out {
            assert!(!r.in_soil, "{model}: in soil at t {} above ground", r.t);
            assert_eq!(
                r.force_bk,
                Vector2::zeros(),
                "{model}: force out of soil at t {}",
                r.t
            );
        }
        let left = recs.iter().position(|r| r.tip[1] > 0.01).unwrap();
        let back = left + recs[left..].iter().position(|r| r.in_soil).unwrap();
        let after = &recs[back..];
        assert!(
            after.iter().any(|r| r.force_bk.norm() > 1.0),
            "{model}: no force after re-entry"
        );
        if model == "ratchet" {
            // The set point starts at the tip where it went below ground.
            let e = recs[back].env;
            assert!(
                e[1] <= 0.0 && e[1] > -2e-3,
                "{model}: set point {e:?} at entry"
            );
            assert!(
                (e - recs[back].tip).norm() < 2e-3,
                "{model}: set point {e:?}"
            );
        }
    }
}

/// The FEE's rake turns with the bucket: a cut at a bucket angle is the
/// cut of a blade whose rake is turned by the same angle.
#[test]
fn the_fee_rake_follows_the_bucket() {
    use excav::soil::{Fee, FeeParams};
    let p = FeeParams {
        rake_angle_deg: 80.0,
        ..FeeParams::default()
    };
    let fee = Fee::try_new(p).unwrap();
    assert_eq!(fee.force_turned(0.1, 0.02, 0.0), fee.force(0.1, 0.02));
    for turn_deg in [-30.0f64, -10.0, 15.0] {
        let turned = fee.force_turned(0.1, 0.02, turn_deg.to_radians());
        let rake = Fee::try_new(FeeParams {
            rake_angle_deg: 80.0 + turn_deg,
            ..p
        })
        .unwrap()
        .force(0.1, 0.02);
        assert!(
            (turned.horizontal - rake.horizontal).abs() <= 1e-9 * rake.horizontal.abs(),
            "{turn_deg}: {} vs {}",
            turned.horizontal,
            rake.horizontal
        );
        assert!((turned.vertical - rake.vertical).abs() <= 1e-9 * rake.total);
    }
    // A steeper rake (bucket turned back) needs more force to cut.
    let back = fee.force_turned(0.1, 0.02, 0.3).horizontal;
    let fwd = fee.force_turned(0.1, 0.02, -0.3).horizontal;
    assert!(back > fee.force(0.1, 0.02).horizontal && fee.force(0.1, 0.02).horizontal > fwd);
    // Curled far past the domain, the rake is held at its edge.
    let curled = fee.force_turned(0.1, 0.02, -3.0);
    assert!(
        (curled.factors.n_gamma
            - fee
                .force_turned(0.1, 0.02, -70f64.to_radians())
                .factors
                .n_gamma)
            .abs()
            < 1e-9
    );
}

fn key_of(e: Error) -> String {
    match e {
        Error::InvalidParameter { key, .. } => key,
        other => panic!("not an invalid-parameter error: {other}"),
    }
}

#[test]
fn bad_paths_get_errors_naming_the_key() {
    let with = |sets: &[(&str, &str)]| {
        let mut sc = Scenario::paper_moving();
        for (k, v) in sets {
            sc.set(k, v).unwrap();
        }
        sc.validate()
    };
    let wp = ("path.kind", "waypoints");
    for (sets, key, says) in [
        (vec![wp], "path.waypoints", "at least 2 points"),
        (
            vec![wp, ("path.waypoints", "0, 1, -0.1, -90, 5, 0.9, -0.1")],
            "path.waypoints",
            "multiple of 4",
        ),
        (
            vec![
                wp,
                (
                    "path.waypoints",
                    "0, 1, -0.1, -90, 5, 0.9, -0.1, -90, 5, 0.8, -0.1, -90",
                ),
            ],
            "path.waypoints",
            "rising strictly",
        ),
        (
            vec![
                wp,
                ("path.waypoints", "0, 1, -0.1, -90, 0.1, 0.2, -0.1, -90"),
            ],
            "path.waypoints",
            "m/s",
        ),
        (
            vec![
                wp,
                ("path.waypoints", "0, 1, -0.1, -90, 5, 0.9, -0.1, -90"),
                ("path.depth", "0.2"),
            ],
            "path.depth",
            "path.kind = waypoints",
        ),
        (
            vec![("path.time_scale", "2")],
            "path.time_scale",
            "path.kind = trench",
        ),
        (vec![("path.kind", "file")], "path.file", "CSV"),
        (
            // Behind the base, the boom's angle wraps past 180°.
            vec![
                wp,
                (
                    "path.waypoints",
                    "0, -0.208, 1.382, 90, 10, -1.128, 0.610, 90",
                ),
            ],
            "path.waypoints",
            "one branch",
        ),
    ] {
        let e = with(&sets).unwrap_err();
        let text = e.to_string();
        assert_eq!(key_of(e), key, "{sets:?}: {text}");
        assert!(text.contains(says), "{sets:?}: {text}");
    }
    // Out of reach: the point and its time.
    let e = with(&[wp, ("path.waypoints", "0, 3.0, -0.1, -90, 5, 1, -0.1, -90")]).unwrap_err();
    assert!(
        matches!(e, Error::PathUnreachable { t, x, .. } if t == 0.0 && x == 3.0),
        "{e}"
    );
    // A missing path file: the file named.
    let e = with(&[("path.kind", "file"), ("path.file", "/nonexistent/p.csv")]).unwrap_err();
    assert!(
        matches!(&e, Error::Io { path, .. } if path.contains("p.csv")),
        "{e}"
    );
    // The built-in dig cycle is valid, and so kind = waypoints and file are accepted.
    Scenario::dig_cycle().validate().unwrap();
    assert_eq!(Scenario::dig_cycle().path.kind, PathKind::Waypoints);
}

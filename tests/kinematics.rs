//! Kinematics against independent facts: the tip Jacobian and J̇q̇ against
//! finite differences of forward kinematics (`Arm::tip`), the bucket-angle row
//! of the task Jacobian against differences of the bucket segment's direction,
//! joint positions against the link lengths and absolute angles, and inverse
//! kinematics by the round trip fk(ik(x, y, φ)) on both elbow branches, with
//! the branch identified geometrically (which side of the shoulder–wrist line
//! the elbow lies on), not from the code's own sign convention.
//!
//! Differences use the fourth-order five-point stencils with ε = 1e-3
//! (first derivative: truncation ~ε⁴ ≈ 1e-12, rounding ~1e-16/ε ≈ 1e-13) and
//! ε = 1e-2 (second derivative: truncation ~ε⁴ ≈ 1e-8, rounding ~1e-16/ε² ≈
//! 1e-12), relative to the arm's reach.

mod common;
use common::SplitMix64;
use excav::{Arm, ArmParams, Elbow, Error};
use nalgebra::{Vector2, Vector3};
use std::f64::consts::PI;

impl SplitMix64 {
    /// Default arm half the time, otherwise random geometry (masses do not
    /// enter kinematics but are randomised too).
    fn arm(&mut self, trial: usize) -> Arm {
        if trial.is_multiple_of(2) {
            return Arm::default();
        }
        Arm::try_new(self.arm_params_with_gravity(9.81)).unwrap()
    }
}

const EPS1: f64 = 1e-3;
const EPS2: f64 = 1e-2;

/// f'(0), fourth-order five-point stencil.
fn d1(f: impl Fn(f64) -> Vector2<f64>, h: f64) -> Vector2<f64> {
    (-f(2.0 * h) + f(h) * 8.0 - f(-h) * 8.0 + f(-2.0 * h)) / (12.0 * h)
}

/// f''(0), fourth-order five-point stencil.
fn d2(f: impl Fn(f64) -> Vector2<f64>, h: f64) -> Vector2<f64> {
    (-f(2.0 * h) + f(h) * 16.0 - f(0.0) * 30.0 + f(-h) * 16.0 - f(-2.0 * h)) / (12.0 * h * h)
}

/// Wraps an angle to (−π, π].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

fn reach(arm: &Arm) -> f64 {
    arm.lengths().iter().sum()
}

#[test]
fn tip_jacobian_matches_differences_of_forward_kinematics() {
    let mut rng = SplitMix64(0x6b1_0001);
    for trial in 0..300 {
        let arm = rng.arm(trial);
        let q = rng.vec3(-PI, PI);
        let j = arm.jacobian(&q);
        for c in 0..3 {
            let fd = d1(|s| arm.tip(&(q + Vector3::ith(c, s))), EPS1);
            let col = j.column(c).into_owned();
            assert!(
                (col - fd).amax() < 1e-10 * reach(&arm),
                "trial {trial}, column {c}: J = {col}, differences {fd}"
            );
        }
    }
}

#[test]
fn jdot_qdot_is_second_derivative_of_tip_along_the_motion() {
    // Along θ(t) = θ + t θ̇ (θ̈ = 0) the tip acceleration is exactly J̇θ̇.
    let mut rng = SplitMix64(0x6b1_0002);
    for trial in 0..300 {
        let arm = rng.arm(trial);
        let q = rng.vec3(-PI, PI);
        let qd = rng.vec3(-3.0, 3.0);
        let a = arm.jdot_qdot(&q, &qd);
        let fd = d2(|s| arm.tip(&(q + qd * s)), EPS2);
        let scale = reach(&arm) * (1.0 + qd.norm_squared()) * (1.0 + qd.norm_squared());
        assert!(
            (a - fd).amax() < 1e-7 * scale,
            "trial {trial}: J̇q̇ = {a}, differences {fd}"
        );
        // And the tip velocity is J q̇ (first derivative along the motion).
        let v = d1(|s| arm.tip(&(q + qd * s)), EPS1);
        assert!((arm.jacobian(&q) * qd - v).amax() < 1e-9 * scale);
    }
}

#[test]
fn task_jacobian_rows() {
    // Rows 1–2 are the tip Jacobian; row 3 is ∂φ3/∂θ with φ3 measured as the
    // direction of the bucket segment wrist → tip.
    let mut rng = SplitMix64(0x6b1_0003);
    for trial in 0..300 {
        let arm = rng.arm(trial);
        let q = rng.vec3(-PI, PI);
        let jt = arm.task_jacobian(&q);
        let j = arm.jacobian(&q);
        for r in 0..2 {
            for c in 0..3 {
                assert_eq!(jt[(r, c)], j[(r, c)]);
            }
        }
        let bucket_dir = |q: &Vector3<f64>| {
            let p = arm.joint_positions(q);
            let d = p[3] - p[2];
            d[1].atan2(d[0])
        };
        let phi0 = bucket_dir(&q);
        for c in 0..3 {
            // Unwrap relative to the centre so a ±π jump does not spoil the stencil.
            let f = |s: f64| Vector2::new(wrap(bucket_dir(&(q + Vector3::ith(c, s))) - phi0), 0.0);
            let fd = d1(f, EPS1)[0];
            assert!(
                (jt[(2, c)] - fd).abs() < 1e-9,
                "trial {trial}: ∂φ3/∂θ{} = {}, differences {fd}",
                c + 1,
                jt[(2, c)]
            );
        }
    }
}

#[test]
fn joint_positions_follow_link_geometry() {
    let mut rng = SplitMix64(0x6b1_0004);
    for trial in 0..300 {
        let arm = rng.arm(trial);
        let l = arm.lengths();
        let q = rng.vec3(-2.0 * PI, 2.0 * PI);
        let p = arm.joint_positions(&q);
        assert_eq!(p[0], Vector2::zeros(), "the base is at the origin");
        let tip = arm.tip(&q);
        assert!(
            (p[3] - tip).amax() < 1e-14 * reach(&arm),
            "last joint point is the tip"
        );
        let phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        for k in 0..3 {
            let seg = p[k + 1] - p[k];
            assert!((seg.norm() - l[k]).abs() < 1e-13 * l[k], "link {k} length");
            let expect = Vector2::new(phi[k].cos(), phi[k].sin()) * l[k];
            assert!((seg - expect).amax() < 1e-13 * l[k], "link {k} direction");
        }
    }
}

/// Which side of the shoulder → wrist line the elbow is on: > 0 left of it
/// (above it for a wrist to the right of the shoulder).
fn elbow_side(arm: &Arm, q: &Vector3<f64>) -> f64 {
    let p = arm.joint_positions(q);
    let (w, e) = (p[2], p[1]);
    w[0] * e[1] - w[1] * e[0]
}

/// The elbow branch the pose `q` is on, from the geometry ([`elbow_side`]).
fn branch_of(arm: &Arm, q: &Vector3<f64>) -> Elbow {
    if elbow_side(arm, q) > 0.0 {
        Elbow::Up
    } else {
        Elbow::Down
    }
}

#[test]
fn ik_round_trip_on_both_branches() {
    let mut rng = SplitMix64(0x6b1_0005);
    let mut checked = 0;
    for trial in 0..2000 {
        let arm = rng.arm(trial);
        let [l1, l2, l3] = arm.lengths();
        // A reachable target: wrist point inside the two-link annulus, away
        // from its rims (where the branches merge).
        let r_in = (l1 - l2).abs();
        let r_out = l1 + l2;
        let r = rng.range(r_in + 0.02 * r_out, 0.98 * r_out);
        let ang = rng.range(-PI, PI);
        let phi = rng.range(-PI, PI);
        let wrist = Vector2::new(r * ang.cos(), r * ang.sin());
        let x = wrist[0] + l3 * phi.cos();
        let y = wrist[1] + l3 * phi.sin();
        for elbow in [Elbow::Up, Elbow::Down] {
            let q = arm.ik(x, y, phi, elbow).unwrap();
            let tip = arm.tip(&q);
            assert!(
                (tip - Vector2::new(x, y)).amax() < 1e-12 * reach(&arm),
                "trial {trial} {elbow:?}: fk(ik) = {tip}, target ({x}, {y})"
            );
            let bucket = q[0] + q[1] + q[2];
            assert!(
                wrap(bucket - phi).abs() < 1e-12,
                "bucket angle {bucket} vs {phi}"
            );
            // Branch: Up has θ2 < 0 and, for a wrist to the right, the elbow
            // above the shoulder–wrist line; Down the mirror image.
            let side = elbow_side(&arm, &q);
            let sign = if elbow == Elbow::Up { 1.0 } else { -1.0 };
            assert!(
                sign * side > 0.0,
                "trial {trial} {elbow:?}: elbow on the wrong side"
            );
            assert!(-sign * q[1] > 0.0, "trial {trial} {elbow:?}: θ2 = {}", q[1]);
            if wrist[0] > 0.0 {
                // For a reach to the right, "left of the line" means above it.
                let e = arm.joint_positions(&q)[1];
                let line_y = wrist[1] * e[0] / wrist[0];
                assert!(sign * (e[1] - line_y) > 0.0);
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 4000);
}

#[test]
fn ik_recovers_the_pose_it_came_from() {
    // fk then ik on the branch the pose is on gives the pose back (mod 2π).
    let mut rng = SplitMix64(0x6b1_0006);
    for trial in 0..1000 {
        let arm = rng.arm(trial);
        let q = rng.vec3(-PI, PI);
        if q[1].sin().abs() < 0.05 {
            continue; // near-stretched: the branches merge
        }
        let tip = arm.tip(&q);
        let phi = q[0] + q[1] + q[2];
        let elbow = branch_of(&arm, &q);
        let back = arm.ik(tip[0], tip[1], phi, elbow).unwrap();
        for i in 0..3 {
            assert!(
                wrap(back[i] - q[i]).abs() < 1e-9,
                "trial {trial}: ik(fk(q)) = {back}, q = {q}"
            );
        }
    }
}

#[test]
fn paper_start_pose_is_elbow_up() {
    // The trench start (1.0, −0.15) with the bucket pointing down, on the
    // default branch: the tip lands on the point and the elbow is above.
    let arm = Arm::default();
    let phi = -PI / 2.0;
    let q = arm.ik(1.0, -0.15, phi, Elbow::Up).unwrap();
    assert!((arm.tip(&q) - Vector2::new(1.0, -0.15)).amax() < 1e-14);
    assert!(q[1] < 0.0);
    let p = arm.joint_positions(&q);
    // The wrist is straight above the tip, 0.2 m up (bucket pointing down).
    assert!((p[2] - Vector2::new(1.0, 0.05)).amax() < 1e-14);
    assert!(
        p[1][1] > 0.05 * p[1][0] / 1.0,
        "elbow above the shoulder–wrist line"
    );
}

#[test]
fn ik_refuses_unreachable_points() {
    let mut rng = SplitMix64(0x6b1_0007);
    let arms = [
        Arm::default(),
        // Unequal links leave a hole around the shoulder as well.
        Arm::try_new(ArmParams {
            link_length: [1.2, 0.5, 0.2],
            ..ArmParams::default()
        })
        .unwrap(),
    ];
    for arm in arms {
        let [l1, l2, l3] = arm.lengths();
        for _ in 0..500 {
            let phi = rng.range(-PI, PI);
            let ang = rng.range(-PI, PI);
            let outer = rng.range(1.001, 3.0) * (l1 + l2);
            let mut radii = vec![outer];
            if (l1 - l2).abs() > 0.0 {
                radii.push(rng.range(0.0, 0.999) * (l1 - l2).abs());
            }
            for r in radii {
                let x = r * ang.cos() + l3 * phi.cos();
                let y = r * ang.sin() + l3 * phi.sin();
                for elbow in [Elbow::Up, Elbow::Down] {
                    match arm.ik(x, y, phi, elbow) {
                        Err(Error::PathUnreachable {
                            x: ex,
                            y: ey,
                            phi: ep,
                            ..
                        }) => {
                            assert_eq!((ex, ey, ep), (x, y, phi));
                        }
                        other => panic!("wrist radius {r}: expected unreachable, got {other:?}"),
                    }
                }
            }
        }
        // Non-finite input is refused too, not turned into NaN angles.
        assert!(arm.ik(f64::NAN, 0.0, 0.0, Elbow::Up).is_err());
    }
}

#[test]
fn angle_errors_are_the_ik_angles_less_the_pose_without_wrapping() {
    // θ_c − θ by angle differences against the pose the IK came from: it is
    // the perturbation δ itself (up to the IK's rounding), and exactly what
    // `angles() − q` gives (no 2π jump) whenever it answers; it declines
    // only when an absolute-angle difference exceeds atan(7/16) or the pose
    // is near atan2's branch cut.
    use excav::arm::Trig;
    let mut rng = SplitMix64(0x6b1_0009);
    let (mut answered, mut declined) = (0, 0);
    for trial in 0..4000 {
        let arm = rng.arm(trial);
        let q = rng.vec3(-PI, PI);
        let scale = [0.001, 0.05, 0.6][trial % 3];
        let q_c = q + rng.vec3(-scale, scale);
        if q_c[1].sin().abs() < 0.05 {
            continue; // near-stretched: the branches merge
        }
        let elbow = branch_of(&arm, &q_c);
        let tip = arm.tip(&q_c);
        let phi = q_c[0] + q_c[1] + q_c[2];
        let sol = arm
            .ik_solve(tip[0], tip[1], phi, phi.sin_cos(), elbow)
            .unwrap();
        let abs_diff = |k: usize| wrap(q_c.rows(0, k + 1).sum() - q.rows(0, k + 1).sum());
        match sol.angle_errors(&q, &Trig::new(&q)) {
            Some(e) => {
                answered += 1;
                let via_atan2 = sol.angles() - q;
                assert!(
                    (e - via_atan2).amax() < 1e-14,
                    "trial {trial}: {e} vs angles() − q = {via_atan2}"
                );
                for i in 0..3 {
                    assert!(
                        (e[i] - wrap(q_c[i] - q[i])).abs() < 1e-9,
                        "trial {trial}: error {e} for δ = {}",
                        q_c - q
                    );
                }
            }
            None => {
                declined += 1;
                let big = (0..2).any(|k| abs_diff(k).abs() > (7.0f64 / 16.0).atan() - 1e-9);
                let cut = (0..2).any(|i| (q[i] + wrap(q_c[i] - q[i])).abs() > PI - 1e-6);
                assert!(
                    big || cut,
                    "trial {trial}: declined at q = {q}, q_c = {q_c}"
                );
            }
        }
    }
    // Most small perturbations are answered; the large ones and the poses
    // near the cut exercise the fallback.
    assert!(
        answered > 2000 && declined > 200,
        "{answered} answered, {declined} declined"
    );
}

#[test]
fn ik_rates_are_the_derivative_of_ik_along_the_velocity() {
    // θ̇ = rates(v) against differences of ik(x + s v) in s, and the tip
    // velocity J θ̇ = v with the bucket angle held (Σ θ̇ = 0).
    let mut rng = SplitMix64(0x6b1_000a);
    let mut checked = 0;
    for trial in 0..1000 {
        let arm = rng.arm(trial);
        let q = rng.vec3(-PI, PI);
        // Away from the stretched and folded elbow, where the rates and
        // their curvature blow up (the five-point truncation ~ ε⁴ θ⁽⁵⁾).
        if q[1].sin().abs() < 0.3 {
            continue;
        }
        let elbow = branch_of(&arm, &q);
        let tip = arm.tip(&q);
        let phi = q[0] + q[1] + q[2];
        let v = rng.vec2(-1.0, 1.0);
        let sol = arm
            .ik_solve(tip[0], tip[1], phi, phi.sin_cos(), elbow)
            .unwrap();
        let qd = sol.rates(v[0], v[1]).unwrap();
        let at = |s: f64| {
            let p = tip + v * s;
            let a = arm.ik(p[0], p[1], phi, elbow).unwrap();
            Vector2::new(wrap(a[0] - q[0]), wrap(a[1] - q[1]))
        };
        let fd = d1(at, 1e-4);
        let scale = 1.0 + qd.amax();
        assert!(
            (Vector2::new(qd[0], qd[1]) - fd).amax() < 1e-8 * scale,
            "trial {trial}: rates {qd} vs differences {fd}"
        );
        assert!((qd[0] + qd[1] + qd[2]).abs() < 1e-12 * scale);
        let tip_vel = arm.jacobian(&q) * qd;
        assert!(
            (tip_vel - v).amax() < 1e-11 * scale,
            "trial {trial}: J θ̇ = {tip_vel}, v = {v}"
        );
        checked += 1;
    }
    assert!(checked > 500, "{checked}");
    // The stretched elbow has no rates.
    let arm = Arm::default();
    let [l1, l2, l3] = arm.lengths();
    let sol = arm
        .ik_solve(l1 + l2 + l3, 0.0, 0.0, (0.0, 1.0), Elbow::Up)
        .unwrap();
    assert!(sol.rates(0.1, 0.0).is_none());
}

//! Arm dynamics (Eq. 7) against an independent Lagrangian: M(q), C(q,q̇)q̇ and
//! G(q) are compared with finite differences of L = T − V written here from the
//! link geometry alone (rods, point masses, absolute angles), not from the
//! core's a_jk / b_k coefficients; the structure (SPD M, skew Ṁ − 2C) and the
//! conservation of energy by the free arm are checked on top.
//!
//! Tolerances follow from the difference schemes: T is exactly quadratic in q̇,
//! so its Hessian in q̇ by polarisation with unit steps is exact up to rounding
//! (~1e-15 relative); derivatives in q use the fourth-order five-point stencil
//! with ε = 1e-3 (truncation ~ε⁴ ≈ 1e-12, rounding ~1e-16/ε ≈ 1e-13, relative).

mod common;
use common::SplitMix64;
use excav::arm::{ArmEval, accel_phi, joint_from_absolute};
use excav::{Arm, ArmParams, Rk4};
use nalgebra::{Matrix2x3, Matrix3, SVector, Vector2, Vector3};

type State = SVector<f64, 6>;

impl SplitMix64 {
    /// Uniform in [lo, hi).
    /// A random direction scaled to norm `n`.
    fn vec3_norm(&mut self, n: f64) -> Vector3<f64> {
        loop {
            let v = self.vec3(-1.0, 1.0);
            let r = v.norm();
            if r > 0.1 && r <= 1.0 {
                return v * (n / r);
            }
        }
    }

    fn arm_params(&mut self) -> ArmParams {
        let mut p = self.arm_params_with_gravity(0.0);
        p.gravity = self.range(0.0, 20.0); // drawn last, as before
        p
    }
}

/// The independent model: geometry and masses only, plus an optional
/// anisotropic point mass carried at the tip (kg along x and y).
#[derive(Clone, Copy)]
struct Model {
    p: ArmParams,
    tip_mass: [f64; 2],
}

impl Model {
    fn new(p: ArmParams) -> Self {
        Model {
            p,
            tip_mass: [0.0, 0.0],
        }
    }

    /// Joint points P0..P3 (base, elbow, wrist, tip) and their velocities.
    fn points(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
    ) -> ([Vector2<f64>; 4], [Vector2<f64>; 4]) {
        let phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        let w = [qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]];
        let mut p = [Vector2::zeros(); 4];
        let mut v = [Vector2::zeros(); 4];
        for k in 0..3 {
            let l = self.p.link_length[k];
            let e = Vector2::new(phi[k].cos(), phi[k].sin());
            let e_perp = Vector2::new(-phi[k].sin(), phi[k].cos());
            p[k + 1] = p[k] + e * l;
            v[k + 1] = v[k] + e_perp * (l * w[k]);
        }
        (p, v)
    }

    /// Kinetic energy: uniform rods (COM at l/2, I = m l²/12), joint point
    /// masses at the base / end of link 1 / end of link 2, the tip mass.
    fn kinetic(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
        let (_, v) = self.points(q, qd);
        let w = [qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]];
        let phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        let mut t = 0.0;
        for k in 0..3 {
            let (m, l) = (self.p.link_mass[k], self.p.link_length[k]);
            let e_perp = Vector2::new(-phi[k].sin(), phi[k].cos());
            let v_com = v[k] + e_perp * (0.5 * l * w[k]);
            t += 0.5 * m * v_com.norm_squared() + 0.5 * (m * l * l / 12.0) * w[k] * w[k];
            // Joint point mass k sits at P_k (the base for k = 0).
            t += 0.5 * self.p.joint_mass[k] * v[k].norm_squared();
        }
        t += 0.5 * (self.tip_mass[0] * v[3][0] * v[3][0] + self.tip_mass[1] * v[3][1] * v[3][1]);
        t
    }

    /// Potential energy g Σ m y (zero at y = 0).
    fn potential(&self, q: &Vector3<f64>) -> f64 {
        let (p, _) = self.points(q, &Vector3::zeros());
        let phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        let mut v = 0.0;
        for k in 0..3 {
            let (m, l) = (self.p.link_mass[k], self.p.link_length[k]);
            v += m * (p[k][1] + 0.5 * l * phi[k].sin());
            v += self.p.joint_mass[k] * p[k][1];
        }
        self.p.gravity * v
    }

    fn tip(&self, q: &Vector3<f64>) -> Vector2<f64> {
        self.points(q, &Vector3::zeros()).0[3]
    }

    /// M = ∂²T/∂q̇² by polarisation with unit steps (exact for a quadratic form).
    fn mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let e = |i: usize| Vector3::ith(i, 1.0);
        let mut m = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                let t = |v: Vector3<f64>| self.kinetic(q, &v);
                m[(i, j)] =
                    (t(e(i) + e(j)) - t(e(i) - e(j)) - t(-e(i) + e(j)) + t(-e(i) - e(j))) / 4.0;
            }
        }
        m
    }

    /// ∂T/∂q̇ by a central difference with a unit step (exact: T is quadratic in q̇).
    fn momentum(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| {
            let e = Vector3::ith(i, 1.0);
            (self.kinetic(q, &(qd + e)) - self.kinetic(q, &(qd - e))) / 2.0
        })
    }

    /// G = ∂V/∂q.
    fn gravity(&self, q: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| d5(|s| self.potential(&(q + Vector3::ith(i, s))), EPS))
    }

    /// C q̇ = (∂²T/∂q̇∂q) q̇ − ∂T/∂q: the first term is the derivative of the
    /// momentum along q̇ in q, the second a gradient in q.
    fn coriolis(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
        let dp = Vector3::from_fn(|i, _| d5(|s| self.momentum(&(q + qd * s), qd)[i], EPS));
        let dt_dq =
            Vector3::from_fn(|i, _| d5(|s| self.kinetic(&(q + Vector3::ith(i, s)), qd), EPS));
        dp - dt_dq
    }

    /// Tip Jacobian by differences of the tip position.
    fn jacobian(&self, q: &Vector3<f64>) -> Matrix2x3<f64> {
        let mut j = Matrix2x3::zeros();
        for c in 0..3 {
            for r in 0..2 {
                j[(r, c)] = d5(|s| self.tip(&(q + Vector3::ith(c, s)))[r], EPS);
            }
        }
        j
    }
}

/// Step of the five-point stencils.
const EPS: f64 = 1e-3;

/// f'(0) by the fourth-order five-point central stencil.
fn d5(f: impl Fn(f64) -> f64, h: f64) -> f64 {
    (-f(2.0 * h) + 8.0 * f(h) - 8.0 * f(-h) + f(-2.0 * h)) / (12.0 * h)
}

fn max_abs3(m: &Matrix3<f64>) -> f64 {
    m.iter().fold(0.0_f64, |a, v| a.max(v.abs()))
}

#[test]
fn spec_check_values_at_zero() {
    // docs/conventions.md, printed to 6 decimals (rounding ≤ 5e-7).
    let expect_m = Matrix3::new(
        10.29, 3.823333, 0.106667, 3.823333, 1.773333, 0.056667, 0.106667, 0.056667, 0.006667,
    );
    let expect_g = Vector3::new(66.708, 20.1105, 0.4905);
    let arm = Arm::default();
    let model = Model::new(ArmParams::default());
    let q = Vector3::zeros();
    let m_core = arm.mass_matrix(&q);
    let m_indep = model.mass_matrix(&q);
    assert!(
        max_abs3(&(m_core - expect_m)) < 1e-6,
        "core M(0) = {m_core}"
    );
    assert!(
        max_abs3(&(m_indep - expect_m)) < 1e-6,
        "test model M(0) = {m_indep}"
    );
    let g_core = arm.gravity(&q);
    let g_indep = model.gravity(&q);
    assert!((g_core - expect_g).amax() < 1e-9, "core G(0) = {g_core}");
    assert!(
        (g_indep - expect_g).amax() < 1e-8,
        "test model G(0) = {g_indep}"
    );
}

#[test]
fn mass_matrix_is_hessian_of_kinetic_energy() {
    let mut rng = SplitMix64(0x5eed_0001);
    for trial in 0..200 {
        let p = if trial < 50 {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let model = Model::new(p);
        let q = rng.vec3(-std::f64::consts::PI, std::f64::consts::PI);
        let m = arm.mass_matrix(&q);
        let m_ref = model.mass_matrix(&q);
        let scale = max_abs3(&m_ref);
        assert!(
            max_abs3(&(m - m_ref)) < 1e-12 * scale,
            "trial {trial}: M = {m}, reference {m_ref}"
        );
        // And the energy helpers agree with the independent energies.
        let qd = rng.vec3(-2.0, 2.0);
        let t_ref = model.kinetic(&q, &qd);
        assert!((arm.kinetic_energy(&q, &qd) - t_ref).abs() < 1e-12 * (1.0 + t_ref));
        let v_ref = model.potential(&q);
        let v_scale = 1.0 + p.gravity * 10.0 * p.link_length.iter().sum::<f64>();
        assert!((arm.potential_energy(&q) - v_ref).abs() < 1e-12 * v_scale);
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = SplitMix64(0x5eed_0002);
    for trial in 0..500_u32 {
        let p = if trial.is_multiple_of(2) {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let q = rng.vec3(-10.0, 10.0);
        let m = arm.mass_matrix(&q);
        assert!(
            max_abs3(&(m - m.transpose())) <= 1e-14 * max_abs3(&m),
            "M not symmetric: {m}"
        );
        let eig = m.symmetric_eigenvalues();
        assert!(
            eig.min() > 0.0,
            "trial {trial}: eigenvalues {eig} at q = {q}"
        );
        assert!(m.cholesky().is_some());
    }
}

#[test]
fn gravity_is_gradient_of_potential() {
    let mut rng = SplitMix64(0x5eed_0003);
    for trial in 0..200 {
        let p = if trial < 50 {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let model = Model::new(p);
        let q = rng.vec3(-std::f64::consts::PI, std::f64::consts::PI);
        let g = arm.gravity(&q);
        let g_ref = model.gravity(&q);
        // Scale of G: g × total mass × total length.
        let scale = p.gravity
            * (p.link_mass.iter().sum::<f64>() + p.joint_mass.iter().sum::<f64>())
            * p.link_length.iter().sum::<f64>();
        assert!(
            (g - g_ref).amax() < 1e-9 * (1.0 + scale),
            "trial {trial}: G = {g}, reference {g_ref}"
        );
    }
}

#[test]
fn coriolis_vector_matches_lagrangian() {
    let mut rng = SplitMix64(0x5eed_0004);
    for trial in 0..200 {
        let p = if trial < 50 {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let model = Model::new(p);
        let q = rng.vec3(-std::f64::consts::PI, std::f64::consts::PI);
        let qd = rng.vec3(-3.0, 3.0);
        let c = arm.coriolis(&q, &qd);
        let c_ref = model.coriolis(&q, &qd);
        let scale = max_abs3(&model.mass_matrix(&q)) * qd.norm_squared();
        assert!(
            (c - c_ref).amax() < 1e-9 * (1.0 + scale),
            "trial {trial}: Cq̇ = {c}, reference {c_ref}"
        );
        // Matrix form reproduces the vector.
        let cm = arm.coriolis_matrix(&q, &qd) * qd;
        assert!(
            (cm - c).amax() <= 1e-12 * (1.0 + c.amax()),
            "C(q,q̇)q̇ = {cm} vs {c}"
        );
    }
}

#[test]
fn mdot_minus_two_c_is_skew_symmetric() {
    let mut rng = SplitMix64(0x5eed_0005);
    for trial in 0..200 {
        let p = if trial < 50 {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let model = Model::new(p);
        let q = rng.vec3(-std::f64::consts::PI, std::f64::consts::PI);
        let qd = rng.vec3(-3.0, 3.0);
        // Ṁ = dM/dt along q̇ (from the independent model).
        let mut mdot = Matrix3::zeros();
        for r in 0..3 {
            for c in 0..3 {
                mdot[(r, c)] = d5(|s| model.mass_matrix(&(q + qd * s))[(r, c)], EPS);
            }
        }
        let s = mdot - 2.0 * arm.coriolis_matrix(&q, &qd);
        let scale = max_abs3(&model.mass_matrix(&q)) * qd.amax();
        assert!(
            max_abs3(&(s + s.transpose())) < 1e-9 * (1.0 + scale),
            "trial {trial}: Ṁ − 2C = {s}"
        );
        // Equivalently, xᵀ(Ṁ − 2C)x = 0 for any x.
        let x = rng.vec3(-1.0, 1.0);
        assert!(x.dot(&(s * x)).abs() < 1e-9 * (1.0 + scale));
    }
}

#[test]
fn forward_dynamics_solves_lagranges_equations() {
    // M q̈ + C q̇ + G = τ − Jᵀ f with every term from the independent model.
    let mut rng = SplitMix64(0x5eed_0006);
    for trial in 0..200 {
        let p = if trial < 50 {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let model = Model::new(p);
        let q = rng.vec3(-std::f64::consts::PI, std::f64::consts::PI);
        let qd = rng.vec3(-3.0, 3.0);
        let tau = rng.vec3(-50.0, 50.0);
        let f = Vector2::new(rng.range(-100.0, 100.0), rng.range(-100.0, 100.0));
        let qdd = arm.forward_dynamics(&q, &qd, &tau, &f).unwrap();
        let m = model.mass_matrix(&q);
        let res = m * qdd + model.coriolis(&q, &qd) + model.gravity(&q) - tau
            + model.jacobian(&q).transpose() * f;
        let scale = tau.amax() + 100.0 * p.link_length.iter().sum::<f64>() + 100.0 * p.gravity;
        assert!(res.amax() < 1e-9 * scale, "trial {trial}: residual {res}");
    }
}

#[test]
fn added_tip_mass_matches_lagrangian_with_tip_point_mass() {
    // The carried soil is a point mass diag(M_x, M_y) at the tip: the core's
    // (H + JᵀM_sJ)φ̈ = … − Jᵀ(M_s J̇θ̇ + f) must be Lagrange's equations of the
    // arm plus that mass.
    let mut rng = SplitMix64(0x5eed_0007);
    for trial in 0..200 {
        let p = if trial < 50 {
            ArmParams::default()
        } else {
            rng.arm_params()
        };
        let arm = Arm::try_new(p).unwrap();
        let m_add = Vector2::new(rng.range(0.0, 300.0), rng.range(0.0, 300.0));
        let model = Model {
            p,
            tip_mass: [m_add[0], m_add[1]],
        };
        let q = rng.vec3(-std::f64::consts::PI, std::f64::consts::PI);
        let qd = rng.vec3(-3.0, 3.0);
        let tau = rng.vec3(-50.0, 50.0);
        let f = Vector2::new(rng.range(-100.0, 100.0), rng.range(-100.0, 100.0));
        let mut e = ArmEval::default();
        arm.eval(&q, &qd, &mut e);
        let qdd = joint_from_absolute(&accel_phi(&e, &tau, &m_add, &f).unwrap());
        let m = model.mass_matrix(&q);
        let res = m * qdd + model.coriolis(&q, &qd) + model.gravity(&q) - tau
            + model.jacobian(&q).transpose() * f;
        let scale = tau.amax()
            + 100.0 * p.link_length.iter().sum::<f64>()
            + 100.0 * p.gravity
            + max_abs3(&m) * (1.0 + qd.norm_squared());
        assert!(res.amax() < 1e-9 * scale, "trial {trial}: residual {res}");
    }
}

/// Integrates the free arm (optionally carrying a tip mass; no soil force,
/// no torque) with RK4 at step `h` for 10 s and returns the worst
/// |E(t) − E(0)| / (E(0) − V_min) over all steps, E = T + V from the
/// independent model and V_min the potential with every link hanging straight
/// down (so the denominator is E(0) itself when gravity is off).
fn energy_drift(
    p: ArmParams,
    tip_mass: [f64; 2],
    q0: Vector3<f64>,
    qd0: Vector3<f64>,
    h: f64,
) -> f64 {
    let arm = Arm::try_new(p).unwrap();
    let model = Model { p, tip_mass };
    let m_add = Vector2::new(tip_mass[0], tip_mass[1]);
    let energy = |x: &State| {
        let q = x.fixed_rows::<3>(0).into_owned();
        let qd = x.fixed_rows::<3>(3).into_owned();
        model.kinetic(&q, &qd) + model.potential(&q)
    };
    let mut rhs = |_t: f64, x: &State, dx: &mut State| {
        let q = x.fixed_rows::<3>(0).into_owned();
        let qd = x.fixed_rows::<3>(3).into_owned();
        let qdd = if m_add == Vector2::zeros() {
            arm.forward_dynamics(&q, &qd, &Vector3::zeros(), &Vector2::zeros())
                .unwrap()
        } else {
            let mut e = ArmEval::default();
            arm.eval(&q, &qd, &mut e);
            joint_from_absolute(
                &accel_phi(&e, &Vector3::zeros(), &m_add, &Vector2::zeros()).unwrap(),
            )
        };
        dx.fixed_rows_mut::<3>(0).copy_from(&qd);
        dx.fixed_rows_mut::<3>(3).copy_from(&qdd);
    };
    let mut x = State::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&q0);
    x.fixed_rows_mut::<3>(3).copy_from(&qd0);
    let e0 = energy(&x);
    let v_min = model.potential(&Vector3::new(-std::f64::consts::FRAC_PI_2, 0.0, 0.0));
    let scale = e0 - v_min;
    assert!(scale > 0.0);
    let mut rk4 = Rk4::<6>::new();
    let n = (10.0 / h).round() as usize;
    let mut worst = 0.0_f64;
    for k in 0..n {
        rk4.step(&mut rhs, k as f64 * h, h, &mut x);
        worst = worst.max((energy(&x) - e0).abs() / scale);
    }
    worst
}

// RK4 on an oscillation of frequency ω loses a relative energy of about
// (ωh)⁶/72 per step (|R(iωh)|² = 1 − (ωh)⁶/72 + …). The free arm started at
// |q̇| ≈ 1 rad/s reaches joint rates of a few rad/s (the light bucket whips
// faster), so over 10⁴ steps of 1 ms the drift should be ~1e-11 to 1e-9:
// 1e-8 leaves margin, while a non-conservative term in the dynamics would
// show up at O(1e-3) or more.

/// Six trials from `seed`: per trial the arm `arm(trial, rng)`, the carried
/// tip mass `tip_mass(rng)`, the start pose `q0(rng)` and rates of norm `rate`
/// (drawn in that order) are integrated at step `h`; each must keep the
/// relative energy drift below 1e-8.
fn assert_energy_conserved(
    seed: u64,
    arm: impl Fn(usize, &mut SplitMix64) -> ArmParams,
    tip_mass: impl Fn(&mut SplitMix64) -> [f64; 2],
    q0: impl Fn(&mut SplitMix64) -> Vector3<f64>,
    rate: f64,
    h: f64,
) {
    let mut rng = SplitMix64(seed);
    for trial in 0..6 {
        let p = arm(trial, &mut rng);
        let m = tip_mass(&mut rng);
        let q = q0(&mut rng);
        let qd = rng.vec3_norm(rate);
        let drift = energy_drift(p, m, q, qd, h);
        assert!(
            drift < 1e-8,
            "trial {trial}: relative energy drift {drift:e}"
        );
    }
}

/// Table 2 for the first two trials, then random arms.
fn table2_then_random(trial: usize, rng: &mut SplitMix64) -> ArmParams {
    if trial < 2 {
        ArmParams::default()
    } else {
        rng.arm_params()
    }
}

fn no_tip_mass(_: &mut SplitMix64) -> [f64; 2] {
    [0.0, 0.0]
}

fn any_pose(rng: &mut SplitMix64) -> Vector3<f64> {
    rng.vec3(-std::f64::consts::PI, std::f64::consts::PI)
}

#[test]
fn free_arm_without_gravity_conserves_kinetic_energy() {
    let weightless = |trial, rng: &mut SplitMix64| ArmParams {
        gravity: 0.0,
        ..table2_then_random(trial, rng)
    };
    assert_energy_conserved(0x5eed_0008, weightless, no_tip_mass, any_pose, 1.0, 1e-3);
}

#[test]
fn free_arm_under_gravity_conserves_total_energy() {
    // Swinging about the hanging pose: a free fall from an arbitrary pose
    // whips the bucket to ~100 rad/s, where 1 ms is no longer a fine step
    // (see the note above), so the random poses are taken near hanging;
    // arbitrary poses are covered at a finer step below.
    let near_hanging = |rng: &mut SplitMix64| {
        Vector3::new(-std::f64::consts::FRAC_PI_2, 0.0, 0.0) + rng.vec3(-0.3, 0.3)
    };
    assert_energy_conserved(
        0x5eed_0009,
        table2_then_random,
        no_tip_mass,
        near_hanging,
        1.0,
        1e-3,
    );
}

#[test]
fn arm_carrying_tip_mass_conserves_energy() {
    // The carried-soil term alone (no B, K) is conservative: this checks the
    // J̇θ̇ term of the added mass. Table 3's 200 kg on a 0.2 m, 0.5 kg bucket
    // makes the light links whip when the arm passes near a singular pose, so
    // the rates are kept at digging scale (0.1 rad/s) and the step at 0.5 ms.
    let weightless_table2 = |_, _: &mut SplitMix64| ArmParams {
        gravity: 0.0,
        ..ArmParams::default()
    };
    let carried = |rng: &mut SplitMix64| [200.0, rng.range(0.0, 50.0)];
    assert_energy_conserved(0x5eed_000a, weightless_table2, carried, any_pose, 0.1, 5e-4);
}

#[test]
fn free_fall_from_arbitrary_poses_conserves_total_energy() {
    // From arbitrary poses the arm falls and the bucket whips at up to
    // ~100 rad/s; at h = 0.125 ms, (ωh)⁶/72 per step keeps the drift near
    // 1e-10 (a halving of h cuts it ~50×, the signature of RK4's own error).
    assert_energy_conserved(
        0x5eed_000b,
        table2_then_random,
        no_tip_mass,
        any_pose,
        1.0,
        1.25e-4,
    );
}

//! RK4 against closed forms: fourth-order convergence (halving dt cuts the
//! global error by 2⁴ = 16, accepted between 12 and 20) on a harmonic
//! oscillator, a damped oscillator, a non-autonomous scalar ODE (x' = −2tx,
//! x = e^{−t²}, which checks the stage times) and the free arm against a very
//! fine reference; and `rk4_amplification` against the stability polynomial
//! evaluated here, its exact stability limits on the real and imaginary axes
//! (roots of polynomials solved here), and the actual one-step growth factor
//! of `Rk4::step` on the test equation x' = λx.

mod common;
use common::{SplitMix64, stability_poly_abs};
use excav::integrate::rk4_amplification;
use excav::{Arm, ArmParams, Rk4};
use nalgebra::{SVector, Vector2, Vector3};

/// Integrates `f` from `x0` at t = 0 to `t_end` in `n` RK4 steps.
fn integrate<const N: usize>(
    f: impl Fn(f64, &SVector<f64, N>) -> SVector<f64, N>,
    x0: SVector<f64, N>,
    t_end: f64,
    n: usize,
) -> SVector<f64, N> {
    let h = t_end / n as f64;
    let mut rhs = |t: f64, x: &SVector<f64, N>, dx: &mut SVector<f64, N>| *dx = f(t, x);
    let mut rk4 = Rk4::<N>::new();
    let mut x = x0;
    for k in 0..n {
        rk4.step(&mut rhs, k as f64 * h, h, &mut x);
    }
    x
}

/// Successive error ratios e(dt) / e(dt/2) must lie in [12, 20].
fn assert_fourth_order(name: &str, errors: &[f64]) {
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (12.0..=20.0).contains(&ratio),
            "{name}: errors {errors:?}, ratio {ratio}"
        );
    }
}

#[test]
fn harmonic_oscillator_converges_at_fourth_order() {
    // x'' = −ω²x, x(0) = 1, x'(0) = 0: x = cos ωt. Over T = 10 at ω = 2 the
    // errors (~1e-4 … 1e-8) stay far above rounding.
    let w = 2.0;
    let t_end = 10.0;
    let f = |_t: f64, x: &Vector2<f64>| Vector2::new(x[1], -w * w * x[0]);
    let exact = Vector2::new((w * t_end).cos(), -w * (w * t_end).sin());
    let errors: Vec<f64> = [200, 400, 800, 1600]
        .iter()
        .map(|&n| (integrate(f, Vector2::new(1.0, 0.0), t_end, n) - exact).norm())
        .collect();
    assert_fourth_order("harmonic", &errors);
}

#[test]
fn damped_oscillator_converges_at_fourth_order() {
    // x'' + 2ζω x' + ω² x = 0, ζ = 0.2: x = e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t).
    let (w, z): (f64, f64) = (3.0, 0.2);
    let wd = w * (1.0 - z * z).sqrt();
    let t_end = 4.0;
    let f = |_t: f64, x: &Vector2<f64>| Vector2::new(x[1], -2.0 * z * w * x[1] - w * w * x[0]);
    let pos = |t: f64| (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
    let vel = |t: f64| -(-z * w * t).exp() * (w * w / wd) * (wd * t).sin();
    let exact = Vector2::new(pos(t_end), vel(t_end));
    let errors: Vec<f64> = [100, 200, 400, 800]
        .iter()
        .map(|&n| (integrate(f, Vector2::new(1.0, 0.0), t_end, n) - exact).norm())
        .collect();
    assert_fourth_order("damped", &errors);
}

#[test]
fn time_dependent_system_converges_at_fourth_order() {
    // x' = −2 t x, x(0) = 1: x = e^{−t²}. Wrong stage times would drop the order.
    let t_end: f64 = 2.0;
    let f = |t: f64, x: &SVector<f64, 1>| SVector::<f64, 1>::new(-2.0 * t * x[0]);
    let exact = (-t_end * t_end).exp();
    let errors: Vec<f64> = [20, 40, 80, 160]
        .iter()
        .map(|&n| (integrate(f, SVector::<f64, 1>::new(1.0), t_end, n)[0] - exact).abs())
        .collect();
    assert_fourth_order("x' = -2tx", &errors);
}

#[test]
fn free_arm_converges_at_fourth_order_to_a_fine_reference() {
    // The arm under gravity, no torque, 1 s from a swinging pose, at dt from
    // 1.25 ms to 0.16 ms (at 5 ms the fast bucket swing is not yet in the
    // asymptotic range: the ratio there is ~9). The reference at dt = 1e-5 s
    // has an error ~(1e-5/1.6e-4)⁴ ≈ 2e-5 of the finest one.
    let arm = Arm::try_new(ArmParams::default()).unwrap();
    let f = |_t: f64, x: &SVector<f64, 6>| {
        let q = x.fixed_rows::<3>(0).into_owned();
        let qd = x.fixed_rows::<3>(3).into_owned();
        let qdd = arm
            .forward_dynamics(&q, &qd, &Vector3::zeros(), &Vector2::zeros())
            .unwrap();
        let mut dx = SVector::<f64, 6>::zeros();
        dx.fixed_rows_mut::<3>(0).copy_from(&qd);
        dx.fixed_rows_mut::<3>(3).copy_from(&qdd);
        dx
    };
    let x0 = SVector::<f64, 6>::from_column_slice(&[0.3, -1.2, -0.6, 0.5, -0.3, 0.8]);
    let t_end = 1.0;
    let reference = integrate(f, x0, t_end, 100_000);
    let errors: Vec<f64> = [800, 1600, 3200, 6400]
        .iter()
        .map(|&n| (integrate(f, x0, t_end, n) - reference).norm())
        .collect();
    assert!(
        errors[0] > 1e-8,
        "errors {errors:?} too small to measure an order"
    );
    assert_fourth_order("free arm", &errors);
}

/// Bisection for a sign change of `f` in [a, b].
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    assert!(f(a) * f(b) < 0.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(a) * f(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    0.5 * (a + b)
}

#[test]
fn amplification_matches_stability_polynomial() {
    let mut g = SplitMix64(0x1234_5678);
    let mut next = || g.range(-4.0, 4.0);
    for _ in 0..10_000 {
        let (re, im) = (next(), next());
        let a = rk4_amplification(re, im);
        let b = stability_poly_abs(re, im);
        assert!(
            (a - b).abs() < 1e-12 * (1.0 + b),
            "z = {re} + {im}i: {a} vs {b}"
        );
    }
}

#[test]
fn amplification_stability_limits() {
    // Real axis: |R(x)| = 1 at x < 0 where R(x) = 1, i.e. x³ + 4x² + 12x + 24 = 0
    // (R(x) − 1 = x(24 + 12x + 4x² + x³)/24; R(x) = −1 has no real root).
    let x_lim = bisect(|x| x * x * x + 4.0 * x * x + 12.0 * x + 24.0, -3.0, -2.5);
    assert!((x_lim + 2.785_293_563).abs() < 1e-8, "real limit {x_lim}");
    assert!((rk4_amplification(x_lim, 0.0) - 1.0).abs() < 1e-12);
    assert!(rk4_amplification(x_lim + 1e-6, 0.0) < 1.0);
    assert!(rk4_amplification(x_lim - 1e-6, 0.0) > 1.0);
    // Imaginary axis: |R(iy)|² = 1 − y⁶/72 + y⁸/576, = 1 at y² = 8.
    let y_lim = 8.0_f64.sqrt();
    assert!((rk4_amplification(0.0, y_lim) - 1.0).abs() < 1e-12);
    assert!(rk4_amplification(0.0, y_lim - 1e-6) < 1.0);
    assert!(rk4_amplification(0.0, y_lim + 1e-6) > 1.0);
    assert!(rk4_amplification(0.0, -y_lim - 1e-6) > 1.0);
    // Inside: the origin is neutral, small negative z strictly stable; the
    // stiff soil mode of docs/conventions.md (B/m_eff ≈ 1400 1/s) at 1 ms and 2 ms.
    assert!((rk4_amplification(0.0, 0.0) - 1.0).abs() < 1e-15);
    assert!(rk4_amplification(-0.1, 0.0) < 1.0);
    assert!(rk4_amplification(-1.4, 0.0) < 1.0);
    assert!(rk4_amplification(-2.8, 0.0) > 1.0);
    // Close to 0, R(z) = e^z + O(z⁵).
    for (re, im) in [(1e-2, 0.0), (-1e-2, 3e-3), (0.0, 1e-2)] {
        let e = f64::exp(re);
        assert!((rk4_amplification(re, im) - e).abs() < 1e-10);
    }
}

#[test]
fn rk4_step_grows_the_test_equation_by_the_amplification() {
    // x' = λx with λ = a + ib as a real 2-vector: one step multiplies |x| by |R(λh)|.
    for (a, b) in [
        (-1.0, 0.0),
        (-2.5, 1.0),
        (0.0, 2.0),
        (-0.3, -2.9),
        (0.5, 0.5),
    ] {
        let f =
            move |_t: f64, x: &Vector2<f64>| Vector2::new(a * x[0] - b * x[1], b * x[0] + a * x[1]);
        let x1 = integrate(f, Vector2::new(1.0, 0.0), 1.0, 1);
        assert!(
            (x1.norm() - rk4_amplification(a, b)).abs() < 1e-14,
            "λh = {a} + {b}i"
        );
    }
}

//! The sign-convention resolution of docs/conventions.md, proved: with F_c the force the
//! bucket exerts on the soil, the paper's printed y-conditions ("if ẏ > 0 and
//! F_y > 0 then F_y = 0; if ẏ < 0 and F_y < 0 then F_y = 0") would let the
//! soil push the bucket along its motion (positive work: an active soil) and
//! never resist digging downward, whereas the ratchet we implement
//! (`excav::soil::ratchet_force`) is passive on every sample. The check is
//! the power −F·v of the soil on the bucket, computed here, not by the code.

mod common;
use common::SplitMix64;
use excav::soil::ratchet_force;
use nalgebra::Vector2;

/// The paper's printed rules, taken literally with F = bucket on soil.
fn paper_literal(k: f64, b: f64, y: f64, vy: f64, env: f64) -> f64 {
    let f = b * vy + k * (y - env);
    if (vy > 0.0 && f > 0.0) || (vy < 0.0 && f < 0.0) {
        0.0
    } else {
        f
    }
}

#[test]
fn printed_y_rule_is_active_and_ours_is_passive() {
    let mut g = SplitMix64(7);
    let mut rng = |_: &mut ()| g.range(-1.0, 1.0);
    let mut s = ();
    let (mut literal_active, mut literal_resists_down) = (0, 0);
    for _ in 0..100_000 {
        let (k, b) = (9700.0 * (1.0 + rng(&mut s)), 4000.0 * (1.0 + rng(&mut s)));
        let y = -0.15 + 0.05 * rng(&mut s);
        let env = -0.15 + 0.05 * rng(&mut s);
        let vy = 0.05 * rng(&mut s);
        let vx = 0.05 * rng(&mut s);
        let lit = paper_literal(k, b, y, vy, env);
        // Power of the soil on the bucket is −F·v (F is the bucket's force on the soil).
        if -lit * vy > 1e-12 {
            literal_active += 1;
        }
        if vy < 0.0 && lit < 0.0 {
            literal_resists_down += 1;
        }
        let ours = ratchet_force(
            &Vector2::new(1200.0, k),
            &Vector2::new(3500.0, b),
            &Vector2::new(0.9, y),
            &Vector2::new(vx, vy),
            &Vector2::new(0.95, env),
        );
        let power = -(ours[0] * vx + ours[1] * vy);
        assert!(power <= 0.0, "our ratchet did positive work {power}");
    }
    assert!(
        literal_active > 1000,
        "the printed rule should be active often: {literal_active}"
    );
    assert_eq!(
        literal_resists_down, 0,
        "the printed rule never resists digging down"
    );
}

//! Helpers shared by the integration tests: a small seeded generator.

#![allow(dead_code)]

use excav::ArmParams;
use nalgebra::{Vector2, Vector3};

/// splitmix64 (Steele, Lea, Flood 2014): a tiny seeded generator so random
/// test states are reproducible without the rand crate.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    /// Each component uniform in [lo, hi).
    pub fn vec2(&mut self, lo: f64, hi: f64) -> Vector2<f64> {
        Vector2::new(self.range(lo, hi), self.range(lo, hi))
    }

    /// Each component uniform in [lo, hi).
    pub fn vec3(&mut self, lo: f64, hi: f64) -> Vector3<f64> {
        Vector3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
}

impl SplitMix64 {
    /// Random but physical arm geometry and masses, with gravity `gravity`.
    pub fn arm_params_with_gravity(&mut self, gravity: f64) -> ArmParams {
        ArmParams {
            link_mass: [
                self.range(0.2, 5.0),
                self.range(0.2, 5.0),
                self.range(0.1, 2.0),
            ],
            link_length: [
                self.range(0.3, 2.0),
                self.range(0.3, 2.0),
                self.range(0.05, 0.6),
            ],
            joint_mass: [
                self.range(0.0, 2.0),
                self.range(0.0, 2.0),
                self.range(0.0, 2.0),
            ],
            gravity,
        }
    }
}

/// RK4's stability function R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 by plain complex
/// arithmetic (independent of the core's `rk4_amplification`), |R| at z = re + i·im.
pub fn stability_poly_abs(re: f64, im: f64) -> f64 {
    let (mut sum_re, mut sum_im) = (1.0, 0.0);
    let (mut pow_re, mut pow_im) = (1.0, 0.0);
    let mut fact = 1.0;
    for k in 1..=4 {
        let (a, b) = (pow_re * re - pow_im * im, pow_re * im + pow_im * re);
        pow_re = a;
        pow_im = b;
        fact *= k as f64;
        sum_re += pow_re / fact;
        sum_im += pow_im / fact;
    }
    sum_re.hypot(sum_im)
}

/// Sample `i` of a family of trench digs under `kind`: paper-fixed for every
/// third (i % 3 == 1), paper-moving otherwise.
pub fn trench(i: usize, kind: excav::ControllerKind) -> excav::Scenario {
    let name = if i % 3 == 1 {
        "paper-fixed"
    } else {
        "paper-moving"
    };
    let mut sc = excav::Scenario::builtin(name).expect("a built-in");
    sc.controller = kind;
    sc
}

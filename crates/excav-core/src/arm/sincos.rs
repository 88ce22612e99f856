//! sin and cos together, inlined and branch-light, accurate to about one ulp
//! for the angles of an arm (|x| ≲ 1e5 rad; larger arguments fall back to
//! the standard library).
//!
//! Cody–Waite reduction by π/2 in three parts (fdlibm's constants), then the
//! fdlibm minimax kernels __kernel_sin / __kernel_cos on [−π/4, π/4]
//! (Sun Microsystems, 1993; the polynomials are public domain). The quadrant
//! is read from the bits of the rounded quotient, so the code has no branch
//! but the fallback, and the three links' angles vectorise.

// The fdlibm constants are written as printed in its sources.
#![allow(clippy::excessive_precision)]

use crate::lanes::{Mask, Real};

/// 2/π.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// π/2 in three parts: the first 33 bits, the next 33, and the rest.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
/// 1.5 × 2^52: adding and subtracting it rounds to the nearest integer.
const ROUND: f64 = 6_755_399_441_055_744.0;

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// (sin x, cos x), per lane; |x| ≥ 1e5, infinities and NaN go to the
/// standard library (only the lanes that hold them).
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    let k = T::splat;
    let t = x * k(INV_PIO2) + k(ROUND);
    let n = t - k(ROUND);
    let r = ((x - n * k(PIO2_1)) - n * k(PIO2_2)) - n * k(PIO2_3);
    let z = r * r;
    // __kernel_sin(r, 0, 0)
    let s = r + r * z * (k(S1) + z * (k(S2) + z * (k(S3) + z * (k(S4) + z * (k(S5) + z * k(S6))))));
    // __kernel_cos(r, 0)
    let poly = z * z * (k(C1) + z * (k(C2) + z * (k(C3) + z * (k(C4) + z * (k(C5) + z * k(C6))))));
    let hz = k(0.5) * z;
    let w = k(1.0) - hz;
    let c = w + (((k(1.0) - w) - hz) + poly);
    // Quadrant n mod 4 (the low bits of t): (s, c), (c, −s), (−s, −c), (−c, s).
    let swap = t.bit(0);
    let neg_s = t.bit(1);
    let neg_c = neg_s ^ swap;
    let (ss, cc) = (T::select(swap, c, s), T::select(swap, s, c));
    let one = k(1.0);
    let out = (
        T::select(neg_s, -one, one) * ss,
        T::select(neg_c, -one, one) * cc,
    );
    let far = !x.abs().lt(k(1.0e5));
    T::rare(far.any(), out, |(s, c)| {
        (
            T::select(far, x.map(f64::sin), s),
            T::select(far, x.map(f64::cos), c),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_libm_to_an_ulp_or_two() {
        let mut worst: f64 = 0.0;
        let mut x = -50.0;
        while x < 50.0 {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
            x += 0.000_731;
        }
        assert!(worst < 3.0e-16, "worst {worst:e}");
        for x in [0.0, -0.0, 1e-300, std::f64::consts::FRAC_PI_2, 1e5, 1e300] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!((s - s0).abs() < 3e-16 && (c - c0).abs() < 3e-16, "{x}");
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
    }
}

/// The largest |t| [`atan_kernel`] takes (7/16: atan t within 23.6°).
pub const ATAN_KERNEL_MAX: f64 = 7.0 / 16.0;

/// fdlibm's atan kernel (s_atan.c): atan(t) for |t| ≤ [`ATAN_KERNEL_MAX`]
/// as t − t z P(z), z = t², P its 11-term minimax polynomial (< 1 ulp),
/// evaluated by Estrin's scheme (depth 4 in z instead of fdlibm's 6 in z²:
/// the angle errors of the compliance command sit on the chain from the
/// measured force to the torque).
#[inline(always)]
pub fn atan_kernel<T: Real>(t: T) -> T {
    const AT: [f64; 11] = [
        3.333_333_333_333_293_180_27e-1,
        -1.999_999_999_987_648_324_76e-1,
        1.428_571_427_250_346_637_11e-1,
        -1.111_111_040_546_235_578_80e-1,
        9.090_887_133_436_506_561_96e-2,
        -7.691_876_205_044_829_994_95e-2,
        6.661_073_137_387_531_206_69e-2,
        -5.833_570_133_790_573_486_45e-2,
        4.976_877_994_615_932_360_17e-2,
        -3.653_157_274_421_691_552_70e-2,
        1.628_582_011_536_578_236_23e-2,
    ];
    let z = t * t;
    let z2 = z * z;
    let z4 = z2 * z2;
    let z8 = z4 * z4;
    let a = |i: usize| T::splat(AT[i]);
    let pair = |i: usize| a(i) + z * a(i + 1);
    let q0 = pair(0) + z2 * pair(2);
    let q1 = pair(4) + z2 * pair(6);
    let q2 = pair(8) + z2 * a(10);
    let p = (q0 + z4 * q1) + z8 * q2;
    t - (t * z) * p
}

/// atan2(y, x) for finite non-zero arguments with one division and no
/// branch: the octant folds (|y|, |x|) to a ≤ b; t = a/b, or (a − b)/(a + b)
/// with π/4 added when a/b > tan(π/8), so |t| ≤ tan(π/8) < 7/16 for fdlibm's
/// kernel; the result is ±(m·π/4 ± atan t) with m·π/4 in two parts (< 1 ulp
/// more than the kernel). Zeros and non-finite values go to the standard library.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    // m·π/4 for m = 0..4, high and low parts.
    const HI: [f64; 5] = [
        0.0,
        std::f64::consts::FRAC_PI_4,
        std::f64::consts::FRAC_PI_2,
        2.356_194_490_192_345,
        std::f64::consts::PI,
    ];
    const LO: [f64; 5] = [
        0.0,
        3.061_616_997_868_383e-17,
        6.123_233_995_736_766e-17,
        9.184_850_993_605_148e-17,
        1.224_646_799_147_353_2e-16,
    ];
    const TAN_PI_8: f64 = 0.414_213_562_373_095;
    if !(x.is_finite() && y.is_finite()) || x == 0.0 || y == 0.0 {
        return y.atan2(x);
    }
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let (a, b) = if swap { (ax, ay) } else { (ay, ax) };
    let big = a > TAN_PI_8 * b;
    let t = if big { (a - b) / (a + b) } else { a / b };
    let p = atan_kernel(t);
    // atan(a/b) = base + p;  atan2(|y|, |x|) = swap ? π/2 − that : that;
    // x < 0: π − that.
    let mut m = usize::from(big);
    let mut sign = 1.0;
    if swap {
        m = 2 - m;
        sign = -sign;
    }
    if x < 0.0 {
        m = 4 - m;
        sign = -sign;
    }
    let r = HI[m] + (LO[m] + sign * p);
    r.copysign(y)
}

#[cfg(test)]
mod atan_tests {
    use super::*;

    #[test]
    fn atan2_agrees_with_libm() {
        let mut worst: f64 = 0.0;
        let mut a: f64 = -3.2;
        while a < 3.2 {
            for r in [1e-12, 1e-3, 0.37, 1.0, 2.9, 1e4] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let d = (atan2(y, x) - y.atan2(x)).abs();
                worst = worst.max(d / y.atan2(x).abs().clamp(1e-300, 1.0));
            }
            a += 0.000_917;
        }
        assert!(worst < 4.5e-16, "worst {worst:e}");
        for (y, x) in [
            (0.0, 1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (1e-310, 1.0),
            (1e300, 1e-300),
            (f64::INFINITY, 1.0),
        ] {
            assert_eq!(atan2(y, x).to_bits(), y.atan2(x).to_bits(), "{y} {x}");
        }
        assert!(atan2(f64::NAN, 1.0).is_nan());
    }
}

#[cfg(test)]
mod kernel_tests {
    use super::*;

    #[test]
    fn atan_kernel_is_within_an_ulp_of_libm() {
        let n = 50_000;
        let mut worst: f64 = 0.0;
        for i in -n..=n {
            let t = ATAN_KERNEL_MAX * f64::from(i) / f64::from(n);
            let want = t.atan();
            let ulp = f64::from_bits(want.abs().to_bits() + 1) - want.abs();
            worst = worst.max((atan_kernel(t) - want).abs() / ulp.max(f64::MIN_POSITIVE));
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
        assert_eq!(atan_kernel(0.0), 0.0);
        assert!(atan_kernel(f64::NAN).is_nan());
    }
}

//! e^x for the compliance gain's sech, inlined: 2^(k/32) from a table times
//! a degree-6 Taylor polynomial of e^r on |r| ≤ ln2/64, within about an ulp
//! of libm's exp. A libm call costs more than the arithmetic here, and the
//! exponential sits on the chain from the measured force to the torque.

// The table is written as computed (50-digit decimal arithmetic, rounded to
// the nearest double).
#![allow(clippy::excessive_precision)]

use crate::lanes::{Mask, Real};

/// 2^(j/32), j = 0..31, each the double nearest the exact value.
const EXP2_J32: [f64; 32] = [
    1.0,
    1.0218971486541166,
    1.0442737824274138,
    1.0671404006768237,
    1.0905077326652577,
    1.1143867425958924,
    1.1387886347566916,
    1.1637248587775775,
    1.189207115002721,
    1.215247359980469,
    1.241857812073484,
    1.2690509571917332,
    1.2968395546510096,
    1.3252366431597413,
    1.3542555469368927,
    1.383909881963832,
    std::f64::consts::SQRT_2,
    1.4451808069770467,
    1.4768261459394993,
    1.5091644275934228,
    1.5422108254079407,
    1.5759808451078865,
    1.6104903319492543,
    1.645755478153965,
    1.681792830507429,
    1.718619298122478,
    1.7562521603732995,
    1.7947090750031072,
    1.8340080864093424,
    1.8741676341103,
    1.9152065613971474,
    1.9571441241754002,
];

/// 32/ln 2.
const INV_LN2_32: f64 = 32.0 / std::f64::consts::LN_2;
/// ln2/32 in two parts (fdlibm's ln2_hi has 32 trailing zero bits, so
/// k·LN2_32_HI is exact for the k here).
const LN2_32_HI: f64 = 6.931_471_803_691_238_164_90e-1 / 32.0;
const LN2_32_LO: f64 = 1.908_214_929_270_587_700_02e-10 / 32.0;
/// 1.5 × 2^52: adding and subtracting it rounds to the nearest integer.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// 2^(k/32) for the k that `t` = x·32/ln2 + 1.5·2^52 holds in its low bits:
/// 2^(k >> 5) · 2^((k & 31)/32), the table entry with k >> 5 added to its
/// exponent field (a table look-up per lane).
#[inline(always)]
fn scale_of(t: f64) -> f64 {
    let k = t.to_bits().wrapping_sub(ROUND.to_bits()) as i64;
    let m = k >> 5;
    f64::from_bits(
        EXP2_J32[(k & 31) as usize]
            .to_bits()
            .wrapping_add((m as u64) << 52),
    )
}

/// e^x per lane, within about an ulp; |x| > 708 (where 2^k leaves the
/// normal range), infinities and NaN go to the standard library (only the
/// lanes that hold them).
#[inline(always)]
pub fn exp<T: Real>(x: T) -> T {
    let c = T::splat;
    // x = (k/32) ln 2 + r, |r| ≤ ln2/64 (Cody–Waite).
    let t = x * c(INV_LN2_32) + c(ROUND);
    let kd = t - c(ROUND);
    let r = (x - kd * c(LN2_32_HI)) - kd * c(LN2_32_LO);
    let scale = t.map(scale_of);
    // e^r − 1 = r + r²/2 + … + r⁶/720 (the next term < 4e-18 |r|), Estrin.
    let r2 = r * r;
    let r4 = r2 * r2;
    let p = (r + r2 * (c(0.5) + r * c(1.0 / 6.0)))
        + r4 * ((c(1.0 / 24.0) + r * c(1.0 / 120.0)) + r2 * c(1.0 / 720.0));
    let out = scale + scale * p;
    let far = !x.abs().le(c(708.0));
    if far.any() {
        return T::select(far, x.map(f64::exp), out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(got: f64, want: f64) -> f64 {
        let ulp = f64::from_bits(want.abs().to_bits() + 1) - want.abs();
        (got - want).abs() / ulp
    }

    #[test]
    fn table_is_two_to_the_j_over_32() {
        for (j, v) in EXP2_J32.iter().enumerate() {
            assert!(ulps(*v, (j as f64 / 32.0).exp2()) <= 0.5, "j = {j}");
        }
    }

    #[test]
    fn agrees_with_libm_to_about_an_ulp() {
        let mut worst: f64 = 0.0;
        let mut x = -708.0;
        while x <= 708.0 {
            worst = worst.max(ulps(exp(x), x.exp()));
            x += 0.003_17;
        }
        let mut x = -1.0;
        while x <= 1.0 {
            worst = worst.max(ulps(exp(x), x.exp()));
            x += 1.3e-5;
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert!(ulps(exp(-745.0), (-745.0f64).exp()) <= 1.0);
    }
}

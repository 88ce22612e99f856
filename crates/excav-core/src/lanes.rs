//! Lane numbers: the physics written once over a number type [`Real`], run
//! as one dig (`f64`) or as W digs in lockstep ([`Lanes<W>`], one dig per
//! SIMD lane).
//!
//! A branch on data becomes a per-lane selection ([`Real::select`] under a
//! [`Mask`]); a rare path (a huge angle, a numerical breakdown) is taken
//! only by the lanes that need it, after a cheap `any()` test, so the `f64`
//! case keeps its branch and its speed. Every operation of [`Lanes<W>`] is
//! the same IEEE operation as the `f64` one, lane by lane (no FMA
//! contraction: Rust never contracts `a * b + c`), so lane i of a batch
//! equals the scalar dig of sample i to the bit, whatever the width or the
//! instruction set.
//!
//! `Lanes<W>` is a plain `[f64; W]` whose operations the compiler
//! vectorises (LLVM's SLP vectoriser): compiled inside [`dispatch`]'s
//! `#[target_feature]` functions it becomes AVX2 (4 lanes a register) or
//! AVX-512 code; elsewhere it is the target's baseline (SSE2 on x86-64,
//! 2 lanes a register) or plain scalar code on targets without SIMD.

use std::ops::{
    Add, AddAssign, BitAnd, BitOr, BitXor, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign,
};

/// A per-lane truth value: `bool` for one dig, [`LaneMask<W>`] for W.
pub trait Mask:
    Copy
    + std::fmt::Debug
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + BitXor<Output = Self>
    + Not<Output = Self>
{
    /// The same value in every lane.
    fn splat(b: bool) -> Self;
    /// Whether any lane is true.
    fn any(self) -> bool;
    /// Whether every lane is true.
    fn all(self) -> bool;
    /// Lane `i`'s value.
    fn lane(self, i: usize) -> bool;
}

/// The number type the physics is written over: `f64` (one dig) or
/// [`Lanes<W>`] (W digs in lockstep). Arithmetic is IEEE per lane.
pub trait Real:
    Copy
    + Default
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The per-lane truth value of comparisons.
    type Mask: Mask;
    /// Number of lanes (digs) in one value.
    const WIDTH: usize;
    /// The same value in every lane.
    fn splat(v: f64) -> Self;
    /// Lane i from `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane `i`'s value.
    fn lane(self, i: usize) -> f64;
    /// Sets lane `i` to `v`.
    fn set_lane(&mut self, i: usize, v: f64);
    /// `f` applied to every lane (for the rare paths and table look-ups;
    /// branch-free `f` vectorises).
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    /// Per lane: `a` where `m` is true, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Per lane `self < o` (false with a NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// Per lane `self <= o` (false with a NaN).
    fn le(self, o: Self) -> Self::Mask;
    /// Per lane `self > o` (false with a NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// Per lane `self >= o` (false with a NaN).
    fn ge(self, o: Self) -> Self::Mask;
    /// Per lane `self == o` (false with a NaN).
    fn eq(self, o: Self) -> Self::Mask;
    /// Per lane whether bit `k` of the IEEE-754 representation is set.
    fn bit(self, k: u32) -> Self::Mask;
    /// |x|.
    fn abs(self) -> Self;
    /// √x (correctly rounded).
    fn sqrt(self) -> Self;
    /// The larger of the two, as [`f64::max`] (a NaN loses).
    fn max(self, o: Self) -> Self;
    /// The smaller of the two, as [`f64::min`] (a NaN loses).
    fn min(self, o: Self) -> Self;
    /// Per lane whether the value is finite.
    fn is_finite(self) -> Self::Mask;
    /// |self| with the sign of `sign`, as [`f64::copysign`].
    fn copysign(self, sign: Self) -> Self;
    /// `fix(v)` when `cond` holds, else `v`: a rare path (a fallback some
    /// lanes need). One dig branches inline; lanes take it out of line
    /// ([`rare`]), so `v` joins the common path whole.
    fn rare<V: Copy>(cond: bool, v: V, fix: impl FnOnce(V) -> V) -> V;
}

impl Mask for bool {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        b
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> bool {
        self
    }
}

impl Real for f64 {
    type Mask = bool;
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, v: f64) {
        *self = v;
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq(self, o: Self) -> bool {
        self == o
    }
    #[inline(always)]
    fn bit(self, k: u32) -> bool {
        (self.to_bits() >> k) & 1 == 1
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn rare<V: Copy>(cond: bool, v: V, fix: impl FnOnce(V) -> V) -> V {
        if cond { fix(v) } else { v }
    }
}

/// `[f(0), f(1), …, f(N−1)]`, always inlined: `std::array::from_fn` over
/// lane values is sometimes left as a call, and a call in the lane kernel
/// makes it spill every live vector register (all are caller-saved).
#[inline(always)]
pub fn each<T: Copy + Default, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [T::default(); N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}

/// `fix(v)` when `cond` holds, else `v`, out of line: the rare path of a
/// lane kernel ([`Real::rare`]). Inline, the merge after such a branch
/// leaves the vectoriser per-lane values to join, which it does lane by
/// lane on the common path too (extracting every lane and re-packing
/// them: a tenth of the AVX2 kernel's instructions went to that); through
/// this call `v` joins in memory, as whole vectors.
#[inline(always)]
pub fn rare<V: Copy>(cond: bool, mut v: V, fix: impl FnOnce(V) -> V) -> V {
    if cond {
        rare_path(&mut v, fix);
    }
    v
}

/// The out-of-line body of [`rare`].
#[cold]
#[inline(never)]
fn rare_path<V: Copy>(v: &mut V, fix: impl FnOnce(V) -> V) {
    *v = fix(*v);
}

/// W truth values, one per lane, each held as a 64-bit word of all ones
/// (true) or all zeros (false): the form SIMD comparisons produce and
/// blends read, so no conversion runs between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(align(32))]
pub struct LaneMask<const W: usize>([u64; W]);

/// A truth value as a lane word: all ones or all zeros.
#[inline(always)]
const fn word(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

impl<const W: usize> LaneMask<W> {
    /// The mask of these truth values.
    pub fn from_bools(b: [bool; W]) -> Self {
        LaneMask(b.map(word))
    }

    /// Its truth values.
    pub fn to_bools(self) -> [bool; W] {
        self.0.map(|w| w != 0)
    }
}

/// W doubles, one per lane (one dig each), stepped together. Aligned to
/// an AVX2 register (32 bytes), so no vector load or store of a lane value
/// straddles two cache lines.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(align(32))]
pub struct Lanes<const W: usize>(pub [f64; W]);

impl<const W: usize> Default for Lanes<W> {
    #[inline(always)]
    fn default() -> Self {
        Lanes([0.0; W])
    }
}

macro_rules! mask_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const W: usize> $tr for LaneMask<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                LaneMask(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}
mask_op!(BitAnd, bitand, &);
mask_op!(BitOr, bitor, |);
mask_op!(BitXor, bitxor, ^);

impl<const W: usize> Not for LaneMask<W> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        LaneMask(self.0.map(|b| !b))
    }
}

impl<const W: usize> Mask for LaneMask<W> {
    #[inline(always)]
    fn splat(b: bool) -> Self {
        LaneMask([word(b); W])
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |a, &b| a | b) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(!0, |a, &b| a & b) != 0
    }
    #[inline(always)]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
}

macro_rules! lanes_op {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt) => {
        impl<const W: usize> $tr for Lanes<W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Lanes(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
        impl<const W: usize> $tra for Lanes<W> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
    };
}
lanes_op!(Add, add, AddAssign, add_assign, +);
lanes_op!(Sub, sub, SubAssign, sub_assign, -);
lanes_op!(Mul, mul, MulAssign, mul_assign, *);

impl<const W: usize> Div for Lanes<W> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        Lanes(std::array::from_fn(|i| self.0[i] / o.0[i]))
    }
}

impl<const W: usize> Neg for Lanes<W> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Lanes(self.0.map(|v| -v))
    }
}

macro_rules! lanes_cmp {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        fn $f(self, o: Self) -> LaneMask<W> {
            LaneMask(std::array::from_fn(|i| word(self.0[i] $op o.0[i])))
        }
    };
}

impl<const W: usize> Real for Lanes<W> {
    type Mask = LaneMask<W>;
    const WIDTH: usize = W;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; W])
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes(std::array::from_fn(f))
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, v: f64) {
        self.0[i] = v;
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Lanes(self.0.map(f))
    }
    #[inline(always)]
    fn select(m: LaneMask<W>, a: Self, b: Self) -> Self {
        Lanes(std::array::from_fn(|i| {
            f64::from_bits((a.0[i].to_bits() & m.0[i]) | (b.0[i].to_bits() & !m.0[i]))
        }))
    }
    lanes_cmp!(lt, <);
    lanes_cmp!(le, <=);
    lanes_cmp!(gt, >);
    lanes_cmp!(ge, >=);
    lanes_cmp!(eq, ==);
    #[inline(always)]
    fn bit(self, k: u32) -> LaneMask<W> {
        LaneMask(self.0.map(|v| ((v.to_bits() >> k) & 1).wrapping_neg()))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Lanes(std::array::from_fn(|i| self.0[i].max(o.0[i])))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        Lanes(std::array::from_fn(|i| self.0[i].min(o.0[i])))
    }
    #[inline(always)]
    fn is_finite(self) -> LaneMask<W> {
        LaneMask(self.0.map(|v| word(v.is_finite())))
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        Lanes(std::array::from_fn(|i| self.0[i].copysign(sign.0[i])))
    }
    #[inline(always)]
    fn rare<V: Copy>(cond: bool, v: V, fix: impl FnOnce(V) -> V) -> V {
        rare(cond, v, fix)
    }
}

/// The instruction sets a lane kernel is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// The target's baseline: SSE2 on x86-64 (2 lanes a register), plain
    /// code elsewhere.
    Baseline,
    /// x86-64 AVX2 (4 lanes a register).
    Avx2,
    /// x86-64 AVX-512F (8 lanes a register).
    Avx512,
}

impl Isa {
    /// Every instruction set, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The widest instruction set this CPU runs.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// The instruction set that [`Isa::name`] prints as `name`, if any.
    pub fn named(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|i| i.name() == name)
    }

    /// Whether this CPU runs it.
    pub fn available(self) -> bool {
        self <= Isa::detect()
    }

    /// Its name as reports print it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline if cfg!(target_arch = "x86_64") => "sse2",
            Isa::Baseline => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Doubles in one of its registers (1 without SIMD).
    pub fn register_lanes(self) -> usize {
        match self {
            Isa::Baseline if cfg!(target_arch = "x86_64") => 2,
            Isa::Baseline => 1,
            Isa::Avx2 => 4,
            Isa::Avx512 => 8,
        }
    }
}

/// A computation over lanes of some width, run by [`dispatch`] compiled for
/// an instruction set. `run` and everything it calls on the hot path must
/// be `#[inline]`d into it (the dispatch functions carry the target features).
pub trait LaneKernel {
    /// What the kernel returns.
    type Output;
    /// Runs the kernel with W lanes a value.
    fn run<const W: usize>(self) -> Self::Output;
}

/// Runs `k` with `W` lanes, compiled for `isa` (the baseline if this CPU
/// lacks it: see [`Isa::available`]). The results are the same bits for
/// every `isa` and `W`: the instruction set changes only the speed.
#[inline(never)]
pub fn dispatch<const W: usize, K: LaneKernel>(isa: Isa, k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<const W: usize, K: LaneKernel>(k: K) -> K::Output {
            k.run::<W>()
        }
        // Not under the fuzzers' coverage instrumentation (`cfg(fuzzing)`,
        // fuzz/): LLVM fails to select instructions for the AVX-512 mask
        // code there; the fuzz targets run no lanes.
        #[cfg(not(fuzzing))]
        #[target_feature(enable = "avx512f")]
        fn avx512<const W: usize, K: LaneKernel>(k: K) -> K::Output {
            k.run::<W>()
        }
        #[cfg(not(fuzzing))]
        if isa == Isa::Avx512 && Isa::Avx512.available() {
            #[allow(unsafe_code)]
            // SAFETY: the CPU supports AVX-512F (checked on the line above
            // by `is_x86_feature_detected!`), the only requirement of a
            // `#[target_feature(enable = "avx512f")]` function.
            return unsafe { avx512::<W, K>(k) };
        }
        if isa >= Isa::Avx2 && Isa::Avx2.available() {
            #[allow(unsafe_code)]
            // SAFETY: the CPU supports AVX2 (checked on the line above by
            // `is_x86_feature_detected!`), the only requirement of a
            // `#[target_feature(enable = "avx2")]` function.
            return unsafe { avx2::<W, K>(k) };
        }
    }
    let _ = isa;
    k.run::<W>()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Operands that exercise signs, zeros, infinities, NaN and subnormals.
    fn specials() -> Vec<f64> {
        vec![
            0.0,
            -0.0,
            1.0,
            -2.5,
            1e-310,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            3.0,
            7.25,
            -0.125,
        ]
    }

    #[test]
    fn every_lane_op_is_the_f64_op_to_the_bit() {
        let v = specials();
        let n = v.len();
        for s in 0..n {
            let a = Lanes::<4>::from_fn(|i| v[(s + i) % n]);
            let b = Lanes::<4>::from_fn(|i| v[(s * 5 + 3 * i + 1) % n]);
            for i in 0..4 {
                let (x, y) = (a.lane(i), b.lane(i));
                let same = |l: Lanes<4>, f: f64| assert_eq!(l.lane(i).to_bits(), f.to_bits());
                same(a + b, x + y);
                same(a - b, x - y);
                same(a * b, x * y);
                same(a / b, x / y);
                same(-a, -x);
                same(a.abs(), x.abs());
                same(a.sqrt(), x.sqrt());
                same(a.max(b), x.max(y));
                same(a.min(b), x.min(y));
                same(a.copysign(b), x.copysign(y));
                same(Real::select(a.lt(b), a, b), if x < y { x } else { y });
                assert_eq!(a.le(b).lane(i), x <= y);
                assert_eq!(a.gt(b).lane(i), x > y);
                assert_eq!(a.ge(b).lane(i), x >= y);
                assert_eq!(Real::eq(a, b).lane(i), x == y);
                assert_eq!(a.is_finite().lane(i), x.is_finite());
                assert_eq!(a.bit(63).lane(i), x.is_sign_negative());
            }
        }
        let m = LaneMask::from_bools([true, false, true, false]);
        assert!(m.any() && !m.all() && !(m & !m).any() && (m | !m).all());
        assert_eq!(
            (m ^ LaneMask::splat(true)).to_bools(),
            [false, true, false, true]
        );
        assert!(!LaneMask::<4>::splat(false).any() && LaneMask::<4>::splat(true).all());
    }

    /// A kernel that reports its width and a lane-wise result.
    struct Probe(f64);
    impl LaneKernel for Probe {
        type Output = (usize, Vec<u64>);
        fn run<const W: usize>(self) -> (usize, Vec<u64>) {
            let x = Lanes::<W>::from_fn(|i| self.0 + i as f64);
            let y = (x * x + Lanes::splat(1.0)).sqrt() / x;
            (W, y.0.iter().map(|v| v.to_bits()).collect())
        }
    }

    #[test]
    fn dispatch_gives_the_same_bits_on_every_isa_and_width() {
        let want: Vec<u64> = (0..8)
            .map(|i| {
                let x = 0.3 + i as f64;
                ((x * x + 1.0).sqrt() / x).to_bits()
            })
            .collect();
        for isa in Isa::ALL {
            assert_eq!(dispatch::<2, _>(isa, Probe(0.3)).1, want[..2]);
            assert_eq!(dispatch::<4, _>(isa, Probe(0.3)).1, want[..4]);
            assert_eq!(dispatch::<8, _>(isa, Probe(0.3)), (8, want.clone()));
        }
        assert!(Isa::Baseline.available());
        assert!(Isa::detect().register_lanes() >= 1);
    }

    /// Inputs for the transcendental kernels: a dense sweep of the arm's
    /// range, wide magnitudes, both fallbacks' triggers and the specials.
    fn kernel_inputs() -> Vec<f64> {
        let mut v = specials();
        let mut x = -40.0;
        while x < 40.0 {
            v.push(x);
            x += 0.000_913;
        }
        let mut e = -30.0;
        while e < 310.0 {
            let m = 10f64.powf(e);
            v.extend([m, -m, m * 0.7, -m * 1.3]);
            e += 0.37;
        }
        v.extend([
            1.0e5,
            -1.0e5,
            99_999.99,
            708.0,
            -708.0,
            708.1,
            -745.2,
            7.0 / 16.0,
        ]);
        v
    }

    /// sin, cos, exp and atan's kernel of every input, through `dispatch`.
    struct Kernels<'a>(&'a [f64]);
    impl LaneKernel for Kernels<'_> {
        type Output = Vec<[u64; 4]>;
        fn run<const W: usize>(self) -> Vec<[u64; 4]> {
            let mut out = Vec::new();
            for chunk in self.0.chunks(W) {
                let x = Lanes::<W>::from_fn(|i| chunk.get(i).copied().unwrap_or(0.5));
                let (s, c) = crate::arm::sincos::sin_cos(x);
                let e = crate::control::exp::exp(x);
                let lim = crate::arm::sincos::ATAN_KERNEL_MAX;
                let a = crate::arm::sincos::atan_kernel(
                    x.max(Lanes::splat(-lim)).min(Lanes::splat(lim)),
                );
                for i in 0..chunk.len() {
                    out.push([s.0[i], c.0[i], e.0[i], a.0[i]].map(f64::to_bits));
                }
            }
            out
        }
    }

    #[test]
    fn transcendental_kernels_give_the_scalar_bits_in_every_lane() {
        let xs = kernel_inputs();
        let lim = crate::arm::sincos::ATAN_KERNEL_MAX;
        let want: Vec<[u64; 4]> = xs
            .iter()
            .map(|&x| {
                let (s, c) = crate::arm::sincos::sin_cos(x);
                let e = crate::control::exp::exp(x);
                let a = crate::arm::sincos::atan_kernel(x.max(-lim).min(lim));
                [s, c, e, a].map(f64::to_bits)
            })
            .collect();
        for isa in Isa::ALL {
            assert!(dispatch::<2, _>(isa, Kernels(&xs)) == want, "{isa:?} x2");
            assert!(dispatch::<4, _>(isa, Kernels(&xs)) == want, "{isa:?} x4");
            assert!(dispatch::<8, _>(isa, Kernels(&xs)) == want, "{isa:?} x8");
        }
        // The fallbacks themselves: libm's values in their lanes.
        let far = Lanes([1e6, 0.5, f64::INFINITY, 2.0]);
        let (s, _) = crate::arm::sincos::sin_cos(far);
        assert_eq!(s.0[0].to_bits(), 1e6f64.sin().to_bits());
        assert!(s.0[2].is_nan());
        let e = crate::control::exp::exp(Lanes([800.0, 1.0, -800.0, f64::NAN]));
        assert!(e.0[0].is_infinite() && e.0[2] == 0.0 && e.0[3].is_nan());
    }
}

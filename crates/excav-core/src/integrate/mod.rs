//! Fixed-step explicit integration: the ODE-system trait and classical RK4.
//!
//! Knows nothing of excavators: a system maps (t, x) to dx/dt for a state of
//! fixed size `N`; the integrator owns its stage buffers so a step allocates
//! nothing.

use crate::lanes::Real;
use nalgebra::SVector;

/// dx/dt = f(t, x) per lane, for [`rk4_finish`] (a closure, or a type whose
/// `#[inline(always)]` method keeps a lane kernel's stages inside the
/// kernel's instruction set: closures cannot be marked so).
pub trait Derivative<T, const N: usize> {
    /// f(t, x).
    fn at(&mut self, t: T, x: &[T; N]) -> [T; N];
}

impl<T, const N: usize, F: FnMut(T, &[T; N]) -> [T; N]> Derivative<T, N> for F {
    #[inline(always)]
    fn at(&mut self, t: T, x: &[T; N]) -> [T; N] {
        self(t, x)
    }
}

/// One classical RK4 step of dx/dt = f(t, x) of length `h` from (t, `x`),
/// in place, given the first stage k1 = f(t, x): stages 2–4 by `f`, then
/// x += (k1 + 2 k2 + 2 k3 + k4) h/6. Per lane: every lane takes the same
/// arithmetic as the scalar step (t and h may differ between lanes).
/// Returns (k2, k3, k4).
#[inline(always)]
pub fn rk4_finish<T: Real, const N: usize>(
    f: &mut impl Derivative<T, N>,
    t: T,
    h: T,
    x: &mut [T; N],
    k1: &[T; N],
) -> [[T; N]; 3] {
    let half = T::splat(0.5) * h;
    let stage =
        |k: &[T; N], s: T, x: &[T; N]| -> [T; N] { crate::lanes::each(|i| x[i] + k[i] * s) };
    let k2 = f.at(t + half, &stage(k1, half, x));
    let k3 = f.at(t + half, &stage(&k2, half, x));
    let k4 = f.at(t + h, &stage(&k3, h, x));
    let sixth = h / T::splat(6.0);
    for i in 0..N {
        x[i] += (k1[i] + (k2[i] + k3[i]) * T::splat(2.0) + k4[i]) * sixth;
    }
    [k2, k3, k4]
}

/// A first-order ODE system dx/dt = f(t, x) with a state of `N` numbers.
pub trait OdeSystem<const N: usize> {
    /// Writes f(t, x) into `dxdt`.
    fn derivative(&mut self, t: f64, x: &SVector<f64, N>, dxdt: &mut SVector<f64, N>);
}

impl<const N: usize, F> OdeSystem<N> for F
where
    F: FnMut(f64, &SVector<f64, N>, &mut SVector<f64, N>),
{
    fn derivative(&mut self, t: f64, x: &SVector<f64, N>, dxdt: &mut SVector<f64, N>) {
        self(t, x, dxdt)
    }
}

/// The classical fourth-order Runge–Kutta method ([`rk4_finish`]) on
/// nalgebra vectors, keeping the last first stage.
#[derive(Debug, Clone)]
pub struct Rk4<const N: usize> {
    k1: SVector<f64, N>,
}

impl<const N: usize> Default for Rk4<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Rk4<N> {
    /// A new integrator with zeroed stage buffers.
    pub fn new() -> Self {
        Rk4 {
            k1: SVector::zeros(),
        }
    }

    /// Advances `x` from `t` to `t + h` in place by one RK4 step.
    #[inline]
    pub fn step<S: OdeSystem<N>>(&mut self, sys: &mut S, t: f64, h: f64, x: &mut SVector<f64, N>) {
        sys.derivative(t, x, &mut self.k1);
        self.finish_step(sys, t, h, x);
    }

    /// As [`Rk4::step`], with the stage-1 derivative f(t, x) already known
    /// (`k1`), e.g. shared with other work done at the same state.
    #[inline]
    pub fn step_with_k1<S: OdeSystem<N>>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &mut SVector<f64, N>,
        k1: &SVector<f64, N>,
    ) {
        self.k1 = *k1;
        self.finish_step(sys, t, h, x);
    }

    #[inline]
    fn finish_step<S: OdeSystem<N>>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &mut SVector<f64, N>,
    ) {
        let mut f = |t: f64, x: &[f64; N]| {
            let mut d = SVector::<f64, N>::zeros();
            sys.derivative(t, &SVector::from(*x), &mut d);
            d.into()
        };
        let mut xa: [f64; N] = (*x).into();
        let k1: [f64; N] = self.k1.into();
        rk4_finish(&mut f, t, h, &mut xa, &k1);
        *x = xa.into();
    }

    /// The stage-1 derivative of the last step, f(t, x) at its start.
    pub fn last_k1(&self) -> &SVector<f64, N> {
        &self.k1
    }
}

/// The RK4 stability function R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 for the
/// test equation x' = λx with z = λh (complex, as (re, im)); |R| ≤ 1 is stable.
pub fn rk4_amplification(re: f64, im: f64) -> f64 {
    // Horner in complex arithmetic: R = 1 + z(1 + z/2(1 + z/3(1 + z/4))).
    let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    let z = (re, im);
    let mut r = (1.0 + re / 4.0, im / 4.0);
    r = mul(r, (z.0 / 3.0, z.1 / 3.0));
    r.0 += 1.0;
    r = mul(r, (z.0 / 2.0, z.1 / 2.0));
    r.0 += 1.0;
    r = mul(r, z);
    r.0 += 1.0;
    (r.0 * r.0 + r.1 * r.1).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplification_matches_known_real_limit() {
        // RK4's real stability interval ends near z = -2.7853.
        assert!(rk4_amplification(-2.78, 0.0) < 1.0);
        assert!(rk4_amplification(-2.79, 0.0) > 1.0);
        // Imaginary-axis limit 2√2.
        assert!(rk4_amplification(0.0, 2.82) <= 1.0);
        assert!(rk4_amplification(0.0, 2.84) > 1.0);
    }
}

//! Seraji's nonlinear compliance control by position accommodation (Eqs. 9–13).
//!
//! Per Cartesian axis the measured force F (bucket on soil) is filtered,
//! F̂ = F/(τ_f s + 1), and turned into an accommodation
//!
//! `x_f = α dF̂/dt + β(F̂) F̂`, `β(F̂) = β0 − β1 sech(β2 F̂)` (Eqs. 11, 13),
//!
//! which shifts the PD's reference: `x_c = x_d − x_f` (Eq. 12). The joint
//! command is θ_c = IK(x_c, y_c, φ_des); the velocity command stays θ̇_des.
//! With no force, F̂ = x_f = 0 and this is exactly the PD controller.
//!
//! The filter is discretised exactly for a force held over the control
//! period: `F̂_k = e^{−dt/τ_f} F̂_{k−1} + (1 − e^{−dt/τ_f}) F_k`, and
//! `dF̂/dt = (F_k − F̂_k)/τ_f` (the filter's own ODE).
//!
//! Units: Table 1 prints α in m·s/N and β0, β1 in m/N. Read as SI they would
//! move the path by metres for tens of newtons; read in mm (× 1e-3, the
//! default `gain_scale`) they give the paper's path changes of a few cm
//! (Figs. 10, 16). β2 is in 1/N as printed. τ_f is not given: 0.1 s (it must
//! satisfy k_arm (β_max dt + α)/τ_f ≲ 0.5 for the loop to be stable at 1 ms).

use super::pd::{Pd, PdParams};
use super::{ControlInput, ControlOutput, Controller, with_offset};
use crate::error::Result;
use crate::lanes::Real;
use nalgebra::Vector2;

/// Gains of the nonlinear compliance controller (Table 1, axis order x, y).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComplianceParams {
    /// α (x, y) in Table 1's printed unit (m·s/N read with `gain_scale`); default (0.005, 0.01).
    pub alpha: [f64; 2],
    /// β0 (x, y) in Table 1's printed unit; default (1, 26).
    pub beta0: [f64; 2],
    /// β1 (x, y) in Table 1's printed unit; default (0.9, 23.4).
    pub beta1: [f64; 2],
    /// β2 (x, y), 1/N; default (0.04, 0.22).
    pub beta2: [f64; 2],
    /// Metres per printed unit of α, β0, β1: 1e-3 reads Table 1 in mm (default), 1 as SI.
    pub gain_scale: f64,
    /// Force filter time constant τ_f, s; default 0.1.
    pub tau_f: f64,
}

impl Default for ComplianceParams {
    fn default() -> Self {
        // Table 1 of the paper.
        ComplianceParams {
            alpha: [0.005, 0.01],
            beta0: [1.0, 26.0],
            beta1: [0.9, 23.4],
            beta2: [0.04, 0.22],
            gain_scale: 1e-3,
            tau_f: 0.1,
        }
    }
}

/// sech(x) = 1/cosh(x) = 2e/(1 + e²) with e = exp(−|x|): one exponential
/// (inlined, table-driven), no overflow for any x (→ 0 as |x| → ∞), within a few ulp.
#[inline]
pub fn sech(x: f64) -> f64 {
    let (two_e, inv) = sech_parts(x);
    two_e * inv
}

/// (2e, 1/(1 + e²)) with e = exp(−|x|), whose product is [`sech`] x: kept
/// apart so the accommodation can take the division last.
#[inline(always)]
fn sech_parts<T: Real>(x: T) -> (T, T) {
    let e = super::exp::exp(-x.abs());
    (T::splat(2.0) * e, T::splat(1.0) / (T::splat(1.0) + e * e))
}

/// One step of the force filter F̂ = F/(τ_f s + 1) held exactly over the
/// period (decay e^{−dt/τ_f}, rate gain e^{−dt/τ_f}/τ_f), per lane: updates
/// `fhat` (N) from the force `force` (N) and returns dF̂/dt (N/s), from
/// F̂_{k−1} (= (F_k − F̂_k)/τ_f).
#[inline(always)]
pub fn filter_step<T: Real>(decay: T, rate_gain: T, fhat: &mut [T; 2], force: &[T; 2]) -> [T; 2] {
    let a = decay;
    let rate = crate::lanes::each(|i| (force[i] - fhat[i]) * rate_gain);
    *fhat = crate::lanes::each(|i| fhat[i] * a + force[i] * (T::splat(1.0) - a));
    rate
}

/// The accommodation of Eqs. 11 and 13 on one axis, per lane: x_f =
/// α dF̂/dt + β(F̂) F̂ with β = β0 − β1 sech(β2 F̂), written as
/// (α dF̂/dt + β0 F̂) − β1 F̂ sech so that the division is the last step
/// from the force to x_f; returns (x_f m, β m/N).
#[inline(always)]
pub fn accommodation<T: Real>(alpha: T, beta0: T, beta1: T, beta2: T, fhat: T, dfhat: T) -> (T, T) {
    let (two_e, inv) = sech_parts(beta2 * fhat);
    let beta = beta0 - beta1 * (two_e * inv); // Eq. 13
    let xf = (alpha * dfhat + beta0 * fhat) - (beta1 * fhat * two_e) * inv; // Eq. 11
    (xf, beta)
}

/// The first-order force filter F̂ = F/(τ_f s + 1) on both axes, discretised
/// exactly for a force held over each period, with its rate dF̂/dt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceFilter {
    pub(crate) decay: f64,
    /// e^{−dt/τ_f}/τ_f, 1/s.
    pub(crate) rate_gain: f64,
    pub(crate) fhat: Vector2<f64>,
}

impl ForceFilter {
    /// A filter with time constant `tau_f` s sampled every `dt` s, starting at F̂ = 0.
    pub fn new(tau_f: f64, dt: f64) -> Self {
        let decay = (-dt / tau_f).exp();
        ForceFilter {
            decay,
            rate_gain: decay / tau_f,
            fhat: Vector2::zeros(),
        }
    }

    /// Feeds this step's force F (N); returns (F̂, dF̂/dt) with
    /// F̂_k = e^{−dt/τ_f} F̂_{k−1} + (1 − e^{−dt/τ_f}) F_k and dF̂/dt = (F_k − F̂_k)/τ_f,
    /// the latter as e^{−dt/τ_f} (F_k − F̂_{k−1})/τ_f (the same quantity, off
    /// the dependency on F̂_k).
    #[inline]
    pub fn update(&mut self, force: &Vector2<f64>) -> (Vector2<f64>, Vector2<f64>) {
        let mut fhat: [f64; 2] = self.fhat.into();
        let rate = filter_step(self.decay, self.rate_gain, &mut fhat, &(*force).into());
        self.fhat = fhat.into();
        (self.fhat, rate.into())
    }

    /// Back to F̂ = 0.
    pub fn reset(&mut self) {
        self.fhat = Vector2::zeros();
    }
}

/// The nonlinear compliance controller around a joint PD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    pub(crate) pd: Pd,
    pub(crate) alpha: Vector2<f64>,
    pub(crate) beta0: Vector2<f64>,
    pub(crate) beta1: Vector2<f64>,
    pub(crate) beta2: Vector2<f64>,
    pub(crate) filter: ForceFilter,
}

impl Compliance {
    /// A compliance controller at control period `dt` s.
    pub fn new(pd: &PdParams, p: &ComplianceParams, dt: f64) -> Self {
        let s = p.gain_scale;
        Compliance {
            pd: Pd::new(pd),
            alpha: Vector2::from(p.alpha) * s,
            beta0: Vector2::from(p.beta0) * s,
            beta1: Vector2::from(p.beta1) * s,
            beta2: Vector2::from(p.beta2),
            filter: ForceFilter::new(p.tau_f, dt),
        }
    }

    /// β(F̂) = β0 − β1 sech(β2 F̂) on axis `i` (Eq. 13), m/N.
    #[inline]
    pub fn beta(&self, i: usize, fhat: f64) -> f64 {
        self.beta0[i] - self.beta1[i] * sech(self.beta2[i] * fhat) // Eq. 13
    }

    /// Filters the force and returns (x_f, F̂, β) for this step (Eqs. 11, 13).
    #[inline]
    pub fn accommodate(
        &mut self,
        force: &Vector2<f64>,
    ) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let (fhat, dfhat) = self.filter.update(force);
        let mut xf = Vector2::zeros();
        let mut beta = Vector2::zeros();
        for i in 0..2 {
            (xf[i], beta[i]) = accommodation(
                self.alpha[i],
                self.beta0[i],
                self.beta1[i],
                self.beta2[i],
                fhat[i],
                dfhat[i],
            );
        }
        (xf, fhat, beta)
    }
}

impl Controller for Compliance {
    #[inline]
    fn update(&mut self, inp: &ControlInput<'_>, out: &mut ControlOutput) -> Result<()> {
        let (xf, fhat, beta) = self.accommodate(&inp.force);
        let xf = with_offset(xf.into(), &inp.offset.into());
        self.pd.accommodated(inp, xf.into(), out)?;
        out.fhat = fhat;
        out.beta = beta;
        Ok(())
    }

    fn reset(&mut self) {
        self.filter.reset();
    }

    fn tracks_desired_angles(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sech_matches_one_over_cosh_and_vanishes_far_out() {
        let mut x: f64 = -30.0;
        while x < 30.0 {
            let want = 1.0 / x.cosh();
            assert!((sech(x) - want).abs() <= 4.0 * f64::EPSILON * want, "{x}");
            x += 0.0137;
        }
        assert_eq!(sech(0.0), 1.0);
        assert_eq!(sech(800.0), 0.0);
        assert_eq!(sech(f64::NEG_INFINITY), 0.0);
        assert!(sech(f64::NAN).is_nan());
    }

    #[test]
    fn filter_rate_is_the_derivative_of_the_filtered_force() {
        // dF̂/dt = (F_k − F̂_k)/τ_f, whichever way it is computed.
        let (tau_f, dt) = (0.1, 0.001);
        let mut f = ForceFilter::new(tau_f, dt);
        for k in 0..500 {
            let force = Vector2::new((k as f64 * 0.01).sin() * 80.0, -20.0 + k as f64 * 0.1);
            let (fhat, rate) = f.update(&force);
            let want = (force - fhat) / tau_f;
            assert!((rate - want).norm() <= 1e-12 * (1.0 + want.norm()), "{k}");
        }
    }
}

crate::snapshot::persist!(ForceFilter {
    decay,
    rate_gain,
    fhat
});

//! Adaptive compliance control by position accommodation (Seraji 1998, the
//! paper's "future work").
//!
//! Seraji's primary text is not to hand; this is our derivation from the
//! structure of his adaptive schemes, documented in
//! docs/paper-reproduction.md ("Adaptive compliance").
//!
//! **Target.** Per Cartesian axis, an invariant first-order compliance
//! between the tip's deviation from the desired path and the force,
//! `Δx = x_d − x = C_d F̂`, `F̂ = F/(τ_f s + 1)` — Eq. 9's K(s) = 1/(k_d s + k_s)
//! with C_d = 1/k_s and τ_f = k_d/k_s — whatever the soil stiffness.
//!
//! **Error.** `e = ψ(F̂) (C_d F̂ − (x_d − x))`: positive when the arm yields
//! less than the target. ψ = min(1, |F̂|/F_min) fades the error out as the
//! force vanishes, so that in free space (F ≡ 0) the controller is exactly the
//! PD (position accommodation: no force, no change to the path). With the PD's own servo compliance the tip sits at
//! x ≈ x_c + F_on_tip/k_arm, so `x_d − x ≈ x_f + F/k_arm` and ∂e/∂x_f ≈ −1:
//! raising x_f lowers e, and positive adaptation gains close a stable loop.
//!
//! **Law** (Seraji's integral-plus-proportional adaptation):
//! `q = w_p e + w_v ė`,
//! `x_f = d + k_p e + k_v ė` with
//! `d = d0 + δ1 ∫q + δ2 q`, `k_p = k_p0 + a1 ∫q e + a2 q e`,
//! `k_v = k_v0 + b1 ∫q ė + b2 q ė`.
//! The integral d is what learns the soil: at equilibrium e = 0, i.e. the
//! target compliance holds exactly; k_p, k_v shape the transient.
//!
//! **Bounds.** The integrals leak at rate σ (σ-modification:
//! `İ = (·) − σ I`), k_p ∈ [0, k_p,max], k_v ∈ [0, k_v,max],
//! |x_f| ≤ x_f,max with conditional integration (no wind-up while clamped).
//! ė is the backward difference of e over the control period.
//! `adapt = false` freezes d, k_p, k_v at d0, k_p0, k_v0 (a fixed linear
//! accommodation): the switch the tests use to show what adaptation buys.

use super::compliance::ForceFilter;
use super::pd::{Pd, PdParams};
use super::{ControlInput, ControlOutput, Controller};
use crate::error::Result;
use nalgebra::Vector2;

/// Gains of the adaptive compliance controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveParams {
    /// Target compliance C_d (x, y), m/N; default (0.0015, 0.0001).
    pub c_d: [f64; 2],
    /// Weight of e in q, dimensionless; default 1.
    pub w_p: f64,
    /// Weight of ė in q, s; default 0.05.
    pub w_v: f64,
    /// Integral gain δ1 of d, 1/s; default 16.
    pub delta1: f64,
    /// Proportional gain δ2 of d, dimensionless; default 0.2.
    pub delta2: f64,
    /// Integral adaptation gain a1 of k_p, 1/(m²·s); default 50.
    pub a1: f64,
    /// Proportional adaptation gain a2 of k_p, 1/m²; default 10.
    pub a2: f64,
    /// Integral adaptation gain b1 of k_v, 1/m²; default 5.
    pub b1: f64,
    /// Proportional adaptation gain b2 of k_v, s/m²; default 1.
    pub b2: f64,
    /// Initial d0, m; default 0.
    pub d0: f64,
    /// Initial k_p0, dimensionless; default 0.2.
    pub kp0: f64,
    /// Initial k_v0, s; default 0.
    pub kv0: f64,
    /// Leakage σ of the integrals, 1/s; default 0.01.
    pub leak: f64,
    /// Upper bound of k_p, dimensionless; default 1.
    pub kp_max: f64,
    /// Upper bound of k_v, s; default 0.05.
    pub kv_max: f64,
    /// Bound on |x_f| and |d|, m; default 0.3.
    pub xf_max: f64,
    /// Force below which the error fades out (contact weight ψ), N; default 1.
    pub f_min: f64,
    /// Adapt the gains (false: fixed d0, k_p0, k_v0); default true.
    pub adapt: bool,
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        AdaptiveParams {
            c_d: [0.0015, 0.0001],
            w_p: 1.0,
            w_v: 0.05,
            delta1: 16.0,
            delta2: 0.2,
            a1: 50.0,
            a2: 10.0,
            b1: 5.0,
            b2: 1.0,
            d0: 0.0,
            kp0: 0.2,
            kv0: 0.0,
            leak: 0.01,
            kp_max: 1.0,
            kv_max: 0.05,
            xf_max: 0.3,
            f_min: 1.0,
            adapt: true,
        }
    }
}

/// The adaptive compliance controller around a joint PD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    pd: Pd,
    p: AdaptiveParams,
    dt: f64,
    filter: ForceFilter,
    e_prev: Vector2<f64>,
    started: bool,
    int_d: Vector2<f64>,
    int_p: Vector2<f64>,
    int_v: Vector2<f64>,
    /// Current d, k_p, k_v per axis.
    gains: [Vector2<f64>; 3],
}

impl Adaptive {
    /// An adaptive controller at control period `dt` s; τ_f comes from the compliance gains.
    pub fn new(pd: &PdParams, p: &AdaptiveParams, tau_f: f64, dt: f64) -> Self {
        let mut a = Adaptive {
            pd: Pd::new(pd),
            p: *p,
            dt,
            filter: ForceFilter::new(tau_f, dt),
            e_prev: Vector2::zeros(),
            started: false,
            int_d: Vector2::zeros(),
            int_p: Vector2::zeros(),
            int_v: Vector2::zeros(),
            gains: [Vector2::zeros(); 3],
        };
        a.reset();
        a
    }

    /// Current adapted (d, k_p, k_v) per axis (m, −, s).
    pub fn gains(&self) -> [Vector2<f64>; 3] {
        self.gains
    }

    /// One adaptation step on axis `i` from error `e` (m) and its rate `ed` (m/s); returns x_f.
    #[inline]
    fn axis(&mut self, i: usize, e: f64, ed: f64) -> f64 {
        let p = &self.p;
        let dt = self.dt;
        let q = p.w_p * e + p.w_v * ed;
        let keep = 1.0 - p.leak * dt;
        let (d, kp, kv) = if p.adapt {
            let kp = (p.kp0 + p.a1 * self.int_p[i] + p.a2 * q * e).clamp(0.0, p.kp_max);
            let kv = (p.kv0 + p.b1 * self.int_v[i] + p.b2 * q * ed).clamp(0.0, p.kv_max);
            let d = p.d0 + p.delta1 * self.int_d[i] + p.delta2 * q;
            (d, kp, kv)
        } else {
            (p.d0, p.kp0, p.kv0)
        };
        let raw = d + kp * e + kv * ed;
        let xf = raw.clamp(-p.xf_max, p.xf_max);
        if p.adapt {
            // Conditional integration: no wind-up of d while x_f is clamped
            // in the direction q pushes it.
            let clamped = (raw > p.xf_max && q > 0.0) || (raw < -p.xf_max && q < 0.0);
            if !clamped {
                self.int_d[i] = self.int_d[i] * keep + q * dt;
            }
            self.int_p[i] = self.int_p[i] * keep + q * e * dt;
            self.int_v[i] = self.int_v[i] * keep + q * ed * dt;
        }
        self.gains[0][i] = d.clamp(-p.xf_max, p.xf_max);
        self.gains[1][i] = kp;
        self.gains[2][i] = kv;
        xf
    }
}

impl Controller for Adaptive {
    fn update(&mut self, inp: &ControlInput<'_>, out: &mut ControlOutput) -> Result<()> {
        let d = inp.desired;
        let (fhat, _) = self.filter.update(&inp.force);
        let tip = inp.arm.tip(&inp.q);
        let c_d = Vector2::from(self.p.c_d);
        let psi = fhat.map(|f| (f.abs() / self.p.f_min).min(1.0));
        let e = (c_d.component_mul(&fhat) - (d.tip - tip)).component_mul(&psi);
        let ed = if self.started {
            (e - self.e_prev) / self.dt
        } else {
            Vector2::zeros()
        };
        self.started = true;
        self.e_prev = e;
        let xf = Vector2::new(self.axis(0, e[0], ed[0]), self.axis(1, e[1], ed[1]));
        self.pd.accommodated(inp, xf, out)?;
        out.fhat = fhat;
        out.beta = Vector2::zeros();
        out.gains = self.gains;
        Ok(())
    }

    fn reset(&mut self) {
        self.filter.reset();
        self.e_prev = Vector2::zeros();
        self.started = false;
        self.int_d = Vector2::zeros();
        self.int_p = Vector2::zeros();
        self.int_v = Vector2::zeros();
        let p = &self.p;
        self.gains = [
            Vector2::repeat(p.d0),
            Vector2::repeat(p.kp0),
            Vector2::repeat(p.kv0),
        ];
    }

    fn tracks_desired_angles(&self) -> bool {
        false
    }
}

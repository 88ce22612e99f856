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
use super::{ControlInput, ControlOutput, Controller, with_offset};
use crate::error::Result;
use crate::lanes::Real;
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

/// The adaptation law's parameters per lane (an [`AdaptiveParams`] and the
/// control period; `adapt` as 1 or 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdaptiveLaw<T> {
    /// Target compliance C_d (x, y), m/N.
    pub c_d: [T; 2],
    /// Weights of e and ė in q.
    pub w_p: T,
    /// Weight of ė in q, s.
    pub w_v: T,
    /// Integral and proportional adaptation gains of d.
    pub delta1: T,
    /// Proportional adaptation gain of d.
    pub delta2: T,
    /// Integral adaptation gain of k_p.
    pub a1: T,
    /// Proportional adaptation gain of k_p.
    pub a2: T,
    /// Integral adaptation gain of k_v.
    pub b1: T,
    /// Proportional adaptation gain of k_v.
    pub b2: T,
    /// Initial d, m.
    pub d0: T,
    /// Initial k_p.
    pub kp0: T,
    /// Initial k_v, s.
    pub kv0: T,
    /// Leak rate σ of the integrals, 1/s.
    pub leak: T,
    /// Upper bound of k_p.
    pub kp_max: T,
    /// Upper bound of k_v, s.
    pub kv_max: T,
    /// Bound of |x_f|, m.
    pub xf_max: T,
    /// Force below which the error fades out, N.
    pub f_min: T,
    /// 1 to adapt, 0 to hold d0, k_p0, k_v0.
    pub adapt: T,
    /// Control period, s.
    pub dt: T,
}

/// The adaptation law's state per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdaptiveState<T> {
    /// The error of the last step, m.
    pub e_prev: [T; 2],
    /// 1 once a step has run (ė is then a backward difference), else 0.
    pub started: T,
    /// The leaky integrals behind d, k_p and k_v.
    pub int_d: [T; 2],
    /// The integral behind k_p.
    pub int_p: [T; 2],
    /// The integral behind k_v.
    pub int_v: [T; 2],
    /// Current d (m), k_p (−), k_v (s) per axis.
    pub gains: [[T; 2]; 3],
}

/// x clamped to [lo, hi] as [`f64::clamp`] does it, per lane.
#[inline(always)]
fn clamp<T: Real>(x: T, lo: T, hi: T) -> T {
    let x = T::select(x.lt(lo), lo, x);
    T::select(x.gt(hi), hi, x)
}

impl AdaptiveLaw<f64> {
    /// The law of `p` at control period `dt` s.
    pub fn new(p: &AdaptiveParams, dt: f64) -> Self {
        AdaptiveLaw {
            c_d: p.c_d,
            w_p: p.w_p,
            w_v: p.w_v,
            delta1: p.delta1,
            delta2: p.delta2,
            a1: p.a1,
            a2: p.a2,
            b1: p.b1,
            b2: p.b2,
            d0: p.d0,
            kp0: p.kp0,
            kv0: p.kv0,
            leak: p.leak,
            kp_max: p.kp_max,
            kv_max: p.kv_max,
            xf_max: p.xf_max,
            f_min: p.f_min,
            adapt: if p.adapt { 1.0 } else { 0.0 },
            dt,
        }
    }
}

impl<T: Real> AdaptiveState<T> {
    /// The state before the first step: no error yet, the gains at their
    /// initial values.
    pub fn initial(law: &AdaptiveLaw<T>) -> Self {
        let z = T::splat(0.0);
        AdaptiveState {
            e_prev: [z; 2],
            started: z,
            int_d: [z; 2],
            int_p: [z; 2],
            int_v: [z; 2],
            gains: [[law.d0; 2], [law.kp0; 2], [law.kv0; 2]],
        }
    }

    /// Sets lane `i` to the state `st`.
    pub fn set_lane(&mut self, i: usize, st: &AdaptiveState<f64>) {
        let s2 = |x: &mut [T; 2], v: [f64; 2]| {
            x[0].set_lane(i, v[0]);
            x[1].set_lane(i, v[1]);
        };
        s2(&mut self.e_prev, st.e_prev);
        self.started.set_lane(i, st.started);
        s2(&mut self.int_d, st.int_d);
        s2(&mut self.int_p, st.int_p);
        s2(&mut self.int_v, st.int_v);
        for (g, v) in self.gains.iter_mut().zip(st.gains) {
            s2(g, v);
        }
    }

    /// Lane `i`'s state.
    pub fn lane(&self, i: usize) -> AdaptiveState<f64> {
        let l2 = |x: &[T; 2]| [x[0].lane(i), x[1].lane(i)];
        AdaptiveState {
            e_prev: l2(&self.e_prev),
            started: self.started.lane(i),
            int_d: l2(&self.int_d),
            int_p: l2(&self.int_p),
            int_v: l2(&self.int_v),
            gains: self.gains.map(|g| l2(&g)),
        }
    }
}

impl<T: Real> AdaptiveLaw<T> {
    /// Sets lane `i` to the law `p`.
    pub fn set_lane(&mut self, i: usize, p: &AdaptiveLaw<f64>) {
        let s = |x: &mut T, v: f64| x.set_lane(i, v);
        s(&mut self.c_d[0], p.c_d[0]);
        s(&mut self.c_d[1], p.c_d[1]);
        s(&mut self.w_p, p.w_p);
        s(&mut self.w_v, p.w_v);
        s(&mut self.delta1, p.delta1);
        s(&mut self.delta2, p.delta2);
        s(&mut self.a1, p.a1);
        s(&mut self.a2, p.a2);
        s(&mut self.b1, p.b1);
        s(&mut self.b2, p.b2);
        s(&mut self.d0, p.d0);
        s(&mut self.kp0, p.kp0);
        s(&mut self.kv0, p.kv0);
        s(&mut self.leak, p.leak);
        s(&mut self.kp_max, p.kp_max);
        s(&mut self.kv_max, p.kv_max);
        s(&mut self.xf_max, p.xf_max);
        s(&mut self.f_min, p.f_min);
        s(&mut self.adapt, p.adapt);
        s(&mut self.dt, p.dt);
    }

    /// One step of the law, per lane: from the filtered force `fhat` (N)
    /// and the tip's deviation `dev` = x_d − x (m), updates the state and
    /// returns the accommodation x_f (m) (the module docs' equations).
    #[inline(always)]
    pub fn step(&self, st: &mut AdaptiveState<T>, fhat: &[T; 2], dev: &[T; 2]) -> [T; 2] {
        let one = T::splat(1.0);
        let started = st.started.gt(T::splat(0.0));
        let e: [T; 2] = crate::lanes::each(|i| {
            let psi = (fhat[i].abs() / self.f_min).min(one);
            (self.c_d[i] * fhat[i] - dev[i]) * psi
        });
        let ed: [T; 2] = crate::lanes::each(|i| {
            T::select(started, (e[i] - st.e_prev[i]) / self.dt, T::splat(0.0))
        });
        st.started = one;
        st.e_prev = e;
        crate::lanes::each(|i| self.axis(st, i, e[i], ed[i]))
    }

    /// One adaptation step on axis `i` from error `e` (m) and its rate `ed`
    /// (m/s); returns x_f.
    #[inline(always)]
    fn axis(&self, st: &mut AdaptiveState<T>, i: usize, e: T, ed: T) -> T {
        let zero = T::splat(0.0);
        let adapt = self.adapt.gt(zero);
        let dt = self.dt;
        let q = self.w_p * e + self.w_v * ed;
        let keep = T::splat(1.0) - self.leak * dt;
        let kp = clamp(
            self.kp0 + self.a1 * st.int_p[i] + self.a2 * q * e,
            zero,
            self.kp_max,
        );
        let kv = clamp(
            self.kv0 + self.b1 * st.int_v[i] + self.b2 * q * ed,
            zero,
            self.kv_max,
        );
        let d = self.d0 + self.delta1 * st.int_d[i] + self.delta2 * q;
        let (d, kp, kv) = (
            T::select(adapt, d, self.d0),
            T::select(adapt, kp, self.kp0),
            T::select(adapt, kv, self.kv0),
        );
        let raw = d + kp * e + kv * ed;
        let xf = clamp(raw, -self.xf_max, self.xf_max);
        // Conditional integration: no wind-up of d while x_f is clamped in
        // the direction q pushes it.
        let clamped = (raw.gt(self.xf_max) & q.gt(zero)) | (raw.lt(-self.xf_max) & q.lt(zero));
        let grow_d = adapt & !clamped;
        st.int_d[i] = T::select(grow_d, st.int_d[i] * keep + q * dt, st.int_d[i]);
        st.int_p[i] = T::select(adapt, st.int_p[i] * keep + q * e * dt, st.int_p[i]);
        st.int_v[i] = T::select(adapt, st.int_v[i] * keep + q * ed * dt, st.int_v[i]);
        st.gains[0][i] = clamp(d, -self.xf_max, self.xf_max);
        st.gains[1][i] = kp;
        st.gains[2][i] = kv;
        xf
    }
}

/// The adaptive compliance controller around a joint PD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adaptive {
    pub(crate) pd: Pd,
    p: AdaptiveParams,
    pub(crate) law: AdaptiveLaw<f64>,
    pub(crate) filter: ForceFilter,
    pub(crate) state: AdaptiveState<f64>,
}

impl Adaptive {
    /// An adaptive controller at control period `dt` s; τ_f comes from the compliance gains.
    pub fn new(pd: &PdParams, p: &AdaptiveParams, tau_f: f64, dt: f64) -> Self {
        let law = AdaptiveLaw::new(p, dt);
        Adaptive {
            pd: Pd::new(pd),
            p: *p,
            law,
            filter: ForceFilter::new(tau_f, dt),
            state: AdaptiveState::initial(&law),
        }
    }

    /// Current adapted (d, k_p, k_v) per axis (m, −, s).
    pub fn gains(&self) -> [Vector2<f64>; 3] {
        self.state.gains.map(Vector2::from)
    }

    /// The parameters.
    pub fn params(&self) -> &AdaptiveParams {
        &self.p
    }
}

impl Controller for Adaptive {
    fn update(&mut self, inp: &ControlInput<'_>, out: &mut ControlOutput) -> Result<()> {
        let d = inp.desired;
        let (fhat, _) = self.filter.update(&inp.force);
        let tip = inp.arm.tip(&inp.q);
        let dev = d.tip - tip;
        let xf = self.law.step(&mut self.state, &fhat.into(), &dev.into());
        let xf = with_offset(xf, &inp.offset.into());
        self.pd.accommodated(inp, Vector2::from(xf), out)?;
        out.fhat = fhat;
        out.beta = Vector2::zeros();
        out.gains = self.gains();
        Ok(())
    }

    fn reset(&mut self) {
        self.filter.reset();
        self.state = AdaptiveState::initial(&self.law);
    }

    fn tracks_desired_angles(&self) -> bool {
        false
    }
}

crate::snapshot::persist!(AdaptiveState<f64> { e_prev, started, int_d, int_p, int_v, gains });

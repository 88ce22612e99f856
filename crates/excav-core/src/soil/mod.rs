//! The soil–bucket interaction: a "spring on a ratchet" (Eq. 4) with a fixed
//! or moving set point (Eqs. 5–6), and Zelenin's cutting-force sizing (Eqs. 2–3).
//!
//! # Force (Eq. 4)
//!
//! Per Cartesian axis i ∈ {x, y}, only while the tip is in the soil,
//! `F_c,i = M_i ρ̈_i + B_i ρ̇_i + K_i (ρ_i − ρ_env,i)`, where F_c is the force the
//! bucket tip exerts **on** the soil (what a wrist sensor reads).
//!
//! - Passivity ratchet: the B+K part of F_c,i is zero whenever it has the
//!   opposite sign to ρ̇_i (strict signs: at ρ̇_i = 0 the soil holds its load),
//!   so the soil never does positive work on the bucket.
//! - Withdrawal: the B+K part of F_c,x is zero whenever ρ̇_x > 0 (the bucket
//!   moves away from the cutting face; digging runs toward −x).
//! - The inertia term is soil carried with the bucket: an added tip mass
//!   diag(M_x, M_y) on the arm while in soil, whatever the direction of motion
//!   (see [`SoilModel::added_mass`]); the plant puts `Jᵀ M_s J` into the mass
//!   matrix. On entry the carried mass starts at rest (a plastic impact).
//!
//! Table 3's units (N s²/m², N s/m², N/m²) are read per metre of bucket width:
//! the effective coefficient is the table value × `soil.width` (default 1 m).
//!
//! # Set point (Eqs. 5–6)
//!
//! - Fixed: ρ_env is the initial tip point for the whole run.
//! - Moving: after each plant substep, if ρ_env,x − ρ_x > S_dist(h) (travel in
//!   the digging direction), the soil fails along a new rupture surface and the
//!   whole set point (both axes) moves to the tip; each reset is one failure.
//!   `S_dist = 0.365 h + 0.00754` m (Malaguti 1994), h the depth of the tip.
//! - In both modes, when the tip enters the soil from above, ρ_env = ρ at entry.
//!
//! Contact is a discrete mode updated after each plant substep (entry when the
//! tip goes below `ground_y`, exit when it is at or above it); within the RK4
//! stages the mode is held, and the B+K force additionally vanishes at any stage
//! whose tip is not below the ground.

pub mod fee;
pub mod profile;

use crate::error::{Error, Result};
use crate::lanes::Real;
pub use fee::{Fee, FeeParams};
use nalgebra::Vector2;
pub use profile::{Grid, LocalSoil, ProfileParams, SoilModelKind, Terrain, random_field};

/// How the spring set point ρ_env evolves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setpoint {
    /// ρ_env stays at the initial tip point (the paper's first case).
    Fixed,
    /// ρ_env jumps to the tip after S_dist of travel (Eq. 5; the paper's second case).
    Moving,
}

/// What happened to the soil after a plant substep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SoilEvent {
    /// Nothing changed.
    None,
    /// The tip entered the soil from above: the set point is the entry point,
    /// and the carried mass starts at rest (the plant applies the impact).
    Entered,
    /// The tip left the soil.
    Left,
    /// The soil failed along a new rupture surface: the set point moved to the tip.
    Failed,
}

/// Parameters of the ratchet soil model (Table 3, moving set point by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilParams {
    /// Stiffness K (x, y) per metre of bucket width, N/m per m; default (1200, 9700).
    pub k: [f64; 2],
    /// Damping B (x, y) per metre of width, N·s/m per m; default (3500, 4000).
    pub b: [f64; 2],
    /// Carried soil mass M (x, y) per metre of width, kg per m; default (200, 0).
    pub m: [f64; 2],
    /// Bucket width the per-metre coefficients are multiplied by, m; default 1.
    pub width: f64,
    /// Set-point rule; default moving.
    pub setpoint: Setpoint,
    /// Slope of the failure distance S_dist = slope·h + offset (Eq. 6), m/m; default 0.365.
    pub s_dist_slope: f64,
    /// Offset of the failure distance (Eq. 6), m; default 0.00754.
    pub s_dist_offset: f64,
    /// Height of the flat ground surface, m; default 0.
    pub ground_y: f64,
}

impl SoilParams {
    /// Table 3, "moving set point" columns.
    pub fn paper_moving() -> Self {
        SoilParams {
            k: [1200.0, 9700.0],
            b: [3500.0, 4000.0],
            m: [200.0, 0.0],
            width: 1.0,
            setpoint: Setpoint::Moving,
            s_dist_slope: 0.365,
            s_dist_offset: 0.00754,
            ground_y: 0.0,
        }
    }

    /// Table 3, "fixed set point" columns.
    pub fn paper_fixed() -> Self {
        SoilParams {
            k: [8000.0, 7000.0],
            b: [3000.0, 3500.0],
            m: [300.0, 0.0],
            setpoint: Setpoint::Fixed,
            ..Self::paper_moving()
        }
    }

    /// Effective stiffness (x, y) for the configured width, N/m.
    pub fn k_eff(&self) -> Vector2<f64> {
        Vector2::new(self.k[0], self.k[1]) * self.width
    }

    /// Effective damping (x, y), N·s/m.
    pub fn b_eff(&self) -> Vector2<f64> {
        Vector2::new(self.b[0], self.b[1]) * self.width
    }

    /// Effective carried mass (x, y), kg.
    pub fn m_eff(&self) -> Vector2<f64> {
        Vector2::new(self.m[0], self.m[1]) * self.width
    }

    /// Failure distance S_dist(h) of Eq. 6 for tip depth `depth` m, m.
    #[inline]
    pub fn s_dist(&self, depth: f64) -> f64 {
        self.s_dist_slope * depth + self.s_dist_offset // Eq. 6
    }
}

impl Default for SoilParams {
    fn default() -> Self {
        Self::paper_moving()
    }
}

/// The B+K part of Eq. 4 after the passivity ratchet and the withdrawal rule:
/// the force the tip exerts on the soil, N, for stiffness `k` (N/m), damping
/// `b` (N·s/m), tip position `tip` and velocity `vel`, set point `env`.
#[inline]
pub fn ratchet_force(
    k: &Vector2<f64>,
    b: &Vector2<f64>,
    tip: &Vector2<f64>,
    vel: &Vector2<f64>,
    env: &Vector2<f64>,
) -> Vector2<f64> {
    let v = |x: &Vector2<f64>| [x[0], x[1]];
    Vector2::from(ratchet(&v(k), &v(b), &v(tip), &v(vel), &v(env)))
}

/// [`ratchet_force`] per lane, on arrays (x, y).
#[inline(always)]
pub fn ratchet<T: Real>(
    k: &[T; 2],
    b: &[T; 2],
    tip: &[T; 2],
    vel: &[T; 2],
    env: &[T; 2],
) -> [T; 2] {
    let zero = T::splat(0.0);
    let mut f = [zero; 2];
    for i in 0..2 {
        let fi = b[i] * vel[i] + k[i] * (tip[i] - env[i]); // Eq. 4, B and K terms
        // Passive: zero when F_i has the strict opposite sign of ρ̇_i.
        f[i] = T::select((fi * vel[i]).lt(zero), zero, fi);
    }
    // Withdrawal from the cutting face.
    f[0] = T::select(vel[0].gt(zero), zero, f[0]);
    f
}

/// Whether the soil fails along a new rupture surface after a substep, per
/// lane: the set point ρ_env,x lies more than S_dist = slope·h + offset
/// (Eq. 6; h the tip's depth `depth`, m) ahead of the tip x `tip_x` in the
/// digging direction (Eq. 5).
#[inline(always)]
pub fn fails<T: Real>(env_x: T, tip_x: T, depth: T, slope: T, offset: T) -> T::Mask {
    let s_dist = slope * depth + offset; // Eq. 6
    (env_x - tip_x).gt(s_dist) // Eq. 5
}

/// What the plant reads of a soil inside the RK4 stages, per lane: the
/// ratcheted B+K force and the carried mass (see [`SoilModel`]).
pub trait SoilForce<T: Real> {
    /// The ratcheted B+K force the tip exerts on the soil, N, at tip
    /// position `tip` (m) and velocity `vel` (m/s), the arm at the pose of
    /// absolute angles' sines and cosines `trig` (the bucket's, index 2, for
    /// a model that depends on it). Zero out of soil.
    fn force(&self, tip: &[T; 2], vel: &[T; 2], trig: &crate::arm::Trig<T>) -> [T; 2];
    /// The carried soil mass per axis, kg; zero out of soil.
    fn carried_mass(&self) -> [T; 2];
}

impl<S: SoilModel> SoilForce<f64> for S {
    #[inline(always)]
    fn force(&self, tip: &[f64; 2], vel: &[f64; 2], trig: &crate::arm::Trig) -> [f64; 2] {
        self.resist_force_at(
            &Vector2::from(*tip),
            &Vector2::from(*vel),
            (trig.s[2], trig.c[2]),
        )
        .into()
    }
    #[inline(always)]
    fn carried_mass(&self) -> [f64; 2] {
        self.added_mass().into()
    }
}

/// The homogeneous ratchet soil over a flat ground, per lane: what a batch
/// of digs holds of [`RatchetSoil`] when it has no layers, rock, random
/// field, carving or FEE (the same force, by the same [`ratchet`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct FlatSoil<T> {
    /// Effective stiffness K (x, y), N/m.
    pub k: [T; 2],
    /// Effective damping B (x, y), N·s/m.
    pub b: [T; 2],
    /// Carried mass while in soil (x, y), kg.
    pub m: [T; 2],
    /// Spring set point ρ_env, m.
    pub env: [T; 2],
    /// Height of the ground, m.
    pub ground_y: T,
    /// Lanes whose tip is in soil (the contact mode), as 1.0 (in) or 0.0.
    pub in_soil: T,
}

impl<T: Real> SoilForce<T> for FlatSoil<T> {
    #[inline(always)]
    fn force(&self, tip: &[T; 2], vel: &[T; 2], _trig: &crate::arm::Trig<T>) -> [T; 2] {
        let f = ratchet(&self.k, &self.b, tip, vel, &self.env);
        let active = self.in_soil.gt(T::splat(0.0)) & tip[1].lt(self.ground_y);
        let zero = T::splat(0.0);
        [T::select(active, f[0], zero), T::select(active, f[1], zero)]
    }
    #[inline(always)]
    fn carried_mass(&self) -> [T; 2] {
        let inside = self.in_soil.gt(T::splat(0.0));
        let zero = T::splat(0.0);
        [
            T::select(inside, self.m[0], zero),
            T::select(inside, self.m[1], zero),
        ]
    }
}

impl<T: Real> FlatSoil<T> {
    /// Lane i from the homogeneous soil `f(i)` over a flat ground (see
    /// [`RatchetSoil::is_flat_homogeneous`]).
    pub fn from_fn(f: impl Fn(usize) -> RatchetSoil) -> Self {
        let lane = |g: &dyn Fn(&RatchetSoil) -> f64| T::from_fn(|i| g(&f(i)));
        FlatSoil {
            k: [lane(&|s| s.k[0]), lane(&|s| s.k[1])],
            b: [lane(&|s| s.b[0]), lane(&|s| s.b[1])],
            m: [lane(&|s| s.m[0]), lane(&|s| s.m[1])],
            env: [lane(&|s| s.env[0]), lane(&|s| s.env[1])],
            ground_y: lane(&|s| s.params.ground_y),
            in_soil: lane(&|s| if s.in_soil { 1.0 } else { 0.0 }),
        }
    }
}

/// A soil model as the plant sees it: a passive resisting force and an added
/// mass while in soil, both functions of the tip state and the soil's own
/// state; events (entry, failures) happen after a plant substep.
pub trait SoilModel {
    /// The ratcheted B+K force the tip exerts on the soil, N, at tip position
    /// `tip` (m) and velocity `vel` (m/s). Zero out of soil.
    fn resist_force(&self, tip: &Vector2<f64>, vel: &Vector2<f64>) -> Vector2<f64>;
    /// [`SoilModel::resist_force`] with the bucket at the absolute angle φ
    /// whose (sin φ, cos φ) is `bucket`: a model whose force depends on the
    /// bucket's angle (the FEE's rake) takes it from here; the ratchet, a
    /// point contact at the tip, does not (docs/paths.md).
    #[inline(always)]
    fn resist_force_at(
        &self,
        tip: &Vector2<f64>,
        vel: &Vector2<f64>,
        bucket: (f64, f64),
    ) -> Vector2<f64> {
        let _ = bucket;
        self.resist_force(tip, vel)
    }
    /// The carried soil mass per axis, kg; zero out of soil.
    fn added_mass(&self) -> Vector2<f64>;
    /// Updates contact mode and set point after a plant substep at tip `tip`.
    fn after_substep(&mut self, tip: &Vector2<f64>) -> SoilEvent;
    /// Restarts the soil with the tip at `tip` (in soil if below the ground).
    fn reset(&mut self, tip: &Vector2<f64>);
    /// The current spring set point ρ_env, m.
    fn setpoint(&self) -> Vector2<f64>;
    /// Soil failures (set-point resets) so far.
    fn failures(&self) -> u32;
    /// Whether the tip is in soil (the contact mode).
    fn in_soil(&self) -> bool;
    /// Depth of the tip below the local ground, m (≥ 0).
    fn depth(&self, tip: &Vector2<f64>) -> f64;
}

/// The ratchet soil of docs/conventions.md, homogeneous by default, optionally layered,
/// with a rock, a random stiffness field and a carved terrain (see [`profile`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RatchetSoil {
    pub(crate) params: SoilParams,
    pub(crate) k: Vector2<f64>,
    pub(crate) b: Vector2<f64>,
    pub(crate) m: Vector2<f64>,
    pub(crate) env: Vector2<f64>,
    pub(crate) in_soil: bool,
    pub(crate) failures: u32,
    pub(crate) homogeneous: bool,
    pub(crate) profile: ProfileParams,
    pub(crate) field: Option<Grid>,
    pub(crate) terrain: Terrain,
    pub(crate) rock_active: bool,
    pub(crate) rock_inside: bool,
    pub(crate) rock_breakouts: u32,
    pub(crate) fee: Option<Fee>,
}

fn check_nonneg(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(key, v, "a finite number >= 0"))
    }
}

impl RatchetSoil {
    /// Builds the homogeneous soil over a flat ground with the tip initially
    /// at `tip`, after checking the parameters.
    pub fn try_new(params: SoilParams, tip: &Vector2<f64>) -> Result<Self> {
        Self::try_with_profile(
            params,
            ProfileParams::default(),
            tip,
            tip[0] - 1.0,
            tip[0] + 1.0,
        )
    }

    /// Builds the soil with a profile (layers, rock, field, terrain), tabulated
    /// over x ∈ [x_lo, x_hi] m, with the tip initially at `tip`.
    pub fn try_with_profile(
        params: SoilParams,
        profile: ProfileParams,
        tip: &Vector2<f64>,
        x_lo: f64,
        x_hi: f64,
    ) -> Result<Self> {
        check_nonneg("soil.k_x", params.k[0])?;
        check_nonneg("soil.k_y", params.k[1])?;
        check_nonneg("soil.b_x", params.b[0])?;
        check_nonneg("soil.b_y", params.b[1])?;
        check_nonneg("soil.m_x", params.m[0])?;
        check_nonneg("soil.m_y", params.m[1])?;
        check_nonneg("soil.s_dist_slope", params.s_dist_slope)?;
        if !(params.width.is_finite() && params.width > 0.0) {
            return Err(Error::invalid(
                "soil.width",
                params.width,
                "a finite number > 0 m",
            ));
        }
        if !(params.s_dist_offset.is_finite() && params.s_dist_offset > 0.0) {
            return Err(Error::invalid(
                "soil.s_dist_offset",
                params.s_dist_offset,
                "a finite number > 0 m",
            ));
        }
        if !params.ground_y.is_finite() {
            return Err(Error::invalid(
                "soil.ground_y",
                params.ground_y,
                "a finite number (m)",
            ));
        }
        if profile.layers > 2 {
            return Err(Error::invalid("soil.layers", profile.layers, "0, 1 or 2"));
        }
        let p = &profile.surface;
        if p.len() % 2 == 1
            || p.chunks_exact(2)
                .collect::<Vec<_>>()
                .windows(2)
                .any(|w| !(w[1][0] > w[0][0]))
        {
            return Err(Error::invalid(
                "soil.surface",
                format!("{p:?}"),
                "x1, y1, x2, y2, ... with x strictly increasing (or empty: flat)",
            ));
        }
        let r = &profile.rock;
        if r.enabled && !(r.x_max > r.x_min && r.depth_bottom > r.depth_top) {
            return Err(Error::invalid(
                "soil.rock.x_max",
                r.x_max,
                "a rock with x_min < x_max and depth_top < depth_bottom",
            ));
        }
        if profile.field.std > 0.0 && !(profile.field.length > 0.0) {
            return Err(Error::invalid(
                "soil.field.length",
                profile.field.length,
                "a number > 0 m",
            ));
        }
        let field = (profile.field.std > 0.0).then(|| random_field(&profile.field, x_lo, x_hi));
        let fee = match profile.model {
            SoilModelKind::Fee => Some(Fee::try_new(profile.fee)?),
            SoilModelKind::Ratchet => None,
        };
        let terrain = Terrain::new(params.ground_y, &profile.surface, profile.carve, x_lo, x_hi);
        let mut s = RatchetSoil {
            params,
            k: params.k_eff(),
            b: params.b_eff(),
            m: params.m_eff(),
            env: *tip,
            in_soil: false,
            failures: 0,
            homogeneous: profile.is_homogeneous(),
            field,
            terrain,
            rock_active: profile.rock.enabled,
            rock_inside: false,
            rock_breakouts: 0,
            fee,
            profile,
        };
        s.reset(tip);
        Ok(s)
    }

    /// Whether it is the homogeneous ratchet soil over a flat ground that
    /// never carves (what [`FlatSoil`] holds per lane).
    pub fn is_flat_homogeneous(&self) -> bool {
        self.homogeneous
            && self.fee.is_none()
            && !self.terrain.carves()
            && self.profile.surface.is_empty()
    }

    /// The parameters.
    pub fn params(&self) -> &SoilParams {
        &self.params
    }

    /// The profile parameters.
    pub fn profile(&self) -> &ProfileParams {
        &self.profile
    }

    /// The terrain (original and carved surface).
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Effective stiffness (x, y) of the base soil, N/m.
    pub fn stiffness(&self) -> Vector2<f64> {
        self.k
    }

    /// Effective damping (x, y) of the base soil, N·s/m.
    pub fn damping(&self) -> Vector2<f64> {
        self.b
    }

    /// Effective carried mass (x, y) now, kg.
    pub fn mass(&self) -> Vector2<f64> {
        self.m
    }

    /// Bounds for the time-step check: the largest K and B and the smallest M
    /// anywhere in the profile (rock and field included).
    pub fn stability_bounds(&self) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
        let (mut k, mut b, mut m) = (
            self.params.k_eff(),
            self.params.b_eff(),
            self.params.m_eff(),
        );
        let w = self.params.width;
        for l in &self.profile.layer[..self.profile.layers as usize] {
            for i in 0..2 {
                k[i] = k[i].max(l.k[i] * w);
                b[i] = b[i].max(l.b[i] * w);
                m[i] = m[i].min(l.m[i] * w);
            }
        }
        if let Some(f) = &self.field {
            let fmax = f.points().map(|p| p.1).fold(1.0, f64::max);
            k *= fmax;
        }
        if self.profile.rock.enabled {
            k *= self.profile.rock.k_scale.max(1.0);
        }
        (k, b, m)
    }

    /// Rocks broken out so far.
    pub fn rock_breakouts(&self) -> u32 {
        self.rock_breakouts
    }

    /// Whether the tip is pushing against an impassable rock now.
    pub fn blocked(&self) -> bool {
        self.rock_inside && self.rock_active && self.profile.rock.breakout_force == 0.0
    }

    /// The soil properties at tip position (x, y).
    #[inline]
    pub fn local(&self, x: f64, y: f64) -> LocalSoil {
        let p = &self.params;
        let base = LocalSoil {
            k: self.k,
            b: self.b,
            m: p.m_eff(),
            s_dist_slope: p.s_dist_slope,
            s_dist_offset: p.s_dist_offset,
            in_rock: false,
        };
        if self.homogeneous {
            return base;
        }
        self.local_profiled(x, y, base)
    }

    /// [`RatchetSoil::local`] through the layers, field and rock, from the base soil `l`.
    #[inline(never)]
    fn local_profiled(&self, x: f64, y: f64, mut l: LocalSoil) -> LocalSoil {
        let w = self.params.width;
        let d = self.terrain.original(x) - y;
        for layer in &self.profile.layer[..self.profile.layers as usize] {
            if d >= layer.top {
                l.k = Vector2::from(layer.k) * w;
                l.b = Vector2::from(layer.b) * w;
                l.m = Vector2::from(layer.m) * w;
                l.s_dist_slope = layer.s_dist_slope;
                l.s_dist_offset = layer.s_dist_offset;
            }
        }
        if let Some(f) = &self.field {
            l.k *= f.at(x);
        }
        let r = &self.profile.rock;
        if self.rock_active
            && x >= r.x_min
            && x <= r.x_max
            && d >= r.depth_top
            && d <= r.depth_bottom
        {
            l.k *= r.k_scale;
            l.in_rock = true;
        }
        l
    }

    /// The B+K force in a layered, rocky, random or FEE soil (in soil,
    /// below the surface), the bucket at the angle of (sin, cos) `bucket`.
    #[inline(never)]
    fn resist_force_profiled(
        &self,
        tip: &Vector2<f64>,
        vel: &Vector2<f64>,
        (sin_b, cos_b): (f64, f64),
    ) -> Vector2<f64> {
        if let Some(fee) = &self.fee {
            // The FEE at the local cut depth and speed, applied passively,
            // its rake turned with the bucket from −90°: by φ + π/2, in (−π, π].
            let depth = self.terrain.height(tip[0]) - tip[1];
            let turn = crate::arm::sincos::atan2(cos_b, -sin_b);
            let f = fee.force_turned(depth, (-vel[0]).max(0.0), turn);
            return fee::fee_tip_force(&f, vel);
        }
        let l = self.local(tip[0], tip[1]);
        ratchet_force(&l.k, &l.b, tip, vel, &self.env)
    }
}

impl SoilModel for RatchetSoil {
    /// The force with the bucket at −90° (the FEE's rake as given).
    #[inline(always)]
    fn resist_force(&self, tip: &Vector2<f64>, vel: &Vector2<f64>) -> Vector2<f64> {
        self.resist_force_at(tip, vel, (-1.0, 0.0))
    }

    #[inline(always)]
    fn resist_force_at(
        &self,
        tip: &Vector2<f64>,
        vel: &Vector2<f64>,
        bucket: (f64, f64),
    ) -> Vector2<f64> {
        if !self.in_soil || tip[1] >= self.terrain.height(tip[0]) {
            return Vector2::zeros();
        }
        // Per RK4 stage, the homogeneous soil skips the profile lookup
        // (`local` would return these same K and B, but through it — even
        // inlined, with its out-of-line profile call in the stage code — the
        // closed loop takes ≈ 180 more instructions a step).
        if self.homogeneous {
            return ratchet_force(&self.k, &self.b, tip, vel, &self.env);
        }
        self.resist_force_profiled(tip, vel, bucket)
    }

    #[inline]
    fn added_mass(&self) -> Vector2<f64> {
        if self.in_soil {
            self.m
        } else {
            Vector2::zeros()
        }
    }

    fn after_substep(&mut self, tip: &Vector2<f64>) -> SoilEvent {
        let below = tip[1] < self.terrain.height(tip[0]);
        if !self.in_soil {
            if below {
                self.in_soil = true;
                self.env = *tip;
                self.m = self.local(tip[0], tip[1]).m;
                self.terrain.carve_to(tip[0], tip[1]);
                return SoilEvent::Entered;
            }
            return SoilEvent::None;
        }
        if !below {
            self.in_soil = false;
            self.terrain.lift();
            return SoilEvent::Left;
        }
        self.terrain.carve_to(tip[0], tip[1]);
        if self.fee.is_some() {
            return SoilEvent::None; // continuous failure: no spring, no set point
        }
        let l = self.local(tip[0], tip[1]);
        if self.rock_active {
            if l.in_rock && !self.rock_inside {
                // Contact with the rock face: its spring starts here.
                self.rock_inside = true;
                self.env = *tip;
                return SoilEvent::None;
            }
            if !l.in_rock && self.rock_inside {
                self.rock_inside = false;
                self.env = *tip;
                return SoilEvent::None;
            }
            if l.in_rock {
                let bo = self.profile.rock.breakout_force;
                if bo > 0.0 && l.k[0] * (self.env[0] - tip[0]) >= bo {
                    self.rock_active = false;
                    self.rock_inside = false;
                    self.rock_breakouts += 1;
                    self.env = *tip;
                    self.m = self.local(tip[0], tip[1]).m;
                    return SoilEvent::Failed;
                }
                return SoilEvent::None;
            }
        }
        let (slope, offset) = (l.s_dist_slope, l.s_dist_offset);
        if self.params.setpoint == Setpoint::Moving
            && fails(self.env[0], tip[0], self.depth(tip), slope, offset)
        {
            // Eq. 5 along the cut
            self.env = *tip;
            self.failures += 1;
            self.m = l.m;
            return SoilEvent::Failed;
        }
        SoilEvent::None
    }

    fn reset(&mut self, tip: &Vector2<f64>) {
        self.terrain.reset();
        self.rock_active = self.profile.rock.enabled;
        self.rock_inside = false;
        self.rock_breakouts = 0;
        self.env = *tip;
        self.in_soil = tip[1] < self.terrain.height(tip[0]);
        self.failures = 0;
        self.m = self.local(tip[0], tip[1]).m;
    }

    fn setpoint(&self) -> Vector2<f64> {
        self.env
    }

    fn failures(&self) -> u32 {
        self.failures
    }

    fn in_soil(&self) -> bool {
        self.in_soil
    }

    #[inline]
    fn depth(&self, tip: &Vector2<f64>) -> f64 {
        (self.terrain.height(tip[0]) - tip[1]).max(0.0)
    }
}

/// Zelenin's empirical cutting force for a bucket (Eqs. 2–3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zelenin {
    /// Blows of the compaction tester C (soil compactness); default 1 (loose sand).
    pub blows: f64,
    /// Tool width l, m; default 0.1.
    pub width_m: f64,
    /// Tool (cutting) angle α, degrees; default 45.
    pub tool_angle_deg: f64,
    /// Plate thickness s, cm; default 0.5.
    pub plate_thickness_cm: f64,
    /// Teeth reduction coefficient νμ (1: no teeth); default 1.
    pub nu_mu: f64,
}

impl Default for Zelenin {
    fn default() -> Self {
        Zelenin {
            blows: 1.0,
            width_m: 0.1,
            tool_angle_deg: 45.0,
            plate_thickness_cm: 0.5,
            nu_mu: 1.0,
        }
    }
}

impl Zelenin {
    /// K_z = 10 C (1 + 2.6 l)(1 + 0.0075 α)(1 + 0.03 s) νμ (Eq. 2), N/cm^1.35.
    pub fn k_z(&self) -> f64 {
        10.0 * self.blows
            * (1.0 + 2.6 * self.width_m)
            * (1.0 + 0.0075 * self.tool_angle_deg)
            * (1.0 + 0.03 * self.plate_thickness_cm)
            * self.nu_mu // Eq. 2
    }

    /// Cutting force P = K_z h^1.35 (Eq. 3) at depth `depth_m` (m; h is taken in cm), N.
    pub fn cutting_force(&self, depth_m: f64) -> f64 {
        self.k_z() * (100.0 * depth_m.max(0.0)).powf(1.35) // Eq. 3
    }

    /// The spring stiffness whose force at the failure distance `s_dist` (m)
    /// equals the cutting force at `depth_m`, N/m.
    pub fn spring_stiffness(&self, depth_m: f64, s_dist: f64) -> f64 {
        self.cutting_force(depth_m) / s_dist
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zelenin_matches_spec_order_of_magnitude() {
        // docs/conventions.md: a 0.1 m bucket in loose sand gives P ≈ 660 N at 15 cm.
        let p = Zelenin::default().cutting_force(0.15);
        assert!((p - 660.0).abs() < 0.02 * 660.0, "P = {p}");
    }

    #[test]
    fn ratchet_holds_at_zero_speed_and_releases_on_withdrawal() {
        let k = Vector2::new(1000.0, 1000.0);
        let b = Vector2::new(10.0, 10.0);
        let env = Vector2::new(1.0, -0.1);
        let tip = Vector2::new(0.99, -0.11);
        let held = ratchet_force(&k, &b, &tip, &Vector2::zeros(), &env);
        assert!((held[0] + 10.0).abs() < 1e-12 && (held[1] + 10.0).abs() < 1e-12);
        let back = ratchet_force(&k, &b, &tip, &Vector2::new(1e-9, 0.0), &env);
        assert_eq!(back[0], 0.0);
    }
}

crate::snapshot::persist!(RatchetSoil {
    k,
    b,
    m,
    env,
    in_soil,
    failures,
    terrain,
    rock_active,
    rock_inside,
    rock_breakouts,
});

//! The fundamental earthmoving equation (FEE): the force on a flat blade that
//! cuts a level soil, from a trial soil wedge whose failure plane is the one
//! needing the least force (Reece 1964; McKyes 1985, *Soil Cutting and
//! Tillage*, Elsevier, ch. 4, with McKyes' inertia term for the speed). A
//! passive soil force, like the ratchet of [`super`]: it resists the cut and
//! never drives the tool. `docs/fee.md` has the derivation and the checks.
//!
//! # Geometry
//!
//! A blade of width w has its tip at depth d below a level surface and moves
//! horizontally at speed v in the cutting direction. Its face rises from the
//! tip at the rake angle α above the horizontal, leaning back, away from the
//! cut, when α < 90° (α = 90°: a vertical blade, like the excav bucket held at
//! −90°; α > 90°: leaning forward over the soil). The soil ahead fails as a
//! rigid wedge bounded by the face, the surface and a straight failure plane
//! that rises forward from the tip at β above the horizontal. Soil: density ρ
//! (unit weight γ = ρ g), cohesion c, internal friction φ; soil–blade adhesion
//! c_a and friction δ; surcharge q on the surface.
//!
//! # Equations (numbered as in `docs/fee.md`)
//!
//! - (F1) `P = w d (ρ g d N_γ + c N_c + c_a N_ca + q N_q + ρ v² N_a)`, the FEE:
//!   the resultant of the normal and friction stresses on the face, inclined
//!   at δ to the face normal.
//! - With `D = cos(α+δ) + sin(α+δ) cot(β+φ)` (McKyes' forms):
//!   - (F2) `N_γ = (cot α + cot β) / (2 D)`
//!   - (F3) `N_c = (1 + cot β cot(β+φ)) / D`
//!   - (F4) `N_ca = (1 − cot α cot(β+φ)) / D`
//!   - (F5) `N_q = (cot α + cot β) / D = 2 N_γ`
//!   - (F6) `N_a = (tan β + cot(β+φ)) / ((1 + tan β cot α) D)`, the inertia of
//!     the soil accelerated from rest across the failure plane to the wedge's
//!     velocity `v sin α / sin(α+β)` along it.
//! - They are computed in the equivalent sine form (the form of Swick and
//!   Perumpral's 1988 model),
//!   regular over the whole domain (no cot or tan pole at β = 90°): with
//!   `S = D sin(β+φ) = sin(α+β+δ+φ)`, `N_γ = sin(α+β) sin(β+φ) / (2 sin α sin β S)`,
//!   `N_c = cos φ / (sin β S)`, `N_ca = −cos(α+β+φ) / (sin α S)`,
//!   `N_a = sin α cos φ / (sin(α+β) S)`; see [`fee_factors`].
//! - (F7) β* minimises P over the wedges that exist, `0 < β < π − α − δ − φ`
//!   (where S > 0): the soil fails on the plane that needs the least force.
//!   One β* serves all terms: the total is minimised, not each factor (the
//!   common shortcut, β* of N_γ alone, differs only when c, q or v matter).
//! - (F8) `H = P sin(α+δ) + c_a d w cot α` and (F9) `V = P cos(α+δ) − c_a d w`:
//!   the force of the blade **on the soil** (the F_c convention of docs/conventions.md), H
//!   along the cutting direction, V upward. The adhesion `c_a d w / sin α`
//!   acts along the face, down towards the tip, apart from P (McKyes'
//!   decomposition). V > 0: the blade lifts the soil, and the soil pulls the
//!   blade down into the cut; V < 0 (steep or rough blades, α + δ > 90°): the
//!   soil pushes the blade up and out. `√(H² + V²) = P` only when c_a = 0.
//!
//! # Passive use (not wired into the simulator)
//!
//! The FEE is a failure force: it exists only while the blade advances into
//! the soil. Apply it at the tip while the tip is below the ground (depth
//! `max(0, ground_y − y_tip)`) and moves in the cutting direction (−x in
//! excav), with `speed = −ρ̇_x`; zero when the tip withdraws (ρ̇_x ≥ 0) or is
//! out of soil. [`fee_tip_force`] does this per axis in excav's frame: F_c =
//! (−H, V) while ρ̇_x < 0, with V zeroed, as the ratchet does, whenever it has
//! the strict opposite sign to ρ̇_y. The soil then never does positive work
//! on the bucket. Holding a load at rest is not the FEE's job (a stalled tool
//! fails no soil); combine with the ratchet spring if that is wanted.
//!
//! # Numerics
//!
//! P(β) is scanned at [`SCAN_POINTS`] interior points of the domain, then a
//! golden-section search runs on the two scan intervals around the best
//! point until the bracket is below [`BETA_TOL_RAD`]. P is flat at its
//! minimum: rounding limits β* itself to ~1e-8 rad, which costs ~1e-16
//! relative in P, so P is exact to rounding (the tests demand 1e-9 relative
//! against a brute-force search). About 115 evaluations of one `sin_cos`
//! each, ~2 µs in a release build; no allocation, no panic, no unbounded loop.
//!
//! # Validation
//!
//! [`Fee::try_new`] and [`fee_force`] check the parameters once and name the
//! key of the first bad one: `soil.fee.width`, `soil.fee.rake_angle_deg`,
//! `soil.fee.density`, `soil.fee.gravity`, `soil.fee.cohesion`,
//! `soil.fee.adhesion`, `soil.fee.surcharge`, `soil.fee.friction_angle_deg`,
//! `soil.fee.tool_friction_angle_deg`. [`Fee::force`] is then infallible: a
//! depth that is not > 0 (out of soil, or NaN) or a non-finite depth or speed
//! gives [`FeeForce::ZERO`]. In the rare corner where adhesion outweighs every
//! other term (a weightless, cohesionless soil on a low-rake blade) the
//! minimum of (F1) is negative; P is then clamped to 0.
//!
//! # Checks (unit tests below)
//!
//! - Rankine (α = 90°, δ = 0): `H = ½ ρ g d² w K_p + 2 c d w √K_p + q d w K_p`,
//!   `K_p = tan²(45° + φ/2)`, `β* = 45° − φ/2`, to 1e-9 relative.
//! - Coulomb's passive wedge with wall friction and batter (c = q = 0):
//!   `2 N_γ(β*) = K_p`, to 1e-9 relative over a grid of α, δ, φ.
//! - (F1)–(F6) against a direct solve of the wedge's two force balances,
//!   inertia included, at random β.
//! - A published worked example (PitStudio's terramechanics notes, an
//!   independent implementation; no textbook example with full numbers could
//!   be found for this work): β*, N_γ, P, H, V within 1% and to its printed
//!   precision.
//!
//! McKyes' own equation numbers could not be checked against the book; the
//! forms above were transcribed from the secondary sources listed in
//! `docs/fee.md` and verified by the independent wedge solve.

use crate::error::{Error, Result};
use nalgebra::Vector2;
use std::f64::consts::PI;

/// The smallest rake a bucket turned from its rake is taken at, deg: below
/// it the face is nearly level and the equation's cot α terms grow without
/// bound (see [`Fee::force_turned`]).
pub const MIN_RAKE_DEG: f64 = 10.0;

/// Interior points of the β pre-scan over `(0, π − α − δ − φ)`.
pub const SCAN_POINTS: usize = 64;

/// Width of the golden-section bracket at which the β search stops, rad.
pub const BETA_TOL_RAD: f64 = 1e-11;

/// Golden-section iterations at most (the bracket shrinks below
/// [`BETA_TOL_RAD`] in about 50).
const MAX_GOLDEN_ITERS: usize = 100;

/// 1/φ_golden = (√5 − 1)/2.
const INV_GOLDEN: f64 = 0.618_033_988_749_894_8;

/// Parameters of the FEE blade and soil (defaults: the 0.1 m excav bucket,
/// vertical, in a loose dry sand).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeeParams {
    /// Blade width w, m; > 0; default 0.1 (the Zelenin bucket of docs/conventions.md).
    pub width_m: f64,
    /// Rake angle α of the blade face from the horizontal, deg; in (0, 180);
    /// typical 30–90; default 90 (the bucket held vertical, at −90°).
    pub rake_angle_deg: f64,
    /// Soil bulk density ρ, kg/m³; > 0; typical 1300–2000; default 1600
    /// (unit weight ρ g ≈ 15.7 kN/m³).
    pub density_kg_m3: f64,
    /// Gravitational acceleration g, m/s²; ≥ 0; default 9.81 (set it from
    /// `arm.gravity` when wiring; 3.71 on Mars).
    pub gravity_m_s2: f64,
    /// Soil cohesion c, Pa; ≥ 0; 0 for dry sand, 1–50 kPa for loams and clays;
    /// default 0.
    pub cohesion_pa: f64,
    /// Soil–blade adhesion c_a, Pa; ≥ 0; usually ≤ c; default 0.
    pub adhesion_pa: f64,
    /// Surcharge q on the soil surface ahead of the blade, Pa; ≥ 0; default 0.
    pub surcharge_pa: f64,
    /// Internal friction angle φ of the soil, deg; in [0, 90); typical 25–45;
    /// default 30.
    pub friction_angle_deg: f64,
    /// Soil–blade friction angle δ, deg; in [0, 90); typically ½φ to ⅔φ;
    /// default 20.
    pub tool_friction_angle_deg: f64,
}

impl Default for FeeParams {
    fn default() -> Self {
        FeeParams {
            width_m: 0.1,
            rake_angle_deg: 90.0,
            density_kg_m3: 1600.0,
            gravity_m_s2: 9.81,
            cohesion_pa: 0.0,
            adhesion_pa: 0.0,
            surcharge_pa: 0.0,
            friction_angle_deg: 30.0,
            tool_friction_angle_deg: 20.0,
        }
    }
}

impl FeeParams {
    /// Soil unit weight γ = ρ g, N/m³ (default ≈ 15 700).
    pub fn unit_weight_n_m3(&self) -> f64 {
        self.density_kg_m3 * self.gravity_m_s2
    }

    /// Checks every parameter; the error names the first bad key.
    pub fn validate(&self) -> Result<()> {
        let positive = |key: &str, v: f64, unit: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    key,
                    v,
                    &format!("a finite number > 0 ({unit})"),
                ))
            }
        };
        let nonneg = |key: &str, v: f64, unit: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    key,
                    v,
                    &format!("a finite number >= 0 ({unit})"),
                ))
            }
        };
        let angle = |key: &str, v: f64| {
            if v.is_finite() && (0.0..90.0).contains(&v) {
                Ok(())
            } else {
                Err(Error::invalid(key, v, "an angle in [0, 90) deg"))
            }
        };
        positive("soil.fee.width", self.width_m, "m")?;
        if !(self.rake_angle_deg.is_finite()
            && self.rake_angle_deg > 0.0
            && self.rake_angle_deg < 180.0)
        {
            return Err(Error::invalid(
                "soil.fee.rake_angle_deg",
                self.rake_angle_deg,
                "an angle in (0, 180) deg",
            ));
        }
        positive("soil.fee.density", self.density_kg_m3, "kg/m^3")?;
        nonneg("soil.fee.gravity", self.gravity_m_s2, "m/s^2")?;
        nonneg("soil.fee.cohesion", self.cohesion_pa, "Pa")?;
        nonneg("soil.fee.adhesion", self.adhesion_pa, "Pa")?;
        nonneg("soil.fee.surcharge", self.surcharge_pa, "Pa")?;
        angle("soil.fee.friction_angle_deg", self.friction_angle_deg)?;
        angle(
            "soil.fee.tool_friction_angle_deg",
            self.tool_friction_angle_deg,
        )?;
        let limit = 180.0 - self.friction_angle_deg - self.tool_friction_angle_deg;
        if self.rake_angle_deg >= limit {
            // No wedge exists: S = sin(α+β+δ+φ) ≤ 0 for every β > 0.
            return Err(Error::invalid(
                "soil.fee.rake_angle_deg",
                self.rake_angle_deg,
                &format!(
                    "an angle below 180 - friction - tool friction = {limit} deg (no failure wedge otherwise)"
                ),
            ));
        }
        Ok(())
    }
}

/// The dimensionless FEE factors at one failure-plane angle (F2)–(F6).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeeFactors {
    /// Weight factor N_γ (F2), multiplies ρ g d² w; ~0.5–5.
    pub n_gamma: f64,
    /// Cohesion factor N_c (F3), multiplies c d w; ~1–5.
    pub n_c: f64,
    /// Adhesion factor N_ca (F4), multiplies c_a d w; may be negative for low rakes.
    pub n_ca: f64,
    /// Surcharge factor N_q = 2 N_γ (F5), multiplies q d w.
    pub n_q: f64,
    /// Inertia (speed) factor N_a (F6), multiplies ρ v² d w.
    pub n_a: f64,
}

/// The FEE force on the soil at the least-force failure plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeeForce {
    /// P of (F1), N: the normal-plus-friction resultant on the face, inclined
    /// at δ to its normal; ≥ 0.
    pub total: f64,
    /// H of (F8), N: the blade's force on the soil along the cutting
    /// direction (the draft); ≥ 0 in practice.
    pub horizontal: f64,
    /// V of (F9), N: the blade's force on the soil, upward positive (the soil
    /// then pulls the blade down into the cut); negative for steep blades.
    pub vertical: f64,
    /// Failure-plane angle β* from the horizontal (F7), rad; 0 when out of soil.
    pub beta_rad: f64,
    /// The factors (F2)–(F6) at β*; all zero when out of soil.
    pub factors: FeeFactors,
}

impl FeeForce {
    /// No force: the tool is out of soil.
    pub const ZERO: FeeForce = FeeForce {
        total: 0.0,
        horizontal: 0.0,
        vertical: 0.0,
        beta_rad: 0.0,
        factors: FeeFactors {
            n_gamma: 0.0,
            n_c: 0.0,
            n_ca: 0.0,
            n_q: 0.0,
            n_a: 0.0,
        },
    };
}

/// Upper end of the wedge domain `π − α − δ − φ`, rad, for rake α, soil
/// friction φ and blade friction δ (rad); β* lies strictly between 0 and it.
#[inline]
pub fn beta_max_rad(rake_rad: f64, friction_rad: f64, tool_friction_rad: f64) -> f64 {
    PI - rake_rad - tool_friction_rad - friction_rad
}

/// The factors (F2)–(F6) at failure-plane angle `beta_rad` for rake α, soil
/// friction φ and blade friction δ (all rad), in the sine form. Meaningful for
/// `0 < β < beta_max_rad(α, φ, δ)`; outside it the values are not those of a
/// wedge (they may be negative or infinite, never a panic).
pub fn fee_factors(
    rake_rad: f64,
    friction_rad: f64,
    tool_friction_rad: f64,
    beta_rad: f64,
) -> FeeFactors {
    let (a, p, b) = (rake_rad, friction_rad, beta_rad);
    let s = (a + b + tool_friction_rad + p).sin(); // S = D sin(β+φ)
    let n_gamma = (a + b).sin() * (b + p).sin() / (2.0 * a.sin() * b.sin() * s); // (F2)
    FeeFactors {
        n_gamma,
        n_c: p.cos() / (b.sin() * s),                 // (F3)
        n_ca: -(a + b + p).cos() / (a.sin() * s),     // (F4)
        n_q: 2.0 * n_gamma,                           // (F5)
        n_a: a.sin() * p.cos() / ((a + b).sin() * s), // (F6)
    }
}

/// The depth- and speed-dependent coefficients of (F1) per unit w d.
#[derive(Debug, Clone, Copy)]
struct Loads {
    /// ρ g d + 2 q, multiplying N_γ (the surcharge folded in by N_q = 2 N_γ), Pa.
    weight_surcharge: f64,
    /// c, Pa.
    cohesion: f64,
    /// c_a, Pa.
    adhesion: f64,
    /// ρ v², Pa.
    inertia: f64,
}

/// A validated FEE blade-and-soil, with its angles' sines and cosines
/// precomputed so that each trial wedge costs one `sin_cos`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fee {
    params: FeeParams,
    /// The rake α, rad (the parameter's, or turned with the bucket).
    rake_rad: f64,
    sin_a: f64,
    cos_a: f64,
    sin_ad: f64,
    cos_ad: f64,
    sin_p: f64,
    cos_p: f64,
    sin_ap: f64,
    cos_ap: f64,
    sin_adp: f64,
    cos_adp: f64,
    beta_hi: f64,
}

impl Fee {
    /// Builds the model after checking the parameters (see [`FeeParams::validate`]).
    pub fn try_new(params: FeeParams) -> Result<Self> {
        params.validate()?;
        Ok(Self::with_rake(params, params.rake_angle_deg.to_radians()))
    }

    /// The model of valid `params` with the rake `a` rad in place of theirs.
    fn with_rake(params: FeeParams, a: f64) -> Self {
        let p = params.friction_angle_deg.to_radians();
        let d = params.tool_friction_angle_deg.to_radians();
        let (sin_a, cos_a) = a.sin_cos();
        let (sin_ad, cos_ad) = (a + d).sin_cos();
        let (sin_p, cos_p) = p.sin_cos();
        let (sin_ap, cos_ap) = (a + p).sin_cos();
        let (sin_adp, cos_adp) = (a + d + p).sin_cos();
        Fee {
            params,
            rake_rad: a,
            sin_a,
            cos_a,
            sin_ad,
            cos_ad,
            sin_p,
            cos_p,
            sin_ap,
            cos_ap,
            sin_adp,
            cos_adp,
            beta_hi: beta_max_rad(a, p, d),
        }
    }

    /// [`Fee::force`] with the blade turned by `turn` rad from its rake (the
    /// bucket turned from −90°, counter-clockwise positive: the rake grows
    /// with the bucket's absolute angle). The turned rake is held within the
    /// FEE's domain, from [`MIN_RAKE_DEG`] to 1° short of the wedge limit
    /// 180° − φ − δ: a bucket curled past them is taken as the nearest blade
    /// the equation holds for (docs/paths.md). `turn` = 0 is [`Fee::force`].
    pub fn force_turned(&self, depth_m: f64, speed_m_s: f64, turn: f64) -> FeeForce {
        if turn == 0.0 || !turn.is_finite() {
            return self.force(depth_m, speed_m_s);
        }
        let p = &self.params;
        let hi = (180.0 - p.friction_angle_deg - p.tool_friction_angle_deg - 1.0).to_radians();
        let lo = MIN_RAKE_DEG.to_radians();
        if !(hi > lo) {
            // A domain narrower than the bounds (friction angles summing to
            // over 160°): the blade cannot turn within it.
            return self.force(depth_m, speed_m_s);
        }
        let a = (p.rake_angle_deg.to_radians() + turn).clamp(lo, hi);
        Self::with_rake(*p, a).force(depth_m, speed_m_s)
    }

    /// The rake α the model cuts with, rad.
    pub fn rake_rad(&self) -> f64 {
        self.rake_rad
    }

    /// The parameters.
    pub fn params(&self) -> &FeeParams {
        &self.params
    }

    /// Upper end of the wedge domain π − α − δ − φ, rad.
    pub fn beta_max_rad(&self) -> f64 {
        self.beta_hi
    }

    /// P/(w d) of (F1) at failure-plane angle `beta` (rad, inside the domain), Pa.
    #[inline]
    fn per_area(&self, loads: &Loads, beta: f64) -> f64 {
        let (sb, cb) = beta.sin_cos();
        let s_ab = self.sin_a * cb + self.cos_a * sb; // sin(α+β)
        let s_bp = sb * self.cos_p + cb * self.sin_p; // sin(β+φ)
        let c_abp = cb * self.cos_ap - sb * self.sin_ap; // cos(α+β+φ)
        let s = sb * self.cos_adp + cb * self.sin_adp; // S = sin(α+β+δ+φ)
        let numerator = loads.weight_surcharge * s_ab * s_bp / (2.0 * self.sin_a * sb)
            + loads.cohesion * self.cos_p / sb
            - loads.adhesion * c_abp / self.sin_a
            + loads.inertia * self.sin_a * self.cos_p / s_ab;
        numerator / s
    }

    fn loads(&self, depth_m: f64, speed_m_s: f64) -> Loads {
        let p = &self.params;
        Loads {
            weight_surcharge: p.density_kg_m3 * p.gravity_m_s2 * depth_m + 2.0 * p.surcharge_pa,
            cohesion: p.cohesion_pa,
            adhesion: p.adhesion_pa,
            inertia: p.density_kg_m3 * speed_m_s * speed_m_s,
        }
    }

    /// P of (F1) at a given failure-plane angle `beta_rad` (rad, in
    /// `(0, beta_max_rad)`), for tip depth `depth_m` (m, > 0) and cutting
    /// speed `speed_m_s` (m/s), N, unclamped: the trial-wedge force that (F7)
    /// minimises.
    pub fn total_at_beta(&self, depth_m: f64, speed_m_s: f64, beta_rad: f64) -> f64 {
        let loads = self.loads(depth_m, speed_m_s);
        self.per_area(&loads, beta_rad) * self.params.width_m * depth_m
    }

    /// β* and P/(w d) at it (F7): pre-scan, then golden section.
    fn minimise(&self, loads: &Loads) -> (f64, f64) {
        let h = self.beta_hi / SCAN_POINTS as f64;
        let mut best_i = 1;
        let mut best_f = self.per_area(loads, h);
        for i in 2..SCAN_POINTS {
            let f = self.per_area(loads, h * i as f64);
            if f < best_f {
                best_i = i;
                best_f = f;
            }
        }
        let mut best_beta = h * best_i as f64;
        // The minimum lies between the scan neighbours of the best point
        // (the domain ends, where P → +∞, are never evaluated).
        let mut lo = h * (best_i - 1) as f64;
        let mut hi = h * (best_i + 1) as f64;
        let mut x1 = hi - INV_GOLDEN * (hi - lo);
        let mut x2 = lo + INV_GOLDEN * (hi - lo);
        let mut f1 = self.per_area(loads, x1);
        let mut f2 = self.per_area(loads, x2);
        for _ in 0..MAX_GOLDEN_ITERS {
            if hi - lo <= BETA_TOL_RAD {
                break;
            }
            if f1 <= f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - INV_GOLDEN * (hi - lo);
                f1 = self.per_area(loads, x1);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + INV_GOLDEN * (hi - lo);
                f2 = self.per_area(loads, x2);
            }
        }
        for (x, f) in [(x1, f1), (x2, f2)] {
            if f < best_f {
                best_beta = x;
                best_f = f;
            }
        }
        (best_beta, best_f)
    }

    /// The FEE force for tip depth `depth_m` (m; ≤ 0 or NaN: out of soil) and
    /// cutting speed `speed_m_s` (m/s along the cut; its square enters), with
    /// β minimising P (F7); [`FeeForce::ZERO`] out of soil or for a
    /// non-finite depth or speed.
    pub fn force(&self, depth_m: f64, speed_m_s: f64) -> FeeForce {
        if !(depth_m > 0.0 && depth_m.is_finite() && speed_m_s.is_finite()) {
            return FeeForce::ZERO;
        }
        let loads = self.loads(depth_m, speed_m_s);
        let (beta, per_area) = self.minimise(&loads);
        let w = self.params.width_m;
        let total = (per_area * w * depth_m).max(0.0); // (F1), clamped (module docs)
        let adhesion = self.params.adhesion_pa * depth_m * w;
        FeeForce {
            total,
            horizontal: total * self.sin_ad + adhesion * self.cos_a / self.sin_a, // (F8)
            vertical: total * self.cos_ad - adhesion,                             // (F9)
            beta_rad: beta,
            factors: fee_factors(
                self.rake_rad,
                self.params.friction_angle_deg.to_radians(),
                self.params.tool_friction_angle_deg.to_radians(),
                beta,
            ),
        }
    }
}

/// The FEE force with β minimising it (F1)–(F9), checking the parameters
/// (errors name `soil.fee.*`) and requiring a finite `depth_m` (m; ≤ 0 is out
/// of soil and gives [`FeeForce::ZERO`]) and `speed_m_s` (m/s along the cut).
/// [`Fee::try_new`] once and [`Fee::force`] per step is the cheaper pair.
pub fn fee_force(params: &FeeParams, depth_m: f64, speed_m_s: f64) -> Result<FeeForce> {
    let fee = Fee::try_new(*params)?;
    if !depth_m.is_finite() {
        return Err(Error::invalid(
            "depth_m",
            depth_m,
            "a finite depth in m (<= 0: out of soil)",
        ));
    }
    if !speed_m_s.is_finite() {
        return Err(Error::invalid(
            "speed_m_s",
            speed_m_s,
            "a finite speed in m/s",
        ));
    }
    Ok(fee.force(depth_m, speed_m_s))
}

/// The force the tip exerts on the soil (the F_c of docs/conventions.md, N) in excav's frame
/// (x right, y up, digging toward −x) from an FEE force evaluated at the tip's
/// depth and cutting speed −ρ̇_x, applied passively: (−H, V) while the tip
/// advances (ρ̇_x < 0), zero otherwise; V zeroed when it has the strict
/// opposite sign to ρ̇_y, and H never pulls. So F_c·ρ̇ ≥ 0 always: the soil
/// never does positive work on the bucket.
pub fn fee_tip_force(force: &FeeForce, tip_vel: &Vector2<f64>) -> Vector2<f64> {
    if !(tip_vel[0] < 0.0) {
        return Vector2::zeros(); // withdrawing, at rest or NaN: no cut, no failure force
    }
    let fx = -force.horizontal.max(0.0);
    let fy = if force.vertical * tip_vel[1] < 0.0 {
        0.0
    } else {
        force.vertical
    };
    Vector2::new(fx, fy)
}

#[cfg(test)]
mod tests {
    //! The FEE against closed forms it must reduce to (Rankine, Coulomb), an
    //! independent solve of the wedge's force balance, a brute-force search
    //! for β*, and a published worked example; plus validation and passivity.
    use super::*;
    use crate::rng::SampleRng;

    const G: f64 = 9.81;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    fn params(rake: f64, phi: f64, delta: f64) -> FeeParams {
        FeeParams {
            width_m: 1.0,
            rake_angle_deg: rake,
            density_kg_m3: 1800.0,
            gravity_m_s2: G,
            cohesion_pa: 0.0,
            adhesion_pa: 0.0,
            surcharge_pa: 0.0,
            friction_angle_deg: phi,
            tool_friction_angle_deg: delta,
        }
    }

    fn kp_rankine(phi_deg: f64) -> f64 {
        (PI / 4.0 + phi_deg.to_radians() / 2.0).tan().powi(2)
    }

    /// Coulomb's passive coefficient for a wall with friction δ, batter θ from
    /// the vertical and a level backfill (plane failure surface; the form
    /// printed in geotechnical texts, e.g. Das, with θ > 0 leaning over the soil).
    fn kp_coulomb(phi: f64, delta: f64, theta: f64) -> f64 {
        let s = ((phi + delta).sin() * phi.sin() / ((delta - theta).cos() * theta.cos())).sqrt();
        (phi + theta).cos().powi(2)
            / (theta.cos().powi(2) * (delta - theta).cos() * (1.0 - s).powi(2))
    }

    #[test]
    fn rankine_passive_smooth_vertical_wall_cohesionless() {
        // α = 90°, δ = 0, c = q = 0: H = ½ ρ g d² w K_p, V = 0, β* = 45° − φ/2.
        for phi in [20.0, 30.0, 37.5, 45.0] {
            let mut p = params(90.0, phi, 0.0);
            p.width_m = 0.7;
            let d = 0.23;
            let f = fee_force(&p, d, 0.0).unwrap();
            let h = 0.5 * 1800.0 * G * d * d * 0.7 * kp_rankine(phi);
            assert!(
                rel(f.horizontal, h) < 1e-9,
                "phi {phi}: {} vs {h}",
                f.horizontal
            );
            assert!(f.vertical.abs() < 1e-9 * h);
            let beta = (45.0 - phi / 2.0).to_radians();
            assert!(
                (f.beta_rad - beta).abs() < 1e-6,
                "beta {} vs {beta}",
                f.beta_rad
            );
        }
    }

    #[test]
    fn rankine_passive_with_cohesion_and_surcharge() {
        // Rankine–Bell: H = ½ γ d² K_p + 2 c d √K_p + q d K_p per unit width;
        // all three factors are least at the same β = 45° − φ/2.
        for phi in [0.0, 15.0, 30.0, 40.0] {
            let mut p = params(90.0, phi, 0.0);
            p.cohesion_pa = 12e3;
            p.surcharge_pa = 3e3;
            p.width_m = 0.4;
            let d = 0.3;
            let kp = kp_rankine(phi);
            let h =
                (0.5 * 1800.0 * G * d * d * kp + 2.0 * 12e3 * d * kp.sqrt() + 3e3 * d * kp) * 0.4;
            let f = fee_force(&p, d, 0.0).unwrap();
            assert!(
                rel(f.horizontal, h) < 1e-9,
                "phi {phi}: {} vs {h}",
                f.horizontal
            );
            assert!(rel(f.total, h) < 1e-9);
            assert!((f.beta_rad - (45.0 - phi / 2.0).to_radians()).abs() < 1e-6);
        }
    }

    #[test]
    fn coulomb_passive_wedge_with_wall_friction_and_batter() {
        // c = q = v = 0: the FEE wedge is Coulomb's passive wedge, so
        // P = ½ ρ g d² w K_p, i.e. 2 N_γ(β*) = K_p with batter θ = 90° − α.
        for rake in [45.0, 60.0, 75.0, 90.0, 105.0] {
            for phi in [25.0, 30.0, 35.0, 40.0] {
                for delta in [0.0, 10.0, 20.0] {
                    let p = params(rake, phi, delta);
                    let f = Fee::try_new(p).unwrap().force(0.5, 0.0);
                    let kp = kp_coulomb(
                        f64::to_radians(phi),
                        f64::to_radians(delta),
                        f64::to_radians(90.0 - rake),
                    );
                    assert!(
                        rel(2.0 * f.factors.n_gamma, kp) < 1e-9,
                        "rake {rake} phi {phi} delta {delta}: {} vs {kp}",
                        2.0 * f.factors.n_gamma
                    );
                    assert!(rel(f.total, 0.5 * 1800.0 * G * 0.25 * kp) < 1e-9);
                }
            }
        }
        // Textbook values (vertical wall, φ = 30°): K_p = 4.143 (δ = 10°), 4.977 (15°), 6.105 (20°).
        for (delta, kp) in [(10.0, 4.143), (15.0, 4.977), (20.0, 6.105)] {
            let f = Fee::try_new(params(90.0, 30.0, delta))
                .unwrap()
                .force(1.0, 0.0);
            assert!((2.0 * f.factors.n_gamma - kp).abs() < 6e-4, "delta {delta}");
        }
    }

    /// P at β from the two force balances of the wedge (forward, up), solved
    /// directly: blade force P along (sin(α+δ), cos(α+δ)), soil reaction R along
    /// (−sin(β+φ), cos(β+φ)), cohesion and inertia along the plane against the
    /// wedge's motion, adhesion down the face, weight and surcharge down.
    fn wedge_by_equilibrium(p: &FeeParams, d: f64, v: f64, beta: f64) -> f64 {
        let a = p.rake_angle_deg.to_radians();
        let phi = p.friction_angle_deg.to_radians();
        let delta = p.tool_friction_angle_deg.to_radians();
        let top = d / a.tan() + d / beta.tan(); // length of the wedge's top
        let weight = 0.5 * p.density_kg_m3 * p.gravity_m_s2 * d * top;
        let surcharge = p.surcharge_pa * top;
        let cohesion = p.cohesion_pa * d / beta.sin(); // along the failure plane
        let adhesion = p.adhesion_pa * d / a.sin(); // along the face
        // Soil enters the wedge at rate ρ v d (per unit width) and leaves the
        // failure plane at v sin α / sin(α+β) along it.
        let inertia = p.density_kg_m3 * v * d * (v * a.sin() / (a + beta).sin());
        let shear = cohesion + inertia; // both act along −(cos β, sin β) on the wedge
        // Unknowns P, R: [sin(α+δ)  −sin(β+φ)] [P]   [ shear cos β − adhesion cos α ]
        //                [cos(α+δ)   cos(β+φ)] [R] = [ weight + surcharge + shear sin β + adhesion sin α ]
        let (m11, m12) = ((a + delta).sin(), -(beta + phi).sin());
        let (m21, m22) = ((a + delta).cos(), (beta + phi).cos());
        let r1 = shear * beta.cos() - adhesion * a.cos();
        let r2 = weight + surcharge + shear * beta.sin() + adhesion * a.sin();
        let det = m11 * m22 - m12 * m21;
        (r1 * m22 - m12 * r2) / det * p.width_m
    }

    #[test]
    fn factors_match_a_direct_solve_of_the_wedge_equilibrium() {
        let mut rng = SampleRng::new(7, 0, 0);
        for _ in 0..500 {
            let mut p = params(
                20.0 + 100.0 * rng.uniform(),
                45.0 * rng.uniform(),
                30.0 * rng.uniform(),
            );
            if p.validate().is_err() {
                continue;
            }
            p.cohesion_pa = 20e3 * rng.uniform();
            p.adhesion_pa = 10e3 * rng.uniform();
            p.surcharge_pa = 5e3 * rng.uniform();
            p.width_m = 0.05 + rng.uniform();
            let fee = Fee::try_new(p).unwrap();
            let (d, v) = (0.02 + 0.5 * rng.uniform(), 3.0 * rng.uniform());
            let beta = fee.beta_max_rad() * (0.02 + 0.96 * rng.uniform());
            let direct = wedge_by_equilibrium(&p, d, v, beta);
            let ours = fee.total_at_beta(d, v, beta);
            assert!(
                (ours - direct).abs() < 1e-9 * direct.abs().max(1.0),
                "{p:?} d {d} v {v} beta {beta}: {ours} vs {direct}"
            );
        }
    }

    #[test]
    fn sine_forms_equal_mckyes_cot_forms() {
        let cot = |x: f64| 1.0 / x.tan();
        let mut rng = SampleRng::new(11, 0, 0);
        for _ in 0..500 {
            let a = (15.0 + 70.0 * rng.uniform()).to_radians();
            let phi = (40.0 * rng.uniform()).to_radians();
            let delta = (30.0 * rng.uniform()).to_radians();
            let b = beta_max_rad(a, phi, delta).min(PI / 2.0) * (0.05 + 0.9 * rng.uniform());
            if (b - PI / 2.0).abs() < 1e-3 {
                continue; // tan β pole of the cot form of N_a
            }
            let dd = (a + delta).cos() + (a + delta).sin() * cot(b + phi);
            let f = fee_factors(a, phi, delta, b);
            let mck = [
                (cot(a) + cot(b)) / (2.0 * dd),
                (1.0 + cot(b) * cot(b + phi)) / dd,
                (1.0 - cot(a) * cot(b + phi)) / dd,
                (cot(a) + cot(b)) / dd,
                (b.tan() + cot(b + phi)) / ((1.0 + b.tan() * cot(a)) * dd),
            ];
            let ours = [f.n_gamma, f.n_c, f.n_ca, f.n_q, f.n_a];
            for (x, y) in ours.iter().zip(mck) {
                assert!(
                    (x - y).abs() < 1e-9 * y.abs().max(1.0),
                    "{ours:?} vs {mck:?}"
                );
            }
        }
    }

    #[test]
    fn beta_star_is_the_minimum_to_1e9() {
        let mut rng = SampleRng::new(3, 0, 0);
        for _ in 0..40 {
            let mut p = params(
                25.0 + 90.0 * rng.uniform(),
                5.0 + 40.0 * rng.uniform(),
                25.0 * rng.uniform(),
            );
            if p.validate().is_err() {
                continue;
            }
            p.cohesion_pa = 15e3 * rng.uniform();
            p.adhesion_pa = p.cohesion_pa * rng.uniform();
            p.surcharge_pa = 2e3 * rng.uniform();
            let fee = Fee::try_new(p).unwrap();
            let (d, v) = (0.05 + 0.4 * rng.uniform(), 2.0 * rng.uniform());
            let f = fee.force(d, v);
            // Brute force: 20 000-point scan, then a 2 000-point scan around its best.
            let hi = fee.beta_max_rad();
            let n = 20_000;
            let (mut bb, mut fb) = (0.0, f64::INFINITY);
            for i in 1..n {
                let b = hi * i as f64 / n as f64;
                let t = fee.total_at_beta(d, v, b);
                if t < fb {
                    (bb, fb) = (b, t);
                }
            }
            let step = hi / n as f64;
            for i in 0..=2000 {
                let b = bb - step + 2.0 * step * i as f64 / 2000.0;
                let t = fee.total_at_beta(d, v, b);
                if t < fb {
                    fb = t;
                }
            }
            assert!(f.total <= fb * (1.0 + 1e-12), "{} vs brute {fb}", f.total);
            assert!(rel(f.total, fb) < 1e-9, "{} vs brute {fb}", f.total);
            // And a stationary point: P(β* ± ε) ≥ P(β*).
            let e = 1e-5;
            assert!(fee.total_at_beta(d, v, f.beta_rad + e) >= f.total * (1.0 - 1e-14));
            assert!(fee.total_at_beta(d, v, f.beta_rad - e) >= f.total * (1.0 - 1e-14));
        }
    }

    #[test]
    fn worked_example_pitstudio_terramechanics_notes() {
        // Source: F. Santibáñez-Leal, PitStudio, docs/theory/loading-and-terramechanics.md,
        // §3 "Worked example 2" (public repository fsantibanezleal/PitStudio). Inputs
        // α = 60°, δ = 20°, φ = 35°, d = 0.5 m, w = 1 m, ρ = 1800 kg/m³ (g = 9.81).
        // No textbook FEE example with full numbers was available (docs/fee.md).
        let p = params(60.0, 35.0, 20.0);
        let f = fee_force(&p, 0.5, 0.0).unwrap();
        // Printed: β* ≈ 28.1°, N_γ ≈ 1.82, F ≈ 8.0 kN, H ≈ 7.9 kN, V ≈ 1.4 kN.
        let within = |ours: f64, printed: f64, pct: f64| rel(ours, printed) < pct / 100.0;
        assert!(
            within(f.beta_rad.to_degrees(), 28.1, 1.0),
            "beta {}",
            f.beta_rad.to_degrees()
        );
        assert!(
            within(f.factors.n_gamma, 1.82, 1.0),
            "N_gamma {}",
            f.factors.n_gamma
        );
        assert!(within(f.total, 8.0e3, 1.0), "P {}", f.total);
        assert!(within(f.horizontal, 7.9e3, 1.0), "H {}", f.horizontal);
        assert!(within(f.vertical, 1.4e3, 1.0), "V {}", f.vertical);
        // With c = 10 kPa and c_a = 5 kPa: β* ≈ 28.2°, F ≈ 25.1 kN.
        let mut pc = p;
        pc.cohesion_pa = 10e3;
        pc.adhesion_pa = 5e3;
        let fc = fee_force(&pc, 0.5, 0.0).unwrap();
        assert!(
            within(fc.beta_rad.to_degrees(), 28.2, 1.0),
            "beta {}",
            fc.beta_rad.to_degrees()
        );
        assert!(within(fc.total, 25.1e3, 1.0), "P {}", fc.total);
        // Its rake table (cohesionless), to the printed precision (half a unit
        // of the last digit): α, β*, N_γ, F, H, V in deg, -, kN.
        let table = [
            (30.0, 35.6, 1.71, 7.6, 5.8, 4.9),
            (45.0, 32.8, 1.61, 7.1, 6.4, 3.0),
            (60.0, 28.1, 1.82, 8.0, 7.9, 1.4),
            (75.0, 22.4, 2.45, 10.8, 10.8, -0.9),
            (90.0, 16.2, 4.16, 18.4, 17.3, -6.3),
        ];
        for (rake, beta, ng, ft, h, v) in table {
            let f = fee_force(&params(rake, 35.0, 20.0), 0.5, 0.0).unwrap();
            let ok = |x: f64, printed: f64, half: f64| (x - printed).abs() <= half * (1.0 + 1e-9);
            assert!(ok(f.beta_rad.to_degrees(), beta, 0.05), "rake {rake} beta");
            assert!(ok(f.factors.n_gamma, ng, 0.005), "rake {rake} N_gamma");
            assert!(ok(f.total / 1e3, ft, 0.05), "rake {rake} F");
            assert!(ok(f.horizontal / 1e3, h, 0.05), "rake {rake} H");
            assert!(ok(f.vertical / 1e3, v, 0.05), "rake {rake} V");
        }
    }

    #[test]
    fn speed_adds_the_inertia_term() {
        let p = FeeParams {
            cohesion_pa: 2e3,
            ..FeeParams::default()
        };
        let fee = Fee::try_new(p).unwrap();
        let (d, v) = (0.15, 1.5);
        let slow = fee.force(d, 0.0);
        let fast = fee.force(d, v);
        assert!(fast.total > slow.total);
        // At a fixed β the speed adds exactly ρ v² d w N_a.
        let b = 0.4;
        let n_a = fee_factors(
            p.rake_angle_deg.to_radians(),
            p.friction_angle_deg.to_radians(),
            p.tool_friction_angle_deg.to_radians(),
            b,
        )
        .n_a;
        let added = fee.total_at_beta(d, v, b) - fee.total_at_beta(d, 0.0, b);
        assert!(rel(added, p.density_kg_m3 * v * v * d * p.width_m * n_a) < 1e-9);
        // The sign of the speed does not matter (v² enters).
        assert_eq!(fee.force(d, -v), fast);
    }

    #[test]
    fn default_bucket_force_is_of_the_papers_order() {
        // The 0.1 m vertical bucket at the paper's 15 cm depth in loose sand:
        // H ≈ 100 N, the size of the paper's Table 3 failure forces.
        let f = fee_force(&FeeParams::default(), 0.15, 0.0).unwrap();
        assert!(
            f.horizontal > 60.0 && f.horizontal < 150.0,
            "H = {}",
            f.horizontal
        );
        assert!(f.vertical < 0.0); // α + δ > 90°: the soil pushes the bucket up
    }

    #[test]
    fn out_of_soil_and_bad_per_call_input() {
        let fee = Fee::try_new(FeeParams::default()).unwrap();
        assert_eq!(fee.force(0.0, 1.0), FeeForce::ZERO);
        assert_eq!(fee.force(-0.1, 1.0), FeeForce::ZERO);
        assert_eq!(fee.force(f64::NAN, 1.0), FeeForce::ZERO);
        assert_eq!(fee.force(0.1, f64::INFINITY), FeeForce::ZERO);
        let p = FeeParams::default();
        assert_eq!(fee_force(&p, -1.0, 0.0).unwrap(), FeeForce::ZERO);
        assert!(fee_force(&p, f64::NAN, 0.0).is_err());
        assert!(fee_force(&p, 0.1, f64::NAN).is_err());
    }

    #[test]
    fn validation_names_the_key() {
        let key_of = |p: FeeParams| match Fee::try_new(p) {
            Err(Error::InvalidParameter { key, .. }) => key,
            other => panic!("expected an invalid parameter, got {other:?}"),
        };
        let base = FeeParams::default();
        let cases: [(FeeParams, &str); 10] = [
            (
                FeeParams {
                    width_m: 0.0,
                    ..base
                },
                "soil.fee.width",
            ),
            (
                FeeParams {
                    rake_angle_deg: 0.0,
                    ..base
                },
                "soil.fee.rake_angle_deg",
            ),
            (
                FeeParams {
                    rake_angle_deg: 135.0,
                    ..base
                },
                "soil.fee.rake_angle_deg",
            ),
            (
                FeeParams {
                    density_kg_m3: f64::NAN,
                    ..base
                },
                "soil.fee.density",
            ),
            (
                FeeParams {
                    gravity_m_s2: -1.0,
                    ..base
                },
                "soil.fee.gravity",
            ),
            (
                FeeParams {
                    cohesion_pa: -1.0,
                    ..base
                },
                "soil.fee.cohesion",
            ),
            (
                FeeParams {
                    adhesion_pa: f64::INFINITY,
                    ..base
                },
                "soil.fee.adhesion",
            ),
            (
                FeeParams {
                    surcharge_pa: -2.0,
                    ..base
                },
                "soil.fee.surcharge",
            ),
            (
                FeeParams {
                    friction_angle_deg: 90.0,
                    ..base
                },
                "soil.fee.friction_angle_deg",
            ),
            (
                FeeParams {
                    tool_friction_angle_deg: -5.0,
                    ..base
                },
                "soil.fee.tool_friction_angle_deg",
            ),
        ];
        for (p, key) in cases {
            assert_eq!(key_of(p), key);
        }
        assert!(Fee::try_new(base).is_ok());
    }

    #[test]
    fn tip_force_is_passive() {
        let mut p = FeeParams {
            cohesion_pa: 5e3,
            adhesion_pa: 2e3,
            ..FeeParams::default()
        };
        let mut rng = SampleRng::new(5, 0, 0);
        for _ in 0..2000 {
            p.rake_angle_deg = 20.0 + 100.0 * rng.uniform();
            let fee = Fee::try_new(p).unwrap();
            let vel = Vector2::new(rng.uniform() - 0.6, rng.uniform() - 0.5);
            let f = fee.force(0.3 * rng.uniform(), -vel[0]);
            let fc = fee_tip_force(&f, &vel);
            assert!(
                fc.dot(&vel) >= 0.0,
                "soil did work on the bucket: {fc:?} at {vel:?}"
            );
            if vel[0] >= 0.0 {
                assert_eq!(fc, Vector2::zeros());
            } else {
                assert!(fc[0] <= 0.0);
            }
        }
        // Cutting straight ahead: F_c = (−H, V).
        let f = fee_force(&FeeParams::default(), 0.15, 0.2).unwrap();
        let fc = fee_tip_force(&f, &Vector2::new(-0.2, 0.0));
        assert_eq!(fc, Vector2::new(-f.horizontal, f.vertical));
    }
}

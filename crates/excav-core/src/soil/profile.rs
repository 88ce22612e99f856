//! Soil that varies along the trench: depth layers, a buried rock, a seeded
//! random stiffness field, and a ground surface that the bucket carves.
//!
//! - **Layers**: bands below the *original* ground surface; from its `top`
//!   depth down, a layer replaces K, B, M (per axis) and the S_dist
//!   coefficients (Eq. 6) of the soil above it (the deepest band that starts
//!   above the tip wins).
//! - **Rock**: a rectangle in (x, depth below the original surface) with a
//!   stiffness K × `k_scale`. When the tip enters it the set point moves to
//!   the tip (contact with the rock face); inside it the soil does not fail
//!   by S_dist — the rock breaks out (and is gone) once the spring force
//!   along x reaches `breakout_force`; with `breakout_force = 0` it is
//!   impassable and the time spent against it is reported (`blocked_time`).
//! - **Random field**: K (both axes) × m(x), m = exp(s g(x) − s²/2) with
//!   s² = ln(1 + σ²) so that m has mean 1 and standard deviation σ, and g a
//!   stationary unit Gaussian process along x with correlation
//!   exp(−Δx²/(2ℓ²)), built from 64 random Fourier modes (frequencies drawn
//!   from the process' spectral density N(0, 1/ℓ²), phases uniform) drawn from
//!   Philox4x32-10 with the field's seed: deterministic from the seed, and a
//!   key like any other for sweeps. Tabulated at build on a 1 mm grid.
//! - **Terrain**: the ground is a surface y_g(x), flat at `soil.ground_y` or
//!   piecewise linear through `soil.surface` points. With `soil.carve`, the
//!   bucket carves it: once the tip has passed a point by more than one grid
//!   cell, the surface there is lowered to the lowest height of the tip's path
//!   over it (it never rises), so a later pass digs into the trench the earlier
//!   one made. Depth h, soil entry and S_dist use the local surface.
//!
//! With none of these configured the soil is the homogeneous ratchet of
//! docs/conventions.md, evaluated by exactly the same arithmetic (bit for bit).

use crate::rng::SampleRng;
use nalgebra::Vector2;

/// One depth band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerParams {
    /// Depth below the original surface where the band starts, m.
    pub top: f64,
    /// K (x, y) per metre of width, N/m per m.
    pub k: [f64; 2],
    /// B (x, y) per metre of width, N·s/m per m.
    pub b: [f64; 2],
    /// M (x, y) per metre of width, kg per m.
    pub m: [f64; 2],
    /// S_dist slope, m/m.
    pub s_dist_slope: f64,
    /// S_dist offset, m.
    pub s_dist_offset: f64,
}

impl Default for LayerParams {
    fn default() -> Self {
        LayerParams {
            top: 0.1,
            k: [2400.0, 19400.0],
            b: [3500.0, 4000.0],
            m: [200.0, 0.0],
            s_dist_slope: 0.365,
            s_dist_offset: 0.00754,
        }
    }
}

/// A buried rock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RockParams {
    /// Whether there is a rock; default false.
    pub enabled: bool,
    /// Left edge, m; default 0.7.
    pub x_min: f64,
    /// Right edge, m; default 0.75.
    pub x_max: f64,
    /// Depth of its top below the original surface, m; default 0.1.
    pub depth_top: f64,
    /// Depth of its bottom, m; default 0.3.
    pub depth_bottom: f64,
    /// Stiffness multiplier inside it; default 10.
    pub k_scale: f64,
    /// Spring force along x at which it breaks out, N; 0 = impassable; default 150.
    pub breakout_force: f64,
}

impl Default for RockParams {
    fn default() -> Self {
        RockParams {
            enabled: false,
            x_min: 0.7,
            x_max: 0.75,
            depth_top: 0.1,
            depth_bottom: 0.3,
            k_scale: 10.0,
            breakout_force: 150.0,
        }
    }
}

/// The random stiffness field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldParams {
    /// Standard deviation σ of the stiffness multiplier (mean 1); 0 = none (default).
    pub std: f64,
    /// Correlation length ℓ, m; default 0.05.
    pub length: f64,
    /// Seed; default 0.
    pub seed: u64,
}

impl Default for FieldParams {
    fn default() -> Self {
        FieldParams {
            std: 0.0,
            length: 0.05,
            seed: 0,
        }
    }
}

/// The soil force law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SoilModelKind {
    /// The "spring on a ratchet" of Eq. 4 (the paper's; the default).
    #[default]
    Ratchet,
    /// The fundamental earthmoving equation (Reece 1964, McKyes 1985), passive.
    Fee,
}

/// Everything about soil variation and terrain (homogeneous and flat by default).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ProfileParams {
    /// The force law; default the ratchet.
    pub model: SoilModelKind,
    /// FEE parameters (with `model = Fee`).
    pub fee: crate::soil::fee::FeeParams,
    /// Number of depth layers in use (0, 1 or 2); default 0.
    pub layers: u32,
    /// The layers (the first `layers` are used, ordered by `top`).
    pub layer: [LayerParams; 2],
    /// The rock.
    pub rock: RockParams,
    /// The random field.
    pub field: FieldParams,
    /// Ground surface points x1, y1, x2, y2, … (m); empty = flat at `soil.ground_y`.
    pub surface: Vec<f64>,
    /// Whether the bucket carves the surface; default false (the paper's soil has no memory).
    pub carve: bool,
}

impl ProfileParams {
    /// True when nothing varies with position (the homogeneous default, carving aside).
    pub fn is_homogeneous(&self) -> bool {
        self.layers == 0
            && !self.rock.enabled
            && self.field.std == 0.0
            && self.model == SoilModelKind::Ratchet
    }
}

/// A function of x tabulated on a uniform grid, linear in between, constant outside.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    x0: f64,
    dx: f64,
    v: Vec<f64>,
}

impl Grid {
    /// `n` points from `x0` every `dx`, valued `f(x)`.
    pub fn new(x0: f64, dx: f64, n: usize, f: impl Fn(f64) -> f64) -> Self {
        Grid {
            x0,
            dx,
            v: (0..n).map(|i| f(x0 + i as f64 * dx)).collect(),
        }
    }

    /// The value at x.
    #[inline]
    pub fn at(&self, x: f64) -> f64 {
        let u = (x - self.x0) / self.dx;
        if !(u > 0.0) {
            return self.v[0];
        }
        let i = u.floor() as usize;
        if i + 1 >= self.v.len() {
            return self.v[self.v.len() - 1];
        }
        let a = self.v[i];
        let b = self.v[i + 1];
        if a == b {
            a
        } else {
            a + (u - i as f64) * (b - a)
        }
    }

    /// The grid's x values and values.
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.v
            .iter()
            .enumerate()
            .map(|(i, v)| (self.x0 + i as f64 * self.dx, *v))
    }
}

/// The ground surface: original and carved.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    flat: Option<f64>,
    original: Grid,
    carved: Grid,
    path_min: Vec<f64>,
    carve: bool,
    last_x: f64,
    last_y: f64,
    /// Bumped whenever the carved surface changes.
    pub version: u64,
}

/// Grid spacing of the terrain and the field, m.
pub const GRID_DX: f64 = 1e-3;

impl Terrain {
    /// A terrain over [x_lo, x_hi] from `points` (x, y pairs; empty: flat at `ground_y`).
    pub fn new(ground_y: f64, points: &[f64], carve: bool, x_lo: f64, x_hi: f64) -> Self {
        // A flat surface that is never carved is read as `flat` alone: its
        // grids are not kept (they would be most of a simulator's memory).
        let n = if points.is_empty() && !carve {
            2
        } else {
            (((x_hi - x_lo) / GRID_DX).ceil() as usize + 1).max(2)
        };
        let pts: Vec<(f64, f64)> = points.chunks_exact(2).map(|c| (c[0], c[1])).collect();
        // The grid's x increase, so the segment searched for only moves on:
        // linear in grid points + surface points, however long the surface.
        let seg = std::cell::Cell::new(0usize);
        let height = |x: f64| -> f64 {
            if pts.is_empty() {
                return ground_y;
            }
            if x <= pts[0].0 {
                return pts[0].1;
            }
            let mut i = seg.get();
            while i + 1 < pts.len() && x > pts[i + 1].0 {
                i += 1;
            }
            seg.set(i);
            if i + 1 < pts.len() {
                let (a, b) = (pts[i], pts[i + 1]);
                let t = (x - a.0) / (b.0 - a.0);
                return a.1 + t * (b.1 - a.1);
            }
            pts[pts.len() - 1].1
        };
        let original = Grid::new(x_lo, GRID_DX, n, height);
        Terrain {
            flat: if pts.is_empty() { Some(ground_y) } else { None },
            carved: original.clone(),
            path_min: vec![f64::INFINITY; n],
            original,
            carve,
            last_x: f64::NAN,
            last_y: f64::NAN,
            version: 0,
        }
    }

    /// The current (carved) surface height at x, m.
    #[inline]
    pub fn height(&self, x: f64) -> f64 {
        match self.flat {
            Some(g) if !self.carve => g,
            _ => self.carved.at(x),
        }
    }

    /// The original surface height at x, m (layers and rocks are measured from it).
    #[inline]
    pub fn original(&self, x: f64) -> f64 {
        match self.flat {
            Some(g) => g,
            None => self.original.at(x),
        }
    }

    /// The carved surface grid (for drawing it; a flat terrain that does
    /// not carve keeps only two points of it).
    pub fn carved(&self) -> &Grid {
        &self.carved
    }

    /// Whether the terrain is carved at all.
    pub fn carves(&self) -> bool {
        self.carve
    }

    /// Records the tip's passage to (x, y) (in soil) and lowers the surface
    /// behind it; never raises it.
    #[inline]
    pub fn carve_to(&mut self, x: f64, y: f64) {
        if self.carve {
            self.carve_path_to(x, y);
        }
    }

    /// [`Terrain::carve_to`] for a carving terrain.
    #[inline(never)]
    fn carve_path_to(&mut self, x: f64, y: f64) {
        let (gx0, gdx) = (self.carved.x0, self.carved.dx);
        let idx = |x: f64| (x - gx0) / gdx;
        let n = self.carved.v.len() as isize;
        if self.last_x.is_finite() {
            let (a, b) = (idx(self.last_x), idx(x));
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            let (i0, i1) = (
                (lo.ceil() as isize).max(0),
                (hi.floor() as isize).min(n - 1),
            );
            for i in i0..=i1 {
                let xi = gx0 + i as f64 * gdx;
                let t = if x != self.last_x {
                    (xi - self.last_x) / (x - self.last_x)
                } else {
                    0.0
                };
                let yc = self.last_y + t * (y - self.last_y);
                let pm = &mut self.path_min[i as usize];
                *pm = pm.min(yc);
            }
        }
        self.last_x = x;
        self.last_y = y;
        // Apply to the few grid points just over one cell away from the tip.
        let c = idx(x).floor() as isize;
        for i in (c - 4)..=(c + 5) {
            if i < 0 || i >= n {
                continue;
            }
            let xi = gx0 + i as f64 * gdx;
            if (xi - x).abs() > gdx {
                let iu = i as usize;
                let pm = self.path_min[iu];
                if pm < self.carved.v[iu] {
                    self.carved.v[iu] = pm;
                    self.version += 1;
                }
            }
        }
    }

    /// Forgets the tip's last position (out of soil, or a new run).
    pub fn lift(&mut self) {
        self.last_x = f64::NAN;
    }

    /// Back to the original surface.
    pub fn reset(&mut self) {
        self.carved = self.original.clone();
        self.path_min.iter_mut().for_each(|v| *v = f64::INFINITY);
        self.lift();
        self.version = 0;
    }
}

/// The stiffness multiplier field m(x), tabulated.
pub fn random_field(p: &FieldParams, x_lo: f64, x_hi: f64) -> Grid {
    const MODES: usize = 64;
    let mut omega = [0.0; MODES];
    let mut phase = [0.0; MODES];
    for i in 0..MODES {
        let mut r = SampleRng::new(p.seed, i as u64, 0x5eed);
        omega[i] = r.normal() / p.length;
        phase[i] = std::f64::consts::TAU * r.uniform();
    }
    let s2 = (1.0 + p.std * p.std).ln();
    let s = s2.sqrt();
    let amp = (2.0 / MODES as f64).sqrt();
    let n = (((x_hi - x_lo) / GRID_DX).ceil() as usize + 1).max(2);
    Grid::new(x_lo, GRID_DX, n, |x| {
        let g: f64 = (0..MODES)
            .map(|i| (omega[i] * x + phase[i]).cos())
            .sum::<f64>()
            * amp;
        (s * g - 0.5 * s2).exp()
    })
}

/// Soil properties at one point: effective K, B, M (× width), S_dist coefficients, rock flag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalSoil {
    /// Stiffness, N/m.
    pub k: Vector2<f64>,
    /// Damping, N·s/m.
    pub b: Vector2<f64>,
    /// Carried mass, kg.
    pub m: Vector2<f64>,
    /// S_dist slope, m/m.
    pub s_dist_slope: f64,
    /// S_dist offset, m.
    pub s_dist_offset: f64,
    /// Whether the point is inside an unbroken rock.
    pub in_rock: bool,
}

crate::snapshot::persist!(Grid { v });
crate::snapshot::persist!(Terrain {
    carved,
    path_min,
    last_x,
    last_y,
    version
});

//! The desired path: a level trench with a minimum-jerk time law, then a
//! hold ([`LevelTrench`]), or any path through timed points with a bucket-angle
//! schedule ([`Waypoints`]); [`Path`] is either.
//!
//! The paper gives neither the end point nor the timing of its trench. Our
//! defaults (docs/conventions.md): from (1.0, −0.15) m to x = 0.5 m, right to
//! left, at constant depth, with the minimum-jerk law s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
//! (τ = t/T) over T = 60 s, then a hold; the bucket's absolute angle is held
//! at −90°.
//!
//! A [`Waypoints`] path joins knots (t, x, y, φ) by quintic Hermite segments
//! (docs/paths.md): each segment matches position, rate and acceleration at
//! both its knots, so the path is C² wherever the knots' rates and
//! accelerations are continuous, which they are by construction. Waypoints
//! given by hand (`path.waypoints`) have zero rate and acceleration at every
//! knot: each segment is then the minimum-jerk move of the trench, a straight
//! line in (x, y) with φ following the same law. Knots read from a file
//! (`path.file`, a logged path) get their rates and accelerations from the
//! parabola through each knot and its two neighbours, zero at both ends, so
//! the path passes through every sample without stopping at it.

use crate::lanes::Real;
use nalgebra::Vector2;
use std::sync::Arc;

/// The minimum-jerk progress s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ = t/T) ∈ [0, 1] and
/// its time derivative ds/dt (1/s) at time `t` s of a move of `duration` T s,
/// per lane: (0, 0) before it starts, (1, 0) once it is over.
#[inline(always)]
pub fn min_jerk<T: Real>(t: T, duration: T) -> (T, T) {
    let c = T::splat;
    let tau = t / duration;
    let t2 = tau * tau;
    let s = t2 * tau * (c(10.0) + tau * (c(-15.0) + c(6.0) * tau));
    let ds = t2 * (c(30.0) + tau * (c(-60.0) + c(30.0) * tau)) / duration;
    let (before, after) = (t.le(c(0.0)), t.ge(duration));
    (
        T::select(before, c(0.0), T::select(after, c(1.0), s)),
        T::select(before | after, c(0.0), ds),
    )
}

/// The desired tip (m) and its velocity (m/s) at time `t` s on the
/// one-pass level trench from `start` to x = `end_x` m over `duration` s
/// (minimum jerk, then the hold), per lane.
#[inline(always)]
pub fn trench_point<T: Real>(start: &[T; 2], end_x: T, duration: T, t: T) -> ([T; 2], [T; 2]) {
    let (s, ds) = min_jerk(t, duration);
    let dx = end_x - start[0];
    ([start[0] + dx * s, start[1]], [dx * ds, T::splat(0.0)])
}

/// A level trench: straight line at constant height from `start` to `end_x`;
/// optionally several passes at increasing depth, with transfers between
/// them (lift to the clearance height, move back, descend), each segment a
/// minimum-jerk move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelTrench {
    /// Start point of the tip (of the first pass), m; default (1.0, −0.15).
    pub start: Vector2<f64>,
    /// End x of the tip, m; default 0.5.
    pub end_x: f64,
    /// Duration of each cutting pass T, s; default 60.
    pub duration: f64,
    /// Bucket absolute angle φ3 along the path, rad; default −π/2.
    pub bucket_angle: f64,
    /// Number of passes; default 1 (the paper's single cut).
    pub passes: u32,
    /// Height of the last pass, m (pass i of n cuts at y0 + (y_last − y0)·i/(n−1)).
    pub final_y: f64,
    /// Duration of the transfer between passes (lift, back, descend), s.
    pub transfer: f64,
    /// Height of the transfers, m.
    pub clearance_y: f64,
}

/// Desired tip position and velocity, bucket angle and rate, and the
/// path's direction at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathPoint {
    /// Desired tip position, m.
    pub pos: Vector2<f64>,
    /// Desired tip velocity, m/s.
    pub vel: Vector2<f64>,
    /// Desired bucket absolute angle φ3, rad.
    pub bucket_angle: f64,
    /// Desired bucket angular rate dφ3/dt, rad/s.
    pub bucket_rate: f64,
    /// Unit tangent of the path here (the direction of travel of the
    /// current segment; see [`path_errors`]).
    pub tangent: Vector2<f64>,
    /// Unit normal of the path here ([`path_normal`] of the tangent).
    pub normal: Vector2<f64>,
}

/// The tracking error normal to the path and the lag along it (m) of the
/// tip `tip` from the desired point `des` on a path of unit tangent `u` and
/// normal `n` ([`path_normal`]), per lane (docs/paths.md "Metrics"): with
/// e = tip − des, the normal error is e·n (positive: above the path; on a
/// level trench, the depth error e_y) and the lag is −e·u (positive: the
/// tip trails the desired point).
#[inline(always)]
pub fn path_errors<T: Real>(tip: &[T; 2], des: &[T; 2], u: &[T; 2], n: &[T; 2]) -> (T, T) {
    let e = [tip[0] - des[0], tip[1] - des[1]];
    let normal = e[0] * n[0] + e[1] * n[1];
    let lag = -(e[0] * u[0] + e[1] * u[1]);
    (normal, lag)
}

/// The normal of a path of unit tangent `u`: u turned clockwise, flipped
/// if it points down, so it points up wherever the path is not vertical
/// (on a vertical stretch, the clockwise turn).
pub fn path_normal(u: Vector2<f64>) -> Vector2<f64> {
    let n = Vector2::new(u[1], -u[0]);
    if n[1] < 0.0 { -n } else { n }
}

/// The normal of a level trench, either way: up.
pub const TRENCH_NORMAL: [f64; 2] = [0.0, 1.0];

/// The unit vector along `d` (m), or `None` when it is shorter than 1 µm.
fn unit(d: Vector2<f64>) -> Option<Vector2<f64>> {
    let n = d.norm();
    (n >= 1e-6).then(|| d / n)
}

/// The unit tangent of a level trench from `start_x` to `end_x`, m: along
/// ±x (right to left, −x, when both are equal).
#[inline(always)]
pub fn trench_tangent<T: Real>(start_x: T, end_x: T) -> [T; 2] {
    let c = T::splat;
    [T::select(end_x.gt(start_x), c(1.0), c(-1.0)), c(0.0)]
}

impl LevelTrench {
    /// Minimum-jerk progress s(τ) ∈ [0, 1] and its time derivative ds/dt (1/s) at `t` s.
    #[inline]
    pub fn progress(&self, t: f64) -> (f64, f64) {
        min_jerk(t, self.duration)
    }

    /// The time the path moves (all passes and transfers), s.
    pub fn moving_time(&self) -> f64 {
        if self.passes <= 1 {
            self.duration
        } else {
            let n = f64::from(self.passes);
            n * self.duration + (n - 1.0) * self.transfer
        }
    }

    /// The last point of the path, m.
    pub fn end_point(&self) -> Vector2<f64> {
        Vector2::new(
            self.end_x,
            if self.passes <= 1 {
                self.start[1]
            } else {
                self.final_y
            },
        )
    }

    /// The desired tip point at time `t` s.
    #[inline]
    pub fn eval(&self, t: f64) -> PathPoint {
        if self.passes > 1 {
            return self.eval_passes(t);
        }
        let (pos, vel) = trench_point(
            &[self.start[0], self.start[1]],
            self.end_x,
            self.duration,
            t,
        );
        PathPoint {
            pos: Vector2::from(pos),
            vel: Vector2::from(vel),
            bucket_angle: self.bucket_angle,
            bucket_rate: 0.0,
            tangent: Vector2::from(trench_tangent(self.start[0], self.end_x)),
            normal: Vector2::from(TRENCH_NORMAL),
        }
    }
}

impl LevelTrench {
    /// Multi-pass evaluation: locate the segment, then a minimum-jerk move on it.
    #[inline(never)]
    fn eval_passes(&self, t: f64) -> PathPoint {
        let n = self.passes;
        let y_of = |i: u32| {
            self.start[1] + (self.final_y - self.start[1]) * f64::from(i) / f64::from(n - 1)
        };
        let leg = self.transfer / 3.0;
        let mut t0 = 0.0;
        let mut seg = (self.start, self.start, 1.0, 0.0);
        'find: for i in 0..n {
            let y = y_of(i);
            let cut = (
                Vector2::new(self.start[0], y),
                Vector2::new(self.end_x, y),
                self.duration,
            );
            let yn = if i + 1 < n { y_of(i + 1) } else { y };
            let c = self.clearance_y;
            let legs = [
                cut,
                (
                    Vector2::new(self.end_x, y),
                    Vector2::new(self.end_x, c),
                    leg,
                ),
                (
                    Vector2::new(self.end_x, c),
                    Vector2::new(self.start[0], c),
                    leg,
                ),
                (
                    Vector2::new(self.start[0], c),
                    Vector2::new(self.start[0], yn),
                    leg,
                ),
            ];
            let count = if i + 1 < n { 4 } else { 1 };
            for &(a, b, d) in &legs[..count] {
                seg = (a, b, d, t0);
                if t < t0 + d {
                    break 'find;
                }
                t0 += d;
            }
        }
        let (a, b, d, t0) = seg;
        let (s, ds) = min_jerk(t - t0, d);
        // A leg's direction (a leg of no length: the cut's).
        let tangent =
            unit(b - a).unwrap_or_else(|| Vector2::from(trench_tangent(self.start[0], self.end_x)));
        PathPoint {
            pos: a + (b - a) * s,
            vel: (b - a) * ds,
            bucket_angle: self.bucket_angle,
            bucket_rate: 0.0,
            tangent,
            normal: path_normal(tangent),
        }
    }

    /// The lowest and highest x of the path's tip, m.
    pub fn x_range(&self) -> (f64, f64) {
        (self.start[0].min(self.end_x), self.start[0].max(self.end_x))
    }
}

/// A knot of a [`Waypoints`] path: the tip (x, y) m and bucket angle φ rad
/// at a time, with their rates and accelerations there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    /// Time, s.
    pub t: f64,
    /// (x m, y m, φ rad).
    pub p: [f64; 3],
    /// Their rates, (m/s, m/s, rad/s).
    pub v: [f64; 3],
    /// Their accelerations, (m/s², m/s², rad/s²).
    pub a: [f64; 3],
}

/// Knots at the points (t s, x m, y m, φ rad), at rest (zero rates and
/// accelerations).
fn at_rest(points: &[[f64; 4]]) -> Vec<Knot> {
    points
        .iter()
        .map(|p| Knot {
            t: p[0],
            p: [p[1], p[2], p[3]],
            v: [0.0; 3],
            a: [0.0; 3],
        })
        .collect()
}

/// A path through timed knots joined by quintic Hermite segments (module
/// docs), at rest before its first knot and after its last.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoints {
    knots: Vec<Knot>,
    /// Whether every knot has zero rate and acceleration (the segments are
    /// then minimum-jerk moves, evaluated as the trench's).
    rest: bool,
    /// Unit tangent and normal ([`path_normal`]) of each segment in (x, y):
    /// its chord's, or for a segment that does not move the tip, the nearest
    /// one's that does before it (else after it; else −x).
    tangents: Vec<[Vector2<f64>; 2]>,
}

impl Waypoints {
    /// The path that stops at each point (t s, x m, y m, φ rad): minimum-jerk
    /// segments. `None` unless there are at least two points, with finite
    /// values and strictly increasing times.
    pub fn stopping(points: &[[f64; 4]]) -> Option<Self> {
        Self::from_knots(at_rest(points), true)
    }

    /// The path that passes through each point (t s, x m, y m, φ rad)
    /// without stopping: each interior knot's rate and acceleration are those
    /// of the parabola through it and its neighbours; zero at both ends.
    /// `None` as for [`Waypoints::stopping`].
    pub fn passing(points: &[[f64; 4]]) -> Option<Self> {
        let n = points.len();
        let mut knots = at_rest(points);
        for i in 1..n.saturating_sub(1) {
            let (a, b, c) = (points[i - 1], points[i], points[i + 1]);
            let (h0, h1) = (b[0] - a[0], c[0] - b[0]);
            for k in 0..3 {
                let s0 = (b[k + 1] - a[k + 1]) / h0;
                let s1 = (c[k + 1] - b[k + 1]) / h1;
                knots[i].v[k] = (s0 * h1 + s1 * h0) / (h0 + h1);
                knots[i].a[k] = 2.0 * (s1 - s0) / (h0 + h1);
            }
        }
        Self::from_knots(knots, false)
    }

    fn from_knots(knots: Vec<Knot>, rest: bool) -> Option<Self> {
        let finite =
            |k: &Knot| k.t.is_finite() && k.p.iter().chain(&k.v).chain(&k.a).all(|v| v.is_finite());
        if knots.len() < 2
            || !knots.iter().all(finite)
            || knots.windows(2).any(|w| !(w[1].t > w[0].t))
        {
            return None;
        }
        let chords: Vec<Option<Vector2<f64>>> = knots
            .windows(2)
            .map(|w| unit(Vector2::new(w[1].p[0] - w[0].p[0], w[1].p[1] - w[0].p[1])))
            .collect();
        let mut tangents = Vec::with_capacity(chords.len());
        for i in 0..chords.len() {
            let before = chords[..=i].iter().rev().find_map(|c| *c);
            let after = chords[i..].iter().find_map(|c| *c);
            let u = before.or(after).unwrap_or(Vector2::new(-1.0, 0.0));
            tangents.push([u, path_normal(u)]);
        }
        Some(Waypoints {
            knots,
            rest,
            tangents,
        })
    }

    /// The knots.
    pub fn knots(&self) -> &[Knot] {
        &self.knots
    }

    /// Whether the path stops at every knot (minimum-jerk segments).
    pub fn stops(&self) -> bool {
        self.rest
    }

    /// The desired point at time `t` s: on the segment holding `t`, the
    /// quintic Hermite interpolant (for a path that stops at its knots, the
    /// minimum-jerk move of the trench, bit for bit); the first knot before
    /// it, the last knot exactly from its time on.
    pub fn eval(&self, t: f64) -> PathPoint {
        let n = self.knots.len();
        let last = &self.knots[n - 1];
        if t >= last.t {
            return PathPoint {
                pos: Vector2::new(last.p[0], last.p[1]),
                vel: Vector2::zeros(),
                bucket_angle: last.p[2],
                bucket_rate: 0.0,
                tangent: self.tangents[n - 2][0],
                normal: self.tangents[n - 2][1],
            };
        }
        let i = self.knots.partition_point(|k| k.t <= t).clamp(1, n - 1) - 1;
        let (k0, k1) = (&self.knots[i], &self.knots[i + 1]);
        let h = k1.t - k0.t;
        let local = t - k0.t;
        let (s, ds) = min_jerk(local, h);
        let mut p = [0.0; 3];
        let mut v = [0.0; 3];
        for j in 0..3 {
            let d = k1.p[j] - k0.p[j];
            p[j] = k0.p[j] + d * s;
            v[j] = d * ds;
        }
        if !self.rest {
            // The rate and acceleration terms of the quintic Hermite basis
            // (docs/paths.md): zero at τ = 0 and 1 in position, so the knots
            // are passed exactly.
            let tau = (local / h).clamp(0.0, 1.0);
            let t2 = tau * tau;
            let t3 = t2 * tau;
            let h1 = tau + t3 * (-6.0 + tau * (8.0 - 3.0 * tau));
            let h4 = t3 * (-4.0 + tau * (7.0 - 3.0 * tau));
            let h2 = 0.5 * t2 + t3 * (-1.5 + tau * (1.5 - 0.5 * tau));
            let h5 = t3 * (0.5 + tau * (-1.0 + 0.5 * tau));
            let d1 = 1.0 + t2 * (-18.0 + tau * (32.0 - 15.0 * tau));
            let d4 = t2 * (-12.0 + tau * (28.0 - 15.0 * tau));
            let d2 = tau + t2 * (-4.5 + tau * (6.0 - 2.5 * tau));
            let d5 = t2 * (1.5 + tau * (-4.0 + 2.5 * tau));
            for j in 0..3 {
                p[j] += h * (k0.v[j] * h1 + k1.v[j] * h4) + h * h * (k0.a[j] * h2 + k1.a[j] * h5);
                v[j] += k0.v[j] * d1 + k1.v[j] * d4 + h * (k0.a[j] * d2 + k1.a[j] * d5);
            }
        }
        PathPoint {
            pos: Vector2::new(p[0], p[1]),
            vel: Vector2::new(v[0], v[1]),
            bucket_angle: p[2],
            bucket_rate: v[2],
            tangent: self.tangents[i][0],
            normal: self.tangents[i][1],
        }
    }
}

/// The desired path of a run: the level trench, or a path through
/// waypoints (given, or read from a file), moved and stretched.
#[derive(Debug, Clone, PartialEq)]
pub enum Path {
    /// The paper's level trench (one pass or several).
    Trench(LevelTrench),
    /// Timed knots joined by Hermite segments.
    Waypoints {
        /// The knots, shared between copies (a file's, between every run).
        points: Arc<Waypoints>,
        /// Added to every knot's (x, y), m.
        offset: Vector2<f64>,
        /// Multiplies every knot's time (> 0; 1: as given).
        time_scale: f64,
    },
}

impl From<LevelTrench> for Path {
    fn from(t: LevelTrench) -> Self {
        Path::Trench(t)
    }
}

impl From<Waypoints> for Path {
    fn from(w: Waypoints) -> Self {
        Path::Waypoints {
            points: Arc::new(w),
            offset: Vector2::zeros(),
            time_scale: 1.0,
        }
    }
}

impl Path {
    /// The desired point at time `t` s (a trench's inline, in the loop).
    #[inline(always)]
    pub fn eval(&self, t: f64) -> PathPoint {
        match self {
            Path::Trench(p) => p.eval(t),
            Path::Waypoints {
                points,
                offset,
                time_scale,
            } => moved_point(points, offset, *time_scale, t),
        }
    }
}

/// The point at `t` s of the waypoint path `points` moved by `offset` m and
/// stretched by `time_scale` ([`Path::eval`], out of the trench's loop).
#[inline(never)]
fn moved_point(points: &Waypoints, offset: &Vector2<f64>, time_scale: f64, t: f64) -> PathPoint {
    let mut p = points.eval(t / time_scale);
    p.pos += offset;
    p.vel /= time_scale;
    p.bucket_rate /= time_scale;
    p
}

impl Path {
    /// The time the path moves, s: the path phase of the metrics.
    pub fn moving_time(&self) -> f64 {
        match self {
            Path::Trench(p) => p.moving_time(),
            Path::Waypoints {
                points, time_scale, ..
            } => points.knots[points.knots.len() - 1].t * time_scale,
        }
    }

    /// The single-pass level trench, if that is what this is (the path the
    /// batch lane kernel covers).
    pub fn single_trench(&self) -> Option<&LevelTrench> {
        match self {
            Path::Trench(p) if p.passes <= 1 => Some(p),
            _ => None,
        }
    }

    /// The lowest and highest x of the path's knots (of a trench: its ends), m.
    pub fn x_range(&self) -> (f64, f64) {
        match self {
            Path::Trench(p) => p.x_range(),
            Path::Waypoints { points, offset, .. } => {
                let (a, b) = points
                    .knots
                    .iter()
                    .fold((f64::INFINITY, -f64::INFINITY), |r, k| {
                        (r.0.min(k.p[0]), r.1.max(k.p[0]))
                    });
                (a + offset[0], b + offset[0])
            }
        }
    }

    /// The points (x, y) m that draw the desired path as it is: a trench's
    /// corners, a stopping path's knots (its segments are straight), or a
    /// passing path sampled evenly in time (8 points a segment, at most 2,001).
    pub fn polyline(&self) -> Vec<Vector2<f64>> {
        match self {
            Path::Trench(p) if p.passes <= 1 => vec![p.start, p.end_point()],
            Path::Waypoints { points, offset, .. } if points.rest => points
                .knots
                .iter()
                .map(|k| Vector2::new(k.p[0], k.p[1]) + offset)
                .collect(),
            _ => {
                let segments = match self {
                    Path::Waypoints { points, .. } => points.knots.len() - 1,
                    Path::Trench(_) => 250,
                };
                let t1 = self.moving_time();
                let n = (8 * segments).clamp(2, 2000);
                (0..=n)
                    .map(|i| self.eval(t1 * i as f64 / n as f64).pos)
                    .collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_velocity_is_derivative_of_position() {
        let p = LevelTrench {
            start: Vector2::new(1.0, -0.15),
            end_x: 0.5,
            duration: 60.0,
            bucket_angle: -std::f64::consts::FRAC_PI_2,
            passes: 1,
            final_y: -0.15,
            transfer: 0.0,
            clearance_y: 0.05,
        };
        for &t in &[0.5, 13.0, 30.0, 47.2, 59.9] {
            let h = 1e-5;
            let fd = (p.eval(t + h).pos[0] - p.eval(t - h).pos[0]) / (2.0 * h);
            assert!((fd - p.eval(t).vel[0]).abs() < 1e-9);
        }
        assert_eq!(p.eval(60.0).pos[0], 0.5);
        assert_eq!(p.eval(70.0).vel[0], 0.0);
        // Peak speed of min-jerk is 1.875 × mean speed.
        assert!((p.eval(30.0).vel[0] + 1.875 * 0.5 / 60.0).abs() < 1e-12);
    }

    /// A passing path through points on a curve: the knots exactly, the
    /// velocity the derivative of the position, and C² across the knots
    /// (the one-sided second differences agree).
    #[test]
    fn a_passing_path_is_c2_through_its_knots() {
        let pts: Vec<[f64; 4]> = (0..12)
            .map(|i| {
                let t = 0.7 * f64::from(i) + 0.05 * f64::from(i * i % 5);
                let a = 0.3 * t;
                [t, 0.9 + 0.2 * a.cos(), 0.1 * a.sin(), -1.5 + 0.1 * a]
            })
            .collect();
        let w = Waypoints::passing(&pts).unwrap();
        for p in &pts {
            let e = w.eval(p[0]);
            assert_eq!([e.pos[0], e.pos[1], e.bucket_angle], [p[1], p[2], p[3]]);
        }
        let h = 1e-5;
        for k in 0..=600 {
            let t = pts[11][0] * f64::from(k) / 600.0;
            let (a, b, m) = (w.eval(t - h), w.eval(t + h), w.eval(t));
            let fd = (b.pos - a.pos) / (2.0 * h);
            assert!((fd - m.vel).norm() < 1e-7, "t {t}: {fd} vs {}", m.vel);
            let fr = (b.bucket_angle - a.bucket_angle) / (2.0 * h);
            assert!((fr - m.bucket_rate).abs() < 1e-7);
        }
        // Acceleration from either side of each interior knot (one-sided
        // second differences of the velocity): equal to within the FD error.
        for p in &pts[1..11] {
            let d = 1e-4;
            let acc = |t0: f64, t1: f64| (w.eval(t1).vel - w.eval(t0).vel) / (t1 - t0);
            let left = acc(p[0] - 2.0 * d, p[0] - d);
            let right = acc(p[0] + d, p[0] + 2.0 * d);
            assert!(
                (left - right).norm() < 1e-3,
                "knot {}: {left} vs {right}",
                p[0]
            );
        }
        // At rest at both ends (and a hold outside them).
        assert_eq!(w.eval(pts[0][0]).vel, Vector2::zeros());
        assert_eq!(w.eval(100.0).vel, Vector2::zeros());
        assert!(w.eval(pts[11][0] - 1e-6).vel.norm() < 1e-6);
    }

    /// A stopping path's segment is the trench's minimum-jerk move, bit for
    /// bit, a straight line with the bucket on the same law.
    #[test]
    fn a_stopping_path_is_the_trench_law_on_each_segment() {
        let w = Waypoints::stopping(&[[0.0, 1.0, -0.15, -1.0], [60.0, 0.5, -0.15, -2.0]]).unwrap();
        let t = LevelTrench {
            start: Vector2::new(1.0, -0.15),
            end_x: 0.5,
            duration: 60.0,
            bucket_angle: -1.0,
            passes: 1,
            final_y: -0.15,
            transfer: 0.0,
            clearance_y: 0.05,
        };
        for k in 0..=700 {
            let time = 0.1 * f64::from(k);
            let (a, b) = (w.eval(time), t.eval(time));
            assert_eq!(
                (a.pos, a.vel, a.tangent),
                (b.pos, b.vel, b.tangent),
                "t {time}"
            );
            let (s, ds) = min_jerk(time, 60.0);
            assert_eq!(a.bucket_angle, -1.0 - s);
            assert_eq!(a.bucket_rate, -ds);
        }
        assert!(Waypoints::stopping(&[[0.0, 1.0, 0.0, 0.0]]).is_none());
        assert!(Waypoints::stopping(&[[1.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]).is_none());
    }

    /// The normal error of a level trench is its depth error, whichever
    /// way it runs, and the lag is positive when the tip trails.
    #[test]
    fn path_errors_on_a_trench_are_the_depth_error_and_the_trailing_distance() {
        for (sx, ex) in [(1.0, 0.5), (0.5, 1.0)] {
            let u = trench_tangent(sx, ex);
            let normal = path_normal(Vector2::from(u));
            assert_eq!(normal[1], TRENCH_NORMAL[1]);
            assert_eq!(normal[0].abs(), TRENCH_NORMAL[0]);
            let (tip, des) = ([0.8, -0.13], [0.7, -0.15]);
            let (n, lag) = path_errors(&tip, &des, &u, &TRENCH_NORMAL);
            assert_eq!(n, tip[1] - des[1]);
            // Right to left the tip at larger x trails; left to right it leads.
            let trails = if ex < sx { 1.0 } else { -1.0 };
            assert!((lag - trails * 0.1).abs() < 1e-15, "{lag}");
        }
        // A path straight down: n is u turned clockwise, (−1, 0).
        let down = path_normal(Vector2::new(0.0, -1.0));
        assert_eq!(down, Vector2::new(-1.0, 0.0));
        let (n, lag) = path_errors(&[0.1, 0.0], &[0.0, 0.0], &[0.0, -1.0], &down.into());
        assert_eq!((n, lag), (-0.1, 0.0));
        // A path rising to the left: its normal points up and to the right.
        let n = path_normal(Vector2::new(-0.6, 0.8));
        assert!(n[1] > 0.0 && (n - Vector2::new(0.8, 0.6)).norm() < 1e-15);
    }
}

//! The desired path: a level trench with a minimum-jerk time law, then a hold.
//!
//! The paper gives neither the end point nor the timing. Our defaults
//! (docs/conventions.md): from (1.0, −0.15) m to x = 0.5 m, right to left, at constant
//! depth, with the minimum-jerk law s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (τ = t/T) over
//! T = 60 s, then a hold; the bucket's absolute angle is held at −90°.

use crate::lanes::Real;
use nalgebra::Vector2;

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

/// Desired tip position and velocity at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PathPoint {
    /// Desired tip position, m.
    pub pos: Vector2<f64>,
    /// Desired tip velocity, m/s.
    pub vel: Vector2<f64>,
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
        }
    }
}

impl LevelTrench {
    /// Multi-pass evaluation: locate the segment, then a minimum-jerk move on it.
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
        let m = LevelTrench {
            duration: d,
            ..*self
        };
        let (s, ds) = m.progress(t - t0);
        PathPoint {
            pos: a + (b - a) * s,
            vel: (b - a) * ds,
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
}

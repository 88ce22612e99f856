//! The wrist force/torque sensor between the soil and the controller.
//!
//! The true tip force F_c (docs/conventions.md "Timing": at x_k under the torque held
//! from step k−1) passes, per axis, through
//!
//! 1. a first-order low-pass of bandwidth f_c (exact discretisation at the
//!    control period: `y_k = a y_{k−1} + (1 − a) F_k`, `a = e^{−2π f_c dt}`),
//! 2. a sampler at the sensor's own rate (a new reading when t_k reaches the
//!    next sample time; zero-order hold in between),
//! 3. bias and Gaussian noise added to each new sample: `reading = y + b + σ n`,
//!    n ~ N(0, 1) drawn from Philox4x32-10 indexed by (seed, sample number,
//!    axis), so the noise is reproducible and independent of everything else.
//!
//! Every stage is skipped when its parameter is at its ideal default
//! (bandwidth 0 = none, rate 0 = every control step, bias 0, σ 0), so the
//! default sensor returns F_c bit for bit, and so does a configured sensor
//! whose noise, bias and filter are zero.

use crate::rng::SampleRng;
use nalgebra::Vector2;

/// Sensor parameters (ideal by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Noise standard deviation per axis (x, y), N; default (0, 0).
    pub noise_std: [f64; 2],
    /// Constant bias per axis, N; default (0, 0).
    pub bias: [f64; 2],
    /// First-order bandwidth f_c, Hz; 0 = no filter (default).
    pub bandwidth_hz: f64,
    /// Sample rate, Hz; 0 = a new sample every control step (default).
    pub rate_hz: f64,
    /// Seed of the noise; default 0.
    pub seed: u64,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams {
            noise_std: [0.0; 2],
            bias: [0.0; 2],
            bandwidth_hz: 0.0,
            rate_hz: 0.0,
            seed: 0,
        }
    }
}

/// The sensor's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    p: SensorParams,
    dt: f64,
    decay: f64,
    filtered: Vector2<f64>,
    reading: Vector2<f64>,
    next_sample_t: f64,
    samples: u64,
    started: bool,
    /// Whether every stage is at its ideal default (the reading is F_c).
    ideal: bool,
}

impl Sensor {
    /// A sensor read every `dt` s.
    pub fn new(p: SensorParams, dt: f64) -> Self {
        Sensor {
            p,
            dt,
            decay: if p.bandwidth_hz > 0.0 {
                (-std::f64::consts::TAU * p.bandwidth_hz * dt).exp()
            } else {
                0.0
            },
            filtered: Vector2::zeros(),
            reading: Vector2::zeros(),
            next_sample_t: 0.0,
            samples: 0,
            started: false,
            ideal: p.noise_std == [0.0; 2]
                && p.bias == [0.0; 2]
                && p.bandwidth_hz == 0.0
                && p.rate_hz == 0.0,
        }
    }

    /// True when every stage is at its ideal default.
    #[inline]
    pub fn is_ideal(&self) -> bool {
        self.ideal
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        *self = Sensor::new(self.p, self.dt);
    }

    /// The reading at time `t` s for true force `force` N (called once per control step).
    #[inline]
    pub fn read(&mut self, t: f64, force: &Vector2<f64>) -> Vector2<f64> {
        if self.is_ideal() {
            return *force;
        }
        let y = if self.p.bandwidth_hz > 0.0 {
            if self.started {
                self.filtered = self.filtered * self.decay + force * (1.0 - self.decay);
            } else {
                self.filtered = *force;
            }
            self.filtered
        } else {
            *force
        };
        self.started = true;
        let due = self.p.rate_hz <= 0.0 || t >= self.next_sample_t - 1e-12;
        if due {
            let mut r = y;
            for i in 0..2 {
                if self.p.bias[i] != 0.0 {
                    r[i] += self.p.bias[i];
                }
                if self.p.noise_std[i] > 0.0 {
                    let mut g = SampleRng::new(self.p.seed, self.samples, i as u32);
                    r[i] += self.p.noise_std[i] * g.normal();
                }
            }
            self.reading = r;
            self.samples += 1;
            if self.p.rate_hz > 0.0 {
                self.next_sample_t = self.samples as f64 / self.p.rate_hz;
            }
        }
        self.reading
    }
}

crate::snapshot::persist!(Sensor {
    filtered,
    reading,
    next_sample_t,
    samples,
    started
});

//! Joint actuators between the controller's torque command and the arm:
//! saturation, an optional first-order motor lag, and joint friction.
//!
//! - Saturation: τ_cmd,i is clamped to ±τ_max,i (0 = unlimited, the default).
//! - Motor lag (`arm.motor_tau` = T > 0): the applied torque follows the
//!   held command as dτ_a/dt = (τ_cmd − τ_a)/T, solved exactly within the
//!   control period, τ_a(t) = τ_cmd + (τ_a(t_k) − τ_cmd) e^{−(t − t_k)/T}, and
//!   evaluated at each RK4 stage's time. T = 0 (default): τ_a = τ_cmd.
//! - Friction: τ_f,i = −b_i θ̇_i − c_i tanh(θ̇_i/ω_s) — viscous plus Coulomb,
//!   the sign function regularised over ω_s (default 0.01 rad/s) so explicit
//!   RK4 can integrate it; the build-time step check includes its stiffness
//!   (b + c/ω_s)/M_ii.
//!
//! With the defaults every stage is skipped and the arm sees τ_cmd bit for bit.

use crate::lanes::{Mask, Real};
use nalgebra::Vector3;

/// Actuator parameters (ideal by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorParams {
    /// Torque limit per joint, N·m; 0 = unlimited (default).
    pub torque_limit: [f64; 3],
    /// Viscous joint friction b, N·m·s/rad; default 0.
    pub viscous: [f64; 3],
    /// Coulomb joint friction c, N·m; default 0.
    pub coulomb: [f64; 3],
    /// Velocity scale ω_s of the regularised Coulomb friction, rad/s; default 0.01.
    pub coulomb_speed: f64,
    /// Motor time constant T, s; 0 = no lag (default, as in the paper).
    pub motor_tau: f64,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        ActuatorParams {
            torque_limit: [0.0; 3],
            viscous: [0.0; 3],
            coulomb: [0.0; 3],
            coulomb_speed: 0.01,
            motor_tau: 0.0,
        }
    }
}

/// The command `tau` (N·m) clamped to the torque limits `limit` (0: none),
/// per lane, and the lanes where a joint was clamped.
#[inline(always)]
pub fn saturate<T: Real>(limit: &[T; 3], tau: &[T; 3]) -> ([T; 3], T::Mask) {
    let mut hit = T::Mask::splat(false);
    let out = crate::lanes::each(|i| {
        let lim = limit[i];
        let over = lim.gt(T::splat(0.0)) & tau[i].abs().gt(lim);
        hit = hit | over;
        T::select(over, lim.copysign(tau[i]), tau[i])
    });
    (out, hit)
}

impl ActuatorParams {
    /// Whether any joint has friction.
    pub fn has_friction(&self) -> bool {
        self.viscous.iter().chain(&self.coulomb).any(|v| *v != 0.0)
    }

    /// Saturates a command; returns it and whether any joint was clamped.
    #[inline]
    pub fn saturate(&self, tau: &Vector3<f64>) -> (Vector3<f64>, bool) {
        let (out, hit) = saturate(&self.torque_limit, &(*tau).into());
        (Vector3::from(out), hit)
    }

    /// Whether the lane kernel covers it: no motor lag and no friction (the
    /// torque limits are per-lane selections, [`saturate`]).
    pub fn is_lane_kernel(&self) -> bool {
        self.motor_tau == 0.0 && !self.has_friction()
    }

    /// The applied motor torque `elapsed` s into a period that started at
    /// `tau0` with command `cmd`, N·m.
    #[inline]
    pub fn applied(&self, tau0: &Vector3<f64>, cmd: &Vector3<f64>, elapsed: f64) -> Vector3<f64> {
        if self.motor_tau > 0.0 {
            cmd + (tau0 - cmd) * (-elapsed / self.motor_tau).exp()
        } else {
            *cmd
        }
    }

    /// The friction torque at joint rates `qd`, N·m (zero without friction).
    #[inline]
    pub fn friction(&self, qd: &Vector3<f64>) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        for i in 0..3 {
            if self.viscous[i] != 0.0 {
                f[i] -= self.viscous[i] * qd[i];
            }
            if self.coulomb[i] != 0.0 {
                f[i] -= self.coulomb[i] * (qd[i] / self.coulomb_speed).tanh();
            }
        }
        f
    }

    /// The net joint torque (applied motor torque plus friction) at `elapsed`.
    #[inline]
    pub fn net(
        &self,
        tau0: &Vector3<f64>,
        cmd: &Vector3<f64>,
        elapsed: f64,
        qd: &Vector3<f64>,
    ) -> Vector3<f64> {
        let a = self.applied(tau0, cmd, elapsed);
        if self.has_friction() {
            a + self.friction(qd)
        } else {
            a
        }
    }
}

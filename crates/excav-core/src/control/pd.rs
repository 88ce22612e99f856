//! Joint-space PD position control (Eq. 8), gravity compensation optional.

use super::{ControlInput, ControlOutput, Controller};
use crate::arm::{Arm, IkSolution};
use crate::error::{Error, Result};
use nalgebra::{Vector2, Vector3};

/// PD gains (defaults: SPEC.md "Numerics").
///
/// The paper gives no gains. K_p = (1000, 1000, 300) N·m/rad and
/// K_d = (127.9, 83.8, 2.83) N·m·s/rad, i.e. K_d,i = 2√(K_p,i M_ii(θ0)) —
/// critical damping of each joint against the arm's own inertia at the start
/// pose — reproduce the paper's PD figures (Figs. 9, 13, 14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdParams {
    /// Proportional gains K_p, N·m/rad; default (1000, 1000, 300).
    pub kp: [f64; 3],
    /// Derivative gains K_d, N·m·s/rad; default (127.9, 83.8, 2.83).
    pub kd: [f64; 3],
    /// Add G(θ) to the torque (the paper's PD has none); default false.
    pub gravity_comp: bool,
}

impl Default for PdParams {
    fn default() -> Self {
        PdParams {
            kp: [1000.0, 1000.0, 300.0],
            kd: [127.9, 83.8, 2.83],
            gravity_comp: false,
        }
    }
}

/// The joint PD controller of Eq. 8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pd {
    kp: Vector3<f64>,
    kd: Vector3<f64>,
    gravity_comp: bool,
}

impl Pd {
    /// A PD controller with the given gains.
    pub fn new(p: &PdParams) -> Self {
        Pd {
            kp: Vector3::from(p.kp),
            kd: Vector3::from(p.kd),
            gravity_comp: p.gravity_comp,
        }
    }

    /// τ = K_d(θ̇_c − θ̇) + K_p(θ_c − θ) [+ G(θ)] (Eq. 8), N·m.
    #[inline]
    pub fn torque(
        &self,
        arm: &Arm,
        q_cmd: &Vector3<f64>,
        qd_cmd: &Vector3<f64>,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.torque_from_errors(arm, &(q_cmd - q), qd_cmd, q, qd)
    }

    /// τ = K_d(θ̇_c − θ̇) + K_p e [+ G(θ)] (Eq. 8) for the angle error
    /// e = θ_c − θ, N·m.
    #[inline]
    pub fn torque_from_errors(
        &self,
        arm: &Arm,
        e: &Vector3<f64>,
        qd_cmd: &Vector3<f64>,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
    ) -> Vector3<f64> {
        let tau = self.kd.component_mul(&(qd_cmd - qd)) + self.kp.component_mul(e); // Eq. 8
        if self.gravity_comp {
            tau + arm.gravity(q)
        } else {
            tau
        }
    }

    /// Tracks the IK solution `sol` with rates `qd_cmd`: fills the torque
    /// and θ_c of `out`. The angle errors θ_c − θ come from
    /// [`IkSolution::angle_errors`] (no atan2), θ_c = θ + error; far from
    /// the command or near the branch cut, θ_c = [`IkSolution::angles`].
    #[inline(always)]
    fn track(
        &self,
        inp: &ControlInput<'_>,
        sol: &IkSolution,
        qd_cmd: &Vector3<f64>,
        out: &mut ControlOutput,
    ) {
        let (q_cmd, e) = match sol.angle_errors(&inp.q, inp.trig) {
            Some(e) => (inp.q + e, e),
            None => {
                let q_cmd = sol.angles();
                (q_cmd, q_cmd - inp.q)
            }
        };
        out.tau = self.torque_from_errors(inp.arm, &e, qd_cmd, &inp.q, &inp.qd);
        out.q_cmd = q_cmd;
    }
}

impl Pd {
    /// Position accommodation (Eq. 12): the PD tracks x_c = x_d − x_f, with
    /// θ_c = IK(x_c, y_c, φ_des) and θ̇_c = θ̇_des; fills the command part of
    /// `out` (torque, θ_c, x_c, x_f). With x_f = 0 this is exactly the PD.
    #[inline(always)]
    pub fn accommodated(
        &self,
        inp: &ControlInput<'_>,
        xf: Vector2<f64>,
        out: &mut ControlOutput,
    ) -> Result<()> {
        let d = inp.desired;
        let tip_cmd = d.tip - xf; // Eq. 12
        // θ_c = IK(x_c, y_c), from the wrist point w_d − x_f (the bucket angle
        // is the desired one); with x_f = 0 the desired point's IK, to the bit.
        let (wx, wy) = d.ik.wrist();
        let sol = inp
            .arm
            .ik_solve_wrist(wx - xf[0], wy - xf[1], d.bucket_angle, inp.elbow)
            .ok_or_else(|| Error::Unreachable {
                t: inp.t,
                step: inp.step,
                x: tip_cmd[0],
                y: tip_cmd[1],
            })?;
        self.track(inp, &sol, &d.qd, out);
        out.tip_cmd = tip_cmd;
        out.accommodation = xf;
        Ok(())
    }
}

impl Controller for Pd {
    #[inline]
    fn update(&mut self, inp: &ControlInput<'_>, out: &mut ControlOutput) -> Result<()> {
        let d = inp.desired;
        self.track(inp, &d.ik, &d.qd, out);
        out.tip_cmd = d.tip;
        Ok(())
    }

    fn reset(&mut self) {}

    fn tracks_desired_angles(&self) -> bool {
        false
    }
}

//! Joint-space PD position control (Eq. 8), gravity compensation optional.

use super::{ControlInput, ControlOutput, Controller, with_offset};
use crate::arm::Trig;
use crate::arm::{Arm, IkSolution};
use crate::error::{Error, Result};
use crate::lanes::{Mask, Real};
use nalgebra::{Vector2, Vector3};

/// τ = K_d(θ̇_c − θ̇) + K_p e (Eq. 8) for the angle error e = θ_c − θ, per
/// lane, N·m.
#[inline(always)]
pub fn pd_torque<T: Real>(
    kp: &[T; 3],
    kd: &[T; 3],
    e: &[T; 3],
    qd_cmd: &[T; 3],
    qd: &[T; 3],
) -> [T; 3] {
    crate::lanes::each(|k| kd[k] * (qd_cmd[k] - qd[k]) + kp[k] * e[k]) // Eq. 8
}

/// The command θ_c of the IK solution `sol` and its error θ_c − θ from the
/// measured pose `q` (absolute angles' trig `trig`), per lane: by
/// [`IkSolution::angle_errors_lanes`] (no atan2), θ_c = θ + error; in the
/// lanes where that declines (far from the command, or near the branch
/// cut), θ_c = [`IkSolution::angles`] of the lane.
#[inline(always)]
pub fn command_errors<T: Real>(
    sol: &IkSolution<T>,
    q: &[T; 3],
    trig: &Trig<T>,
) -> ([T; 3], [T; 3]) {
    let (e, ok) = sol.angle_errors_lanes(q, trig);
    let q_cmd = crate::lanes::each(|k| q[k] + e[k]);
    T::rare(!ok.all(), (q_cmd, e), |(mut q_cmd, mut e)| {
        let a = sol.lane_angles();
        for k in 0..3 {
            q_cmd[k] = T::select(ok, q_cmd[k], a[k]);
            e[k] = T::select(ok, e[k], a[k] - q[k]);
        }
        (q_cmd, e)
    })
}

/// PD gains (defaults: docs/conventions.md "Numerics").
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
    pub(crate) kp: Vector3<f64>,
    pub(crate) kd: Vector3<f64>,
    pub(crate) gravity_comp: bool,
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
        let v = |x: &Vector3<f64>| [x[0], x[1], x[2]];
        let tau = pd_torque(&v(&self.kp), &v(&self.kd), &v(e), &v(qd_cmd), &v(qd));
        let tau = Vector3::from(tau);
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
        let (q_cmd, e) = command_errors(sol, &inp.q.into(), inp.trig);
        let (q_cmd, e) = (Vector3::from(q_cmd), Vector3::from(e));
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
        if inp.offset != Vector2::zeros() {
            // An accommodation from outside: the PD tracks x_d − offset (Eq. 12).
            let xf = with_offset([0.0; 2], &inp.offset.into());
            return self.accommodated(inp, xf.into(), out);
        }
        let d = inp.desired;
        self.track(inp, &d.ik, &d.qd, out);
        out.tip_cmd = d.tip;
        out.accommodation = Vector2::zeros();
        Ok(())
    }

    fn reset(&mut self) {}

    fn tracks_desired_angles(&self) -> bool {
        false
    }
}

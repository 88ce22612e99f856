#!/usr/bin/env python3
"""Independent plain-NumPy reference of the excav closed loop (docs/conventions.md conventions).

Written from docs/conventions.md and the paper (Richardson-Little & Damaren 2008) only, to
cross-check the Rust implementation.  Written for clarity, not speed: every
control step is a handful of small NumPy operations (it doubles as a speed
baseline for "plain per-step NumPy").

What is simulated (docs/conventions.md section in brackets):

* Arm [Conventions]: planar 3-link arm, uniform rods (link masses 2, 2, 0.5 kg;
  lengths 1, 1, 0.2 m), point masses 0.75 kg at joint 2 (end of link 1) and
  0.5 kg at joint 3 (end of link 2); the shoulder mass sits on the base and has
  no dynamic effect.  theta1 absolute, theta2, theta3 relative; gravity along -y.
* Dynamics (Eq. 7): M q'' + C q' + G = tau - J^T F_c, F_c the force of the tip
  on the soil.  M, C q', G derived from the Lagrangian of point masses and
  rods (see `Arm.terms`).
* Soil (Eq. 4) per axis while the tip is below the ground:
  F_c,i = M_i rho''_i + [B_i rho'_i + K_i (rho_i - rho_env,i)]_ratchet.
  Ratchet: the B+K part is zero when strictly opposite in sign to rho'_i, and
  the x B+K part is zero when rho'_x > 0.  The inertial part is carried mass:
  J^T diag(M_x, M_y) J is added to the mass matrix (with its J' q' term).
* Set point: fixed (initial tip point) or moving (after each plant substep, if
  env_x - x > S_dist(h) = 0.365 h + 0.00754, the whole set point jumps to the
  tip: one soil failure).  Entry from above (processed after the substep):
  plastic impact, set point = tip.  Leaving: the carried mass stays for the
  rest of that substep, the B+K part is zero in RK4 stages above the ground,
  velocities unchanged (`exit_rule`; SPEC does not spell this out).
* Joint work: tau is held over a substep, so its integral of tau . q' is
  tau . (q_new - q_old).
* Timing: control period dt, `substeps` RK4 steps per period, tau held.  The
  measured force at step k is F_c at x_k with the acceleration from the
  dynamics at x_k under tau_{k-1} (tau_{-1} = 0).
* PD (Eq. 8), no gravity compensation, and nonlinear compliance via position
  accommodation (Eqs. 9-13) with a first-order force lag discretised exactly.

Usage:
    python3 reference_loop.py --setpoint moving --controller pd
    python3 reference_loop.py --setpoint fixed --controller compliance --scale-k 0.7
Prints the run's metrics as JSON.  `run(params)` returns metrics and arrays.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field, replace

import numpy as np

# ----------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------

# Table 3, per metre of bucket width (width 1 m): K [N/m], B [N s/m], M [kg].
TABLE3 = {
    "fixed": dict(k=(8000.0, 7000.0), b=(3000.0, 3500.0), m=(300.0, 0.0)),
    "moving": dict(k=(1200.0, 9700.0), b=(3500.0, 4000.0), m=(200.0, 0.0)),
}


@dataclass
class Params:
    # arm (Table 2)
    link_mass: tuple = (2.0, 2.0, 0.5)
    link_len: tuple = (1.0, 1.0, 0.2)
    joint_mass: tuple = (0.75, 0.75, 0.5)  # shoulder (base), elbow, wrist
    gravity: float = 9.81
    # soil (Table 3)
    setpoint: str = "moving"  # fixed | moving
    k: tuple = TABLE3["moving"]["k"]
    b: tuple = TABLE3["moving"]["b"]
    m: tuple = TABLE3["moving"]["m"]
    width: float = 1.0
    ground_y: float = 0.0
    s_dist_slope: float = 0.365
    s_dist_offset: float = 0.00754
    # leaving the soil: B+K off in RK4 stages above the ground ("stage"), or
    # kept until the exit is processed after the substep ("substep")
    exit_rule: str = "stage"
    # controller
    controller: str = "pd"  # pd | compliance
    kp: tuple = (1000.0, 1000.0, 300.0)
    kd: tuple = (127.9, 83.8, 2.83)
    # Table 1, alpha and beta0, beta1 read in mm (x 1e-3 to SI), beta2 as printed
    alpha: tuple = (0.005e-3, 0.01e-3)
    beta0: tuple = (1.0e-3, 26.0e-3)
    beta1: tuple = (0.9e-3, 23.4e-3)
    beta2: tuple = (0.04, 0.22)
    tau_f: float = 0.1
    # path
    start_x: float = 1.0
    end_x: float = 0.5
    depth: float = 0.15
    path_duration: float = 60.0
    hold: float = 10.0
    bucket_angle: float = -math.pi / 2
    elbow_up: bool = True
    # simulation
    dt: float = 1e-3
    substeps: int = 1
    duration: float | None = None  # total simulated time; default path + hold

    def total_time(self) -> float:
        return self.path_duration + self.hold if self.duration is None else self.duration


def paper_params(setpoint: str, controller: str, **overrides) -> Params:
    """The paper scenario `paper-<setpoint>` with the given controller."""
    t = TABLE3[setpoint]
    p = Params(setpoint=setpoint, k=t["k"], b=t["b"], m=t["m"], controller=controller)
    return replace(p, **overrides)


# ----------------------------------------------------------------------------
# Arm: kinematics and Lagrangian dynamics
# ----------------------------------------------------------------------------


def e(phi: float) -> np.ndarray:
    """Unit vector along absolute angle phi."""
    return np.array([math.cos(phi), math.sin(phi)])


def e_perp(phi: float) -> np.ndarray:
    """d e(phi) / d phi."""
    return np.array([-math.sin(phi), math.cos(phi)])


class Arm:
    """Planar 3R arm as a set of bodies.

    A body sits on link k at distance d from joint k along the link, with mass m
    and centroidal inertia I.  Its position is
        p = sum_{i<k} l_i e(phi_i) + d e(phi_k),  phi_i = theta_1 + ... + theta_i,
    so its Jacobian column j is
        dp/dtheta_j = sum_{j<=i<k} l_i e_perp(phi_i) + [j<=k] d e_perp(phi_k),
    and its angular velocity is phi_k' = sum_{j<=k} theta_j'.

    Lagrangian L = sum_b (1/2 m_b |v_b|^2 + 1/2 I_b w_b^2) - sum_b m_b g y_b.
    With v_b = J_b q' and w_b = j_w,b q' (j_w constant in the plane):
        d/dt dL/dq' - dL/dq = M q'' + C q' + G, where
        M    = sum_b m_b J_b^T J_b + I_b j_w,b^T j_w,b,
        C q' = sum_b m_b J_b^T (J_b' q'),   J_b' q' = -sum_i phi_i'^2 r_i e(phi_i)
               (the centripetal acceleration of the body point; the rotational
               part contributes nothing since j_w is constant),
        G    = sum_b m_b g (dy_b/dq)^T.
    (Proof of the C term: T = 1/2 m |J q'|^2; d/dt dT/dq' = m J^T (J q'' + J' q')
    + m J'^T J q', and dT/dq = m (dJ/dq . q')^T J q' = m J'^T J q' because
    d(J q')/dq_j = d(dp/dq_j)/dt; the J'^T J q' terms cancel.)
    """

    def __init__(self, p: Params):
        self.l = np.array(p.link_len, dtype=float)
        self.g = p.gravity
        lm = p.link_mass
        jm = p.joint_mass
        # (mass, centroidal inertia, link index, distance along link)
        self.bodies = [
            (lm[0], lm[0] * self.l[0] ** 2 / 12.0, 0, self.l[0] / 2.0),  # rod 1
            (lm[1], lm[1] * self.l[1] ** 2 / 12.0, 1, self.l[1] / 2.0),  # rod 2
            (lm[2], lm[2] * self.l[2] ** 2 / 12.0, 2, self.l[2] / 2.0),  # rod 3 (bucket)
            (jm[1], 0.0, 1, 0.0),  # elbow mass, at the end of link 1
            (jm[2], 0.0, 2, 0.0),  # wrist mass, at the end of link 2
            # shoulder mass jm[0] on the base: no dynamic effect
        ]
        # per-link collections of the bodies (see `terms`)
        self.L = np.tril(np.ones((3, 3)))
        self.W = np.zeros((3, 3))
        self.w = np.zeros(3)
        self.I = np.zeros(3)
        for m, inertia, k, d in self.bodies:
            R = np.array([self.l[i] if i < k else (d if i == k else 0.0) for i in range(3)])
            self.W += m * np.outer(R, R)
            self.w += m * R
            self.I[k] += inertia
        self.I_diag = np.diag(self.I)

    @staticmethod
    def absolute_angles(q: np.ndarray) -> np.ndarray:
        return np.cumsum(q)

    def point_jacobian(self, phi: np.ndarray, k: int, d: float) -> np.ndarray:
        """2x3 Jacobian of the point at distance d along link k."""
        J = np.zeros((2, 3))
        for j in range(3):
            col = np.zeros(2)
            for i in range(j, k):
                col += self.l[i] * e_perp(phi[i])
            if j <= k:
                col += d * e_perp(phi[k])
            J[:, j] = col
        return J

    def point_bias_acc(self, phi: np.ndarray, phid: np.ndarray, k: int, d: float) -> np.ndarray:
        """J' q' of the point at distance d along link k (centripetal part)."""
        a = np.zeros(2)
        for i in range(k):
            a -= phid[i] ** 2 * self.l[i] * e(phi[i])
        a -= phid[k] ** 2 * d * e(phi[k])
        return a

    def tip(self, q: np.ndarray) -> np.ndarray:
        phi = self.L @ q
        return np.array([self.l @ np.cos(phi), self.l @ np.sin(phi)])

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        phi = self.L @ q
        return (np.array((-np.sin(phi), np.cos(phi))) * self.l) @ self.L

    def terms_bodywise(self, q: np.ndarray, qd: np.ndarray):
        """M, C q', G body by body (slow; the definition, used as a check)."""
        phi = self.absolute_angles(q)
        phid = self.absolute_angles(qd)
        M = np.zeros((3, 3))
        Cqd = np.zeros(3)
        G = np.zeros(3)
        for m, inertia, k, d in self.bodies:
            Jb = self.point_jacobian(phi, k, d)
            jw = np.array([1.0 if j <= k else 0.0 for j in range(3)])
            M += m * Jb.T @ Jb + inertia * np.outer(jw, jw)
            Cqd += m * Jb.T @ self.point_bias_acc(phi, phid, k, d)
            G += m * self.g * Jb[1, :]
        return M, Cqd, G

    def terms(self, q: np.ndarray, qd: np.ndarray):
        """M, C q', G, and the tip's position, Jacobian and J' q'.

        The body sums of `terms_bodywise`, collected per link.  Write body b's
        position as p_b = sum_i R_bi e(phi_i) (R_bi = l_i before its link, d on
        it, 0 after) and L the lower-triangular ones (phi = L q).  Then
            J_b = [R_b0 e_perp(phi_0), ...] L,   J_b' q' = -sum_i R_bi phi_i'^2 e(phi_i),
        and with W_ij = sum_b m_b R_bi R_bj, w_i = sum_b m_b R_bi, I_i the
        rods' centroidal inertias,
            M    = L^T (W o cos(phi_i - phi_j) + diag(I)) L,
            C q' = -L^T (W o sin(phi_j - phi_i)) phi'^2,
            G    = g L^T (w o cos(phi)).
        """
        phi = self.L @ q
        phid = self.L @ qd
        c, s = np.cos(phi), np.sin(phi)
        dphi = phi[None, :] - phi[:, None]  # [i, j] = phi_j - phi_i
        M = self.L.T @ (self.W * np.cos(dphi) + self.I_diag) @ self.L
        Cqd = -self.L.T @ ((self.W * np.sin(dphi)) @ (phid * phid))
        G = self.g * self.L.T @ (self.w * c)
        E = np.array((c, s))  # columns e(phi_i)
        Eperp = np.array((-s, c))  # columns e_perp(phi_i)
        tip = E @ self.l
        J = (Eperp * self.l) @ self.L
        Jdqd = -E @ (self.l * phid * phid)
        return M, Cqd, G, tip, J, Jdqd

    def ik(self, x: float, y: float, phi3: float, elbow_up: bool) -> np.ndarray:
        """Closed-form IK: tip at (x, y) with bucket absolute angle phi3."""
        l1, l2, l3 = self.l
        wx = x - l3 * math.cos(phi3)
        wy = y - l3 * math.sin(phi3)
        c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        if not -1.0 <= c2 <= 1.0:
            raise ValueError(f"unreachable tip point ({x}, {y})")
        t2 = math.acos(c2)
        if elbow_up:
            t2 = -t2  # elbow up: theta2 < 0
        t1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
        t3 = phi3 - t1 - t2
        return np.array([t1, t2, t3])

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """3x3 Jacobian of (x_tip, y_tip, phi3)."""
        return np.vstack([self.tip_jacobian(q), np.ones(3)])


# ----------------------------------------------------------------------------
# Soil
# ----------------------------------------------------------------------------


class Soil:
    def __init__(self, p: Params):
        self.K = np.array(p.k, dtype=float) * p.width
        self.B = np.array(p.b, dtype=float) * p.width
        self.m = np.array(p.m, dtype=float) * p.width  # carried mass, diag(M_x, M_y)
        self.ground_y = p.ground_y
        self.moving = p.setpoint == "moving"
        if p.setpoint not in ("fixed", "moving"):
            raise ValueError(f"setpoint {p.setpoint!r}")
        self.slope = p.s_dist_slope
        self.offset = p.s_dist_offset

    def below_ground(self, rho: np.ndarray) -> bool:
        return rho[1] < self.ground_y

    def depth(self, rho: np.ndarray) -> float:
        return max(0.0, self.ground_y - rho[1])

    def s_dist(self, rho: np.ndarray) -> float:
        return self.slope * self.depth(rho) + self.offset

    def bk_force(self, rho: np.ndarray, rhod: np.ndarray, env: np.ndarray) -> np.ndarray:
        """B+K part of F_c (tip on soil) with the passivity ratchet."""
        f = self.B * rhod + self.K * (rho - env)
        # strictly opposite sign to the velocity: the soil would push along
        f[f * rhod < 0.0] = 0.0
        if rhod[0] > 0.0:  # moving away from the cutting face
            f[0] = 0.0
        return f


# ----------------------------------------------------------------------------
# Plant: forward dynamics and RK4
# ----------------------------------------------------------------------------


class Plant:
    def __init__(self, p: Params):
        self.arm = Arm(p)
        self.soil = Soil(p)
        if p.exit_rule not in ("stage", "substep"):
            raise ValueError(f"exit_rule {p.exit_rule!r}")
        self.exit_rule = p.exit_rule

    def accel(self, q, qd, tau, env, in_soil):
        """q'' and the measured force F_c at (q, q') under tau."""
        M, Cqd, G, tip, J, Jdqd = self.arm.terms(q, qd)
        if in_soil:
            rhod = J @ qd
            # Eq. 4 acts "only while the tip is below the ground" and the soil
            # force is evaluated in every RK4 stage: in a stage whose tip is
            # above the ground (the substep in which the tip leaves) the B+K
            # part is zero; the carried mass stays until the exit is processed
            # after the substep.  exit_rule = "substep" keeps B+K on instead.
            if self.exit_rule == "stage" and not self.soil.below_ground(tip):
                Fbk = np.zeros(2)
            else:
                Fbk = self.soil.bk_force(tip, rhod, env)
            m = self.soil.m  # Ms = diag(m)
            # M q'' + C q' + G = tau - J^T (Ms (J q'' + J' q') + Fbk)
            A = M + (J.T * m) @ J
            rhs = tau - Cqd - G - J.T @ (m * Jdqd + Fbk)
            qdd = np.linalg.solve(A, rhs)
            Fc = m * (J @ qdd + Jdqd) + Fbk
        else:
            qdd = np.linalg.solve(M, tau - Cqd - G)
            Fc = np.zeros(2)
        return qdd, Fc

    def rk4(self, q, qd, tau, env, in_soil, h):
        def f(qq, vv):
            a, _ = self.accel(qq, vv, tau, env, in_soil)
            return vv, a

        k1q, k1v = f(q, qd)
        k2q, k2v = f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
        k3q, k3v = f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
        k4q, k4v = f(q + h * k3q, qd + h * k3v)
        qn = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        qdn = qd + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        return qn, qdn

    def plastic_entry(self, q, qd):
        """Joint velocities after the carried soil mass (at rest) is picked up."""
        M, _, _, _, J, _ = self.arm.terms(q, qd)
        A = M + (J.T * self.soil.m) @ J
        return np.linalg.solve(A, M @ qd)


# ----------------------------------------------------------------------------
# Desired path and controllers
# ----------------------------------------------------------------------------


class Path:
    """Level trench, minimum-jerk in x over path_duration, then hold."""

    def __init__(self, p: Params):
        self.x0, self.x1 = p.start_x, p.end_x
        self.y = p.ground_y - p.depth
        self.T = p.path_duration

    def at(self, t: float):
        s = min(max(t / self.T, 0.0), 1.0)
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.T if 0.0 < t < self.T else 0.0
        dx = self.x1 - self.x0
        return self.x0 + dx * pos, self.y, dx * vel


class PD:
    def __init__(self, p: Params):
        self.kp = np.array(p.kp, dtype=float)
        self.kd = np.array(p.kd, dtype=float)

    def torque(self, q, qd, q_c, qd_c):
        return self.kd * (qd_c - qd) + self.kp * (q_c - q)


class Compliance:
    """Nonlinear compliance via position accommodation (Eqs. 9-13), per axis."""

    def __init__(self, p: Params):
        self.alpha = np.array(p.alpha, dtype=float)
        self.beta0 = np.array(p.beta0, dtype=float)
        self.beta1 = np.array(p.beta1, dtype=float)
        self.beta2 = np.array(p.beta2, dtype=float)
        self.tau_f = p.tau_f
        self.a = math.exp(-p.dt / p.tau_f)
        self.fhat = np.zeros(2)  # filter starts at rest (no force before t = 0)
        self.beta = self.beta0 - self.beta1

    def update(self, F: np.ndarray) -> np.ndarray:
        """Feed the measured force F_k; returns x_f = (x_f, y_f)."""
        self.fhat = self.a * self.fhat + (1.0 - self.a) * F
        dfhat = (F - self.fhat) / self.tau_f
        z = np.abs(self.beta2 * self.fhat)
        sech = 2.0 * np.exp(-z) / (1.0 + np.exp(-2.0 * z))
        self.beta = self.beta0 - self.beta1 * sech
        return self.alpha * dfhat + self.beta * self.fhat


# ----------------------------------------------------------------------------
# Closed loop
# ----------------------------------------------------------------------------

COLUMNS = [
    "t_s", "q1", "q2", "q3", "qd1", "qd2", "qd3", "tau1", "tau2", "tau3",
    "tip_x", "tip_y", "tip_x_des", "tip_y_des", "tip_x_cmd", "tip_y_cmd",
    "f_x", "f_y", "env_x", "env_y", "depth_err", "x_f", "y_f",
    "fhat_x", "fhat_y", "beta_x", "beta_y", "in_soil", "failures",
]


def run(p: Params, record: bool = True) -> dict:
    """Simulate one dig; returns {"metrics": ..., "columns": ..., "rows": array}."""
    plant = Plant(p)
    arm, soil = plant.arm, plant.soil
    path = Path(p)
    pd = PD(p)
    comp = Compliance(p) if p.controller == "compliance" else None
    if p.controller not in ("pd", "compliance"):
        raise ValueError(f"controller {p.controller!r}")

    dt = p.dt
    h = dt / p.substeps
    n_steps = int(round(p.total_time() / dt))
    n_path = int(round(p.path_duration / dt))

    # start at rest on the path
    x_d0, y_d0, _ = path.at(0.0)
    q = arm.ik(x_d0, y_d0, p.bucket_angle, p.elbow_up)
    qd = np.zeros(3)
    rho = arm.tip(q)
    in_soil = soil.below_ground(rho)
    env = rho.copy()  # set point: the initial tip point (also for entry)
    failures = 0
    tau_prev = np.zeros(3)  # tau_{-1} = 0

    rows = np.zeros((n_steps + 1, len(COLUMNS))) if record else None
    e_max = 0.0
    e_sq = 0.0
    n_e = 0
    fmax = np.zeros(2)
    acc_max = np.zeros(2)
    work = 0.0
    x_des_last = x_d0

    t_start = time.perf_counter()
    for k in range(n_steps + 1):
        t = k * dt
        # measured force at x_k, acceleration under the torque held from step k-1
        _, F = plant.accel(q, qd, tau_prev, env, in_soil)
        rho = arm.tip(q)

        # desired path, and joint references
        x_d, y_d, xd_d = path.at(t)
        q_des = arm.ik(x_d, y_d, p.bucket_angle, p.elbow_up)
        qd_des = np.linalg.solve(arm.task_jacobian(q_des), np.array([xd_d, 0.0, 0.0]))
        if comp is not None:
            xf = comp.update(F)
            x_c, y_c = x_d - xf[0], y_d - xf[1]
            q_c = arm.ik(x_c, y_c, p.bucket_angle, p.elbow_up)
        else:
            xf = np.zeros(2)
            x_c, y_c = x_d, y_d
            q_c = q_des
        tau = pd.torque(q, qd, q_c, qd_des)

        # metrics and record of step k
        err = rho[1] - y_d
        if k <= n_path:
            e_max = max(e_max, abs(err))
            e_sq += err * err
            n_e += 1
        fmax = np.maximum(fmax, np.abs(F))
        acc_max = np.maximum(acc_max, np.abs(xf))
        x_des_last = x_d
        if record:
            fh = comp.fhat if comp is not None else np.zeros(2)
            be = comp.beta if comp is not None else np.zeros(2)
            rows[k] = [t, *q, *qd, *tau, rho[0], rho[1], x_d, y_d, x_c, y_c,
                       F[0], F[1], env[0], env[1], err, xf[0], xf[1],
                       fh[0], fh[1], be[0], be[1], float(in_soil), failures]
        if k == n_steps:
            break

        # plant over one control period, tau held
        for _ in range(p.substeps):
            q_old = q
            q, qd = plant.rk4(q, qd, tau, env, in_soil, h)
            # joint work: tau is held, so the integral of tau . q' over the
            # substep is tau . (q_new - q_old) along the integrated path (a
            # trapezoid on the endpoint velocities is wrong when the ratchet
            # switches inside the step)
            work += tau @ (q - q_old)
            rho = arm.tip(q)
            if soil.below_ground(rho):
                if not in_soil:  # entry from above: plastic impact
                    qd = plant.plastic_entry(q, qd)
                    env = rho.copy()
                    in_soil = True
                elif soil.moving and env[0] - rho[0] > soil.s_dist(rho):
                    env = rho.copy()  # the whole set point moves to the tip
                    failures += 1
            else:
                in_soil = False  # leaving: velocities unchanged
            if not np.all(np.isfinite(qd)):
                raise FloatingPointError(f"diverged at t = {t:.3f} s (step {k})")
        tau_prev = tau

    elapsed = time.perf_counter() - t_start
    rho = arm.tip(q)
    metrics = {
        "setpoint": p.setpoint,
        "controller": p.controller,
        "max_depth_err": e_max,
        "rms_depth_err": math.sqrt(e_sq / max(n_e, 1)),
        "final_x_err": abs(rho[0] - x_des_last),
        "peak_force_x": float(fmax[0]),
        "peak_force_y": float(fmax[1]),
        "failures": failures,
        "max_x_f": float(acc_max[0]),
        "max_y_f": float(acc_max[1]),
        "joint_work": work,
        "steps": n_steps,
        "wall_s": elapsed,
        "us_per_step": 1e6 * elapsed / max(n_steps, 1),
    }
    return {"metrics": metrics, "columns": COLUMNS, "rows": rows}


# ----------------------------------------------------------------------------
# Self checks (SPEC check values) and CLI
# ----------------------------------------------------------------------------


def check_arm(p: Params | None = None) -> None:
    """M and G at q = 0 against SPEC's check values; C q' against Christoffel."""
    arm = Arm(p or Params())
    M, _, G, _, _, _ = arm.terms(np.zeros(3), np.zeros(3))
    assert np.allclose(arm.terms_bodywise(np.zeros(3), np.zeros(3))[0], M, atol=1e-12)
    M_ref = np.array([[10.29, 3.823333, 0.106667],
                      [3.823333, 1.773333, 0.056667],
                      [0.106667, 0.056667, 0.006667]])
    G_ref = np.array([66.708, 20.1105, 0.4905])
    assert np.allclose(M, M_ref, atol=1e-6), M
    assert np.allclose(G, G_ref, atol=1e-9), G
    # C q' from Christoffel symbols of M by central differences at a random state
    rng = np.random.default_rng(1)
    q, qd = rng.normal(size=3), rng.normal(size=3)
    eps = 1e-6
    dM = []
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = eps
        dM.append((arm.terms(q + dq, qd)[0] - arm.terms(q - dq, qd)[0]) / (2 * eps))
    dM = np.array(dM)  # dM[j] = dM/dq_j
    c = np.zeros(3)
    for i in range(3):
        for j in range(3):
            for kk in range(3):
                c[i] += 0.5 * (dM[kk][i, j] + dM[j][i, kk] - dM[i][j, kk]) * qd[j] * qd[kk]
    M1, C1, G1, tip, J, Jdqd = arm.terms(q, qd)
    assert np.allclose(C1, c, atol=1e-7), (C1, c)
    M2, C2, G2 = arm.terms_bodywise(q, qd)
    assert np.allclose(M1, M2, atol=1e-12) and np.allclose(C1, C2, atol=1e-12)
    assert np.allclose(G1, G2, atol=1e-12)
    phi = np.cumsum(q)
    assert np.allclose(J, arm.point_jacobian(phi, 2, arm.l[2]), atol=1e-14)
    assert np.allclose(Jdqd, arm.point_bias_acc(phi, np.cumsum(qd), 2, arm.l[2]), atol=1e-14)
    # tip Jacobian against finite differences of the tip position
    Jfd = np.column_stack([(arm.tip(q + eps * np.eye(3)[j]) - arm.tip(q - eps * np.eye(3)[j]))
                           / (2 * eps) for j in range(3)])
    assert np.allclose(J, Jfd, atol=1e-8)


def parse_args(argv=None) -> Params:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--setpoint", choices=["fixed", "moving"], default="moving",
                    help="Table 3 column and set-point rule")
    ap.add_argument("--controller", choices=["pd", "compliance"], default="pd")
    ap.add_argument("--scale-k", type=float, default=1.0, help="multiply K_x, K_y")
    ap.add_argument("--scale-b", type=float, default=1.0, help="multiply B_x, B_y")
    ap.add_argument("--kp", type=str, default=None, help="Kp as a,b,c [N m/rad]")
    ap.add_argument("--kd", type=str, default=None, help="Kd as a,b,c [N m s/rad]")
    ap.add_argument("--duration-s", type=float, default=None,
                    help="total simulated time [s] (default: path + hold = 70)")
    ap.add_argument("--path-duration", type=float, default=60.0)
    ap.add_argument("--hold", type=float, default=10.0)
    ap.add_argument("--depth", type=float, default=0.15, help="trench depth below ground [m]")
    ap.add_argument("--ground-y", type=float, default=0.0, help="ground surface height [m]")
    ap.add_argument("--exit-rule", choices=["stage", "substep"], default="stage",
                    help="B+K in the RK4 stages of the substep where the tip leaves the soil")
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--substeps", type=int, default=1)
    ap.add_argument("--csv", type=str, default=None, help="write the per-step rows")
    ap.add_argument("--check", action="store_true", help="run the arm self checks only")
    a = ap.parse_args(argv)
    if a.check:
        check_arm()
        print("arm checks ok")
        sys.exit(0)
    t = TABLE3[a.setpoint]
    p = paper_params(
        a.setpoint, a.controller,
        k=tuple(a.scale_k * v for v in t["k"]),
        b=tuple(a.scale_b * v for v in t["b"]),
        path_duration=a.path_duration, hold=a.hold, duration=a.duration_s,
        dt=a.dt, substeps=a.substeps, depth=a.depth, ground_y=a.ground_y,
        exit_rule=a.exit_rule,
    )
    if a.kp:
        p = replace(p, kp=tuple(float(v) for v in a.kp.split(",")))
    if a.kd:
        p = replace(p, kd=tuple(float(v) for v in a.kd.split(",")))
    p._csv = a.csv  # type: ignore[attr-defined]
    return p


def main(argv=None) -> None:
    p = parse_args(argv)
    check_arm(p)
    out = run(p, record=bool(getattr(p, "_csv", None)))
    if getattr(p, "_csv", None):
        np.savetxt(p._csv, out["rows"], delimiter=",", header=",".join(COLUMNS),
                   comments="", fmt="%.17g")
    print(json.dumps(out["metrics"], indent=2))


if __name__ == "__main__":
    main()

//! The planar 3-link digging arm (Table 2): parameters, kinematics and
//! Lagrangian dynamics in closed form.
//!
//! Conventions (docs/conventions.md): base at the origin, x right, y up, gravity along −y.
//! θ1 is absolute from +x; θ2, θ3 are relative. Absolute link angles are
//! φ = T θ with T lower-triangular ones: φ1 = θ1, φ2 = θ1+θ2, φ3 = θ1+θ2+θ3.
//! Links are uniform rods of mass m_k and length l_k (centre of mass at l_k/2,
//! inertia m_k l_k²/12); joint 2 and joint 3 carry point masses at the ends of
//! links 1 and 2 (joint 1 sits at the base and has no dynamic effect).
//!
//! # Dynamics (Eq. 7)
//!
//! `M(θ)θ̈ + C(θ,θ̇)θ̇ + G(θ) = τ − Jᵀ(θ) F_c`.
//!
//! In absolute angles the kinetic energy is `T = ½ φ̇ᵀ H(φ) φ̇` with
//! `H_jk = a_jk cos(φ_j − φ_k)` and constant coefficients
//!
//! - `a_kk = I_k + m_k c_k² + m_{>k} l_k²`,
//! - `a_jk = l_j (m_k c_k + m_{>k} l_k)` for j < k,
//!
//! where `c_k = l_k/2` and `m_{>k}` is all mass carried beyond joint k+1 (the
//! joint point masses included). The potential is `V = g Σ_k b_k sin φ_k`,
//! `b_k = m_k c_k + m_{>k} l_k`. Lagrange's equations give
//! `H φ̈ + c_φ + G_φ = Q_φ` with `c_φ,j = Σ_k a_jk sin(φ_j − φ_k) φ̇_k²` and
//! `G_φ,k = g b_k cos φ_k`. Since φ = Tθ with T constant, `M = TᵀHT`,
//! `C(θ,θ̇)θ̇ = Tᵀ c_φ`, `G = Tᵀ G_φ`, and the Christoffel-consistent matrix is
//! `C = Tᵀ C_φ T` with `C_φ,jk = a_jk sin(φ_j − φ_k) φ̇_k` (so `Ṁ − 2C` is
//! skew-symmetric).
//!
//! The tip is `p = Σ_k l_k (cos φ_k, sin φ_k)`; its Jacobian in φ is
//! `∂p/∂φ_k = l_k (−sin φ_k, cos φ_k)` and `J̇θ̇ = −Σ_k l_k (cos φ_k, sin φ_k) φ̇_k²`.

pub mod sincos;

use crate::error::{Error, Result};
use crate::lanes::{Mask, Real};
use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

/// Physical parameters of the arm (Table 2 defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParams {
    /// Link masses (boom, stick, bucket), kg; default (2.0, 2.0, 0.5).
    pub link_mass: [f64; 3],
    /// Link lengths (boom, stick, bucket to tip), m; default (1.0, 1.0, 0.2).
    pub link_length: [f64; 3],
    /// Joint point masses (shoulder at the base, elbow at the end of link 1,
    /// wrist at the end of link 2), kg; default (0.75, 0.75, 0.5).
    pub joint_mass: [f64; 3],
    /// Gravitational acceleration along −y, m/s²; default 9.81.
    pub gravity: f64,
}

impl Default for ArmParams {
    fn default() -> Self {
        // Table 2 of the paper.
        ArmParams {
            link_mass: [2.0, 2.0, 0.5],
            link_length: [1.0, 1.0, 0.2],
            joint_mass: [0.75, 0.75, 0.5],
            gravity: 9.81,
        }
    }
}

/// Elbow branch of the inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Elbow {
    /// Elbow above the shoulder–wrist line (θ2 ≤ 0 for a reach to the right); the default.
    Up,
    /// Elbow below the shoulder–wrist line (θ2 ≥ 0).
    Down,
}

/// Sines and cosines of the absolute link angles, computed once and shared
/// (per lane for a batch).
#[derive(Debug, Clone, Copy, Default)]
pub struct Trig<T = f64> {
    /// sin φ_k.
    pub s: [T; 3],
    /// cos φ_k.
    pub c: [T; 3],
}

impl Trig {
    /// One `sin_cos` per absolute angle φ = Tθ.
    #[inline]
    pub fn new(q: &Vector3<f64>) -> Self {
        Self::of(&[q[0], q[1], q[2]])
    }

    /// The sines and cosines at φ + δ from those at φ (see
    /// [`Trig::shift`]); `None` for a change beyond [`Trig::SHIFT_MAX`].
    #[inline]
    pub fn shifted(&self, d: &Vector3<f64>) -> Option<Self> {
        let (out, ok) = self.shift(&[d[0], d[1], d[2]]);
        ok.then_some(out)
    }
}

impl<T: Real> Trig<T> {
    /// One `sin_cos` per absolute angle φ = Tθ of the joint angles `q`, rad.
    #[inline(always)]
    pub fn of(q: &[T; 3]) -> Self {
        let p1 = q[0];
        let p2 = p1 + q[1];
        let p3 = p2 + q[2];
        let (s1, c1) = sincos::sin_cos(p1);
        let (s2, c2) = sincos::sin_cos(p2);
        let (s3, c3) = sincos::sin_cos(p3);
        Trig {
            s: [s1, s2, s3],
            c: [c1, c2, c3],
        }
    }

    /// The sines and cosines at φ + δ from those at φ, for the small changes
    /// `d` = δ of an RK4 stage: the angle-sum identities with sin δ and
    /// cos δ − 1 from their Taylor series, truncated where the first omitted
    /// term is below 1e-17 of the result (δ⁶/7! relative for sin δ, δ⁶/6!
    /// absolute for cos δ at |δ| = 2⁻⁸), under the rounding of a direct
    /// evaluation. The mask is false in the lanes with a larger change (some
    /// |δ_k| > [`Trig::SHIFT_MAX`]: a joint faster than about 4 rad/s at
    /// h = 1 ms), whose values are then not to be used.
    #[inline(always)]
    pub fn shift(&self, d: &[T; 3]) -> (Self, T::Mask) {
        let m = T::splat(Trig::SHIFT_MAX);
        let ok = d[0].abs().le(m) & d[1].abs().le(m) & d[2].abs().le(m);
        let mut out = *self;
        for (k, &x) in d.iter().enumerate() {
            let z = x * x;
            // sin δ = δ − δ³/3! + δ⁵/5!;  cos δ − 1 = −δ²/2! + δ⁴/4!.
            let sd = x + x * z * (T::splat(-1.0 / 6.0) + z * T::splat(1.0 / 120.0));
            let cm = z * (T::splat(-0.5) + z * T::splat(1.0 / 24.0));
            let (s, c) = (self.s[k], self.c[k]);
            out.s[k] = s + (s * cm + c * sd);
            out.c[k] = c + (c * cm - s * sd);
        }
        (out, ok)
    }

    /// The trig at joint angles `q`: shifted from this one by the change
    /// `d` of the absolute angles where [`Trig::shift`] accepts it,
    /// evaluated directly ([`Trig::of`]) in the other lanes.
    #[inline(always)]
    pub fn shifted_or_direct(&self, d: &[T; 3], q: &[T; 3]) -> Self {
        let (out, ok) = self.shift(d);
        T::rare(!ok.all(), out, |out| Self::select(ok, &out, &Self::of(q)))
    }

    /// Per lane: `a` where `m` is true, else `b`.
    #[inline(always)]
    pub fn select(m: T::Mask, a: &Self, b: &Self) -> Self {
        Trig {
            s: crate::lanes::each(|k| T::select(m, a.s[k], b.s[k])),
            c: crate::lanes::each(|k| T::select(m, a.c[k], b.c[k])),
        }
    }

    /// sin(φ_j − φ_k) by the angle-difference identity.
    #[inline(always)]
    pub fn sin_diff(&self, j: usize, k: usize) -> T {
        self.s[j] * self.c[k] - self.c[j] * self.s[k]
    }

    /// cos(φ_j − φ_k) by the angle-difference identity.
    #[inline(always)]
    pub fn cos_diff(&self, j: usize, k: usize) -> T {
        self.c[j] * self.c[k] + self.s[j] * self.s[k]
    }
}

impl Trig {
    /// The largest angle change [`Trig::shift`] accepts, rad (2⁻⁸).
    pub const SHIFT_MAX: f64 = 1.0 / 256.0;
}

/// Everything the dynamics need at one state, in absolute-angle
/// coordinates (per lane for a batch).
#[derive(Debug, Clone, Copy, Default)]
pub struct ArmEval<T = f64> {
    /// Inertia matrix in φ coordinates H(φ), rows, kg·m².
    pub h: [[T; 3]; 3],
    /// Velocity-product vector c_φ, N·m.
    pub c: [T; 3],
    /// Gravity vector G_φ, N·m.
    pub g: [T; 3],
    /// Tip position, m.
    pub tip: [T; 2],
    /// Tip Jacobian with respect to φ, rows (x, y), m/rad.
    pub jac_phi: [[T; 3]; 2],
    /// Absolute angular rates φ̇, rad/s.
    pub phid: [T; 3],
    /// Tip velocity, m/s.
    pub tip_vel: [T; 2],
    /// J̇θ̇ (tip acceleration at zero joint acceleration), m/s².
    pub jdot_qdot: [T; 2],
}

impl ArmEval {
    /// H(φ) as a matrix, kg·m².
    pub fn h_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| self.h[r][c])
    }

    /// J_φ as a matrix, m/rad.
    pub fn jac_phi_matrix(&self) -> Matrix2x3<f64> {
        Matrix2x3::from_fn(|r, c| self.jac_phi[r][c])
    }
}

/// The constant coefficients of the arm's M, C and G (see the module docs)
/// and its link lengths, per lane for a batch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmCoeffs<T = f64> {
    /// Inertia coefficients a_jk (symmetric), kg·m².
    pub a: [[T; 3]; 3],
    /// Gravity coefficients g·b_k, N·m.
    pub gb: [T; 3],
    /// Link lengths l_k, m.
    pub l: [T; 3],
    /// 1/(2 l1 l2) for the law of cosines of the IK, 1/m².
    pub inv_2l1l2: T,
}

impl<T: Real> ArmCoeffs<T> {
    /// Lane i from the coefficients `f(i)` of one arm.
    #[inline]
    pub fn from_fn(f: impl Fn(usize) -> ArmCoeffs<f64>) -> Self {
        ArmCoeffs {
            a: std::array::from_fn(|r| std::array::from_fn(|c| T::from_fn(|i| f(i).a[r][c]))),
            gb: std::array::from_fn(|k| T::from_fn(|i| f(i).gb[k])),
            l: std::array::from_fn(|k| T::from_fn(|i| f(i).l[k])),
            inv_2l1l2: T::from_fn(|i| f(i).inv_2l1l2),
        }
    }

    /// The tip from the trig of the absolute angles (forward kinematics), m.
    #[inline(always)]
    pub fn tip(&self, tr: &Trig<T>) -> [T; 2] {
        let l = &self.l;
        [
            l[0] * tr.c[0] + l[1] * tr.c[1] + l[2] * tr.c[2],
            l[0] * tr.s[0] + l[1] * tr.s[1] + l[2] * tr.s[2],
        ]
    }

    /// Evaluates, at the pose whose absolute angles have the sines and
    /// cosines `tr` and at joint rates `qd`, the φ-coordinate inertia
    /// matrix, velocity and gravity terms, the tip, its Jacobian, velocity
    /// and J̇θ̇ — everything a plant stage needs.
    #[inline(always)]
    pub fn eval(&self, tr: &Trig<T>, qd: &[T; 3]) -> ArmEval<T> {
        let [s1, s2, s3] = tr.s;
        let [c1, c2, c3] = tr.c;
        let [l1, l2, l3] = self.l;
        let a = &self.a;
        let (a12, a13, a23) = (a[0][1], a[0][2], a[1][2]);
        // φ̇ = T θ̇.
        let p1 = qd[0];
        let p2 = p1 + qd[1];
        let p3 = p2 + qd[2];
        // cos and sin of φ_j − φ_k by the angle-difference identities.
        let (k12, k13, k23) = (tr.cos_diff(0, 1), tr.cos_diff(0, 2), tr.cos_diff(1, 2));
        let (n12, n13, n23) = (tr.sin_diff(0, 1), tr.sin_diff(0, 2), tr.sin_diff(1, 2));
        let (h12, h13, h23) = (a12 * k12, a13 * k13, a23 * k23);
        let h = [
            [a[0][0], h12, h13],
            [h12, a[1][1], h23],
            [h13, h23, a[2][2]],
        ];
        let (w1, w2, w3) = (p1 * p1, p2 * p2, p3 * p3);
        // c_φ,j = Σ_k a_jk sin(φ_j − φ_k) φ̇_k², with sin(φ_k − φ_j) = −sin(φ_j − φ_k).
        let (b12, b13, b23) = (a12 * n12, a13 * n13, a23 * n23);
        let c = [
            b12 * w2 + b13 * w3,
            b23 * w3 - b12 * w1,
            -(b13 * w1 + b23 * w2),
        ];
        let g = [self.gb[0] * c1, self.gb[1] * c2, self.gb[2] * c3];
        // Link vectors l_k (cos φ_k, sin φ_k): the tip, J_φ, the tip velocity and J̇θ̇.
        let (x1, x2, x3) = (l1 * c1, l2 * c2, l3 * c3);
        let (y1, y2, y3) = (l1 * s1, l2 * s2, l3 * s3);
        ArmEval {
            h,
            c,
            g,
            tip: [x1 + x2 + x3, y1 + y2 + y3],
            jac_phi: [[-y1, -y2, -y3], [x1, x2, x3]],
            phid: [p1, p2, p3],
            tip_vel: [-(y1 * p1 + y2 * p2 + y3 * p3), x1 * p1 + x2 * p2 + x3 * p3],
            jdot_qdot: [
                -(x1 * w1 + x2 * w2 + x3 * w3),
                -(y1 * w1 + y2 * w2 + y3 * w3),
            ],
        }
    }
}

/// A closed-form IK solution, kept as the wrist point and the elbow angle's
/// cosine and sine: the joint angles, which take two atan2, from
/// [`IkSolution::angles`]; their differences from a measured pose, without
/// any atan2, from [`IkSolution::angle_errors`]; the rates from
/// [`IkSolution::rates`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IkSolution<T = f64> {
    /// The wrist point w = tip − l3 (cos φ3, sin φ3), m.
    wx: T,
    wy: T,
    /// cos θ2, sin θ2 (its sign the elbow branch's).
    c2: T,
    s2: T,
    /// The bucket's absolute angle φ3, rad.
    phi: T,
    l1: T,
    l2: T,
}

impl IkSolution {
    /// The joint angles, rad: θ2 = atan2(sin θ2, cos θ2), θ1 by one atan2 of
    /// the angle difference (the wrist direction less the elbow offset),
    /// θ3 = φ3 − θ1 − θ2.
    #[inline]
    pub fn angles(&self) -> Vector3<f64> {
        let (wk, wxk) = self.d2_cos_sin_th1();
        let th2 = sincos::atan2(self.s2, self.c2);
        let th1 = sincos::atan2(wxk, wk);
        Vector3::new(th1, th2, self.phi - th1 - th2)
    }

    /// The joint-angle errors θ_c − θ from the measured pose `q` (see
    /// [`IkSolution::angle_errors_lanes`]); `None` where that declines.
    #[inline(always)]
    pub fn angle_errors(&self, q: &Vector3<f64>, trig: &Trig) -> Option<Vector3<f64>> {
        let (e, ok) = self.angle_errors_lanes(&[q[0], q[1], q[2]], trig);
        ok.then(|| Vector3::from(e))
    }

    /// Joint rates that move the tip at velocity (vx, vy) m/s with the
    /// bucket angle held (see [`IkSolution::rates_lanes`]); `None` at the
    /// stretched or folded elbow.
    #[inline]
    pub fn rates(&self, vx: f64, vy: f64) -> Option<Vector3<f64>> {
        let (r, ok) = self.rates_lanes(vx, vy);
        ok.then(|| Vector3::from(r))
    }

    /// Joint rates that move the tip at (vx, vy) m/s while the bucket, at
    /// the angle of (sin, cos) `bucket_sc` with a link `l3` m long, turns at
    /// `phi_rate` rad/s: the wrist moves at the tip's velocity less the
    /// bucket's turn about it, v_w = v − φ̇ l3 (−sin φ, cos φ), and
    /// θ̇3 = φ̇ − θ̇1 − θ̇2 ([`IkSolution::rates`] itself when φ̇ = 0).
    #[inline(always)]
    pub fn rates_turning(
        &self,
        (vx, vy): (f64, f64),
        phi_rate: f64,
        l3: f64,
        (sp, cp): (f64, f64),
    ) -> Option<Vector3<f64>> {
        if phi_rate == 0.0 {
            return self.rates(vx, vy);
        }
        self.rates(vx + phi_rate * l3 * sp, vy - phi_rate * l3 * cp)
            .map(|r| Vector3::new(r[0], r[1], r[2] + phi_rate))
    }
}

impl<T: Real> IkSolution<T> {
    /// Lane `i` of the solution.
    #[inline]
    pub fn lane(&self, i: usize) -> IkSolution {
        IkSolution {
            wx: self.wx.lane(i),
            wy: self.wy.lane(i),
            c2: self.c2.lane(i),
            s2: self.s2.lane(i),
            phi: self.phi.lane(i),
            l1: self.l1.lane(i),
            l2: self.l2.lane(i),
        }
    }

    /// The joint angles of every lane, rad: [`IkSolution::angles`] lane by
    /// lane (its atan2 are scalar; for the rare lanes and the `external`
    /// controller's recorded command).
    pub fn lane_angles(&self) -> [T; 3] {
        let mut out = [T::splat(0.0); 3];
        for i in 0..T::WIDTH {
            let a = self.lane(i).angles();
            for k in 0..3 {
                out[k].set_lane(i, a[k]);
            }
        }
        out
    }

    /// The wrist point (x, y), m.
    #[inline(always)]
    pub fn wrist(&self) -> (T, T) {
        (self.wx, self.wy)
    }

    /// d² (cos θ1, sin θ1), d = |w|: θ1 is the wrist direction less the
    /// elbow offset k = (l1 + l2 cos θ2, l2 sin θ2), and |k| = |w|.
    #[inline(always)]
    fn d2_cos_sin_th1(&self) -> (T, T) {
        let k1 = self.l1 + self.l2 * self.c2;
        let k2 = self.l2 * self.s2;
        (self.wx * k1 + self.wy * k2, self.wy * k1 - self.wx * k2)
    }

    /// The joint-angle errors θ_c − θ of this solution from the measured
    /// pose `q`, whose absolute angles φ have sines and cosines `trig`, rad
    /// — what [`IkSolution::angles`] − `q` gives, without atan2: the
    /// absolute-angle differences φ_c,k − φ_k come from the angle-difference
    /// identities, as atan(sin/cos) by fdlibm's kernel ([`sincos::atan_kernel`]).
    ///
    /// The mask is false (use `angles() − q`) in the lanes where an
    /// absolute-angle difference exceeds atan(7/16) ≈ 23.6°, or where
    /// θ_c1 = θ1 + error or θ_c2 would leave (−π, π) (there `angles()`,
    /// atan2's principal values, lie 2π away).
    #[inline(always)]
    pub fn angle_errors_lanes(&self, q: &[T; 3], trig: &Trig<T>) -> ([T; 3], T::Mask) {
        let (wx, wy, c2, s2, l1, l2) = (self.wx, self.wy, self.c2, self.s2, self.l1, self.l2);
        // The wrist w against each measured link direction u_k = e^{iφ_k}:
        // w e^{−iφ_k} = (w·u_k, u_k × w) =: (b_k, a_k).
        let dir = |k: usize| {
            let (c, s) = (trig.c[k], trig.s[k]);
            (wx * c + wy * s, wy * c - wx * s)
        };
        let (b1, a1) = dir(0);
        let (b2, a2) = dir(1);
        // In complex numbers, with k = (l1 + l2 cos θ2, l2 sin θ2) the elbow
        // offset (|k| = |w| = d):
        //   d² e^{iφ1_c} = (k1 − i k2) w,   d² e^{iφ2_c} = (K + i L) w,
        // K = l1 cos θ2 + l2, L = l1 sin θ2; times e^{−iφ_k} these are
        // d² (cos, sin) of φ_c,k − φ_k. Sin θ2 enters last, so after its
        // square root the chain is one product and a sum.
        let (k1, big_k) = (l1 + l2 * c2, l1 * c2 + l2);
        let (m1, n1) = (k1 * b1 + s2 * (l2 * a1), k1 * a1 - s2 * (l2 * b1));
        let (m2, n2) = (big_k * b2 - s2 * (l1 * a2), big_k * a2 + s2 * (l1 * b2));
        let lim = T::splat(sincos::ATAN_KERNEL_MAX);
        let near = n1.abs().le(lim * m1) & n2.abs().le(lim * m2);
        let e1 = sincos::atan_kernel(n1 / m1);
        let e2 = sincos::atan_kernel(n2 / m2);
        let e3 = self.phi - (q[0] + q[1] + q[2]);
        let e = [e1, e2 - e1, e3 - e2];
        // θ_c ≡ θ + e (mod 2π); both in (−π, π) means equal.
        let principal = T::splat(std::f64::consts::PI - 1e-9);
        let inside = (q[0] + e[0]).abs().lt(principal) & (q[1] + e[1]).abs().lt(principal);
        (e, near & inside)
    }

    /// Joint rates that move the tip at velocity (vx, vy) m/s with the bucket
    /// angle held: the wrist moves with the tip, θ̇1,2 = J₂⁻¹ v (the two-link
    /// Jacobian inverted in closed form, det J₂ = l1 l2 sin θ2) and
    /// θ̇3 = −θ̇1 − θ̇2. The mask is false at the stretched or folded elbow
    /// (sin θ2 = 0: rates not finite).
    #[inline(always)]
    pub fn rates_lanes(&self, vx: T, vy: T) -> ([T; 3], T::Mask) {
        let (wx, wy, l1) = (self.wx, self.wy, self.l1);
        let det = l1 * self.l2 * self.s2;
        let d2 = wx * wx + wy * wy;
        // J₂⁻¹ = [l2 u2ᵀ; −wᵀ]/det with l2 u2 = w − l1 u1 the forearm and
        // u1 = (wk, wxk)/d²: one division for both rows.
        let (wk, wxk) = self.d2_cos_sin_th1();
        let inv = T::splat(1.0) / (d2 * det);
        let wv = wx * vx + wy * vy;
        let w1 = (wv * d2 - l1 * (wk * vx + wxk * vy)) * inv;
        let w2 = -(wv * d2) * inv;
        let ok = inv.is_finite() & w1.is_finite() & w2.is_finite();
        ([w1, w2, -w1 - w2], ok)
    }
}

impl<T: Real> ArmCoeffs<T> {
    /// cos θ2 that puts the wrist at (wx, wy) m (the law of cosines).
    #[inline(always)]
    pub fn elbow_cos(&self, wx: T, wy: T) -> T {
        let [l1, l2, _] = self.l;
        (wx * wx + wy * wy - l1 * l1 - l2 * l2) * self.inv_2l1l2
    }

    /// The IK for the wrist point (wx, wy) m with bucket angle `phi` rad on
    /// the elbow branch of sign `elbow` (−1: up, +1: down): cos θ2 by the
    /// law of cosines, sin θ2 = elbow·√(1 − cos²θ2). The mask is false in
    /// the lanes out of reach (|cos θ2| > 1, or NaN).
    #[inline(always)]
    pub fn ik_wrist(&self, wx: T, wy: T, phi: T, elbow: T) -> (IkSolution<T>, T::Mask) {
        let [l1, l2, _] = self.l;
        let c2 = self.elbow_cos(wx, wy);
        let reach = c2.abs().le(T::splat(1.0));
        let s2_mag = (T::splat(1.0) - c2 * c2).max(T::splat(0.0)).sqrt();
        let sol = IkSolution {
            wx,
            wy,
            c2,
            s2: elbow * s2_mag,
            phi,
            l1,
            l2,
        };
        (sol, reach)
    }
}

impl Elbow {
    /// The sign of sin θ2 on this branch: −1 up, +1 down.
    pub fn sign(self) -> f64 {
        match self {
            Elbow::Up => -1.0,
            Elbow::Down => 1.0,
        }
    }
}

/// The arm model: parameters plus the constant coefficients of M, C and G.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    params: ArmParams,
    /// The constant coefficients of M, C and G, and the link lengths.
    coef: ArmCoeffs,
}

impl Default for Arm {
    fn default() -> Self {
        Arm::try_new(ArmParams::default()).expect("Table 2 parameters are valid")
    }
}

/// φ = Tθ (absolute link angles from joint angles).
#[inline]
pub fn absolute(q: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(q[0], q[0] + q[1], q[0] + q[1] + q[2])
}

/// Tᵀ v: maps a generalised force in φ coordinates to joint coordinates.
#[inline]
fn t_transpose(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v[0] + v[1] + v[2], v[1] + v[2], v[2])
}

/// Tᵀ A T for a 3×3 matrix A (congruence with the lower-triangular ones matrix).
#[inline]
fn congruence(a: &Matrix3<f64>) -> Matrix3<f64> {
    // T has rows (1,0,0), (1,1,0), (1,1,1): A T sums columns from the right,
    // Tᵀ (A T) sums rows from the bottom.
    let mut at = *a;
    for r in 0..3 {
        at[(r, 1)] += a[(r, 2)];
        at[(r, 0)] += at[(r, 1)];
    }
    let mut out = at;
    for c in 0..3 {
        out[(1, c)] += at[(2, c)];
        out[(0, c)] += out[(1, c)];
    }
    out
}

impl Arm {
    /// Builds the arm, checking that every link mass is in (0, 1e9] kg, every
    /// joint mass in [0, 1e9] kg, every link length in [1e-6, 1e6] m and
    /// gravity in [0, 1e6] m/s²: bounds far outside any arm, that keep every
    /// coefficient of M, C and G (products such as m l²) finite.
    pub fn try_new(params: ArmParams) -> Result<Self> {
        for k in 0..3 {
            let m = params.link_mass[k];
            if !(m > 0.0 && m <= 1e9) {
                return Err(Error::invalid(
                    "arm.link_mass",
                    m,
                    "masses > 0 and at most 1e9 kg",
                ));
            }
            let l = params.link_length[k];
            if !((1e-6..=1e6).contains(&l)) {
                return Err(Error::invalid(
                    "arm.link_length",
                    l,
                    "lengths from 1e-6 to 1e6 m",
                ));
            }
            let j = params.joint_mass[k];
            if !((0.0..=1e9).contains(&j)) {
                return Err(Error::invalid(
                    "arm.joint_mass",
                    j,
                    "masses from 0 to 1e9 kg",
                ));
            }
        }
        if !((0.0..=1e6).contains(&params.gravity)) {
            return Err(Error::invalid(
                "arm.gravity",
                params.gravity,
                "a number from 0 to 1e6 m/s^2",
            ));
        }
        let [m1, m2, m3] = params.link_mass;
        let [l1, l2, l3] = params.link_length;
        let [_, mj2, mj3] = params.joint_mass;
        let (c1, c2, c3) = (0.5 * l1, 0.5 * l2, 0.5 * l3);
        // Mass carried beyond the far end of each link.
        let beyond1 = mj2 + m2 + mj3 + m3;
        let beyond2 = mj3 + m3;
        let beyond3 = 0.0;
        let inertia = |m: f64, l: f64| m * l * l / 12.0;
        let a11 = inertia(m1, l1) + m1 * c1 * c1 + beyond1 * l1 * l1;
        let a22 = inertia(m2, l2) + m2 * c2 * c2 + beyond2 * l2 * l2;
        let a33 = inertia(m3, l3) + m3 * c3 * c3 + beyond3 * l3 * l3;
        let b1 = m1 * c1 + beyond1 * l1;
        let b2 = m2 * c2 + beyond2 * l2;
        let b3 = m3 * c3 + beyond3 * l3;
        let a12 = l1 * b2;
        let a13 = l1 * b3;
        let a23 = l2 * b3;
        let g = params.gravity;
        Ok(Arm {
            params,
            coef: ArmCoeffs {
                a: [[a11, a12, a13], [a12, a22, a23], [a13, a23, a33]],
                gb: [b1 * g, b2 * g, b3 * g],
                l: [l1, l2, l3],
                inv_2l1l2: 1.0 / (2.0 * l1 * l2),
            },
        })
    }

    /// The parameters this arm was built from.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// The constant coefficients of its M, C and G, and its link lengths.
    #[inline]
    pub fn coeffs(&self) -> &ArmCoeffs {
        &self.coef
    }

    /// Link lengths, m.
    #[inline]
    pub fn lengths(&self) -> [f64; 3] {
        self.params.link_length
    }

    /// Positions of the base, elbow (joint 2), wrist (joint 3) and bucket tip, m.
    pub fn joint_positions(&self, q: &Vector3<f64>) -> [Vector2<f64>; 4] {
        let tr = Trig::new(q);
        let l = self.lengths();
        let mut pts = [Vector2::zeros(); 4];
        for k in 0..3 {
            pts[k + 1] = pts[k] + Vector2::new(l[k] * tr.c[k], l[k] * tr.s[k]);
        }
        pts
    }

    /// Forward kinematics of the bucket tip, m.
    #[inline]
    pub fn tip(&self, q: &Vector3<f64>) -> Vector2<f64> {
        self.tip_from(&Trig::new(q))
    }

    /// Forward kinematics of the bucket tip from the trig of the absolute angles, m.
    #[inline]
    pub fn tip_from(&self, tr: &Trig) -> Vector2<f64> {
        Vector2::from(self.coef.tip(tr))
    }

    /// Tip Jacobian ∂p/∂θ (2×3), m/rad.
    pub fn jacobian(&self, q: &Vector3<f64>) -> Matrix2x3<f64> {
        let mut e = ArmEval::default();
        self.eval(q, &Vector3::zeros(), &mut e);
        let jp = e.jac_phi_matrix();
        // J_θ = J_φ T: column k sums columns k..3 of J_φ.
        let mut j = jp;
        for r in 0..2 {
            j[(r, 1)] += jp[(r, 2)];
            j[(r, 0)] = jp[(r, 0)] + j[(r, 1)];
        }
        j
    }

    /// Task Jacobian ∂(x_tip, y_tip, φ3)/∂θ (3×3): the tip Jacobian plus the
    /// bucket absolute angle row (1, 1, 1).
    pub fn task_jacobian(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let j = self.jacobian(q);
        Matrix3::new(
            j[(0, 0)],
            j[(0, 1)],
            j[(0, 2)],
            j[(1, 0)],
            j[(1, 1)],
            j[(1, 2)],
            1.0,
            1.0,
            1.0,
        )
    }

    /// J̇(θ,θ̇)θ̇, the tip acceleration at zero joint acceleration, m/s².
    pub fn jdot_qdot(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector2<f64> {
        let mut e = ArmEval::default();
        self.eval(q, qd, &mut e);
        Vector2::from(e.jdot_qdot)
    }

    /// Closed-form inverse kinematics: joint angles that put the tip at
    /// (x, y) m with bucket absolute angle `phi` rad, on the chosen elbow branch.
    ///
    /// Fails with [`Error::PathUnreachable`] (t = NaN) when the wrist point is
    /// out of the two-link annulus.
    pub fn ik(&self, x: f64, y: f64, phi: f64, elbow: Elbow) -> Result<Vector3<f64>> {
        self.ik_solve(x, y, phi, phi.sin_cos(), elbow)
            .map(|s| s.angles())
            .ok_or(Error::PathUnreachable {
                t: f64::NAN,
                x,
                y,
                phi,
            })
    }

    /// The wrist point (m) that puts the tip at (x, y) m with the bucket at
    /// the angle whose (sin, cos) is given, and the cosine of the elbow angle
    /// θ2 that reaches it (law of cosines; outside [−1, 1]: out of reach).
    #[inline]
    pub fn wrist_and_elbow_cos(&self, x: f64, y: f64, (sp, cp): (f64, f64)) -> (f64, f64, f64) {
        let l3 = self.params.link_length[2];
        let wx = x - l3 * cp;
        let wy = y - l3 * sp;
        (wx, wy, self.elbow_cos(wx, wy))
    }

    /// cos θ2 that puts the wrist at (wx, wy) m (the law of cosines).
    #[inline(always)]
    fn elbow_cos(&self, wx: f64, wy: f64) -> f64 {
        self.coef.elbow_cos(wx, wy)
    }

    /// [`Arm::ik`] with (sin φ, cos φ) given, returning the solution as
    /// sines and cosines ([`IkSolution::angles`] for the angles, which cost
    /// two atan2); `None` when unreachable.
    #[inline(always)]
    pub fn ik_solve(
        &self,
        x: f64,
        y: f64,
        phi: f64,
        (sp, cp): (f64, f64),
        elbow: Elbow,
    ) -> Option<IkSolution> {
        let [_, _, l3] = self.lengths();
        self.ik_solve_wrist(x - l3 * cp, y - l3 * sp, phi, elbow)
    }

    /// [`Arm::ik_solve`] for the wrist point (wx, wy) m (the tip less
    /// l3 (cos φ, sin φ)); `None` when unreachable.
    #[inline(always)]
    pub fn ik_solve_wrist(&self, wx: f64, wy: f64, phi: f64, elbow: Elbow) -> Option<IkSolution> {
        let (sol, reach) = self.coef.ik_wrist(wx, wy, phi, elbow.sign());
        reach.then_some(sol)
    }

    /// Evaluates, at (θ, θ̇), the φ-coordinate inertia matrix, velocity and
    /// gravity terms, the tip, its Jacobian, velocity and J̇θ̇ — everything a
    /// plant stage needs, from one `sin_cos` per link.
    #[inline]
    pub fn eval(&self, q: &Vector3<f64>, qd: &Vector3<f64>, out: &mut ArmEval) {
        self.eval_trig(&Trig::new(q), qd, out);
    }

    /// [`Arm::eval`] from the sines and cosines `tr` of the absolute angles
    /// (e.g. shared with other work at the same pose, or [`Trig::shifted`]).
    #[inline]
    pub fn eval_trig(&self, tr: &Trig, qd: &Vector3<f64>, out: &mut ArmEval) {
        *out = self.coef.eval(tr, &[qd[0], qd[1], qd[2]]);
    }

    /// Inertia matrix M(θ) in joint coordinates, kg·m².
    pub fn mass_matrix(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let mut e = ArmEval::default();
        self.eval(q, &Vector3::zeros(), &mut e);
        congruence(&e.h_matrix())
    }

    /// Coriolis/centripetal matrix C(θ,θ̇) (Christoffel form: Ṁ − 2C is skew), N·m·s.
    pub fn coriolis_matrix(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Matrix3<f64> {
        let tr = Trig::new(q);
        let phid = absolute(qd);
        let mut cp = Matrix3::zeros();
        for j in 0..3 {
            for k in 0..3 {
                if j != k {
                    cp[(j, k)] = self.coef.a[j][k] * tr.sin_diff(j, k) * phid[k];
                }
            }
        }
        congruence(&cp)
    }

    /// The vector C(θ,θ̇)θ̇, N·m.
    pub fn coriolis(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
        let mut e = ArmEval::default();
        self.eval(q, qd, &mut e);
        t_transpose(&Vector3::from(e.c))
    }

    /// Gravity torques G(θ), N·m.
    pub fn gravity(&self, q: &Vector3<f64>) -> Vector3<f64> {
        let tr = Trig::new(q);
        t_transpose(&Vector3::new(
            self.coef.gb[0] * tr.c[0],
            self.coef.gb[1] * tr.c[1],
            self.coef.gb[2] * tr.c[2],
        ))
    }

    /// Kinetic energy ½ θ̇ᵀ M θ̇, J.
    pub fn kinetic_energy(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }

    /// Potential energy g Σ b_k sin φ_k (zero with every link horizontal), J.
    pub fn potential_energy(&self, q: &Vector3<f64>) -> f64 {
        let tr = Trig::new(q);
        let gb = &self.coef.gb;
        gb[0] * tr.s[0] + gb[1] * tr.s[1] + gb[2] * tr.s[2]
    }

    /// Joint accelerations of the free arm (no soil): M θ̈ = τ − Cθ̇ − G − Jᵀ f_tip.
    ///
    /// `f_tip` is the force the tip exerts on its environment, N. Returns
    /// `None` if M is not positive definite (it always is for valid parameters).
    pub fn forward_dynamics(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
        tau: &Vector3<f64>,
        f_tip: &Vector2<f64>,
    ) -> Option<Vector3<f64>> {
        let mut e = ArmEval::default();
        self.eval(q, qd, &mut e);
        accel_phi(&e, tau, &Vector2::zeros(), f_tip).map(|pdd| joint_from_absolute(&pdd))
    }
}

/// θ = T⁻¹φ componentwise differences (for rates and accelerations).
#[inline]
pub fn joint_from_absolute(p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(p[0], p[1] - p[0], p[2] - p[1])
}

/// Absolute-angle accelerations φ̈ of the arm carrying a diagonal added tip
/// mass `m_add` (kg per axis) and pushing with force `f_resist` (N, on the
/// environment):
///
/// `(H + J_φᵀ M_s J_φ) φ̈ = T⁻ᵀτ − c_φ − G_φ − J_φᵀ (M_s J̇θ̇ + f_resist)`.
///
/// This is Eq. 7 with F_c = M_s ρ̈ + f_resist (Eq. 4) moved to the left, in
/// φ coordinates (the generalised force of joint torques is T⁻ᵀτ, i.e.
/// Q_φ,j = τ_j − τ_{j+1}). `None` if the matrix is not positive definite.
#[inline]
pub fn accel_phi(
    e: &ArmEval,
    tau: &Vector3<f64>,
    m_add: &Vector2<f64>,
    f_resist: &Vector2<f64>,
) -> Option<Vector3<f64>> {
    let (a, ok) = Accel::factor(e, &[m_add[0], m_add[1]], &[f_resist[0], f_resist[1]]);
    ok.then(|| Vector3::from(a.phi_accel(&[tau[0], tau[1], tau[2]])))
}

/// Eq. 7 at one state, factored: gives φ̈ for any torque with one
/// triangular solve (see [`accel_phi`] for the equation).
#[derive(Debug, Clone, Copy, Default)]
pub struct Accel<T = f64> {
    /// LDLᵀ of H + J_φᵀ M_s J_φ, kg·m².
    factor: Spd3<T>,
    /// −c_φ − G_φ − J_φᵀ (M_s J̇θ̇ + f_resist), N·m.
    base: [T; 3],
}

impl<T: Real> Accel<T> {
    /// Factors Eq. 7 at the state of `e` with carried mass `m_add` (kg per
    /// axis) and resisting force `f_resist` (N); the mask is false in the
    /// lanes where the matrix is not positive definite (their values are
    /// not to be used).
    #[inline(always)]
    pub fn factor(e: &ArmEval<T>, m_add: &[T; 2], f_resist: &[T; 2]) -> (Self, T::Mask) {
        let f = [
            m_add[0] * e.jdot_qdot[0] + f_resist[0],
            m_add[1] * e.jdot_qdot[1] + f_resist[1],
        ];
        let j = &e.jac_phi;
        let base = crate::lanes::each(|i| -(e.c[i] + e.g[i]) - (j[0][i] * f[0] + j[1][i] * f[1]));
        let h = &e.h;
        let (mx, my) = (m_add[0], m_add[1]);
        // H + J_φᵀ diag(m) J_φ, lower triangle, entry by entry.
        let (xj0, xj1, xj2) = (mx * j[0][0], mx * j[0][1], mx * j[0][2]);
        let (yj0, yj1, yj2) = (my * j[1][0], my * j[1][1], my * j[1][2]);
        let added = |xr: T, yr: T, c: usize| xr * j[0][c] + yr * j[1][c];
        let lower = [
            h[0][0] + added(xj0, yj0, 0),
            h[1][0] + added(xj1, yj1, 0),
            h[2][0] + added(xj2, yj2, 0),
            h[1][1] + added(xj1, yj1, 1),
            h[2][1] + added(xj2, yj2, 1),
            h[2][2] + added(xj2, yj2, 2),
        ];
        let (factor, ok) = Spd3::factor_lower(lower);
        (Accel { factor, base }, ok)
    }

    /// φ̈ under joint torques `tau` (N·m), rad/s².
    #[inline(always)]
    pub fn phi_accel(&self, tau: &[T; 3]) -> [T; 3] {
        let t = phi_torque(tau);
        self.factor
            .solve(&crate::lanes::each(|i| t[i] + self.base[i]))
    }

    /// The same with the inverse of the inertia matrix formed explicitly:
    /// each φ̈ is then one product with a short dependency chain (for a
    /// state whose acceleration is wanted under more than one torque).
    #[inline(always)]
    pub fn inverted(&self) -> AccelInv<T> {
        AccelInv {
            inv: self.factor.inverse(),
            base: self.base,
        }
    }
}

/// The joint torques τ as generalised forces of the absolute angles φ
/// (τ = Tᵀ q_φ, T lower-triangular ones), N·m.
#[inline(always)]
fn phi_torque<T: Real>(tau: &[T; 3]) -> [T; 3] {
    [tau[0] - tau[1], tau[1] - tau[2], tau[2]]
}

/// [`Accel`] with (H + J_φᵀ M_s J_φ)⁻¹ formed from its LDLᵀ factors.
#[derive(Debug, Clone, Copy, Default)]
pub struct AccelInv<T = f64> {
    /// The inverse (symmetric), rows.
    inv: [[T; 3]; 3],
    /// The torque-independent right-hand side, N·m.
    base: [T; 3],
}

impl<T: Real> AccelInv<T> {
    /// φ̈ under joint torques `tau` (N·m), rad/s².
    #[inline(always)]
    pub fn phi_accel(&self, tau: &[T; 3]) -> [T; 3] {
        let t = phi_torque(tau);
        let v: [T; 3] = crate::lanes::each(|i| t[i] + self.base[i]);
        let a = &self.inv;
        crate::lanes::each(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
    }
}

/// The LDLᵀ factorisation of a symmetric positive-definite 3×3 matrix, on
/// the stack (three divisions, no square root).
#[derive(Debug, Clone, Copy, Default)]
pub struct Spd3<T = f64> {
    /// 1/d_1, 1/d_2, 1/d_3 (the inverse pivots).
    inv_d: [T; 3],
    /// l_21, l_31, l_32 (the unit lower factor).
    l: [T; 3],
}

impl Spd3 {
    /// Factors `a` (its lower triangle is read); `None` if it is not positive definite.
    #[inline]
    pub fn factor(a: &Matrix3<f64>) -> Option<Self> {
        let (f, ok) = Self::factor_lower([
            a[(0, 0)],
            a[(1, 0)],
            a[(2, 0)],
            a[(1, 1)],
            a[(2, 1)],
            a[(2, 2)],
        ]);
        ok.then_some(f)
    }
}

impl<T: Real> Spd3<T> {
    /// Factors the matrix whose lower triangle is (a11, a21, a31, a22, a32,
    /// a33); the mask is false in the lanes where it is not positive
    /// definite (a pivot not > 0; their values are not to be used).
    #[inline(always)]
    pub fn factor_lower([a11, a21, a31, a22, a32, a33]: [T; 6]) -> (Self, T::Mask) {
        let zero = T::splat(0.0);
        let i1 = T::splat(1.0) / a11;
        let l21 = a21 * i1;
        let l31 = a31 * i1;
        let d2 = a22 - l21 * a21;
        let i2 = T::splat(1.0) / d2;
        let e32 = a32 - l31 * a21;
        let l32 = e32 * i2;
        let d3 = a33 - l31 * a31 - l32 * e32;
        let ok = a11.gt(zero) & d2.gt(zero) & d3.gt(zero);
        (
            Spd3 {
                inv_d: [i1, i2, T::splat(1.0) / d3],
                l: [l21, l31, l32],
            },
            ok,
        )
    }

    /// A⁻¹ = L⁻ᵀ D⁻¹ L⁻¹ (rows), with L⁻¹ of the unit lower-triangular L in closed form.
    #[inline(always)]
    pub fn inverse(&self) -> [[T; 3]; 3] {
        let [i1, i2, i3] = self.inv_d;
        let [l21, l31, l32] = self.l;
        // L⁻¹ = [1 0 0; m21 1 0; m31 m32 1].
        let (m21, m31, m32) = (-l21, l21 * l32 - l31, -l32);
        // (A⁻¹)_jk = Σ_i (L⁻¹)_ij (L⁻¹)_ik / d_i.
        let (a31, a32) = (m31 * i3, m32 * i3);
        let a21 = m21 * i2 + m32 * a31;
        let a11 = i1 + m21 * m21 * i2 + m31 * a31;
        let a22 = i2 + m32 * a32;
        [[a11, a21, a31], [a21, a22, a32], [a31, a32, i3]]
    }

    /// Solves A x = b.
    #[inline(always)]
    pub fn solve(&self, b: &[T; 3]) -> [T; 3] {
        let [i1, i2, i3] = self.inv_d;
        let [l21, l31, l32] = self.l;
        // L y = b, then D z = y, then Lᵀ x = z.
        let y1 = b[0];
        let y2 = b[1] - l21 * y1;
        let y3 = b[2] - l31 * y1 - l32 * y2;
        let x3 = y3 * i3;
        let x2 = y2 * i2 - l32 * x3;
        let x1 = y1 * i1 - l21 * x2 - l31 * x3;
        [x1, x2, x3]
    }
}

/// Solves A x = b for a symmetric positive-definite 3×3 A by an LDLᵀ
/// factorisation on the stack; `None` if A is not positive definite.
#[inline]
pub fn solve_spd3(a: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    Spd3::factor(a).map(|f| Vector3::from(f.solve(&[b[0], b[1], b[2]])))
}

/// Effective tip mass along x and y, 1/(J M⁻¹ Jᵀ)_ii, of an arm whose joint
/// inertia is `m` (kg·m²) and tip Jacobian `j`, kg. Infinite where the axis is
/// not moved at all.
pub fn effective_tip_mass(m: &Matrix3<f64>, j: &Matrix2x3<f64>) -> Vector2<f64> {
    let mut out = Vector2::repeat(f64::INFINITY);
    for i in 0..2 {
        let ji: Vector3<f64> = j.row(i).transpose();
        if let Some(x) = solve_spd3(m, &ji) {
            let inv = ji.dot(&x);
            if inv > 0.0 {
                out[i] = 1.0 / inv;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_check_values_at_zero() {
        // docs/conventions.md: M and G at q = 0 for the Table 2 arm.
        let arm = Arm::default();
        let m = arm.mass_matrix(&Vector3::zeros());
        let expect = [
            [10.29, 3.823333, 0.106667],
            [3.823333, 1.773333, 0.056667],
            [0.106667, 0.056667, 0.006667],
        ];
        for r in 0..3 {
            for c in 0..3 {
                assert!(
                    (m[(r, c)] - expect[r][c]).abs() < 1e-6,
                    "M[{r}{c}] = {}",
                    m[(r, c)]
                );
            }
        }
        let g = arm.gravity(&Vector3::zeros());
        for (gi, ei) in g.iter().zip([66.708, 20.1105, 0.4905]) {
            assert!((gi - ei).abs() < 1e-9);
        }
    }

    #[test]
    fn shifted_trig_agrees_with_the_angle_sum_and_direct_evaluation() {
        // Over the whole accepted |δ| ≤ 2⁻⁸: (1) against the angle-sum
        // identity with libm's sin δ, cos δ (the series truncation alone),
        // to 2.5e-16; (2) against sin_cos of the shifted joint angles, to the
        // rounding of the angles themselves (|φ| < 7: a few ulp of φ).
        let (mut trunc, mut direct): (f64, f64) = (0.0, 0.0);
        let mut i = 0u32;
        let mut phi = -7.0;
        while phi < 7.0 {
            // Magnitudes from 2⁻¹⁶ to 2⁻⁸, log-uniform.
            let scale = (-8.0 * (f64::from(i) * 0.754_878).fract()).exp2();
            let d = scale * Trig::SHIFT_MAX * ((f64::from(i) * 0.618_034).fract() * 2.0 - 1.0);
            let q = Vector3::new(phi, 0.3, -1.1);
            let base = Trig::new(&q);
            let dv = Vector3::new(d, -d, 0.5 * d);
            let got = base.shifted(&dv).unwrap();
            let want = Trig::new(&(q + Vector3::new(dv[0], dv[1] - dv[0], dv[2] - dv[1])));
            for k in 0..3 {
                let (sd, cd) = dv[k].sin_cos();
                let (s, c) = (base.s[k], base.c[k]);
                trunc = trunc
                    .max((got.s[k] - (s * cd + c * sd)).abs())
                    .max((got.c[k] - (c * cd - s * sd)).abs());
                direct = direct
                    .max((got.s[k] - want.s[k]).abs())
                    .max((got.c[k] - want.c[k]).abs());
            }
            phi += 0.001_7;
            i += 1;
        }
        assert!(trunc < 2.5e-16, "truncation {trunc:e}");
        assert!(direct < 4.0 * 8.9e-16, "direct {direct:e}");
        assert!(
            Trig::default()
                .shifted(&Vector3::new(0.0, 0.01, 0.0))
                .is_none()
        );
    }

    #[test]
    fn cholesky_solves() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let x = solve_spd3(&a, &b).unwrap();
        assert!((a * x - b).norm() < 1e-14);
        assert!(
            solve_spd3(
                &Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
                &b
            )
            .is_none()
        );
    }

    #[test]
    fn ldlt_inverse_inverts() {
        // A⁻¹ A = I for the arm's own matrices (κ up to ~1e4 at folded
        // poses) and a generic SPD matrix.
        let arm = Arm::default();
        let mut mats = vec![Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0)];
        for k in 0..50 {
            let t = f64::from(k);
            let q = Vector3::new(
                (0.37 * t).sin() * 3.0,
                (0.71 * t).cos() * 3.0,
                (0.13 * t).sin() * 3.0,
            );
            mats.push(arm.mass_matrix(&q));
        }
        for a in mats {
            let inv = Matrix3::from_fn(|r, c| Spd3::factor(&a).unwrap().inverse()[r][c]);
            let err = (inv * a - Matrix3::identity()).amax();
            let kappa = a.norm() * inv.norm();
            assert!(err < 4.0 * f64::EPSILON * kappa, "err {err:e}, κ {kappa:e}");
            assert_eq!(inv, inv.transpose());
        }
    }
}

crate::snapshot::persist!(IkSolution {
    wx,
    wy,
    c2,
    s2,
    phi,
    l1,
    l2
});

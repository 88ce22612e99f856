/*
 * excav_ref.c -- independent, hand-optimised C port of
 * benches/python/reference_loop.py (itself written from docs/conventions.md),
 * scenario `paper-moving`, controllers `pd` and `compliance`.
 *
 * A speed yardstick for the Rust simulator only: it is not part of the
 * library, shares no code with it, and implements just what the Python
 * reference does for these two cases (3-link Lagrangian arm, ratchet soil with
 * carried mass, RK4 with the soil force in every stage, moving set point,
 * PD / Seraji compliance by position accommodation, the SPEC metrics).
 *
 *   ./excav_ref pd|compliance [--csv FILE] [--precise] [--bench N]
 *
 * Without --csv there is no per-step I/O.  --bench N repeats the whole 70 s
 * run N times after one warm-up run and prints the median ns per control step.
 *
 * Build: gcc -O3 -o excav_ref excav_ref.c -lm      (C99, glibc for sincos)
 */
#define _GNU_SOURCE 1
#include "excav_common.h" /* parameters, metrics, timers: shared with excav_lanes.c */

#if !defined(__GLIBC__) && !defined(HAVE_SINCOS)
/* sincos is a GNU extension; elsewhere fall back to sin and cos */
static inline void sincos(double x, double *s, double *c) { *s = sin(x); *c = cos(x); }
#endif

#if defined(__GNUC__)
#define INLINE static inline __attribute__((always_inline))
#define NOINLINE __attribute__((noinline))
#else
#define INLINE static inline
#define NOINLINE
#endif

/* 3x3 solver: 0 = LDL^T (serial divisions), 1 = LDL^T with the three pivots'
 * reciprocals from independent leading minors (divisions in parallel),
 * 2 = adjugate inverse (one division). */
#ifndef SOLVER
#define SOLVER 1
#endif
/* IK: theta1 with one atan2 of the rotated wrist vector when unambiguous */
#ifndef IK_ONE_ATAN2
#define IK_ONE_ATAN2 1
#endif

/* ------------------------------------------------------------------------ */
/* Arm kinematics and dynamics                                               */
/* ------------------------------------------------------------------------ */

/* cos / sin of the three absolute angles of one configuration */
INLINE void trig_of(double q0, double q1, double q2, Trig *t)
{
    double p1 = q0 + q1, p2 = p1 + q2;
    sincos(q0, &t->s0, &t->c0);
    sincos(p1, &t->s1, &t->c1);
    sincos(p2, &t->s2, &t->c2);
}

INLINE void tip_of(const Params *p, const Trig *t, double *x, double *y)
{
    *x = p->L1 * t->c0 + p->L2 * t->c1 + p->L3 * t->c2;
    *y = p->L1 * t->s0 + p->L2 * t->s1 + p->L3 * t->s2;
}

/* Everything of one dynamics evaluation that does not depend on tau:
 * LDL^T factors of the (augmented) mass matrix, the bias part of the rhs,
 * and what is needed to form the measured force F_c = Ms (J qdd + J'qd) + Fbk. */
typedef struct {
#if SOLVER == 2
    double i00, i01, i02, i11, i12, i22; /* A^{-1}, A = M (+ J^T Ms J) */
#else
    double l10, l20, l21, id0, id1, id2; /* LDL^T of A = M (+ J^T Ms J) */
#endif
    double r0, r1, r2;                   /* C q' + G + J^T (Ms J'q' + Fbk) */
    double Jx0, Jx1, Jx2, Jy0, Jy1, Jy2; /* tip Jacobian */
    double ax, ay;                       /* J' q' */
    double fbx, fby;                     /* B+K part of F_c */
    double tx, ty;                       /* tip */
} Dyn;

#if SOLVER == 2
/* inverse of the symmetric positive definite 3x3 by its adjugate */
INLINE void ldl3(double M00, double M01, double M02, double M11, double M12, double M22,
                 Dyn *d)
{
    const double C00 = M11 * M22 - M12 * M12;
    const double C01 = M02 * M12 - M01 * M22;
    const double C02 = M01 * M12 - M02 * M11;
    const double C11 = M00 * M22 - M02 * M02;
    const double C12 = M01 * M02 - M00 * M12;
    const double C22 = M00 * M11 - M01 * M01;
    const double idet = 1.0 / (M00 * C00 + M01 * C01 + M02 * C02);
    d->i00 = C00 * idet; d->i01 = C01 * idet; d->i02 = C02 * idet;
    d->i11 = C11 * idet; d->i12 = C12 * idet; d->i22 = C22 * idet;
}

INLINE void ldl3_solve(const Dyn *d, double b0, double b1, double b2,
                       double *a0, double *a1, double *a2)
{
    *a0 = d->i00 * b0 + d->i01 * b1 + d->i02 * b2;
    *a1 = d->i01 * b0 + d->i11 * b1 + d->i12 * b2;
    *a2 = d->i02 * b0 + d->i12 * b1 + d->i22 * b2;
}
#else
/* LDL^T of the symmetric positive definite 3x3 (upper triangle given) */
INLINE void ldl3(double M00, double M01, double M02, double M11, double M12, double M22,
                 Dyn *d)
{
#if SOLVER == 0
    const double id0 = 1.0 / M00;
    const double l10 = M01 * id0, l20 = M02 * id0;
    const double d1 = M11 - l10 * M01;
    const double id1 = 1.0 / d1;
    const double l21 = (M12 - l20 * M01) * id1;
    const double d2 = M22 - l20 * M02 - l21 * l21 * d1;
    d->id0 = id0; d->id1 = id1; d->id2 = 1.0 / d2;
    d->l10 = l10; d->l20 = l20; d->l21 = l21;
#else
    /* pivots from the leading minors: d0 = D1, d1 = D2 / D1, d2 = D3 / D2 */
    const double D2 = M00 * M11 - M01 * M01;
    const double C00 = M11 * M22 - M12 * M12;
    const double C01 = M02 * M12 - M01 * M22;
    const double C02 = M01 * M12 - M02 * M11;
    const double D3 = M00 * C00 + M01 * C01 + M02 * C02;
    const double r1 = 1.0 / M00, r2 = 1.0 / D2, r3 = 1.0 / D3; /* independent */
    const double l10 = M01 * r1, l20 = M02 * r1;
    const double id1 = M00 * r2;
    const double l21 = (M00 * M12 - M01 * M02) * r2;
    d->id0 = r1; d->id1 = id1; d->id2 = D2 * r3;
    d->l10 = l10; d->l20 = l20; d->l21 = l21;
#endif
}

/* x = A^{-1} b with A = L D L^T */
INLINE void ldl3_solve(const Dyn *d, double b0, double b1, double b2,
                       double *a0, double *a1, double *a2)
{
    const double y0 = b0;
    const double y1 = b1 - d->l10 * y0;
    const double y2 = b2 - d->l20 * y0 - d->l21 * y1;
    const double x2 = y2 * d->id2;
    const double x1 = y1 * d->id1 - d->l21 * x2;
    const double x0 = y0 * d->id0 - d->l10 * x1 - d->l20 * x2;
    *a0 = x0; *a1 = x1; *a2 = x2;
}
#endif

/* M = L^T (W o cos(phi_j - phi_i) + diag I) L, upper triangle */
INLINE void mass_matrix(const Params *p, const Trig *t, double M[6])
{
    const double c10 = t->c1 * t->c0 + t->s1 * t->s0;
    const double c20 = t->c2 * t->c0 + t->s2 * t->s0;
    const double c21 = t->c2 * t->c1 + t->s2 * t->s1;
    const double A01 = p->W01 * c10, A02 = p->W02 * c20, A12 = p->W12 * c21;
    const double A00 = p->W00 + p->I0, A11 = p->W11 + p->I1, A22 = p->W22 + p->I2;
    M[5] = A22;                        /* M22 */
    M[4] = A12 + A22;                  /* M12 */
    M[3] = A11 + 2.0 * A12 + A22;      /* M11 */
    M[2] = A02 + A12 + A22;            /* M02 */
    M[1] = A01 + A02 + M[3];           /* M01 */
    M[0] = A00 + 2.0 * (A01 + A02) + M[3]; /* M00 */
}

/* mass matrix (upper triangle) and C q' + G and the tip kinematics */
INLINE void dyn_eval(const Params *p, const Trig *t, double v0, double v1, double v2,
                            double env_x, double env_y, int in_soil, Dyn *d)
{
    const double c0 = t->c0, s0 = t->s0, c1 = t->c1, s1 = t->s1, c2 = t->c2, s2 = t->s2;
    /* angle differences: cos/sin(phi_j - phi_i) */
    const double s10 = s1 * c0 - c1 * s0;
    const double s20 = s2 * c0 - c2 * s0;
    const double s21 = s2 * c1 - c2 * s1;
    /* absolute angular rates */
    const double w0 = v0, w1 = v0 + v1, w2 = w1 + v2;
    const double ww0 = w0 * w0, ww1 = w1 * w1, ww2 = w2 * w2;

    /* M = L^T (W o cos(dphi) + diag I) L */
    double Mm[6];
    double M00, M01, M02, M11, M12, M22;
    mass_matrix(p, t, Mm);
    M00 = Mm[0]; M01 = Mm[1]; M02 = Mm[2]; M11 = Mm[3]; M12 = Mm[4]; M22 = Mm[5];

    /* C q' = -L^T (W o sin(dphi)) phi'^2 */
    const double S01 = p->W01 * s10, S02 = p->W02 * s20, S12 = p->W12 * s21;
    const double u0 = -(S01 * ww1 + S02 * ww2);
    const double u1 = S01 * ww0 - S12 * ww2;
    const double u2 = S02 * ww0 + S12 * ww1;
    const double C2 = u2, C1 = u1 + C2, C0 = u0 + C1;

    /* G = g L^T (w o cos(phi)) */
    const double g2 = p->w2 * c2, g1 = p->w1 * c1 + g2, g0 = p->w0 * c0 + g1;

    /* tip, J, J'q' */
    const double lx0 = p->L1 * c0, lx1 = p->L2 * c1, lx2 = p->L3 * c2;
    const double ly0 = p->L1 * s0, ly1 = p->L2 * s1, ly2 = p->L3 * s2;
    const double tx = lx0 + lx1 + lx2, ty = ly0 + ly1 + ly2;
    const double Jx2 = -ly2, Jx1 = -(ly1 + ly2), Jx0 = -ty;
    const double Jy2 = lx2, Jy1 = lx1 + lx2, Jy0 = tx;
    const double ax = -(lx0 * ww0 + lx1 * ww1 + lx2 * ww2);
    const double ay = -(ly0 * ww0 + ly1 * ww1 + ly2 * ww2);

    double r0 = C0 + p->g * g0, r1 = C1 + p->g * g1, r2 = C2 + p->g * g2;
    double fbx = 0.0, fby = 0.0;

    if (in_soil) {
        const double mx = p->mx, my = p->my;
        double Xx, Xy;
        if (!(p->exit_stage && !(ty < p->ground_y))) {
            /* B+K part with the passivity ratchet (stage velocity) */
            const double rdx = Jx0 * v0 + Jx1 * v1 + Jx2 * v2;
            const double rdy = Jy0 * v0 + Jy1 * v1 + Jy2 * v2;
            fbx = p->Bx * rdx + p->Kx * (tx - env_x);
            fby = p->By * rdy + p->Ky * (ty - env_y);
            if (fbx * rdx < 0.0) fbx = 0.0;
            if (fby * rdy < 0.0) fby = 0.0;
            if (rdx > 0.0) fbx = 0.0;
        }
        /* added mass J^T Ms J */
        {
            const double mJx0 = mx * Jx0, mJx1 = mx * Jx1, mJx2 = mx * Jx2;
            const double mJy0 = my * Jy0, mJy1 = my * Jy1, mJy2 = my * Jy2;
            M00 += mJx0 * Jx0 + mJy0 * Jy0;
            M01 += mJx0 * Jx1 + mJy0 * Jy1;
            M02 += mJx0 * Jx2 + mJy0 * Jy2;
            M11 += mJx1 * Jx1 + mJy1 * Jy1;
            M12 += mJx1 * Jx2 + mJy1 * Jy2;
            M22 += mJx2 * Jx2 + mJy2 * Jy2;
        }
        Xx = mx * ax + fbx;
        Xy = my * ay + fby;
        r0 += Jx0 * Xx + Jy0 * Xy;
        r1 += Jx1 * Xx + Jy1 * Xy;
        r2 += Jx2 * Xx + Jy2 * Xy;
    }

    ldl3(M00, M01, M02, M11, M12, M22, d);
    d->r0 = r0; d->r1 = r1; d->r2 = r2;
    d->Jx0 = Jx0; d->Jx1 = Jx1; d->Jx2 = Jx2;
    d->Jy0 = Jy0; d->Jy1 = Jy1; d->Jy2 = Jy2;
    d->ax = ax; d->ay = ay; d->fbx = fbx; d->fby = fby;
    d->tx = tx; d->ty = ty;
}

/* qdd = A^{-1} (tau - r) */
INLINE void dyn_solve(const Dyn *d, double t0, double t1, double t2,
                             double *a0, double *a1, double *a2)
{
    ldl3_solve(d, t0 - d->r0, t1 - d->r1, t2 - d->r2, a0, a1, a2);
}

/* Plastic impact at soil entry: the carried mass starts at rest,
 * generalised momentum is conserved: qd+ = (M + J^T Ms J)^{-1} M qd-. */
static void plastic_entry(const Params *p, const Trig *t, double *v0, double *v1, double *v2)
{
    double M[6], A[6], b0, b1, b2;
    const double ly0 = p->L1 * t->s0, ly1 = p->L2 * t->s1, ly2 = p->L3 * t->s2;
    const double lx0 = p->L1 * t->c0, lx1 = p->L2 * t->c1, lx2 = p->L3 * t->c2;
    const double Jx0 = -(ly0 + ly1 + ly2), Jx1 = -(ly1 + ly2), Jx2 = -ly2;
    const double Jy0 = lx0 + lx1 + lx2, Jy1 = lx1 + lx2, Jy2 = lx2;
    Dyn d;
    mass_matrix(p, t, M);
    A[0] = M[0] + (p->mx * Jx0 * Jx0 + p->my * Jy0 * Jy0);
    A[1] = M[1] + (p->mx * Jx0 * Jx1 + p->my * Jy0 * Jy1);
    A[2] = M[2] + (p->mx * Jx0 * Jx2 + p->my * Jy0 * Jy2);
    A[3] = M[3] + (p->mx * Jx1 * Jx1 + p->my * Jy1 * Jy1);
    A[4] = M[4] + (p->mx * Jx1 * Jx2 + p->my * Jy1 * Jy2);
    A[5] = M[5] + (p->mx * Jx2 * Jx2 + p->my * Jy2 * Jy2);
    ldl3(A[0], A[1], A[2], A[3], A[4], A[5], &d);
    b0 = M[0] * *v0 + M[1] * *v1 + M[2] * *v2;
    b1 = M[1] * *v0 + M[3] * *v1 + M[4] * *v2;
    b2 = M[2] * *v0 + M[4] * *v1 + M[5] * *v2;
    ldl3_solve(&d, b0, b1, b2, v0, v1, v2);
}

/* one RK4 stage: trig, dynamics, solve */
INLINE void stage(const Params *p, double q0, double q1, double q2,
                         double v0, double v1, double v2, double t0, double t1, double t2,
                         double env_x, double env_y, int in_soil,
                         double *a0, double *a1, double *a2)
{
    Trig tr;
    Dyn d;
    trig_of(q0, q1, q2, &tr);
    dyn_eval(p, &tr, v0, v1, v2, env_x, env_y, in_soil, &d);
    dyn_solve(&d, t0, t1, t2, a0, a1, a2);
}

/* ------------------------------------------------------------------------ */
/* Inverse kinematics                                                        */
/* ------------------------------------------------------------------------ */

/* Closed-form IK, tip at (x, y) with the bucket at phi3.  Returns 0 if the
 * point is unreachable.  Optionally cos/sin of phi1 = t1 and phi2 = t1 + t2
 * (the first two absolute angles) and sin(t2), for the IK rates. */
INLINE int ik(const Params *p, double x, double y, double *t1, double *t2, double *t3,
                     double *cp0, double *cp1, double *st2)
{
    const double L1 = p->L1, L2 = p->L2;
    const double wx = x - p->L3c, wy = y - p->L3s;
    const double r2 = wx * wx + wy * wy;
    const double c2 = (r2 - L1 * L1 - L2 * L2) / (2.0 * L1 * L2);
    double s2, a, b;
    if (!(c2 >= -1.0 && c2 <= 1.0))
        return 0;
    *t2 = acos(c2);
    s2 = sqrt((1.0 - c2) * (1.0 + c2)); /* sin(acos(c2)) */
    if (p->elbow_up) { *t2 = -*t2; s2 = -s2; }
    a = L1 + L2 * c2; /* l1 + l2 cos t2 */
    b = L2 * s2;      /* l2 sin t2 */
#if IK_ONE_ATAN2
    /* atan2(wy, wx) - atan2(b, a) = angle of (wx, wy) rotated by -atan2(b, a)
     * (|(a, b)| = |(wx, wy)|), up to 2 pi: the difference lies in (-pi, 2 pi)
     * for elbow up (b <= 0), (-2 pi, pi) for elbow down, so the principal
     * value is it whenever it is > 0 (up) or < 0 (down); else two atan2. */
    {
        const double g = atan2(wy * a - wx * b, wx * a + wy * b);
        if (p->elbow_up ? g > 0.0 : g < 0.0)
            *t1 = g;
        else
            *t1 = atan2(wy, wx) - atan2(b, a);
    }
#else
    *t1 = atan2(wy, wx) - atan2(b, a);
#endif
    *t3 = p->phi3 - *t1 - *t2;
    if (cp0) {
        /* e(t1) = rotation of (wx, wy) by -atan2(b, a); |(a, b)| = |(wx, wy)| */
        const double ir2 = 1.0 / r2;
        const double c0 = (wx * a + wy * b) * ir2;
        cp0[0] = c0;
        /* wrist = l1 e(phi1) + l2 e(phi2) */
        cp1[0] = (wx - L1 * c0) / L2;
        *st2 = s2;
    }
    return 1;
}

/* ------------------------------------------------------------------------ */
/* Closed loop                                                               */
/* ------------------------------------------------------------------------ */


#define NCOL 11

NOINLINE static void run(const Params *p, Metrics *out, double *rows /* NULL or (n+1) x NCOL */)
{
    const double dt = p->dt, h = p->h, hh = 0.5 * p->h, h6 = p->h / 6.0;
    const int n_steps = p->n_steps, n_path = p->n_path, substeps = p->substeps;
    const double dxp = p->x1 - p->x0;
    double q0, q1, q2, v0 = 0.0, v1 = 0.0, v2 = 0.0;
    double tp0 = 0.0, tp1 = 0.0, tp2 = 0.0; /* tau_{k-1}, tau_{-1} = 0 */
    double env_x, env_y, rho_x, rho_y;
    double fhx = 0.0, fhy = 0.0;             /* filtered force */
    double e_max = 0.0, e_sq = 0.0, fmx = 0.0, fmy = 0.0, xfm = 0.0, yfm = 0.0, work = 0.0;
    double x_des_last;
    int n_e = 0, failures = 0, in_soil, k;
    Trig tr;

    memset(out, 0, sizeof *out);
    /* start at rest on the path */
    {
        double t3;
        if (!ik(p, p->x0, p->y_path, &q0, &q1, &t3, NULL, NULL, NULL)) {
            out->status = 2; return;
        }
        q2 = t3;
    }
    trig_of(q0, q1, q2, &tr);
    tip_of(p, &tr, &rho_x, &rho_y);
    in_soil = rho_y < p->ground_y;
    env_x = rho_x; env_y = rho_y;
    x_des_last = p->x0;

    for (k = 0; k <= n_steps; k++) {
        const double t = k * dt;
        double F_x, F_y, xf = 0.0, yf = 0.0;
        double x_d, y_d, xd_d;
        double qc0, qc1, qc2, tau0, tau1, tau2;
        Dyn d1; /* dynamics at (q_k, qd_k): measurement and RK4 stage 1 */

        /* measured force at x_k, acceleration under tau_{k-1} */
        dyn_eval(p, &tr, v0, v1, v2, env_x, env_y, in_soil, &d1);
        if (in_soil) {
            double a0, a1, a2;
            dyn_solve(&d1, tp0, tp1, tp2, &a0, &a1, &a2);
            F_x = p->mx * ((d1.Jx0 * a0 + d1.Jx1 * a1 + d1.Jx2 * a2) + d1.ax) + d1.fbx;
            F_y = p->my * ((d1.Jy0 * a0 + d1.Jy1 * a1 + d1.Jy2 * a2) + d1.ay) + d1.fby;
        } else {
            F_x = 0.0; F_y = 0.0;
        }
        rho_x = d1.tx; rho_y = d1.ty;

        /* desired path (minimum jerk in x, then hold) */
        {
            double s = t / p->T, pos, vel;
            s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
            pos = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
            vel = (0.0 < t && t < p->T) ? s * s * (30.0 + s * (-60.0 + 30.0 * s)) / p->T : 0.0;
            x_d = p->x0 + dxp * pos;
            y_d = p->y_path;
            xd_d = dxp * vel;
        }
        /* joint references: IK and IK rates (task Jacobian solve, phi3' = 0, y' = 0) */
        {
            double qd_0, qd_1, qd_2, cp0[2], cp1[2], st2, w0, w1, kk;
            if (!ik(p, x_d, y_d, &qd_0, &qd_1, &qd_2, cp0, cp1, &st2)) {
                out->status = 2; out->bad_step = k; return;
            }
            /* [-l1 s0, -l2 s1; l1 c0, l2 c1] (w0, w1) = (xd, 0), w2 = 0 */
            kk = xd_d / st2;
            w0 = cp1[0] * kk / p->L1;
            w1 = -cp0[0] * kk / p->L2;
            if (p->compliance) {
                /* force filter (exact discretisation), Eqs. 11-13 */
                double dfx, dfy, zx, zy, ex, ey, bx, by;
                fhx = p->fa * fhx + p->fb * F_x;
                fhy = p->fa * fhy + p->fb * F_y;
                dfx = (F_x - fhx) / p->tau_f;
                dfy = (F_y - fhy) / p->tau_f;
                zx = fabs(p->b2x * fhx);
                zy = fabs(p->b2y * fhy);
                ex = exp(-zx);
                ey = exp(-zy);
                bx = p->b0x - p->b1x * (2.0 * ex / (1.0 + ex * ex));
                by = p->b0y - p->b1y * (2.0 * ey / (1.0 + ey * ey));
                xf = p->alx * dfx + bx * fhx;
                yf = p->aly * dfy + by * fhy;
                if (!ik(p, x_d - xf, y_d - yf, &qc0, &qc1, &qc2, NULL, NULL, NULL)) {
                    out->status = 2; out->bad_step = k; return;
                }
            } else {
                qc0 = qd_0; qc1 = qd_1; qc2 = qd_2;
            }
            /* PD (Eq. 8), velocity command = desired trajectory's rates */
            tau0 = p->kd0 * (w0 - v0) + p->kp0 * (qc0 - q0);
            tau1 = p->kd1 * ((w1 - w0) - v1) + p->kp1 * (qc1 - q1);
            tau2 = p->kd2 * ((0.0 - w1) - v2) + p->kp2 * (qc2 - q2);
        }

        /* metrics and record of step k */
        {
            const double err = rho_y - y_d;
            if (k <= n_path) {
                const double ae = fabs(err);
                if (ae > e_max) e_max = ae;
                e_sq += err * err;
                n_e++;
            }
            if (fabs(F_x) > fmx) fmx = fabs(F_x);
            if (fabs(F_y) > fmy) fmy = fabs(F_y);
            if (fabs(xf) > xfm) xfm = fabs(xf);
            if (fabs(yf) > yfm) yfm = fabs(yf);
            x_des_last = x_d;
            if (rows) {
                double *r = rows + (size_t)k * NCOL;
                r[0] = t; r[1] = q0; r[2] = q1; r[3] = q2; r[4] = v0; r[5] = v1; r[6] = v2;
                r[7] = rho_x; r[8] = rho_y; r[9] = F_x; r[10] = F_y;
            }
        }
        if (k == n_steps)
            break;

        /* plant over one control period, tau held */
        {
            int sub;
            for (sub = 0; sub < substeps; sub++) {
                double a10, a11, a12, a20, a21, a22, a30, a31, a32, a40, a41, a42;
                double Q0, Q1, Q2, V0, V1, V2, B0, B1, B2, nq0, nq1, nq2;
                if (sub > 0)
                    dyn_eval(p, &tr, v0, v1, v2, env_x, env_y, in_soil, &d1);
                dyn_solve(&d1, tau0, tau1, tau2, &a10, &a11, &a12);
                /* stage 2 */
                Q0 = q0 + hh * v0; Q1 = q1 + hh * v1; Q2 = q2 + hh * v2;
                V0 = v0 + hh * a10; V1 = v1 + hh * a11; V2 = v2 + hh * a12;
                stage(p, Q0, Q1, Q2, V0, V1, V2, tau0, tau1, tau2, env_x, env_y, in_soil,
                      &a20, &a21, &a22);
                B0 = V0; B1 = V1; B2 = V2;
                /* stage 3 */
                Q0 = q0 + hh * B0; Q1 = q1 + hh * B1; Q2 = q2 + hh * B2;
                V0 = v0 + hh * a20; V1 = v1 + hh * a21; V2 = v2 + hh * a22;
                stage(p, Q0, Q1, Q2, V0, V1, V2, tau0, tau1, tau2, env_x, env_y, in_soil,
                      &a30, &a31, &a32);
                /* k1 + 2 k2 + 2 k3 (q part) */
                B0 = v0 + 2.0 * B0 + 2.0 * V0;
                B1 = v1 + 2.0 * B1 + 2.0 * V1;
                B2 = v2 + 2.0 * B2 + 2.0 * V2;
                /* stage 4 */
                Q0 = q0 + h * V0; Q1 = q1 + h * V1; Q2 = q2 + h * V2;
                V0 = v0 + h * a30; V1 = v1 + h * a31; V2 = v2 + h * a32;
                stage(p, Q0, Q1, Q2, V0, V1, V2, tau0, tau1, tau2, env_x, env_y, in_soil,
                      &a40, &a41, &a42);
                nq0 = q0 + h6 * (B0 + V0);
                nq1 = q1 + h6 * (B1 + V1);
                nq2 = q2 + h6 * (B2 + V2);
                v0 = v0 + h6 * (a10 + 2.0 * a20 + 2.0 * a30 + a40);
                v1 = v1 + h6 * (a11 + 2.0 * a21 + 2.0 * a31 + a41);
                v2 = v2 + h6 * (a12 + 2.0 * a22 + 2.0 * a32 + a42);
                /* joint work: tau held, integral of tau . q' = tau . (q_new - q_old) */
                work += tau0 * (nq0 - q0) + tau1 * (nq1 - q1) + tau2 * (nq2 - q2);
                q0 = nq0; q1 = nq1; q2 = nq2;

                /* soil entry / set-point reset / exit, after the substep */
                trig_of(q0, q1, q2, &tr);
                tip_of(p, &tr, &rho_x, &rho_y);
                if (rho_y < p->ground_y) {
                    if (!in_soil) {
                        /* plastic impact: qd+ = (M + J^T Ms J)^{-1} M qd- */
                        plastic_entry(p, &tr, &v0, &v1, &v2);
                        env_x = rho_x; env_y = rho_y;
                        in_soil = 1;
                    } else if (p->moving) {
                        const double depth = p->ground_y - rho_y > 0.0 ? p->ground_y - rho_y : 0.0;
                        if (env_x - rho_x > p->slope * depth + p->offset) {
                            env_x = rho_x; env_y = rho_y; /* whole set point to the tip */
                            failures++;
                        }
                    }
                } else {
                    in_soil = 0; /* leaving: velocities unchanged */
                }
                if (!isfinite(v0 + v1 + v2)) {
                    out->status = 1; out->bad_step = k;
                    return;
                }
            }
        }
        tp0 = tau0; tp1 = tau1; tp2 = tau2;
    }

    out->max_depth_err = e_max;
    out->rms_depth_err = sqrt(e_sq / (n_e > 1 ? n_e : 1));
    out->final_x_err = fabs(rho_x - x_des_last);
    out->peak_fx = fmx; out->peak_fy = fmy;
    out->failures = failures;
    out->max_xf = xfm; out->max_yf = yfm;
    out->joint_work = work;
}

/* ------------------------------------------------------------------------ */
/* CLI                                                                       */
/* ------------------------------------------------------------------------ */

static int usage(void)
{
    fprintf(stderr, "usage: excav_ref pd|compliance [--csv FILE] [--precise] [--bench N] [--depth M]"
                    " [--kx-scale S]\n");
    return 2;
}

int main(int argc, char **argv)
{
    Params p;
    Metrics m;
    const char *csv = NULL, *ctrl;
    double depth = 0.15; /* --depth: test knob (soil entry / exit paths) */
    double kx_scale = 1.0; /* --kx-scale: test knob (K_x of excav_lanes' lane l) */
    int precise = 0, bench = 0, i, comp;

    if (argc < 2)
        return usage();
    ctrl = argv[1];
    comp = controller_of(ctrl);
    if (comp < 0)
        return usage();
    for (i = 2; i < argc; i++) {
        if (strcmp(argv[i], "--csv") == 0 && i + 1 < argc)
            csv = argv[++i];
        else if (strcmp(argv[i], "--precise") == 0)
            precise = 1;
        else if (strcmp(argv[i], "--bench") == 0 && i + 1 < argc)
            bench = atoi(argv[++i]);
        else if (strcmp(argv[i], "--depth") == 0 && i + 1 < argc)
            depth = atof(argv[++i]);
        else if (strcmp(argv[i], "--kx-scale") == 0 && i + 1 < argc)
            kx_scale = atof(argv[++i]);
        else
            return usage();
    }
    init_params(&p, comp);
    p.y_path = p.ground_y - depth;
    if (kx_scale != 1.0)
        p.Kx *= kx_scale;

    if (bench > 0) {
        double *ns = malloc(2 * sizeof(double) * (size_t)bench), *cs, med, cmed;
        int r;
        if (!ns) { perror("malloc"); return 1; }
        cs = ns + bench;
        run(&p, &m, NULL); /* warm-up */
        for (r = 0; r < bench; r++) {
            double t0 = now_ns(), c0 = cpu_ns();
            run(&p, &m, NULL);
            cs[r] = (cpu_ns() - c0) / p.n_steps;
            ns[r] = (now_ns() - t0) / p.n_steps;
        }
        qsort(ns, (size_t)bench, sizeof(double), cmp_d);
        qsort(cs, (size_t)bench, sizeof(double), cmp_d);
        med = median_sorted(ns, bench);
        cmed = median_sorted(cs, bench);
        print_metrics(&p, ctrl, &m, precise);
        printf("bench           %d runs x %d steps: median %.1f ns/step (min %.1f, max %.1f), "
               "median %.3f ms/run; cpu time median %.1f ns/step\n",
               bench, p.n_steps, med, ns[0], ns[bench - 1], med * p.n_steps * 1e-6, cmed);
        free(ns);
        return m.status != 0;
    }

    if (csv) {
        size_t n = (size_t)p.n_steps + 1, k;
        double *rows = calloc(n * NCOL, sizeof(double));
        FILE *f;
        if (!rows) { perror("calloc"); return 1; }
        run(&p, &m, rows);
        f = fopen(csv, "w");
        if (!f) { perror(csv); return 1; }
        fputs("t_s,q1,q2,q3,qd1,qd2,qd3,tip_x,tip_y,f_x,f_y\n", f);
        for (k = 0; k < n; k++) {
            const double *r = rows + k * NCOL;
            int c;
            if (m.status && k > (size_t)m.bad_step) break;
            for (c = 0; c < NCOL; c++)
                fprintf(f, c ? ",%.17g" : "%.17g", r[c]);
            fputc('\n', f);
        }
        fclose(f);
        free(rows);
    } else {
        run(&p, &m, NULL);
    }
    print_metrics(&p, ctrl, &m, precise);
    return m.status != 0;
}

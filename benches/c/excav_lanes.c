/*
 * excav_lanes.c -- the lockstep version of excav_ref.c: W digs of the same
 * 70 s paper-moving scenario (pd or compliance), one per SIMD lane, held as a
 * structure of arrays and stepped together, so that gcc's loop vectoriser
 * turns the per-lane loops into SSE2 / AVX2 code.
 *
 * The physics is excav_ref.c's, step for step and expression for expression
 * (the same equations in the same order of evaluation); what differs:
 *  - every data-dependent branch of the step (in soil or not, the ratchet per
 *    axis, B+K off above the ground, soil entry / set-point reset / exit,
 *    unreachable IK, divergence) is a per-lane select;
 *  - two rare paths are per-lane scalar fallbacks after an any-lane test:
 *    the plastic impact at soil entry, and the IK's second formula for
 *    theta1 (two atan2) when the one-atan2 value is not the principal one;
 *  - sin/cos, atan2, acos and exp are our own branch-free fdlibm
 *    (FreeBSD msun) ports below (VMATH=1, the default) instead of glibc's
 *    scalar calls; -DVMATH=0 puts glibc's calls back (for checking: then the
 *    lanes give excav_ref's bits; and for the "libm left in the loop" figure).
 *
 *   ./excav_lanes pd|compliance [--precise] [--bench N] [--depth M]
 *                 [--same] [--lane L | --all] [--test-math]
 *
 * Lane l's soil stiffness is K_x * (1 + 1e-3 l) (excav_ref --kx-scale gives
 * the same dig), unless --same (all lanes identical).  Metrics are printed in
 * excav_ref's format for lane L (default 0), or for every lane with --all.
 * --bench N: one warm-up and N runs of the whole W-lane dig; the median CPU
 * time of a run / (W x 70,000 steps) is the figure "ns per dig-step".
 *
 * Build (see the Makefile): gcc -O3 -ffp-contract=off -fno-math-errno -DW=8
 *   [-mavx2] -o excav_lanes excav_lanes.c -lm
 * -DSPLIT=1|2|3 (+ -fschedule-insns -fsched-pressure): the same step as many
 * small loops over the lanes (step_lanes_split, README); the same bits.
 */
#define _GNU_SOURCE 1
#include <float.h>
#include <stdbool.h>
#include <stdint.h>

#ifndef W
#define W 8 /* lanes: a compile-time constant (-DW=2,4,8,16) */
#endif
#ifndef VMATH
#define VMATH 1 /* 1: our branch-free kernels; 0: glibc's scalar calls */
#endif
#ifndef SPLIT
#define SPLIT 0 /* 1, 2, 3: the step as fine per-phase loops (below) */
#endif
#ifndef OMPSIMD
#define OMPSIMD 0 /* 1: #pragma omp simd on the two step loops (-fopenmp-simd) */
#endif

#define INLINE static inline __attribute__((always_inline))
#define NOINLINE __attribute__((noinline))
#define A64 __attribute__((aligned(64)))

#include "excav_common.h" /* parameters, metrics, timers: excav_ref.c's */

/* ------------------------------------------------------------------------ */
/* Branch-free elementary functions (fdlibm / FreeBSD msun, Sun Microsystems  */
/* 1993-2004, "freely granted" licence): range reduction and the msun         */
/* polynomials, every branch a select, so a loop over lanes vectorises.       */
/* Only + - * / sqrt, compares and 64-bit integer add/shift/and: all of it    */
/* exists in SSE2, no int64<->double conversion (absent before AVX-512).      */
/* ------------------------------------------------------------------------ */

INLINE uint64_t as_u64(double d) { uint64_t u; memcpy(&u, &d, sizeof u); return u; }
INLINE double as_f64(uint64_t u) { double d; memcpy(&d, &u, sizeof d); return d; }

/* c ? a : b for a state update x = c ? new : x: a plain select of doubles.
 * gcc turns it into a conditional store, which the vectoriser takes on AVX2
 * as a masked store and, on SSE2, only with -fallow-store-data-races (the
 * store is then made unconditional; single-threaded code, no race). */
INLINE double blend(bool c, double a, double b) { return c ? a : b; }

/* 1.5 * 2^52: (x + TOINT) - TOINT rounds x to the nearest integer (|x| < 2^51),
 * and the low bits of x + TOINT are that integer */
static const double TOINT = 6755399441055744.0;

/* sin and cos of x, |x| < ~1e6 (msun's __rem_pio2 medium case with its
 * second Cody-Waite round always taken, good to 118 bits of pi/2: ~1 ulp
 * unless x is within ~2^-60 of a nonzero multiple of pi/2; msun's kernels). */
INLINE void v_sincos(double x, double *sn, double *cs)
{
    static const double
        invpio2 = 6.36619772367581382433e-01, /* 0x3FE45F30, 0x6DC9C883 */
        pio2_1 = 1.57079632673412561417e+00,  /* 0x3FF921FB, 0x54400000 */
        pio2_2 = 6.07710050630396597660e-11,  /* 0x3DD0B461, 0x1A600000 */
        pio2_2t = 2.02226624879595063154e-21, /* 0x3BA3198A, 0x2E037073 */
        S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
        S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
        S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10,
        C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
        C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
        C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    /* x = n pi/2 + (y0 + y1) */
    const double fn = (x * invpio2 + TOINT) - TOINT;
    const double t = x - fn * pio2_1; /* exact */
    const double w2 = fn * pio2_2;     /* exact */
    const double r = t - w2;
    const double w = fn * pio2_2t - ((t - r) - w2);
    const double y0 = r - w;
    const double y1 = (r - y0) - w;
    /* __kernel_sin(y0, y1, 1) and __kernel_cos(y0, y1) */
    const double z = y0 * y0, zz = z * z, v = z * y0;
    const double rs = S2 + z * (S3 + z * S4) + z * zz * (S5 + z * S6);
    const double ks = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * S1);
    const double rc = z * (C1 + z * (C2 + z * C3)) + zz * zz * (C4 + z * (C5 + z * C6));
    const double hz = 0.5 * z, wc = 1.0 - hz;
    const double kc = wc + (((1.0 - wc) - hz) + (z * rc - y0 * y1));
    /* n mod 4 as m in {-2, -1, 0, 1, 2} (doubles: compares are SSE2 compares) */
    const double m = fn - 4.0 * ((fn * 0.25 + TOINT) - TOINT);
    const bool odd = fabs(m) == 1.0;
    const double sa = odd ? kc : ks, ca = odd ? ks : kc;
    /* sin: + for m = 0, 1; cos: + for m = 0, -1 */
    *sn = ((m < 0.0) | (m > 1.0)) ? -sa : sa;
    *cs = ((m > 0.0) | (m < -1.0)) ? -ca : ca;
}

/* exp(x) for x <= 709 (msun e_exp.c; below -708.39 it is clamped: the
 * result is then ~1e-308 instead of a subnormal or 0) */
INLINE double v_exp(double x)
{
    static const double
        ln2hi = 6.93147180369123816490e-01, /* 0x3fe62e42, 0xfee00000 */
        ln2lo = 1.90821492927058770002e-10, /* 0x3dea39ef, 0x35793c76 */
        invln2 = 1.44269504088896338700e+00, /* 0x3ff71547, 0x652b82fe */
        P1 = 1.66666666666666019037e-01, P2 = -2.77777777770155933842e-03,
        P3 = 6.61375632143793436117e-05, P4 = -1.65339022054652515390e-06,
        P5 = 4.13813679705723846039e-08;
    double xc = x < -708.39 ? -708.39 : x;
    xc = xc > 709.0 ? 709.0 : xc; /* NaN passes through */
    {
        const double tk = xc * invln2 + TOINT;
        const double fk = tk - TOINT; /* k = round(x / ln2) */
        const double hi = xc - fk * ln2hi, lo = fk * ln2lo;
        const double r = hi - lo;
        const double rr = r * r;
        const double c = r - rr * (P1 + rr * (P2 + rr * (P3 + rr * (P4 + rr * P5))));
        const double y = 1.0 + (r * c / (2.0 - c) - lo + hi);
        /* 2^k: the low 12 bits of tk's word are k mod 4096 */
        const double two_k = as_f64((as_u64(tk) + 1023u) << 52);
        return y * two_k;
    }
}

/* msun e_acos.c's rational approximation R(z) of (asin(s) - s) / s^3, z = s^2 */
INLINE double acos_R(double z)
{
    static const double
        pS0 = 1.66666666666666657415e-01, pS1 = -3.25565818622400915405e-01,
        pS2 = 2.01212532134862925881e-01, pS3 = -4.00555345006794114027e-02,
        pS4 = 7.91534994289814532176e-04, pS5 = 3.47933107596021167570e-05,
        qS1 = -2.40339491173441421878e+00, qS2 = 2.02094576023350569471e+00,
        qS3 = -6.88283971605453293030e-01, qS4 = 7.70381505559019352791e-02;
    const double p = z * (pS0 + z * (pS1 + z * (pS2 + z * (pS3 + z * (pS4 + z * pS5)))));
    const double q = 1.0 + z * (qS1 + z * (qS2 + z * (qS3 + z * qS4)));
    return p / q;
}

/* acos(x), |x| <= 1 (msun e_acos.c, its three ranges computed with one R
 * and one sqrt, the result selected) */
INLINE double v_acos(double x)
{
    static const double pio2_hi = 1.57079632679489655800e+00, /* 0x3FF921FB, 0x54442D18 */
                        pio2_lo = 6.12323399573676603587e-17; /* 0x3C91A626, 0x33145C07 */
    const double ax = fabs(x);
    const bool small = ax < 0.5;
    const double xx = x * x, zh = (1.0 - ax) * 0.5;
    const double z = small ? xx : zh;
    const double R = acos_R(z);
    const double s = sqrt(small ? 0.0 : z);
    /* |x| < 0.5 */
    const double r_small = pio2_hi - (x - (pio2_lo - x * R));
    /* x <= -0.5 */
    const double r_neg = 2.0 * (pio2_hi - (s + (R * s - pio2_lo)));
    /* x >= 0.5: s = df + c, df = s with its low word cleared */
    const double df = as_f64(as_u64(s) & 0xffffffff00000000ull);
    const double den = s + df;
    const double c = (z - df * df) / (den == 0.0 ? 1.0 : den); /* x = 1: 0 */
    const double r_pos = 2.0 * (df + (R * s + c));
    return small ? r_small : (x < 0.0 ? r_neg : r_pos);
}

/* atan(t) for t >= 0 (msun s_atan.c: its five ranges as a select of the
 * transform (a t + b) / (c t + d) and of atan_hi/lo; the same operations) */
INLINE double v_atan_pos(double t)
{
    static const double
        atanhi0 = 4.63647609000806093515e-01, atanhi1 = 7.85398163397448278999e-01,
        atanhi2 = 9.82793723247329054082e-01, atanhi3 = 1.57079632679489655800e+00,
        atanlo0 = 2.26987774529616870924e-17, atanlo1 = 3.06161699786838301793e-17,
        atanlo2 = 1.39033110312309984516e-17, atanlo3 = 6.12323399573676603587e-17,
        aT0 = 3.33333333333329318027e-01, aT1 = -1.99999999998764832476e-01,
        aT2 = 1.42857142725034663711e-01, aT3 = -1.11111104054623557880e-01,
        aT4 = 9.09088713343650656196e-02, aT5 = -7.69187620504482999495e-02,
        aT6 = 6.66107313738753120669e-02, aT7 = -5.83357013379057348645e-02,
        aT8 = 4.97687799461593236017e-02, aT9 = -3.65315727442169155270e-02,
        aT10 = 1.62858201153657823623e-02;
    /* ranges: [0, 7/16) id -1, [7/16, 11/16) 0, [11/16, 19/16) 1,
     * [19/16, 39/16) 2, [39/16, inf] 3 */
    const bool i0 = t >= 0.4375, i1 = t >= 0.6875, i2 = t >= 1.1875, i3 = t >= 2.4375;
    /* id -1: t / 1; 0: (2t - 1) / (t + 2); 1: (t - 1) / (t + 1);
     * 2: (t - 1.5) / (1.5 t + 1); 3: -1 / t; as a chain of selects */
    double na = 1.0, nb = 0.0, dc = 0.0, dd = 1.0, hi = 0.0, lo = 0.0;
    na = i0 ? 2.0 : na; nb = i0 ? -1.0 : nb; dc = i0 ? 1.0 : dc; dd = i0 ? 2.0 : dd;
    hi = i0 ? atanhi0 : hi; lo = i0 ? atanlo0 : lo;
    na = i1 ? 1.0 : na; dd = i1 ? 1.0 : dd; hi = i1 ? atanhi1 : hi; lo = i1 ? atanlo1 : lo;
    nb = i2 ? -1.5 : nb; dc = i2 ? 1.5 : dc; hi = i2 ? atanhi2 : hi; lo = i2 ? atanlo2 : lo;
    na = i3 ? 0.0 : na; nb = i3 ? -1.0 : nb; dc = i3 ? 1.0 : dc; dd = i3 ? 0.0 : dd;
    hi = i3 ? atanhi3 : hi; lo = i3 ? atanlo3 : lo;
    const double nt = na * t + nb;
    const double num = i3 ? -1.0 : nt; /* i3: t may be inf */
    const double x = num / (dc * t + dd);
    const double z = x * x, w = z * z;
    const double s1 = z * (aT0 + w * (aT2 + w * (aT4 + w * (aT6 + w * (aT8 + w * aT10)))));
    const double s2 = w * (aT1 + w * (aT3 + w * (aT5 + w * (aT7 + w * aT9))));
    /* id -1: x - x (s1 + s2) = 0 - ((x (s1 + s2) - 0) - x) exactly */
    return hi - ((x * (s1 + s2) - lo) - x);
}

/* atan2(y, x) (msun e_atan2.c: atan(|y / x|), then the quadrant by the
 * sign bits; atan2(+-0, +-0) = +-0 / +-pi as msun; no NaN/inf special cases:
 * atan2(y, +-inf) and atan2(+-inf, inf) are not msun's) */
INLINE double v_atan2(double y, double x)
{
    static const double pi = 3.1415926535897931160E+00, pi_lo = 1.2246467991473531772E-16;
    const double ay = fabs(y);
    const double z = v_atan_pos(ay / fabs(x)); /* NaN for 0 / 0 */
    const double zn = pi - (z - pi_lo);
    const bool xneg = copysign(1.0, x) < 0.0;
    const double zq = xneg ? zn : z;
    const double z0 = xneg ? pi : 0.0; /* atan2(+-0, x) */
    return copysign(ay == 0.0 ? z0 : zq, y);
}

#if VMATH
#define SINCOS(x, s, c) v_sincos((x), (s), (c))
#define ATAN2(y, x) v_atan2((y), (x))
#define ACOS(x) v_acos(x)
#define EXP(x) v_exp(x)
#else
#define SINCOS(x, s, c) sincos((x), (s), (c))
#define ATAN2(y, x) atan2((y), (x))
#define ACOS(x) acos(x)
#define EXP(x) exp(x)
#endif

/* ------------------------------------------------------------------------ */
/* Per-lane kernels: excav_ref.c's, on scalars, branches as selects          */
/* ------------------------------------------------------------------------ */

INLINE void trig_of(double q0, double q1, double q2, Trig *t)
{
    const double p1 = q0 + q1, p2 = p1 + q2;
    SINCOS(q0, &t->s0, &t->c0);
    SINCOS(p1, &t->s1, &t->c1);
    SINCOS(p2, &t->s2, &t->c2);
}

/* LDL^T of the (augmented) mass matrix (excav_ref SOLVER 1: the pivots from
 * the leading minors, three independent divisions), rhs bias, tip data */
typedef struct {
    double l10, l20, l21, id0, id1, id2;
    double r0, r1, r2;
    double Jx0, Jx1, Jx2, Jy0, Jy1, Jy2;
    double ax, ay, fbx, fby, tx, ty;
} Dyn;

INLINE void ldl3(double M00, double M01, double M02, double M11, double M12, double M22,
                 Dyn *d)
{
    const double D2 = M00 * M11 - M01 * M01;
    const double C00 = M11 * M22 - M12 * M12;
    const double C01 = M02 * M12 - M01 * M22;
    const double C02 = M01 * M12 - M02 * M11;
    const double D3 = M00 * C00 + M01 * C01 + M02 * C02;
    const double r1 = 1.0 / M00, r2 = 1.0 / D2, r3 = 1.0 / D3;
    const double l10 = M01 * r1, l20 = M02 * r1;
    const double id1 = M00 * r2;
    const double l21 = (M00 * M12 - M01 * M02) * r2;
    d->id0 = r1; d->id1 = id1; d->id2 = D2 * r3;
    d->l10 = l10; d->l20 = l20; d->l21 = l21;
}

INLINE void ldl3_solve(double l10, double l20, double l21, double id0, double id1,
                       double id2, double b0, double b1, double b2,
                       double *a0, double *a1, double *a2)
{
    const double y0 = b0;
    const double y1 = b1 - l10 * y0;
    const double y2 = b2 - l20 * y0 - l21 * y1;
    const double x2 = y2 * id2;
    const double x1 = y1 * id1 - l21 * x2;
    const double x0 = y0 * id0 - l10 * x1 - l20 * x2;
    *a0 = x0; *a1 = x1; *a2 = x2;
}

INLINE void mass_matrix(const Params *p, const Trig *t, double M[6])
{
    const double c10 = t->c1 * t->c0 + t->s1 * t->s0;
    const double c20 = t->c2 * t->c0 + t->s2 * t->s0;
    const double c21 = t->c2 * t->c1 + t->s2 * t->s1;
    const double A01 = p->W01 * c10, A02 = p->W02 * c20, A12 = p->W12 * c21;
    const double A00 = p->W00 + p->I0, A11 = p->W11 + p->I1, A22 = p->W22 + p->I2;
    M[5] = A22;
    M[4] = A12 + A22;
    M[3] = A11 + 2.0 * A12 + A22;
    M[2] = A02 + A12 + A22;
    M[1] = A01 + A02 + M[3];
    M[0] = A00 + 2.0 * (A01 + A02) + M[3];
}

typedef struct {
    double M00, M01, M02, M11, M12, M22, r0, r1, r2;
    double Jx0, Jx1, Jx2, Jy0, Jy1, Jy2, ax, ay, fbx, fby, tx, ty;
} Arm;

/* the arm evaluation's first half: H, c, G (the rhs bias), the tip, J, a = Jdot qdot */
INLINE void arm_hcg(const Params *p, const Trig *t, double v0, double v1, double v2, Arm *o)
{
    const double c0 = t->c0, s0 = t->s0, c1 = t->c1, s1 = t->s1, c2 = t->c2, s2 = t->s2;
    const double s10 = s1 * c0 - c1 * s0;
    const double s20 = s2 * c0 - c2 * s0;
    const double s21 = s2 * c1 - c2 * s1;
    const double w0 = v0, w1 = v0 + v1, w2 = w1 + v2;
    const double ww0 = w0 * w0, ww1 = w1 * w1, ww2 = w2 * w2;
    double Mm[6];
    mass_matrix(p, t, Mm);
    o->M00 = Mm[0]; o->M01 = Mm[1]; o->M02 = Mm[2];
    o->M11 = Mm[3]; o->M12 = Mm[4]; o->M22 = Mm[5];
    {
        const double S01 = p->W01 * s10, S02 = p->W02 * s20, S12 = p->W12 * s21;
        const double u0 = -(S01 * ww1 + S02 * ww2);
        const double u1 = S01 * ww0 - S12 * ww2;
        const double u2 = S02 * ww0 + S12 * ww1;
        const double C2 = u2, C1 = u1 + C2, C0 = u0 + C1;
        const double g2 = p->w2 * c2, g1 = p->w1 * c1 + g2, g0 = p->w0 * c0 + g1;
        const double lx0 = p->L1 * c0, lx1 = p->L2 * c1, lx2 = p->L3 * c2;
        const double ly0 = p->L1 * s0, ly1 = p->L2 * s1, ly2 = p->L3 * s2;
        const double tx = lx0 + lx1 + lx2, ty = ly0 + ly1 + ly2;
        o->Jx2 = -ly2; o->Jx1 = -(ly1 + ly2); o->Jx0 = -ty;
        o->Jy2 = lx2; o->Jy1 = lx1 + lx2; o->Jy0 = tx;
        o->ax = -(lx0 * ww0 + lx1 * ww1 + lx2 * ww2);
        o->ay = -(ly0 * ww0 + ly1 * ww1 + ly2 * ww2);
        o->r0 = C0 + p->g * g0; o->r1 = C1 + p->g * g1; o->r2 = C2 + p->g * g2;
        o->tx = tx; o->ty = ty;
    }
}

/* its second half: the B+K force with the ratchet, the added mass */
INLINE void arm_soil(const Params *p, double Kx, double v0, double v1, double v2,
                     double env_x, double env_y, double in_soil, Arm *o)
{
    const double Jx0 = o->Jx0, Jx1 = o->Jx1, Jx2 = o->Jx2;
    const double Jy0 = o->Jy0, Jy1 = o->Jy1, Jy2 = o->Jy2;
    const double tx = o->tx, ty = o->ty;
    const bool soil = in_soil != 0.0;
    const bool ex = p->exit_stage != 0;
    const bool bk = soil & !(ex & !(ty < p->ground_y));
    const double rdx = Jx0 * v0 + Jx1 * v1 + Jx2 * v2;
    const double rdy = Jy0 * v0 + Jy1 * v1 + Jy2 * v2;
    const double fbx0 = p->Bx * rdx + Kx * (tx - env_x);
    const double fby0 = p->By * rdy + p->Ky * (ty - env_y);
    const double fbx1 = fbx0 * rdx < 0.0 ? 0.0 : fbx0;
    const double fby1 = fby0 * rdy < 0.0 ? 0.0 : fby0;
    const double fbx2 = rdx > 0.0 ? 0.0 : fbx1;
    const double fbx = bk ? fbx2 : 0.0, fby = bk ? fby1 : 0.0;
    const double pmx = p->mx, pmy = p->my;
    const double mx = soil ? pmx : 0.0, my = soil ? pmy : 0.0;
    {
        const double mJx0 = mx * Jx0, mJx1 = mx * Jx1, mJx2 = mx * Jx2;
        const double mJy0 = my * Jy0, mJy1 = my * Jy1, mJy2 = my * Jy2;
        o->M00 += mJx0 * Jx0 + mJy0 * Jy0;
        o->M01 += mJx0 * Jx1 + mJy0 * Jy1;
        o->M02 += mJx0 * Jx2 + mJy0 * Jy2;
        o->M11 += mJx1 * Jx1 + mJy1 * Jy1;
        o->M12 += mJx1 * Jx2 + mJy1 * Jy2;
        o->M22 += mJx2 * Jx2 + mJy2 * Jy2;
    }
    {
        const double Xx = mx * o->ax + fbx, Xy = my * o->ay + fby;
        o->r0 += Jx0 * Xx + Jy0 * Xy;
        o->r1 += Jx1 * Xx + Jy1 * Xy;
        o->r2 += Jx2 * Xx + Jy2 * Xy;
    }
    o->fbx = fbx; o->fby = fby;
}

/* excav_ref's dyn_eval with in_soil a per-lane 0/1: the B+K force, the
 * ratchet and the added mass are computed in every lane and selected (the
 * carried mass is 0 in the lanes above the ground: adding the zero terms
 * leaves M and r as they are, so the bits are the scalar code's); its two
 * halves are the SPLIT build's arm loops */
INLINE void dyn_eval(const Params *p, double Kx, const Trig *t, double v0, double v1,
                     double v2, double env_x, double env_y, double in_soil, Dyn *d)
{
    Arm o;
    arm_hcg(p, t, v0, v1, v2, &o);
    arm_soil(p, Kx, v0, v1, v2, env_x, env_y, in_soil, &o);
    ldl3(o.M00, o.M01, o.M02, o.M11, o.M12, o.M22, d);
    d->r0 = o.r0; d->r1 = o.r1; d->r2 = o.r2;
    d->Jx0 = o.Jx0; d->Jx1 = o.Jx1; d->Jx2 = o.Jx2;
    d->Jy0 = o.Jy0; d->Jy1 = o.Jy1; d->Jy2 = o.Jy2;
    d->ax = o.ax; d->ay = o.ay; d->fbx = o.fbx; d->fby = o.fby;
    d->tx = o.tx; d->ty = o.ty;
}

INLINE void stage(const Params *p, double Kx, double q0, double q1, double q2, double v0,
                  double v1, double v2, double t0, double t1, double t2, double env_x,
                  double env_y, double in_soil, double *a0, double *a1, double *a2)
{
    Trig tr;
    Dyn d;
    trig_of(q0, q1, q2, &tr);
    dyn_eval(p, Kx, &tr, v0, v1, v2, env_x, env_y, in_soil, &d);
    ldl3_solve(d.l10, d.l20, d.l21, d.id0, d.id1, d.id2, t0 - d.r0, t1 - d.r1, t2 - d.r2,
               a0, a1, a2);
}

/* excav_ref's ik in two halves (with the one-atan2 theta1; the SPLIT=3
 * build's two IK loops) */
INLINE void ik_half1(const Params *p, double x, double y, double *wx_, double *wy_,
                     double *c2_, double *s2_, double *a_, double *b_, double *t2_, bool *ok)
{
    const double L1 = p->L1, L2 = p->L2;
    const double wx = x - p->L3c, wy = y - p->L3s;
    const double r2 = wx * wx + wy * wy;
    const double c2 = (r2 - L1 * L1 - L2 * L2) / (2.0 * L1 * L2);
    double s2;
    *ok = (c2 >= -1.0) & (c2 <= 1.0);
    *t2_ = ACOS(c2) * p->up_sign;
    s2 = sqrt((1.0 - c2) * (1.0 + c2)) * p->up_sign;
    *a_ = L1 + L2 * c2;
    *b_ = L2 * s2;
    *wx_ = wx; *wy_ = wy; *c2_ = c2; *s2_ = s2;
}

INLINE void ik_half2(const Params *p, double wx, double wy, double a, double b, double tt2,
                     double *t1, double *t3, double *cp0, double *cp1, bool *gok)
{
    const double L1 = p->L1, L2 = p->L2;
    const bool up = p->elbow_up != 0;
    const double r2 = wx * wx + wy * wy;
    const double g = ATAN2(wy * a - wx * b, wx * a + wy * b);
    {
        const bool gp = g > 0.0, gn = g < 0.0;
        *gok = (up & gp) | (!up & gn);
    }
    *t1 = g;
    *t3 = p->phi3 - g - tt2;
    {
        const double ir2 = 1.0 / r2;
        const double c0 = (wx * a + wy * b) * ir2;
        *cp0 = c0;
        *cp1 = (wx - L1 * c0) / L2;
    }
}

/* excav_ref's ik, branch-free: *ok = reachable, *gok = the one-atan2 theta1
 * is the principal value (else the caller redoes the lane with two_atan2) */
INLINE void ik(const Params *p, double x, double y, int two_atan2, double *t1, double *t2,
               double *t3, double *cp0, double *cp1, double *st2, bool *ok, bool *gok)
{
    double wx, wy, c2, a, b;
    ik_half1(p, x, y, &wx, &wy, &c2, st2, &a, &b, t2, ok);
    ik_half2(p, wx, wy, a, b, *t2, t1, t3, cp0, cp1, gok);
    if (two_atan2) {
        *t1 = ATAN2(wy, wx) - ATAN2(b, a);
        *t3 = p->phi3 - *t1 - *t2;
    }
}

/* the compliance filter (F_hat, dF_hat/dt) and Seraji's accommodation
 * (Eqs. 11, 13) on both axes: updates *fhx, *fhy, gives x_f, y_f */
INLINE void accommodation(const Params *p, double F_x, double F_y, double *fhx_,
                          double *fhy_, double *xf, double *yf)
{
    double fhx = *fhx_, fhy = *fhy_, dfx, dfy, zx, zy, ex, ey, bx, by;
    fhx = p->fa * fhx + p->fb * F_x;
    fhy = p->fa * fhy + p->fb * F_y;
    dfx = (F_x - fhx) / p->tau_f;
    dfy = (F_y - fhy) / p->tau_f;
    zx = fabs(p->b2x * fhx);
    zy = fabs(p->b2y * fhy);
    ex = EXP(-zx);
    ey = EXP(-zy);
    bx = p->b0x - p->b1x * (2.0 * ex / (1.0 + ex * ex));
    by = p->b0y - p->b1y * (2.0 * ey / (1.0 + ey * ey));
    *xf = p->alx * dfx + bx * fhx;
    *yf = p->aly * dfy + by * fhy;
    *fhx_ = fhx; *fhy_ = fhy;
}

/* plastic impact at soil entry (rare: a scalar call per entering lane) */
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
    ldl3_solve(d.l10, d.l20, d.l21, d.id0, d.id1, d.id2, b0, b1, b2, v0, v1, v2);
}

/* ------------------------------------------------------------------------ */
/* The W lanes as a structure of arrays                                      */
/* ------------------------------------------------------------------------ */

typedef struct {
    /* state */
    double q0[W] A64, q1[W] A64, q2[W] A64, v0[W] A64, v1[W] A64, v2[W] A64;
    double tp0[W] A64, tp1[W] A64, tp2[W] A64; /* tau_{k-1} */
    double c0[W] A64, s0[W] A64, c1[W] A64, s1[W] A64, c2[W] A64, s2[W] A64; /* trig(q_k) */
    double env_x[W] A64, env_y[W] A64, in_soil[W] A64; /* in_soil: 0.0 / 1.0 */
    double fhx[W] A64, fhy[W] A64;
    double Kx[W] A64, px0[W] A64, px1[W] A64, py[W] A64; /* per-lane soil and path */
    /* metrics */
    double e_max[W] A64, e_sq[W] A64, fmx[W] A64, fmy[W] A64, xfm[W] A64, yfm[W] A64;
    double work[W] A64, failures[W] A64, x_des_last[W] A64, rho_x[W] A64;
    double status[W] A64, bad_step[W] A64; /* 0 ok, 1 diverged, 2 unreachable */
    /* phase A -> phase B of one step */
    double l10[W] A64, l20[W] A64, l21[W] A64, id0[W] A64, id1[W] A64, id2[W] A64;
    double r0[W] A64, r1[W] A64, r2[W] A64;      /* stage 1 = the measurement's factors */
    double qc0[W] A64, qc1[W] A64, qc2[W] A64, w0[W] A64, w1[W] A64;
    double ik_x[W] A64, ik_y[W] A64, ik_redo[W] A64; /* IK fallback */
    double enter[W] A64;                         /* soil entry fallback */
} Lanes;

/* Step k's end for lane l: status 2 where the IK is unreachable, the
 * theta1 redo flag, and the metrics (in_path is 1 or 0, steps 0..n_path:
 * ae or 0 (<= the max), the sum + e^2 or + 0) */
INLINE void lane_status_metrics(Lanes *restrict S, int l, int k, bool alive, bool reach,
                                bool principal, double ty, double x_d, double y_d,
                                double F_x, double F_y, double xf, double yf, double in_path)
{
    const double bs = S->bad_step[l], st = S->status[l];
    const double err = ty - y_d, ae = fabs(err);
    const double afx = fabs(F_x), afy = fabs(F_y), axf = fabs(xf), ayf = fabs(yf);
    const double em = S->e_max[l], es = S->e_sq[l];
    const double fmx = S->fmx[l], fmy = S->fmy[l], xfm = S->xfm[l], yfm = S->yfm[l];
    const double aep = in_path * ae;
    S->bad_step[l] = blend(alive & !reach, (double)k, bs);
    S->status[l] = blend(alive & !reach, 2.0, st);
    S->ik_redo[l] = alive & reach & !principal ? 1.0 : 0.0;
    S->e_max[l] = aep > em ? aep : em;
    S->e_sq[l] = es + in_path * (err * err);
    S->fmx[l] = afx > fmx ? afx : fmx;
    S->fmy[l] = afy > fmy ? afy : fmy;
    S->xfm[l] = axf > xfm ? axf : xfm;
    S->yfm[l] = ayf > yfm ? ayf : yfm;
    S->x_des_last[l] = x_d;
}

/* soil entry / set-point reset / exit and the divergence test, after the
 * step (trig of q_{k+1} in S->c0.., its rates in S->v0..) */
INLINE void lane_events(const Params *restrict p, Lanes *restrict S, int l, int k)
{
    const double rho_x = p->L1 * S->c0[l] + p->L2 * S->c1[l] + p->L3 * S->c2[l];
    const double rho_y = p->L1 * S->s0[l] + p->L2 * S->s1[l] + p->L3 * S->s2[l];
    const double env_x = S->env_x[l], env_y = S->env_y[l], in_soil = S->in_soil[l];
    const double st = S->status[l], bs = S->bad_step[l], nf = S->failures[l];
    const bool soil = in_soil != 0.0, alive = st == 0.0;
    const bool below = rho_y < p->ground_y;
    const double depth = p->ground_y - rho_y > 0.0 ? p->ground_y - rho_y : 0.0;
    const bool beyond = env_x - rho_x > p->slope * depth + p->offset;
    const bool enter = below & !soil;
    const bool mov = p->moving != 0;
    const bool reset = below & soil & mov & beyond;
    const double sv = S->v0[l] + S->v1[l] + S->v2[l];
    const bool bad = !(sv - sv == 0.0); /* inf or NaN */
    S->env_x[l] = blend(enter | reset, rho_x, env_x);
    S->env_y[l] = blend(enter | reset, rho_y, env_y);
    S->failures[l] = nf + blend(reset, 1.0, 0.0);
    S->in_soil[l] = below ? 1.0 : 0.0;
    S->enter[l] = enter & alive ? 1.0 : 0.0; /* velocity jump: fallback */
    S->bad_step[l] = blend(alive & bad, (double)k, bs);
    S->status[l] = blend(alive & bad, 1.0, st);
}

/* whether any lane has flag m set (a sum: it vectorises) */
INLINE bool any_lane(const double *m)
{
    double any = 0.0;
    int l;
    for (l = 0; l < W; l++)
        any += m[l];
    return any != 0.0;
}

/* The minimum-jerk profile (then hold) at time t: position and rate of the
 * unit path, a function of the time alone, common to the lanes (one
 * duration T); each lane scales it by its own end points in phase_a. */
INLINE void min_jerk(const Params *restrict p, double t, double *pos, double *vel)
{
    double s = t / p->T;
    s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
    *pos = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
    *vel = (0.0 < t && t < p->T) ? s * s * (30.0 + s * (-60.0 + 30.0 * s)) / p->T : 0.0;
}

/* Phase A of step k for lane l: the measured force at x_k under tau_{k-1},
 * the path, the IK and its rates, the force filter and accommodation, the
 * metrics of step k. */
INLINE void phase_a(const Params *restrict p, Lanes *restrict S, int l, int k, double pos,
                    double vel, double in_path, const int comp)
{
    const double v0 = S->v0[l], v1 = S->v1[l], v2 = S->v2[l];
    const double in_soil = S->in_soil[l];
    const bool soil = in_soil != 0.0, alive = S->status[l] == 0.0;
    double F_x, F_y, xf = 0.0, yf = 0.0;
    double qd_0, qd_1, qd_2, cp0, cp1, st2, kk, qc0, qc1, qc2, ikx, iky;
    bool ok, gok, okc = true, gokc = true;
    /* the lane's path (its own end points: here all the same) at the
     * minimum-jerk position and rate of this step */
    const double dxp = S->px1[l] - S->px0[l];
    const double x_d = S->px0[l] + dxp * pos, y_d = S->py[l], xd_d = dxp * vel;
    Trig tr;
    Dyn d1;
    tr.c0 = S->c0[l]; tr.s0 = S->s0[l]; tr.c1 = S->c1[l];
    tr.s1 = S->s1[l]; tr.c2 = S->c2[l]; tr.s2 = S->s2[l];

    dyn_eval(p, S->Kx[l], &tr, v0, v1, v2, S->env_x[l], S->env_y[l], in_soil, &d1);
    {
        double a0, a1, a2;
        ldl3_solve(d1.l10, d1.l20, d1.l21, d1.id0, d1.id1, d1.id2, S->tp0[l] - d1.r0,
                   S->tp1[l] - d1.r1, S->tp2[l] - d1.r2, &a0, &a1, &a2);
        F_x = p->mx * ((d1.Jx0 * a0 + d1.Jx1 * a1 + d1.Jx2 * a2) + d1.ax) + d1.fbx;
        F_y = p->my * ((d1.Jy0 * a0 + d1.Jy1 * a1 + d1.Jy2 * a2) + d1.ay) + d1.fby;
        F_x = soil ? F_x : 0.0;
        F_y = soil ? F_y : 0.0;
    }
    S->l10[l] = d1.l10; S->l20[l] = d1.l20; S->l21[l] = d1.l21;
    S->id0[l] = d1.id0; S->id1[l] = d1.id1; S->id2[l] = d1.id2;
    S->r0[l] = d1.r0; S->r1[l] = d1.r1; S->r2[l] = d1.r2;

    ik(p, x_d, y_d, 0, &qd_0, &qd_1, &qd_2, &cp0, &cp1, &st2, &ok, &gok);
    kk = xd_d / st2;
    S->w0[l] = cp1 * kk / p->L1;
    S->w1[l] = -cp0 * kk / p->L2;
    if (comp) {
        double cp0c, cp1c, st2c;
        accommodation(p, F_x, F_y, &S->fhx[l], &S->fhy[l], &xf, &yf);
        ikx = x_d - xf; iky = y_d - yf;
        ik(p, ikx, iky, 0, &qc0, &qc1, &qc2, &cp0c, &cp1c, &st2c, &okc, &gokc);
        gok = true; /* the desired IK's angles are not used under compliance */
    } else {
        qc0 = qd_0; qc1 = qd_1; qc2 = qd_2;
        ikx = x_d; iky = y_d;
    }
    S->qc0[l] = qc0; S->qc1[l] = qc1; S->qc2[l] = qc2;
    S->ik_x[l] = ikx; S->ik_y[l] = iky;
    /* unreachable: status 2 at step k; else theta1 redone where needed;
     * the metrics of step k */
    lane_status_metrics(S, l, k, alive, ok & okc, gok & gokc, d1.ty, x_d, y_d, F_x, F_y, xf,
                        yf, in_path);
    S->rho_x[l] = d1.tx;
}

/* Phase B of step k for lane l: the PD torque, the RK4 step (tau held), the
 * joint work, the trig of q_{k+1}, and soil entry / set-point reset / exit. */
INLINE void phase_b(const Params *restrict p, Lanes *restrict S, int l, int k)
{
    const double h = p->h, hh = 0.5 * p->h, h6 = p->h / 6.0;
    const double q0 = S->q0[l], q1 = S->q1[l], q2 = S->q2[l];
    const double v0 = S->v0[l], v1 = S->v1[l], v2 = S->v2[l];
    const double Kx = S->Kx[l], env_x = S->env_x[l], env_y = S->env_y[l];
    const double in_soil = S->in_soil[l];
    const double w0 = S->w0[l], w1 = S->w1[l], work = S->work[l];
    double tau0, tau1, tau2;
    double a10, a11, a12, a20, a21, a22, a30, a31, a32, a40, a41, a42;
    double Q0, Q1, Q2, V0, V1, V2, B0, B1, B2, nq0, nq1, nq2, nv0, nv1, nv2;
    Trig tr;

    tau0 = p->kd0 * (w0 - v0) + p->kp0 * (S->qc0[l] - q0);
    tau1 = p->kd1 * ((w1 - w0) - v1) + p->kp1 * (S->qc1[l] - q1);
    tau2 = p->kd2 * ((0.0 - w1) - v2) + p->kp2 * (S->qc2[l] - q2);

    /* stage 1: the measurement's factorisation */
    ldl3_solve(S->l10[l], S->l20[l], S->l21[l], S->id0[l], S->id1[l], S->id2[l],
               tau0 - S->r0[l], tau1 - S->r1[l], tau2 - S->r2[l], &a10, &a11, &a12);
    /* stage 2 */
    Q0 = q0 + hh * v0; Q1 = q1 + hh * v1; Q2 = q2 + hh * v2;
    V0 = v0 + hh * a10; V1 = v1 + hh * a11; V2 = v2 + hh * a12;
    stage(p, Kx, Q0, Q1, Q2, V0, V1, V2, tau0, tau1, tau2, env_x, env_y, in_soil,
          &a20, &a21, &a22);
    B0 = V0; B1 = V1; B2 = V2;
    /* stage 3 */
    Q0 = q0 + hh * B0; Q1 = q1 + hh * B1; Q2 = q2 + hh * B2;
    V0 = v0 + hh * a20; V1 = v1 + hh * a21; V2 = v2 + hh * a22;
    stage(p, Kx, Q0, Q1, Q2, V0, V1, V2, tau0, tau1, tau2, env_x, env_y, in_soil,
          &a30, &a31, &a32);
    B0 = v0 + 2.0 * B0 + 2.0 * V0;
    B1 = v1 + 2.0 * B1 + 2.0 * V1;
    B2 = v2 + 2.0 * B2 + 2.0 * V2;
    /* stage 4 */
    Q0 = q0 + h * V0; Q1 = q1 + h * V1; Q2 = q2 + h * V2;
    V0 = v0 + h * a30; V1 = v1 + h * a31; V2 = v2 + h * a32;
    stage(p, Kx, Q0, Q1, Q2, V0, V1, V2, tau0, tau1, tau2, env_x, env_y, in_soil,
          &a40, &a41, &a42);
    nq0 = q0 + h6 * (B0 + V0);
    nq1 = q1 + h6 * (B1 + V1);
    nq2 = q2 + h6 * (B2 + V2);
    nv0 = v0 + h6 * (a10 + 2.0 * a20 + 2.0 * a30 + a40);
    nv1 = v1 + h6 * (a11 + 2.0 * a21 + 2.0 * a31 + a41);
    nv2 = v2 + h6 * (a12 + 2.0 * a22 + 2.0 * a32 + a42);
    S->work[l] = work + (tau0 * (nq0 - q0) + tau1 * (nq1 - q1) + tau2 * (nq2 - q2));
    S->q0[l] = nq0; S->q1[l] = nq1; S->q2[l] = nq2;
    S->v0[l] = nv0; S->v1[l] = nv1; S->v2[l] = nv2;
    S->tp0[l] = tau0; S->tp1[l] = tau1; S->tp2[l] = tau2;

    /* soil entry / set-point reset / exit, after the step */
    trig_of(nq0, nq1, nq2, &tr);
    S->c0[l] = tr.c0; S->s0[l] = tr.s0; S->c1[l] = tr.c1;
    S->s1[l] = tr.s1; S->c2[l] = tr.c2; S->s2[l] = tr.s2;
    lane_events(p, S, l, k);
}


/* the rare paths, out of line */
NOINLINE static void ik_redo(const Params *p, Lanes *S)
{
    int l;
    for (l = 0; l < W; l++) {
        if (S->ik_redo[l] != 0.0) {
            double t1, t2, t3, cp0, cp1, st2;
            bool ok, gok;
            ik(p, S->ik_x[l], S->ik_y[l], 1, &t1, &t2, &t3, &cp0, &cp1, &st2, &ok, &gok);
            S->qc0[l] = t1;
            S->qc2[l] = t3;
        }
    }
}

NOINLINE static void soil_entry(const Params *p, Lanes *S, int k)
{
    int l;
    for (l = 0; l < W; l++) {
        if (S->enter[l] != 0.0) {
            Trig tr;
            tr.c0 = S->c0[l]; tr.s0 = S->s0[l]; tr.c1 = S->c1[l];
            tr.s1 = S->s1[l]; tr.c2 = S->c2[l]; tr.s2 = S->s2[l];
            plastic_entry(p, &tr, &S->v0[l], &S->v1[l], &S->v2[l]);
            if (!isfinite(S->v0[l] + S->v1[l] + S->v2[l]) && S->status[l] == 0.0) {
                S->status[l] = 1.0;
                S->bad_step[l] = k;
            }
        }
    }
}

/* one step's loops over the lanes; comp is a constant after inlining */
INLINE void step_lanes(const Params *restrict p, Lanes *restrict S, int k, int last,
                       const int comp)
{
    const double t = k * p->dt, in_path = k <= p->n_path ? 1.0 : 0.0;
    double pos, vel;
    int l;
    min_jerk(p, t, &pos, &vel);
#if OMPSIMD
#pragma omp simd
#endif
    for (l = 0; l < W; l++)
        phase_a(p, S, l, k, pos, vel, in_path, comp);
    if (__builtin_expect(any_lane(S->ik_redo), 0))
        ik_redo(p, S);
    if (last)
        return;
#if OMPSIMD
#pragma omp simd
#endif
    for (l = 0; l < W; l++)
        phase_b(p, S, l, k);
    if (__builtin_expect(any_lane(S->enter), 0))
        soil_entry(p, S, k);
}

#if SPLIT
/* ------------------------------------------------------------------------ */
/* -DSPLIT=1|2|3: the same step as fine loops over all W lanes, one per      */
/* phase, the intermediates in per-lane arrays (L1-resident): consecutive    */
/* vector iterations of one small loop are independent lanes, so the         */
/* out-of-order core can overlap them; with the one big loop body of         */
/* step_lanes each vector iteration is one long serial chain.                */
/*   SPLIT=1: one loop per phase (measurement; IK; compliance filter + IK;   */
/*            status and metrics; torque + stage 1; each RK4 stage; the end) */
/*   SPLIT=2: each arm evaluation further split: trig | arm + soil force |   */
/*            LDL^T factor | solve + RK4 accumulation; the end: combine |    */
/*            trig | soil events                                             */
/*   SPLIT=3: as 2, and the arm as H, c, G, tip, J | soil force + added      */
/*            mass, the trig as one sincos per loop, the IK in two loops     */
/* Per lane the arithmetic is step_lanes' (the same expressions in the same  */
/* order): the results are the default build's bits (check_lanes.sh).       */
/* ------------------------------------------------------------------------ */

#define LANE_LOOP for (l = 0; l < W; l++)

typedef struct {
    /* phase A */
    double Fx[W] A64, Fy[W] A64, xd[W] A64, yd[W] A64, xf[W] A64, yf[W] A64;
    double ok[W] A64, gok[W] A64, okc[W] A64, gokc[W] A64;
    /* the IK's first half (SPLIT=3): its inputs and c2, s2, a, b, theta2 */
    double iwx[W] A64, iwy[W] A64, ic2[W] A64, is2[W] A64, ia[W] A64, ib[W] A64, it2[W] A64;
    /* one arm evaluation: trig, M, r, the tip, J, a, F_BK, the factors */
    double tr[6][W] A64; /* c0 s0 c1 s1 c2 s2 */
    double M[6][W] A64;  /* M00 M01 M02 M11 M12 M22 */
    double r[3][W] A64, J[6][W] A64; /* Jx0 Jx1 Jx2 Jy0 Jy1 Jy2 */
    double ax[W] A64, ay[W] A64, fbx[W] A64, fby[W] A64, tx[W] A64, ty[W] A64;
    double L[6][W] A64; /* l10 l20 l21 id0 id1 id2 */
    /* RK4 */
    double tau[3][W] A64, Q[3][W] A64, V[3][W] A64, B[3][W] A64, a[4][3][W] A64;
} Tmp;

/* loops over the lanes (comp, meas, s: constants after inlining) */

/* trig of (q0, q1, q2) into T->tr */
INLINE void loop_trig(const double *restrict q0, const double *restrict q1,
                      const double *restrict q2, double (*restrict tr)[W])
{
    int l;
#if SPLIT >= 3
    LANE_LOOP SINCOS(q0[l], &tr[1][l], &tr[0][l]);
    LANE_LOOP SINCOS(q0[l] + q1[l], &tr[3][l], &tr[2][l]);
    LANE_LOOP SINCOS((q0[l] + q1[l]) + q2[l], &tr[5][l], &tr[4][l]);
#else
    LANE_LOOP {
        Trig t;
        trig_of(q0[l], q1[l], q2[l], &t);
        tr[0][l] = t.c0; tr[1][l] = t.s0; tr[2][l] = t.c1;
        tr[3][l] = t.s1; tr[4][l] = t.c2; tr[5][l] = t.s2;
    }
#endif
}

/* the arm at (trig in tr, velocity v) with lane l's soil: M, r (and for the
 * measurement J, a, F_BK, the tip) into T */
INLINE void loop_arm(const Params *restrict p, const Lanes *restrict S, Tmp *restrict T,
                     const double (*restrict tr)[W], const double *restrict v0,
                     const double *restrict v1, const double *restrict v2, const int meas)
{
    int l;
#if SPLIT >= 3
    LANE_LOOP {
        Trig t;
        Arm o;
        t.c0 = tr[0][l]; t.s0 = tr[1][l]; t.c1 = tr[2][l];
        t.s1 = tr[3][l]; t.c2 = tr[4][l]; t.s2 = tr[5][l];
        arm_hcg(p, &t, v0[l], v1[l], v2[l], &o);
        T->M[0][l] = o.M00; T->M[1][l] = o.M01; T->M[2][l] = o.M02;
        T->M[3][l] = o.M11; T->M[4][l] = o.M12; T->M[5][l] = o.M22;
        T->r[0][l] = o.r0; T->r[1][l] = o.r1; T->r[2][l] = o.r2;
        T->J[0][l] = o.Jx0; T->J[1][l] = o.Jx1; T->J[2][l] = o.Jx2;
        T->J[3][l] = o.Jy0; T->J[4][l] = o.Jy1; T->J[5][l] = o.Jy2;
        T->ax[l] = o.ax; T->ay[l] = o.ay; T->tx[l] = o.tx; T->ty[l] = o.ty;
    }
    LANE_LOOP {
        Arm o;
        o.M00 = T->M[0][l]; o.M01 = T->M[1][l]; o.M02 = T->M[2][l];
        o.M11 = T->M[3][l]; o.M12 = T->M[4][l]; o.M22 = T->M[5][l];
        o.r0 = T->r[0][l]; o.r1 = T->r[1][l]; o.r2 = T->r[2][l];
        o.Jx0 = T->J[0][l]; o.Jx1 = T->J[1][l]; o.Jx2 = T->J[2][l];
        o.Jy0 = T->J[3][l]; o.Jy1 = T->J[4][l]; o.Jy2 = T->J[5][l];
        o.ax = T->ax[l]; o.ay = T->ay[l]; o.tx = T->tx[l]; o.ty = T->ty[l];
        arm_soil(p, S->Kx[l], v0[l], v1[l], v2[l], S->env_x[l], S->env_y[l], S->in_soil[l], &o);
        T->M[0][l] = o.M00; T->M[1][l] = o.M01; T->M[2][l] = o.M02;
        T->M[3][l] = o.M11; T->M[4][l] = o.M12; T->M[5][l] = o.M22;
        T->r[0][l] = o.r0; T->r[1][l] = o.r1; T->r[2][l] = o.r2;
        if (meas) { T->fbx[l] = o.fbx; T->fby[l] = o.fby; }
    }
#else
    LANE_LOOP {
        Trig t;
        Arm o;
        t.c0 = tr[0][l]; t.s0 = tr[1][l]; t.c1 = tr[2][l];
        t.s1 = tr[3][l]; t.c2 = tr[4][l]; t.s2 = tr[5][l];
        arm_hcg(p, &t, v0[l], v1[l], v2[l], &o);
        arm_soil(p, S->Kx[l], v0[l], v1[l], v2[l], S->env_x[l], S->env_y[l], S->in_soil[l], &o);
        T->M[0][l] = o.M00; T->M[1][l] = o.M01; T->M[2][l] = o.M02;
        T->M[3][l] = o.M11; T->M[4][l] = o.M12; T->M[5][l] = o.M22;
        T->r[0][l] = o.r0; T->r[1][l] = o.r1; T->r[2][l] = o.r2;
        if (meas) {
            T->J[0][l] = o.Jx0; T->J[1][l] = o.Jx1; T->J[2][l] = o.Jx2;
            T->J[3][l] = o.Jy0; T->J[4][l] = o.Jy1; T->J[5][l] = o.Jy2;
            T->ax[l] = o.ax; T->ay[l] = o.ay; T->fbx[l] = o.fbx; T->fby[l] = o.fby;
            T->tx[l] = o.tx; T->ty[l] = o.ty;
        }
    }
#endif
}

/* LDL^T of T->M into L */
INLINE void loop_ldl(const Tmp *restrict T, double (*restrict L)[W])
{
    int l;
    LANE_LOOP {
        Dyn d;
        ldl3(T->M[0][l], T->M[1][l], T->M[2][l], T->M[3][l], T->M[4][l], T->M[5][l], &d);
        L[0][l] = d.l10; L[1][l] = d.l20; L[2][l] = d.l21;
        L[3][l] = d.id0; L[4][l] = d.id1; L[5][l] = d.id2;
    }
}

/* after stage s's accelerations a[s-1]: the next stage's (Q, V) (and B), or
 * for s = 4 the new state, the joint work and tau_{k-1} */
INLINE void rk4_update(const Params *restrict p, Lanes *restrict S, Tmp *restrict T, int l,
                       const int s)
{
    const double h = p->h, hh = 0.5 * p->h, h6 = p->h / 6.0;
    const double q0 = S->q0[l], q1 = S->q1[l], q2 = S->q2[l];
    const double v0 = S->v0[l], v1 = S->v1[l], v2 = S->v2[l];
    if (s == 1) {
        T->Q[0][l] = q0 + hh * v0; T->Q[1][l] = q1 + hh * v1; T->Q[2][l] = q2 + hh * v2;
        T->V[0][l] = v0 + hh * T->a[0][0][l]; T->V[1][l] = v1 + hh * T->a[0][1][l];
        T->V[2][l] = v2 + hh * T->a[0][2][l];
    } else if (s == 2) {
        const double B0 = T->V[0][l], B1 = T->V[1][l], B2 = T->V[2][l];
        T->B[0][l] = B0; T->B[1][l] = B1; T->B[2][l] = B2;
        T->Q[0][l] = q0 + hh * B0; T->Q[1][l] = q1 + hh * B1; T->Q[2][l] = q2 + hh * B2;
        T->V[0][l] = v0 + hh * T->a[1][0][l]; T->V[1][l] = v1 + hh * T->a[1][1][l];
        T->V[2][l] = v2 + hh * T->a[1][2][l];
    } else if (s == 3) {
        const double V0 = T->V[0][l], V1 = T->V[1][l], V2 = T->V[2][l];
        T->B[0][l] = v0 + 2.0 * T->B[0][l] + 2.0 * V0;
        T->B[1][l] = v1 + 2.0 * T->B[1][l] + 2.0 * V1;
        T->B[2][l] = v2 + 2.0 * T->B[2][l] + 2.0 * V2;
        T->Q[0][l] = q0 + h * V0; T->Q[1][l] = q1 + h * V1; T->Q[2][l] = q2 + h * V2;
        T->V[0][l] = v0 + h * T->a[2][0][l]; T->V[1][l] = v1 + h * T->a[2][1][l];
        T->V[2][l] = v2 + h * T->a[2][2][l];
    } else {
        const double tau0 = T->tau[0][l], tau1 = T->tau[1][l], tau2 = T->tau[2][l];
        const double nq0 = q0 + h6 * (T->B[0][l] + T->V[0][l]);
        const double nq1 = q1 + h6 * (T->B[1][l] + T->V[1][l]);
        const double nq2 = q2 + h6 * (T->B[2][l] + T->V[2][l]);
        const double nv0 = v0 + h6 * (T->a[0][0][l] + 2.0 * T->a[1][0][l] + 2.0 * T->a[2][0][l] + T->a[3][0][l]);
        const double nv1 = v1 + h6 * (T->a[0][1][l] + 2.0 * T->a[1][1][l] + 2.0 * T->a[2][1][l] + T->a[3][1][l]);
        const double nv2 = v2 + h6 * (T->a[0][2][l] + 2.0 * T->a[1][2][l] + 2.0 * T->a[2][2][l] + T->a[3][2][l]);
        S->work[l] = S->work[l] + (tau0 * (nq0 - q0) + tau1 * (nq1 - q1) + tau2 * (nq2 - q2));
        S->q0[l] = nq0; S->q1[l] = nq1; S->q2[l] = nq2;
        S->v0[l] = nv0; S->v1[l] = nv1; S->v2[l] = nv2;
        S->tp0[l] = tau0; S->tp1[l] = tau1; S->tp2[l] = tau2;
    }
}

/* RK4 stage s = 2, 3, 4 at (T->Q, T->V): a[s-1], then rk4_update */
INLINE void loop_stage(const Params *restrict p, Lanes *restrict S, Tmp *restrict T, const int s)
{
    int l;
#if SPLIT == 1
    LANE_LOOP {
        double a0, a1, a2;
        stage(p, S->Kx[l], T->Q[0][l], T->Q[1][l], T->Q[2][l], T->V[0][l], T->V[1][l],
              T->V[2][l], T->tau[0][l], T->tau[1][l], T->tau[2][l], S->env_x[l], S->env_y[l],
              S->in_soil[l], &a0, &a1, &a2);
        T->a[s - 1][0][l] = a0; T->a[s - 1][1][l] = a1; T->a[s - 1][2][l] = a2;
        rk4_update(p, S, T, l, s);
    }
#else
    loop_trig(T->Q[0], T->Q[1], T->Q[2], T->tr);
    loop_arm(p, S, T, (const double (*)[W])T->tr, T->V[0], T->V[1], T->V[2], 0);
    loop_ldl(T, T->L);
    LANE_LOOP {
        ldl3_solve(T->L[0][l], T->L[1][l], T->L[2][l], T->L[3][l], T->L[4][l], T->L[5][l],
                   T->tau[0][l] - T->r[0][l], T->tau[1][l] - T->r[1][l],
                   T->tau[2][l] - T->r[2][l], &T->a[s - 1][0][l], &T->a[s - 1][1][l],
                   &T->a[s - 1][2][l]);
        rk4_update(p, S, T, l, s);
    }
#endif
}

/* the IK at (x, y) in lane arrays: angles, cp0, cp1, s2 (and ok, gok) */
INLINE void loop_ik(const Params *restrict p, Tmp *restrict T, const double *restrict x,
                    const double *restrict y, double *restrict t1, double *restrict t2,
                    double *restrict t3, double *restrict cp0, double *restrict cp1,
                    double *restrict st2, double *restrict okv, double *restrict gokv)
{
    int l;
#if SPLIT >= 3
    LANE_LOOP {
        bool ok;
        ik_half1(p, x[l], y[l], &T->iwx[l], &T->iwy[l], &T->ic2[l], &T->is2[l], &T->ia[l],
                 &T->ib[l], &T->it2[l], &ok);
        okv[l] = ok ? 1.0 : 0.0;
    }
    LANE_LOOP {
        bool gok;
        double c0, c1;
        ik_half2(p, T->iwx[l], T->iwy[l], T->ia[l], T->ib[l], T->it2[l], &t1[l], &t3[l],
                 &c0, &c1, &gok);
        t2[l] = T->it2[l];
        if (cp0) { cp0[l] = c0; cp1[l] = c1; st2[l] = T->is2[l]; }
        gokv[l] = gok ? 1.0 : 0.0;
    }
#else
    LANE_LOOP {
        bool ok, gok;
        double a1, a2, a3, c0, c1, s2;
        ik(p, x[l], y[l], 0, &a1, &a2, &a3, &c0, &c1, &s2, &ok, &gok);
        t1[l] = a1; t2[l] = a2; t3[l] = a3;
        if (cp0) { cp0[l] = c0; cp1[l] = c1; st2[l] = s2; }
        okv[l] = ok ? 1.0 : 0.0;
        gokv[l] = gok ? 1.0 : 0.0;
    }
#endif
}

INLINE void step_lanes_split(const Params *restrict p, Lanes *restrict S, Tmp *restrict T,
                             int k, int last, const int comp)
{
    const double t = k * p->dt, in_path = k <= p->n_path ? 1.0 : 0.0;
    double pos, vel;
    int l;
    min_jerk(p, t, &pos, &vel);

    /* --- phase A: the measured force at x_k under tau_{k-1} --- */
#if SPLIT == 1
    LANE_LOOP {
        const bool soil = S->in_soil[l] != 0.0;
        double a0, a1, a2, F_x, F_y;
        Trig tr;
        Dyn d1;
        tr.c0 = S->c0[l]; tr.s0 = S->s0[l]; tr.c1 = S->c1[l];
        tr.s1 = S->s1[l]; tr.c2 = S->c2[l]; tr.s2 = S->s2[l];
        dyn_eval(p, S->Kx[l], &tr, S->v0[l], S->v1[l], S->v2[l], S->env_x[l], S->env_y[l],
                 S->in_soil[l], &d1);
        ldl3_solve(d1.l10, d1.l20, d1.l21, d1.id0, d1.id1, d1.id2, S->tp0[l] - d1.r0,
                   S->tp1[l] - d1.r1, S->tp2[l] - d1.r2, &a0, &a1, &a2);
        F_x = p->mx * ((d1.Jx0 * a0 + d1.Jx1 * a1 + d1.Jx2 * a2) + d1.ax) + d1.fbx;
        F_y = p->my * ((d1.Jy0 * a0 + d1.Jy1 * a1 + d1.Jy2 * a2) + d1.ay) + d1.fby;
        T->Fx[l] = soil ? F_x : 0.0;
        T->Fy[l] = soil ? F_y : 0.0;
        S->l10[l] = d1.l10; S->l20[l] = d1.l20; S->l21[l] = d1.l21;
        S->id0[l] = d1.id0; S->id1[l] = d1.id1; S->id2[l] = d1.id2;
        S->r0[l] = d1.r0; S->r1[l] = d1.r1; S->r2[l] = d1.r2;
        T->ty[l] = d1.ty; S->rho_x[l] = d1.tx;
    }
#else
    {
        const double (*trk)[W] = (const double (*)[W])T->tr;
        /* S->c0.. are not laid out as an array of rows: copy (6 W loads) */
        LANE_LOOP {
            T->tr[0][l] = S->c0[l]; T->tr[1][l] = S->s0[l]; T->tr[2][l] = S->c1[l];
            T->tr[3][l] = S->s1[l]; T->tr[4][l] = S->c2[l]; T->tr[5][l] = S->s2[l];
        }
        loop_arm(p, S, T, trk, S->v0, S->v1, S->v2, 1);
    }
    loop_ldl(T, T->L);
    LANE_LOOP {
        const bool soil = S->in_soil[l] != 0.0;
        double a0, a1, a2, F_x, F_y;
        const double r0 = T->r[0][l], r1 = T->r[1][l], r2 = T->r[2][l];
        ldl3_solve(T->L[0][l], T->L[1][l], T->L[2][l], T->L[3][l], T->L[4][l], T->L[5][l],
                   S->tp0[l] - r0, S->tp1[l] - r1, S->tp2[l] - r2, &a0, &a1, &a2);
        F_x = p->mx * ((T->J[0][l] * a0 + T->J[1][l] * a1 + T->J[2][l] * a2) + T->ax[l]) + T->fbx[l];
        F_y = p->my * ((T->J[3][l] * a0 + T->J[4][l] * a1 + T->J[5][l] * a2) + T->ay[l]) + T->fby[l];
        T->Fx[l] = soil ? F_x : 0.0;
        T->Fy[l] = soil ? F_y : 0.0;
        S->l10[l] = T->L[0][l]; S->l20[l] = T->L[1][l]; S->l21[l] = T->L[2][l];
        S->id0[l] = T->L[3][l]; S->id1[l] = T->L[4][l]; S->id2[l] = T->L[5][l];
        S->r0[l] = r0; S->r1[l] = r1; S->r2[l] = r2;
        S->rho_x[l] = T->tx[l];
    }
#endif
    /* the path point and the desired IK and its rates */
    LANE_LOOP {
        const double dxp = S->px1[l] - S->px0[l];
        T->xd[l] = S->px0[l] + dxp * pos;
        T->yd[l] = S->py[l];
    }
    /* pd: the set point is the desired IK's angles (qc = qd) */
    loop_ik(p, T, T->xd, T->yd, S->qc0, S->qc1, S->qc2, T->B[0], T->B[1], T->B[2], T->ok,
            T->gok);
    LANE_LOOP {
        const double dxp = S->px1[l] - S->px0[l];
        const double xd_d = dxp * vel;
        const double kk = xd_d / T->B[2][l];
        S->w0[l] = T->B[1][l] * kk / p->L1;
        S->w1[l] = -T->B[0][l] * kk / p->L2;
    }
    if (comp) {
        LANE_LOOP {
            const double F_x = T->Fx[l], F_y = T->Fy[l];
            double xf, yf;
            accommodation(p, F_x, F_y, &S->fhx[l], &S->fhy[l], &xf, &yf);
            T->xf[l] = xf; T->yf[l] = yf;
            S->ik_x[l] = T->xd[l] - xf; S->ik_y[l] = T->yd[l] - yf;
        }
        loop_ik(p, T, S->ik_x, S->ik_y, S->qc0, S->qc1, S->qc2, 0, 0, 0, T->okc, T->gokc);
    } else {
        LANE_LOOP {
            S->ik_x[l] = T->xd[l]; S->ik_y[l] = T->yd[l];
        }
    }
    /* unreachable / theta1 redo; the metrics of step k */
    LANE_LOOP {
        const bool alive = S->status[l] == 0.0;
        const bool ok = T->ok[l] != 0.0;
        const bool okc = comp ? T->okc[l] != 0.0 : true;
        const bool gok = comp ? true : T->gok[l] != 0.0;
        const bool gokc = comp ? T->gokc[l] != 0.0 : true;
        const double xf = comp ? T->xf[l] : 0.0, yf = comp ? T->yf[l] : 0.0;
        lane_status_metrics(S, l, k, alive, ok & okc, gok & gokc, T->ty[l], T->xd[l], T->yd[l],
                            T->Fx[l], T->Fy[l], xf, yf, in_path);
    }
    if (__builtin_expect(any_lane(S->ik_redo), 0))
        ik_redo(p, S);
    if (last)
        return;

    /* --- phase B: the PD torque, RK4 stage 1 (the measurement's factors) --- */
    LANE_LOOP {
        const double q0 = S->q0[l], q1 = S->q1[l], q2 = S->q2[l];
        const double v0 = S->v0[l], v1 = S->v1[l], v2 = S->v2[l];
        const double w0 = S->w0[l], w1 = S->w1[l];
        const double tau0 = p->kd0 * (w0 - v0) + p->kp0 * (S->qc0[l] - q0);
        const double tau1 = p->kd1 * ((w1 - w0) - v1) + p->kp1 * (S->qc1[l] - q1);
        const double tau2 = p->kd2 * ((0.0 - w1) - v2) + p->kp2 * (S->qc2[l] - q2);
        T->tau[0][l] = tau0; T->tau[1][l] = tau1; T->tau[2][l] = tau2;
        ldl3_solve(S->l10[l], S->l20[l], S->l21[l], S->id0[l], S->id1[l], S->id2[l],
                   tau0 - S->r0[l], tau1 - S->r1[l], tau2 - S->r2[l], &T->a[0][0][l],
                   &T->a[0][1][l], &T->a[0][2][l]);
        rk4_update(p, S, T, l, 1);
    }
    loop_stage(p, S, T, 2);
    loop_stage(p, S, T, 3);
    loop_stage(p, S, T, 4);
    /* trig of q_{k+1}; soil entry / set-point reset / exit */
#if SPLIT == 1
    LANE_LOOP {
        Trig tr;
        trig_of(S->q0[l], S->q1[l], S->q2[l], &tr);
        S->c0[l] = tr.c0; S->s0[l] = tr.s0; S->c1[l] = tr.c1;
        S->s1[l] = tr.s1; S->c2[l] = tr.c2; S->s2[l] = tr.s2;
        lane_events(p, S, l, k);
    }
#else
    loop_trig(S->q0, S->q1, S->q2, T->tr);
    LANE_LOOP {
        S->c0[l] = T->tr[0][l]; S->s0[l] = T->tr[1][l]; S->c1[l] = T->tr[2][l];
        S->s1[l] = T->tr[3][l]; S->c2[l] = T->tr[4][l]; S->s2[l] = T->tr[5][l];
        lane_events(p, S, l, k);
    }
#endif
    if (__builtin_expect(any_lane(S->enter), 0))
        soil_entry(p, S, k);
}
#endif /* SPLIT */

NOINLINE static void run(const Params *restrict p, const double *restrict kx, Lanes *restrict S,
                         Metrics *restrict out)
{
    const int n_steps = p->n_steps;
    int l, k, n_e = 0;
#if SPLIT
    static Tmp Tmp_;
#endif

    memset(S, 0, sizeof *S);
    memset(out, 0, W * sizeof *out);
    for (l = 0; l < W; l++) {
        double q0, q1, t3, cp0, cp1, st2, rho_x, rho_y;
        bool ok, gok;
        Trig tr;
        S->Kx[l] = kx[l];
        S->px0[l] = p->x0; S->px1[l] = p->x1; S->py[l] = p->y_path;
        ik(p, p->x0, p->y_path, 0, &q0, &q1, &t3, &cp0, &cp1, &st2, &ok, &gok);
        if (!gok)
            ik(p, p->x0, p->y_path, 1, &q0, &q1, &t3, &cp0, &cp1, &st2, &ok, &gok);
        if (!ok) {
            S->status[l] = 2.0;
            q0 = q1 = t3 = 0.0;
        }
        S->q0[l] = q0; S->q1[l] = q1; S->q2[l] = t3;
        trig_of(q0, q1, t3, &tr);
        S->c0[l] = tr.c0; S->s0[l] = tr.s0; S->c1[l] = tr.c1;
        S->s1[l] = tr.s1; S->c2[l] = tr.c2; S->s2[l] = tr.s2;
        rho_x = p->L1 * tr.c0 + p->L2 * tr.c1 + p->L3 * tr.c2;
        rho_y = p->L1 * tr.s0 + p->L2 * tr.s1 + p->L3 * tr.s2;
        S->in_soil[l] = rho_y < p->ground_y ? 1.0 : 0.0;
        S->env_x[l] = rho_x; S->env_y[l] = rho_y;
        S->x_des_last[l] = p->x0;
    }
    for (k = 0; k <= n_steps; k++) {
        if (k <= p->n_path)
            n_e++;
#if SPLIT
        if (p->compliance)
            step_lanes_split(p, S, &Tmp_, k, k == n_steps, 1);
        else
            step_lanes_split(p, S, &Tmp_, k, k == n_steps, 0);
#else
        if (p->compliance)
            step_lanes(p, S, k, k == n_steps, 1);
        else
            step_lanes(p, S, k, k == n_steps, 0);
#endif
    }
    for (l = 0; l < W; l++) {
        Metrics *m = &out[l];
        m->status = (int)S->status[l];
        m->bad_step = (int)S->bad_step[l];
        if (m->status)
            continue;
        m->max_depth_err = S->e_max[l];
        m->rms_depth_err = sqrt(S->e_sq[l] / (n_e > 1 ? n_e : 1));
        m->final_x_err = fabs(S->rho_x[l] - S->x_des_last[l]);
        m->peak_fx = S->fmx[l]; m->peak_fy = S->fmy[l];
        m->failures = (int)S->failures[l];
        m->max_xf = S->xfm[l]; m->max_yf = S->yfm[l];
        m->joint_work = S->work[l];
    }
}

/* ------------------------------------------------------------------------ */
/* --test-math: our kernels against glibc, in vectorised loops               */
/* ------------------------------------------------------------------------ */

#define NT 200000

static double ulps(double a, double ref)
{
    double u;
    if (a == ref)
        return 0.0;
    if (!isfinite(a) || !isfinite(ref))
        return INFINITY;
    u = nextafter(fabs(ref), INFINITY) - fabs(ref);
    return fabs(a - ref) / u;
}

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double urand(double lo, double hi)
{
    rng_state ^= rng_state << 13; rng_state ^= rng_state >> 7; rng_state ^= rng_state << 17;
    return lo + (hi - lo) * ((rng_state >> 11) * (1.0 / 9007199254740992.0));
}

static double *ta, *tb, *tc, *td;

NOINLINE static void t_sincos(int n) { int i; for (i = 0; i < n; i++) v_sincos(ta[i], &tc[i], &td[i]); }
NOINLINE static void t_atan2(int n) { int i; for (i = 0; i < n; i++) tc[i] = v_atan2(ta[i], tb[i]); }
NOINLINE static void t_acos(int n) { int i; for (i = 0; i < n; i++) tc[i] = v_acos(ta[i]); }
NOINLINE static void t_exp(int n) { int i; for (i = 0; i < n; i++) tc[i] = v_exp(ta[i]); }

static void report(const char *name, int n, const double *got, const double *ref, double *worst)
{
    double mx = 0.0;
    int i, diff = 0;
    for (i = 0; i < n; i++) {
        const double u = ulps(got[i], ref[i]);
        if (u > mx) mx = u;
        diff += u != 0.0;
    }
    printf("%-28s n %d: max %.3f ulp, %.2f %% differ from glibc\n", name, n, mx,
           100.0 * diff / n);
    if (mx > *worst) *worst = mx;
}

static int test_math(void)
{
    double *ref = malloc(2 * NT * sizeof(double)), *ref2 = ref + NT, worst = 0.0;
    int i;
    ta = malloc(4 * NT * sizeof(double));
    tb = ta + NT; tc = tb + NT; td = tc + NT;
    if (!ta || !ref) return 1;
    /* sin/cos: the arm's range, near multiples of pi/2, and wide */
    for (int pass = 0; pass < 3; pass++) {
        static const char *nm[3] = {"sin,cos [-8, 8]", "sin,cos near k pi/2 (+-1e-6)", "sin,cos [-1e5, 1e5]"};
        for (i = 0; i < NT; i++)
            ta[i] = pass == 0 ? urand(-8.0, 8.0)
                  : pass == 1 ? (double)(int)urand(-6, 7) * M_PI_2 + urand(-1e-6, 1e-6)
                  : urand(-1e5, 1e5);
        t_sincos(NT);
        for (i = 0; i < NT; i++) sincos(ta[i], &ref[i], &ref2[i]);
        report(nm[pass], NT, tc, ref, &worst);
        report(nm[pass], NT, td, ref2, &worst);
    }
    for (i = 0; i < NT; i++) { ta[i] = urand(-3.0, 3.0); tb[i] = urand(-3.0, 3.0); }
    for (i = 0; i < 64; i++) { /* zeros of both signs, x = +-0, y = +-0 */
        tb[i] = (i & 3) == 0 ? 0.0 : (i & 3) == 1 ? -0.0 : (i & 3) == 2 ? 1.0 : -1.0;
        ta[i] = (i & 12) == 0 ? 0.0 : (i & 12) == 4 ? -0.0 : i - 32.0;
    }
    t_atan2(NT);
    for (i = 0; i < NT; i++) ref[i] = atan2(ta[i], tb[i]);
    report("atan2 [-3, 3]^2", NT, tc, ref, &worst);
    for (i = 0; i < NT; i++) { ta[i] = urand(-1.0, 1.0) * exp(urand(-20, 20)); tb[i] = urand(-1.0, 1.0); }
    t_atan2(NT);
    for (i = 0; i < NT; i++) ref[i] = atan2(ta[i], tb[i]);
    report("atan2 ratios e^[-20, 20]", NT, tc, ref, &worst);
    {
        static const double edge[7] = {-1.0, -0.5, -0.0, 0.0, 0.5, 1.0, 0x1p-60};
        for (i = 0; i < NT; i++) ta[i] = i < 7 ? edge[i] : urand(-1.0, 1.0);
    }
    t_acos(NT);
    for (i = 0; i < NT; i++) ref[i] = acos(ta[i]);
    report("acos [-1, 1] (and -1, 0, 1)", NT, tc, ref, &worst);
    for (i = 0; i < NT; i++) ta[i] = urand(-20.0, 5.0);
    t_exp(NT);
    for (i = 0; i < NT; i++) ref[i] = exp(ta[i]);
    report("exp [-20, 5]", NT, tc, ref, &worst);
    for (i = 0; i < NT; i++) ta[i] = urand(-708.0, 709.0);
    t_exp(NT);
    for (i = 0; i < NT; i++) ref[i] = exp(ta[i]);
    report("exp [-708, 709]", NT, tc, ref, &worst);
    printf("worst %.3f ulp\n", worst);
    free(ta); free(ref);
    return worst > 2.0; /* fdlibm's bound is < 1 ulp; allow the reference's own error */
}

/* ------------------------------------------------------------------------ */
/* CLI                                                                       */
/* ------------------------------------------------------------------------ */

static int usage(void)
{
    fprintf(stderr, "usage: excav_lanes pd|compliance [--precise] [--bench N] [--depth M] "
                    "[--same] [--lane L | --all] | --test-math\n");
    return 2;
}

int main(int argc, char **argv)
{
    static Lanes S;
    Params p;
    Metrics m[W];
    double kx[W], depth = 0.15;
    const char *ctrl;
    int precise = 0, bench = 0, same = 0, lane = 0, all = 0, i, comp, bad = 0;

    if (argc == 2 && strcmp(argv[1], "--test-math") == 0)
        return test_math();
    if (argc < 2)
        return usage();
    ctrl = argv[1];
    comp = controller_of(ctrl);
    if (comp < 0)
        return usage();
    for (i = 2; i < argc; i++) {
        if (strcmp(argv[i], "--precise") == 0)
            precise = 1;
        else if (strcmp(argv[i], "--bench") == 0 && i + 1 < argc)
            bench = atoi(argv[++i]);
        else if (strcmp(argv[i], "--depth") == 0 && i + 1 < argc)
            depth = atof(argv[++i]);
        else if (strcmp(argv[i], "--same") == 0)
            same = 1;
        else if (strcmp(argv[i], "--lane") == 0 && i + 1 < argc)
            lane = atoi(argv[++i]);
        else if (strcmp(argv[i], "--all") == 0)
            all = 1;
        else
            return usage();
    }
    if (lane < 0 || lane >= W)
        return usage();
    init_params(&p, comp);
    p.y_path = p.ground_y - depth;
    /* lane l: K_x (1 + 1e-3 l); excav_ref --kx-scale (1 + 1e-3 l) is that dig */
    for (i = 0; i < W; i++)
        kx[i] = same ? p.Kx : p.Kx * (1.0 + 1e-3 * i);

    if (bench > 0) {
        double *cs = malloc(2 * sizeof(double) * (size_t)bench), *ns, med, cmed;
        const double per = (double)W * p.n_steps;
        int r;
        if (!cs) { perror("malloc"); return 1; }
        ns = cs + bench;
        run(&p, kx, &S, m); /* warm-up */
        for (r = 0; r < bench; r++) {
            const double t0 = now_ns(), c0 = cpu_ns();
            run(&p, kx, &S, m);
            cs[r] = (cpu_ns() - c0) / per;
            ns[r] = (now_ns() - t0) / per;
        }
        qsort(ns, (size_t)bench, sizeof(double), cmp_d);
        qsort(cs, (size_t)bench, sizeof(double), cmp_d);
        med = median_sorted(ns, bench);
        cmed = median_sorted(cs, bench);
        print_metrics(&p, ctrl, &m[lane], precise);
        printf("bench           %d runs x %d lanes x %d steps: median %.1f ns/dig-step "
               "(min %.1f, max %.1f), median %.3f ms/run; cpu time median %.1f ns/dig-step\n",
               bench, W, p.n_steps, med, ns[0], ns[bench - 1], med * per * 1e-6, cmed);
        free(cs);
        return m[lane].status != 0;
    }

    run(&p, kx, &S, m);
    if (all) {
        for (i = 0; i < W; i++) {
            printf("# lane %d kx_scale=%.17g\n", i, same ? 1.0 : 1.0 + 1e-3 * i);
            print_metrics(&p, ctrl, &m[i], precise);
            bad |= m[i].status != 0;
        }
        return bad;
    }
    print_metrics(&p, ctrl, &m[lane], precise);
    return m[lane].status != 0;
}

/*
 * excav_common.h -- what the two C yardsticks share outside the physics:
 * the paper-moving parameters (filled in at run time), the trig and metric
 * records and how the metrics are printed, the timers and the controller
 * argument. excav_ref.c (one dig) and excav_lanes.c (W digs in lockstep)
 * include it; each keeps its own port of the step.
 */
#ifndef EXCAV_COMMON_H
#define EXCAV_COMMON_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef NOINLINE
#if defined(__GNUC__)
#define NOINLINE __attribute__((noinline))
#else
#define NOINLINE
#endif
#endif

/* ------------------------------------------------------------------------ */
/* Parameters (runtime values, filled in by init_params: not compile-time    */
/* constants, so the compiler cannot fold the physics away)                  */
/* ------------------------------------------------------------------------ */

typedef struct {
    /* arm (Table 2), link lengths and the per-link body collections */
    double L1, L2, L3, g;
    double W00, W01, W02, W11, W12, W22; /* W_ij = sum_b m_b R_bi R_bj */
    double w0, w1, w2;                   /* w_i  = sum_b m_b R_bi       */
    double I0, I1, I2;                   /* centroidal inertias per link */
    /* soil (Table 3, moving columns, width 1 m) */
    double Kx, Ky, Bx, By, mx, my, ground_y, slope, offset;
    int moving;     /* set point rule: 1 = moving */
    int exit_stage; /* exit_rule == "stage" */
    /* PD */
    double kp0, kp1, kp2, kd0, kd1, kd2;
    /* compliance (Table 1 in mm/N, x 1e-3), tau_f */
    double alx, aly, b0x, b0y, b1x, b1y, b2x, b2y, tau_f, fa, fb;
    /* path */
    double x0, x1, y_path, T, phi3, L3c, L3s;
    int elbow_up;
    /* simulation */
    double dt, h;
    int substeps, n_steps, n_path;
    int compliance;
    double up_sign; /* elbow up: -1, else 1 (the lockstep IK's sign) */
} Params;

/* noinline: the parameters reach run() as memory, as a scenario read at run
 * time would; the compiler cannot fold them into the arithmetic */
NOINLINE static void init_params(Params *p, int compliance)
{
    const double lm[3] = {2.0, 2.0, 0.5};
    const double ll[3] = {1.0, 1.0, 0.2};
    const double jm[3] = {0.75, 0.75, 0.5};
    /* bodies: (mass, centroidal inertia, link k, distance d along link k) */
    const double bm[5] = {lm[0], lm[1], lm[2], jm[1], jm[2]};
    const double bI[5] = {lm[0] * ll[0] * ll[0] / 12.0, lm[1] * ll[1] * ll[1] / 12.0,
                          lm[2] * ll[2] * ll[2] / 12.0, 0.0, 0.0};
    const int bk[5] = {0, 1, 2, 1, 2};
    const double bd[5] = {ll[0] / 2.0, ll[1] / 2.0, ll[2] / 2.0, 0.0, 0.0};
    double Wm[3][3] = {{0}}, w[3] = {0}, I[3] = {0}; /* not W: the lanes macro */
    int b, i, j;

    memset(p, 0, sizeof *p);
    for (b = 0; b < 5; b++) {
        double R[3];
        for (i = 0; i < 3; i++)
            R[i] = i < bk[b] ? ll[i] : (i == bk[b] ? bd[b] : 0.0);
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 3; j++)
                Wm[i][j] += bm[b] * R[i] * R[j];
            w[i] += bm[b] * R[i];
        }
        I[bk[b]] += bI[b];
    }
    p->L1 = ll[0]; p->L2 = ll[1]; p->L3 = ll[2]; p->g = 9.81;
    p->W00 = Wm[0][0]; p->W01 = Wm[0][1]; p->W02 = Wm[0][2];
    p->W11 = Wm[1][1]; p->W12 = Wm[1][2]; p->W22 = Wm[2][2];
    p->w0 = w[0]; p->w1 = w[1]; p->w2 = w[2];
    p->I0 = I[0]; p->I1 = I[1]; p->I2 = I[2];

    p->Kx = 1200.0; p->Ky = 9700.0; p->Bx = 3500.0; p->By = 4000.0;
    p->mx = 200.0; p->my = 0.0;
    p->ground_y = 0.0; p->slope = 0.365; p->offset = 0.00754;
    p->moving = 1; p->exit_stage = 1;

    p->kp0 = 1000.0; p->kp1 = 1000.0; p->kp2 = 300.0;
    p->kd0 = 127.9; p->kd1 = 83.8; p->kd2 = 2.83;

    p->alx = 0.005e-3; p->aly = 0.01e-3;
    p->b0x = 1.0e-3; p->b0y = 26.0e-3;
    p->b1x = 0.9e-3; p->b1y = 23.4e-3;
    p->b2x = 0.04; p->b2y = 0.22;
    p->tau_f = 0.1;

    p->x0 = 1.0; p->x1 = 0.5; p->y_path = p->ground_y - 0.15; p->T = 60.0;
    p->phi3 = -M_PI / 2; p->elbow_up = 1;
    p->up_sign = p->elbow_up ? -1.0 : 1.0;
    p->dt = 1e-3; p->substeps = 1;
    p->h = p->dt / p->substeps;
    p->n_steps = (int)lround((60.0 + 10.0) / p->dt);
    p->n_path = (int)lround(p->T / p->dt);

    p->fa = exp(-p->dt / p->tau_f);
    p->fb = 1.0 - p->fa;
    p->L3c = p->L3 * cos(p->phi3); /* constant bucket angle */
    p->L3s = p->L3 * sin(p->phi3);
    p->compliance = compliance;
}

typedef struct { double c0, s0, c1, s1, c2, s2; } Trig;

typedef struct {
    double max_depth_err, rms_depth_err, final_x_err, peak_fx, peak_fy;
    double max_xf, max_yf, joint_work;
    int failures, status; /* status: 0 ok, 1 diverged, 2 unreachable */
    int bad_step;
} Metrics;

/* "pd" 0, "compliance" 1, anything else -1 */
static int controller_of(const char *name)
{
    if (strcmp(name, "pd") == 0)
        return 0;
    if (strcmp(name, "compliance") == 0)
        return 1;
    return -1;
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static double cpu_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void print_metrics(const Params *p, const char *ctrl, const Metrics *m, int precise)
{
    static const char *st[] = {"ok", "diverged", "unreachable"};
    printf("%-16s%s\n", "scenario", "paper-moving");
    printf("%-16s%s\n", "controller", ctrl);
    if (m->status)
        printf("%-16s%s at t = %.3f s (step %d)\n", "status", st[m->status],
               m->bad_step * p->dt, m->bad_step);
    else
        printf("%-16s%s\n", "status", st[0]);
    if (m->status)
        return;
    printf("%-16s%.4f m   (path phase 0-%g s)\n", "max_depth_err", m->max_depth_err, p->T);
    printf("%-16s%.4f m\n", "rms_depth_err", m->rms_depth_err);
    printf("%-16s%.4f m   (at t = %g s)\n", "final_x_err", m->final_x_err, p->n_steps * p->dt);
    printf("%-16s%.1f N\n", "peak_force_x", m->peak_fx);
    printf("%-16s%.1f N\n", "peak_force_y", m->peak_fy);
    printf("%-16s%d\n", "failures", m->failures);
    printf("%-16s%.4f m\n", "max_x_f", m->max_xf);
    printf("%-16s%.4f m\n", "max_y_f", m->max_yf);
    printf("%-16s%.2f J\n", "joint_work", m->joint_work);
    if (precise) {
        printf("# full precision\n");
        printf("max_depth_err=%.17g\nrms_depth_err=%.17g\nfinal_x_err=%.17g\n",
               m->max_depth_err, m->rms_depth_err, m->final_x_err);
        printf("peak_force_x=%.17g\npeak_force_y=%.17g\nfailures=%d\n",
               m->peak_fx, m->peak_fy, m->failures);
        printf("max_x_f=%.17g\nmax_y_f=%.17g\njoint_work=%.17g\n",
               m->max_xf, m->max_yf, m->joint_work);
    }
}

/* the median of n sorted values */
static double median_sorted(const double *v, int n)
{
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

#endif /* EXCAV_COMMON_H */

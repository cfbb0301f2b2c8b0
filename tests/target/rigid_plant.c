/* The rigid Table 2 test plant in C (see rigid_plant.h). */
#include "rigid_plant.h"

#include <math.h>
#include <string.h>

enum { N = 5 };

static void matmul(double a[N][N], double b[N][N], double out[N][N])
{
    double r[N][N];
    for (int i = 0; i < N; ++i) {
        for (int j = 0; j < N; ++j) {
            double s = 0.0;
            for (int k = 0; k < N; ++k) {
                s += a[i][k] * b[k][j];
            }
            r[i][j] = s;
        }
    }
    memcpy(out, r, sizeof r);
}

/* exp(m) by scaling and squaring: m 2^-s has a 1-norm <= 1/4, where a Taylor
 * series to order 18 is exact to far below a rounding error (0.25^19/19! ~ 1e-29);
 * then s squarings. Only + - * / (and exact scalings by 1/2): no libm. */
static void expm(double m[N][N], double out[N][N])
{
    double norm = 0.0;
    for (int j = 0; j < N; ++j) {
        double col = 0.0;
        for (int i = 0; i < N; ++i) {
            col += fabs(m[i][j]);
        }
        norm = col > norm ? col : norm;
    }
    double scale = 1.0;
    int squarings = 0;
    while (norm * scale > 0.25) {
        scale *= 0.5;
        ++squarings;
    }
    double a[N][N];
    for (int i = 0; i < N; ++i) {
        for (int j = 0; j < N; ++j) {
            a[i][j] = m[i][j] * scale;
        }
    }
    /* Horner: I + a/1 (I + a/2 (I + ... (I + a/18))) */
    double e[N][N];
    memset(e, 0, sizeof e);
    for (int i = 0; i < N; ++i) {
        e[i][i] = 1.0;
    }
    for (int k = 18; k >= 1; --k) {
        double t[N][N];
        matmul(a, e, t);
        for (int i = 0; i < N; ++i) {
            for (int j = 0; j < N; ++j) {
                e[i][j] = (i == j ? 1.0 : 0.0) + t[i][j] / (double)k;
            }
        }
    }
    for (int s = 0; s < squarings; ++s) {
        matmul(e, e, e);
    }
    memcpy(out, e, sizeof e);
}

void rp_table2_defaults(rp_table2_t *p)
{
    p->r_ohm = 7.5;
    p->l_h = 0.0385;
    p->kf_n_per_a = 94.9;
    p->m_kg = 14.9;
    p->ke_v_s_per_m = 0.2;
    p->tpwm_s = 0.1e-3;
}

void rp_init(rp_plant_t *pl, double dt_s, const rp_table2_t *params)
{
    rp_table2_t p;
    if (params != 0) {
        p = *params;
    } else {
        rp_table2_defaults(&p);
    }
    /* the same continuous-time matrix as fwtest::RigidPlant */
    double a[N][N];
    memset(a, 0, sizeof a);
    a[0][0] = -1.0 / p.tpwm_s;
    a[0][4] = 1.0 / p.tpwm_s;
    a[1][0] = 1.0 / p.l_h;
    a[1][1] = -p.r_ohm / p.l_h;
    a[1][2] = -p.ke_v_s_per_m / p.l_h;
    a[2][1] = p.kf_n_per_a / p.m_kg;
    a[3][2] = 1.0;
    for (int i = 0; i < N; ++i) {
        for (int j = 0; j < N; ++j) {
            a[i][j] *= dt_s;
        }
    }
    double e[N][N];
    expm(a, e);
    memset(pl, 0, sizeof *pl);
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
            pl->ad[i][j] = e[i][j];
        }
        pl->bd[i] = e[i][4];
    }
}

void rp_sense(const rp_plant_t *pl, fr_sensors_t *s)
{
    memset(s, 0, sizeof *s);
    s->tick = pl->tick;
    s->valid = 1;
    s->encoder_pos_m = pl->x[3];
    s->current_a = pl->x[1];
    s->aux_pos_m = pl->x[3];
    s->bus_voltage_v = HUGE_VAL;
}

void rp_step(rp_plant_t *pl, const fr_actuation_t *act)
{
    const double u = act->enable ? act->voltage_cmd_v : 0.0;
    double x[4];
    for (int i = 0; i < 4; ++i) { /* one fixed summation order, left to right */
        x[i] = pl->ad[i][0] * pl->x[0] + pl->ad[i][1] * pl->x[1] + pl->ad[i][2] * pl->x[2] +
               pl->ad[i][3] * pl->x[3] + pl->bd[i] * u;
    }
    memcpy(pl->x, x, sizeof x);
    if (!act->enable) { /* switches off: open winding */
        pl->x[0] = 0.0;
        pl->x[1] = 0.0;
    }
    ++pl->tick;
}

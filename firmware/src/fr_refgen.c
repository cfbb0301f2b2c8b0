/* feedrig firmware: reference generator (see fr_refgen.h). */
#include "feedrig/fr_refgen.h"

#include <math.h>

#include "feedrig/fr_params.h"

static const double kTwoPi = 6.283185307179586476925286766559;

int32_t fr_move_check(const fr_move_t *m)
{
    if (m == 0) {
        return FR_E_ARG;
    }
    if (!isfinite(m->amplitude_m) || !isfinite(m->duration_s)) {
        return FR_E_NAN;
    }
    if (!(m->duration_s > 0.0) || fabs(m->amplitude_m) > 10.0) {
        return FR_E_RANGE;
    }
    switch (m->kind) {
    case FR_MOVE_STEP:
    case FR_MOVE_EXCITE:
        return FR_OK;
    case FR_MOVE_SINE:
        if (!isfinite(m->frequency_hz)) {
            return FR_E_NAN;
        }
        return (m->frequency_hz > 0.0 && m->frequency_hz <= 1.0e4) ? FR_OK : FR_E_RANGE;
    case FR_MOVE_TRAPEZOID:
        if (!isfinite(m->v_max_m_s) || !isfinite(m->a_max_m_s2)) {
            return FR_E_NAN;
        }
        return (m->v_max_m_s > 0.0 && m->a_max_m_s2 > 0.0) ? FR_OK : FR_E_RANGE;
    default:
        return FR_E_ARG;
    }
}

/* Trapezoid: accelerate at a to v (or the triangular peak), cruise, brake. */
static void trapezoid(const fr_move_t *m, double t, fr_ref_t *out)
{
    const double dist = fabs(m->amplitude_m);
    const double sgn = m->amplitude_m < 0.0 ? -1.0 : 1.0;
    const double a = m->a_max_m_s2;
    double v = m->v_max_m_s;
    double ta = v / a;                 /* acceleration time */
    double da = 0.5 * a * ta * ta;     /* distance while accelerating */
    double tc;                         /* cruise time */
    if (2.0 * da > dist) {             /* triangular profile */
        ta = sqrt(dist / a);
        v = a * ta;
        da = 0.5 * dist;
        tc = 0.0;
    } else {
        tc = (dist - 2.0 * da) / v;
    }
    double p, vel, acc;
    if (t < ta) {
        p = 0.5 * a * t * t;
        vel = a * t;
        acc = a;
    } else if (t < ta + tc) {
        p = da + v * (t - ta);
        vel = v;
        acc = 0.0;
    } else if (t < 2.0 * ta + tc) {
        const double tb = 2.0 * ta + tc - t; /* time left */
        p = dist - 0.5 * a * tb * tb;
        vel = a * tb;
        acc = -a;
    } else {
        p = dist;
        vel = 0.0;
        acc = 0.0;
    }
    out->pos_m = sgn * p;
    out->vel_m_s = sgn * vel;
    out->acc_m_s2 = sgn * acc;
}

void fr_refgen_sample(const fr_move_t *m, double origin_m, double t_s, fr_ref_t *out)
{
    switch (m->kind) {
    case FR_MOVE_SINE: {
        const double w = kTwoPi * m->frequency_hz;
        const double s = sin(w * t_s);
        const double c = cos(w * t_s);
        out->pos_m = m->amplitude_m * s;
        out->vel_m_s = m->amplitude_m * w * c;
        out->acc_m_s2 = -m->amplitude_m * w * w * s;
        break;
    }
    case FR_MOVE_TRAPEZOID:
        trapezoid(m, t_s, out);
        break;
    case FR_MOVE_EXCITE:
        out->pos_m = 0.0;
        out->vel_m_s = 0.0;
        out->acc_m_s2 = 0.0;
        break;
    case FR_MOVE_STEP:
    default:
        out->pos_m = m->amplitude_m;
        out->vel_m_s = 0.0;
        out->acc_m_s2 = 0.0;
        break;
    }
    out->pos_m += origin_m;
}

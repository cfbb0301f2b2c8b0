/* feedrig firmware: excitation generator (see fr_excite.h). */
#include "feedrig/fr_excite.h"

#include <math.h>
#include <string.h>

#include "feedrig/fr_params.h"

static const double kPi = 3.14159265358979323846264338327950288;

/* Maximal-length LFSR feedback polynomials x^m + ... + 1 (the taps other than m),
 * orders 3..24 (the standard table, e.g. Xilinx XAPP 052). */
static const uint8_t kTaps[FR_EX_PRBS_MAX_ORDER + 1u][4] = {
    [3] = {2, 0, 0, 0},   [4] = {3, 0, 0, 0},    [5] = {3, 0, 0, 0},    [6] = {5, 0, 0, 0},
    [7] = {6, 0, 0, 0},   [8] = {6, 5, 4, 0},    [9] = {5, 0, 0, 0},    [10] = {7, 0, 0, 0},
    [11] = {9, 0, 0, 0},  [12] = {11, 10, 4, 0}, [13] = {12, 11, 8, 0}, [14] = {13, 12, 2, 0},
    [15] = {14, 0, 0, 0}, [16] = {15, 13, 4, 0}, [17] = {14, 0, 0, 0},  [18] = {11, 0, 0, 0},
    [19] = {18, 17, 14, 0}, [20] = {17, 0, 0, 0}, [21] = {19, 0, 0, 0}, [22] = {21, 0, 0, 0},
    [23] = {18, 0, 0, 0}, [24] = {23, 22, 17, 0},
};

uint32_t fr_excite_prbs_clock_ticks(double f_hi_hz, double dt_s)
{
    const double c = floor(1.0 / (2.5 * f_hi_hz * dt_s));
    if (!(c >= 1.0)) {
        return 1u;
    }
    return c > 1.0e6 ? 1000000u : (uint32_t)c;
}

/* The PRBS order m with (2^m - 1) c == period, or 0. */
static uint32_t prbs_order(uint32_t period_ticks, uint32_t clock_ticks)
{
    for (uint32_t m = FR_EX_PRBS_MIN_ORDER; m <= FR_EX_PRBS_MAX_ORDER; ++m) {
        if ((uint64_t)((1u << m) - 1u) * clock_ticks == (uint64_t)period_ticks) {
            return m;
        }
    }
    return 0u;
}

/* DFT bins of the period inside the band: [*k_lo, *k_hi] (empty when k_hi < k_lo). */
static void band_bins(double f_lo_hz, double f_hi_hz, uint32_t period_ticks, double dt_s, uint32_t *k_lo,
                      uint32_t *k_hi)
{
    const double span_s = (double)period_ticks * dt_s;
    double lo = ceil(f_lo_hz * span_s);
    double hi = floor(f_hi_hz * span_s);
    const double top = (double)(period_ticks / 2u) - 1.0; /* below the Nyquist bin */
    if (lo < 1.0) {
        lo = 1.0;
    }
    if (hi > top) {
        hi = top;
    }
    *k_lo = (uint32_t)lo;
    *k_hi = hi >= lo ? (uint32_t)hi : 0u;
}

int32_t fr_excite_check(fr_ex_signal_t signal, double f_lo_hz, double f_hi_hz, uint32_t period_ticks,
                        double dt_s, double point_dt_s)
{
    if (signal == FR_EX_OFF) {
        return FR_OK;
    }
    if (!(f_lo_hz > 0.0 && f_lo_hz < f_hi_hz && f_hi_hz < 0.5 / point_dt_s) || period_ticks < 8u) {
        return FR_E_RANGE;
    }
    switch (signal) {
    case FR_EX_CHIRP:
        return FR_OK;
    case FR_EX_PRBS:
        return prbs_order(period_ticks, fr_excite_prbs_clock_ticks(f_hi_hz, dt_s)) != 0u ? FR_OK
                                                                                         : FR_E_INCONSISTENT;
    case FR_EX_MULTISINE: {
        uint32_t lo, hi;
        band_bins(f_lo_hz, f_hi_hz, period_ticks, dt_s, &lo, &hi);
        return hi >= lo ? FR_OK : FR_E_RANGE;
    }
    default:
        return FR_E_RANGE;
    }
}

static void rewind_period(fr_excite_t *ex)
{
    const fr_excite_design_t *d = &ex->d;
    ex->n = 0u;
    ex->lfsr = d->prbs_order != 0u ? (1u << d->prbs_order) - 1u : 0u;
    ex->bit_ticks = d->prbs_clock_ticks;
    memcpy(ex->c, d->start_c, sizeof(double) * d->n_lines);
    memcpy(ex->s, d->start_s, sizeof(double) * d->n_lines);
}

int32_t fr_excite_design(fr_excite_t *ex, fr_ex_signal_t signal, double amplitude, double f_lo_hz,
                         double f_hi_hz, uint32_t period_ticks, double dt_s)
{
    const int32_t rc = fr_excite_check(signal, f_lo_hz, f_hi_hz, period_ticks, dt_s, dt_s);
    if (rc != FR_OK || signal == FR_EX_OFF) {
        return rc != FR_OK ? rc : FR_E_ARG;
    }
    fr_excite_design_t *d = &ex->d;
    memset(d, 0, sizeof *d);
    d->signal = signal;
    d->period_ticks = period_ticks;
    d->amplitude = amplitude;
    if (signal == FR_EX_CHIRP) {
        const double ln_k = log(f_hi_hz / f_lo_hz);
        d->chirp_scale = 2.0 * kPi * f_lo_hz * (double)period_ticks * dt_s / ln_k;
        d->chirp_rate = ln_k / (double)period_ticks;
    } else if (signal == FR_EX_PRBS) {
        d->prbs_clock_ticks = fr_excite_prbs_clock_ticks(f_hi_hz, dt_s);
        d->prbs_order = prbs_order(period_ticks, d->prbs_clock_ticks);
        const uint32_t m = d->prbs_order;
        uint32_t taps = 1u; /* x^m: bit m - m */
        for (int i = 0; i < 4 && kTaps[m][i] != 0u; ++i) {
            taps |= 1u << (m - kTaps[m][i]);
        }
        d->prbs_taps = taps;
    } else {
        uint32_t lo, hi;
        band_bins(f_lo_hz, f_hi_hz, period_ticks, dt_s, &lo, &hi);
        const uint32_t avail = hi - lo + 1u;
        const uint32_t m = avail < FR_EX_MAX_LINES ? avail : FR_EX_MAX_LINES;
        d->n_lines = m;
        d->line_amp = amplitude / sqrt((double)m);
        uint32_t prev = 0u;
        for (uint32_t j = 0; j < m; ++j) {
            uint32_t k;
            if (avail <= FR_EX_MAX_LINES) {
                k = lo + j;
            } else { /* log-spaced, strictly increasing, ending at hi */
                const double f = m > 1u ? (double)j / (double)(m - 1u) : 0.0;
                k = (uint32_t)floor((double)lo * exp(f * log((double)hi / (double)lo)) + 0.5);
                if (j > 0u && k <= prev) {
                    k = prev + 1u;
                }
            }
            prev = k;
            d->line_bin[j] = k;
            const double w = 2.0 * kPi * (double)k / (double)period_ticks;
            const double phi = -kPi * (double)j * (double)(j + 1u) / (double)m;
            d->rot_c[j] = cos(w);
            d->rot_s[j] = sin(w);
            d->start_c[j] = cos(phi);
            d->start_s[j] = sin(phi);
        }
    }
    rewind_period(ex);
    return FR_OK;
}

static uint32_t parity32(uint32_t v)
{
    v ^= v >> 16;
    v ^= v >> 8;
    v ^= v >> 4;
    v ^= v >> 2;
    v ^= v >> 1;
    return v & 1u;
}

double fr_excite_step(fr_excite_t *ex)
{
    const fr_excite_design_t *d = &ex->d;
    double y;
    switch (d->signal) {
    case FR_EX_CHIRP:
        y = d->amplitude * sin(d->chirp_scale * (exp(d->chirp_rate * (double)ex->n) - 1.0));
        break;
    case FR_EX_PRBS:
        y = (ex->lfsr & 1u) ? d->amplitude : -d->amplitude;
        if (--ex->bit_ticks == 0u) {
            const uint32_t bit = parity32(ex->lfsr & d->prbs_taps);
            ex->lfsr = (ex->lfsr >> 1) | (bit << (d->prbs_order - 1u));
            ex->bit_ticks = d->prbs_clock_ticks;
        }
        break;
    case FR_EX_MULTISINE: {
        double sum = 0.0;
        for (uint32_t j = 0; j < d->n_lines; ++j) {
            const double c = ex->c[j];
            const double s = ex->s[j];
            sum += s;
            ex->c[j] = c * d->rot_c[j] - s * d->rot_s[j];
            ex->s[j] = s * d->rot_c[j] + c * d->rot_s[j];
        }
        y = d->line_amp * sum;
        break;
    }
    case FR_EX_OFF:
    default:
        return 0.0;
    }
    if (++ex->n >= d->period_ticks) {
        rewind_period(ex);
    }
    return y;
}

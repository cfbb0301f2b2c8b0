/*
 * feedrig firmware: the excitation generator of the frequency-response
 * measurement (a drive's "Bode" / "mechanical analysis" function).
 *
 * A periodic signal of `period_ticks` ticks, a pure function of the tick
 * within its period (every period is the same bit for bit, whatever came
 * before), so that averaging over whole periods needs no window and leaks
 * nothing (the host uses a rectangular window of one period):
 *
 *   CHIRP      logarithmic sweep from f_lo to f_hi over one period, peak A:
 *              d[n] = A sin(2 pi f_lo T/ln k (k^(n/N) - 1)),  k = f_hi/f_lo, T = N dt
 *   PRBS       maximal-length pseudo-random binary sequence, +-A, of order m
 *              (2^m - 1 bits) clocked every c ticks: N = (2^m - 1) c, where
 *              c = fr_excite_prbs_clock_ticks(f_hi, dt) puts the first
 *              spectral null at 2.5 f_hi (the band is within 2.4 dB of flat)
 *   MULTISINE  sum of M <= FR_EX_MAX_LINES sines on DFT bins k_j of the period
 *              inside [f_lo, f_hi] (every bin, or M log-spaced bins when the
 *              band holds more), Schroeder phases phi_j = -pi j (j+1) / M,
 *              each of amplitude A / sqrt(M): the RMS is A / sqrt(2), that of a
 *              sine of peak A (the peak is about 1.2 A to 1.7 A)
 *
 * fr_excite_design computes everything (no heap; O(FR_EX_MAX_LINES) libm calls)
 * once when a measurement starts; fr_excite_step costs O(1) per tick for the
 * chirp and PRBS and O(M) multiply-adds for the multisine (each line a unit
 * rotation, re-anchored to its exact start value at every period start).
 */
#ifndef FEEDRIG_FR_EXCITE_H
#define FEEDRIG_FR_EXCITE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Multisine lines at most (48 bytes of axis state each); a small target may build with
 * -DFR_EX_MAX_LINES=n (the Cortex-M build: 8, see docs/target.md), as FR_TRACE_CAPACITY. */
#ifndef FR_EX_MAX_LINES
#define FR_EX_MAX_LINES 1024u
#endif
#define FR_EX_PRBS_MIN_ORDER 3u
#define FR_EX_PRBS_MAX_ORDER 24u

/* Parameter ex_signal (0: no excitation; an excitation move is refused). */
typedef enum { FR_EX_OFF = 0, FR_EX_CHIRP = 1, FR_EX_PRBS = 2, FR_EX_MULTISINE = 3 } fr_ex_signal_t;
/* Parameter ex_point: where the excitation is added. */
typedef enum {
    FR_EX_AT_CURRENT = 0,  /* to the current setpoint i_cmd [A] (the speed loop's output) */
    FR_EX_AT_SPEED = 1,    /* to the speed setpoint v_cmd [m/s] (the position loop's output) */
    FR_EX_AT_POSITION = 2  /* to the position reference r [m] */
} fr_ex_point_t;
/* Parameter ex_open: loops opened during the measurement (their outputs replaced by 0). */
typedef enum {
    FR_EX_LOOPS_CLOSED = 0, /* every loop closed */
    FR_EX_OPEN_POSITION = 1, /* the position loop open: v_cmd = 0 (+ excitation at the speed point) */
    FR_EX_OPEN_SPEED = 2     /* position and speed loops open: i_cmd = the excitation alone */
} fr_ex_open_t;

typedef struct {
    fr_ex_signal_t signal;
    uint32_t period_ticks;   /* N */
    double amplitude;        /* A, in the injection point's unit */
    /* chirp */
    double chirp_scale;      /* 2 pi f_lo T / ln k [rad] */
    double chirp_rate;       /* ln k / N [1/tick] */
    /* prbs */
    uint32_t prbs_order, prbs_clock_ticks, prbs_taps;
    /* multisine */
    uint32_t n_lines;
    double line_amp;
    uint32_t line_bin[FR_EX_MAX_LINES];
    double rot_c[FR_EX_MAX_LINES], rot_s[FR_EX_MAX_LINES];   /* cos, sin of 2 pi k_j / N */
    double start_c[FR_EX_MAX_LINES], start_s[FR_EX_MAX_LINES]; /* cos, sin of phi_j */
} fr_excite_design_t;

typedef struct {
    fr_excite_design_t d;
    uint32_t n;              /* tick within the period */
    uint32_t lfsr;           /* PRBS register */
    uint32_t bit_ticks;      /* ticks left in the current PRBS bit */
    double c[FR_EX_MAX_LINES], s[FR_EX_MAX_LINES]; /* multisine line states */
} fr_excite_t;

/* PRBS bit clock for a band up to f_hi_hz at tick dt_s: max(1, floor(1 / (2.5 f_hi dt))) ticks. */
uint32_t fr_excite_prbs_clock_ticks(double f_hi_hz, double dt_s);

/* Checks a design: FR_OK, FR_E_RANGE (f_hi_hz not below the Nyquist frequency
 * 0.5 / point_dt_s, f_lo >= f_hi, a period shorter than 8 ticks, a multisine
 * band holding no DFT bin of the period) or FR_E_INCONSISTENT (a PRBS period
 * that is not (2^m - 1) c for an order m in [3, 24]). point_dt_s is the period
 * of the loop at the injection point (>= dt_s). */
int32_t fr_excite_check(fr_ex_signal_t signal, double f_lo_hz, double f_hi_hz, uint32_t period_ticks,
                        double dt_s, double point_dt_s);

/* Designs the generator (after fr_excite_check) and rewinds it to tick 0 of a period. */
int32_t fr_excite_design(fr_excite_t *ex, fr_ex_signal_t signal, double amplitude, double f_lo_hz,
                         double f_hi_hz, uint32_t period_ticks, double dt_s);

/* The value for this tick; then advances one tick. */
double fr_excite_step(fr_excite_t *ex);

#ifdef __cplusplus
}
#endif

#endif /* FEEDRIG_FR_EXCITE_H */

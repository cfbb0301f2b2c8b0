/*
 * feedrig firmware: one servo axis. The public surface of the firmware core.
 *
 *   fr_axis_t ax;                      caller-owned storage, no heap
 *   fr_axis_init(&ax, &params);        params validated, axis DISABLED
 *   loop every tick:
 *       fr_axis_step(&ax, &sensors, &actuation);
 *   between ticks (from the comms side): fr_axis_stage_params / set_gains,
 *   enable / disable / start_move / clear_faults, trace arm and read-out.
 *
 * Cascade (paper Fig. 8), outer to inner, each loop at its divider of the tick:
 *   position P:  v_cmd = K_p (r - K_pf x) + kvff dr/dt, clamped to +-v_limit
 *   speed PI:    i_cmd = F_i(PI_v(v_cmd - v_fb) + kaff d2r/dt2), clamped to +-i_limit
 *                v_fb  = F_v(K_vf/(T_vf s + 1) applied to the encoder difference speed)
 *                F_i, F_v: two biquads each (i_filt1/2, v_filt1/2: low-pass or notch, off by
 *                default, when they pass their input through unchanged; docs/filters.md)
 *   current PI:  u_c = PI_i(i_cmd - i_fb), i_fb = K_a/(T_if s + 1) i
 *   modulator:   u = K_PWM u_c clamped to +-min(u_limit, bus); duty = u / bus in [-1, 1]
 *                (0 for an ideal, infinite bus); saturation at the bus is the
 *                FR_LIMIT_DUTY event; on-time per carrier period t_on = |duty| T_PWM
 *                (T_PWM = tpwm_s). The inverter's lag (the paper's T_PWM first-order
 *                lag) is plant dynamics, modelled in the plant, not here.
 *
 * States: DISABLED -> ENABLED (holding) -> RUNNING (test move) -> ENABLED;
 * any state -> FAULT on a fault (latched; output off on the same tick);
 * FAULT -> DISABLED by clear_faults, which clears the latched faults
 * unconditionally (it does not check that the conditions are gone). The axis
 * checks its fault conditions only while ENABLED or RUNNING (an external fault
 * is latched whenever the port raises it), so a condition that persists latches
 * again on the tick the axis is next enabled, with the output off on that tick.
 * Faults (latched, first one kept) are separate from limit events (a clamp
 * acting), which never overwrite a fault.
 */
#ifndef FEEDRIG_FR_AXIS_H
#define FEEDRIG_FR_AXIS_H

#include <stdint.h>

#include "feedrig/fr_blocks.h"
#include "feedrig/fr_excite.h"
#include "feedrig/fr_io.h"
#include "feedrig/fr_params.h"
#include "feedrig/fr_refgen.h"
#include "feedrig/fr_trace.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FR_FIRMWARE_VERSION "0.1.0"

typedef enum {
    FR_STATE_DISABLED = 0,
    FR_STATE_ENABLED = 1,
    FR_STATE_RUNNING = 2,
    FR_STATE_FAULT = 3
} fr_axis_state_t;

/* Fault bits (latched). */
enum {
    FR_FAULT_OVERCURRENT = 1u << 0,     /* |i_meas| > overcurrent_a */
    FR_FAULT_FOLLOWING_ERROR = 1u << 1, /* |r - x| > following_error_m */
    FR_FAULT_TRAVEL = 1u << 2,          /* x outside [travel_min_m, travel_max_m] */
    FR_FAULT_NONFINITE = 1u << 3,       /* a sensor value or controller state not finite */
    FR_FAULT_WATCHDOG = 1u << 4,        /* watchdog_ticks sensor samples missing in a row */
    FR_FAULT_SEQUENCE = 1u << 5,        /* a sensor sample for the wrong tick */
    FR_FAULT_EXTERNAL = 1u << 6,        /* raised by the port (lost link, bus-off, ...) */
    FR_FAULT_DIVERGED = 1u << 7,        /* the loop left every physical bound (FR_DIVERGED_*) */
    FR_FAULT_FEEDBACK_LOST = 1u << 9    /* raised by the port: no sensor sample for its wall-clock
                                           feedback time-out while samples were expected (the core
                                           has no clock: the port measures and tells it) */
};

/* The divergence guard: bounds no feed axis reaches, checked on every rig whatever its
 * parameters (a rig with no travel window and no current trip, such as the paper's ideal
 * ones, has nothing else to stop a diverging loop before its values overflow: issue 13's
 * gains reached 5.9e110 A in 0.1 s and were reported as a success). It is a divergence
 * detector, not a current limit (that is overcurrent_a), so its bounds lie far above
 * whatever a loop that does not diverge produces even in the ideal model:
 *   |encoder| > FR_DIVERGED_POSITION_M   1 km (the travel window's own range ends there)
 *   |i_meas|  > FR_DIVERGED_CURRENT_A    1 GA: the Table 3 sets peak at 4.6-14.9 kA on the
 *                                        ideal rigs, the feasible trials of the paper-scale
 *                                        tune at up to 0.83 MA, its infeasible ones trip the
 *                                        tuner's envelope by 5.5 MA (so a tune is unchanged) */
#define FR_DIVERGED_POSITION_M 1.0e3
#define FR_DIVERGED_CURRENT_A 1.0e9

/* Limit-event bits (a clamp acting; not faults). */
enum {
    FR_LIMIT_SPEED = 1u << 0,   /* speed command clamped */
    FR_LIMIT_CURRENT = 1u << 1, /* current command clamped */
    FR_LIMIT_VOLTAGE = 1u << 2, /* voltage command clamped by u_limit_v */
    FR_LIMIT_DUTY = 1u << 3     /* duty saturated at +-1 by the bus voltage */
};

/* What the cascade follows while ENABLED (fr_axis_t.setpoint_kind). */
typedef enum {
    FR_SETPOINT_POSITION = 0, /* hold_m: position, speed and current loops closed */
    FR_SETPOINT_SPEED = 1,    /* setpoint_speed_m_s: speed and current loops */
    FR_SETPOINT_CURRENT = 2   /* setpoint_current_a: the current loop alone */
} fr_setpoint_kind_t;

/* Controller intermediates, kept so a trace can show them: every double here
 * and each PI's integ, out_unsat and out (the current PI's out is uc) is a
 * traceable signal (fr_signal_t). */
typedef struct {
    double ref_m, ref_vel_m_s, ref_acc_m_s2;
    double encoder_m, aux_m;
    double pos_err_m;      /* r - K_pf x */
    double v_cmd_m_s;
    double v_est_m_s;      /* encoder difference speed */
    double v_fb_m_s;       /* filtered */
    double v_err_m_s;
    double i_cmd_a;
    double i_meas_a;
    double i_fb_a;         /* filtered */
    double i_err_a;
    double uc;             /* current PI output [u_c units] */
    double u_cmd_v;        /* voltage command after limits [V] */
    double duty;
    double t_on_s;         /* on-time per PWM carrier period, |duty| tpwm_s [s] */
    double x_prev_m;       /* encoder at the last speed-loop run */
    fr_pi_t speed_pi;
    fr_pi_t current_pi;
    double excitation;     /* the excitation added this tick, in its point's unit (A, m/s or m) */
    /* the setpoint and feedback filters (biquads; each output is its input when it is off) */
    double i_sp_a;         /* current setpoint before its filters: speed PI out + feedforward */
    double i_filt1_a;      /* after current setpoint filter 1 */
    double i_filt2_a;      /* after filter 2: the filtered setpoint (before excitation and limit) */
    double v_lag_m_s;      /* speed feedback after the lag K_vf/(T_vf s + 1), before its filters */
    double v_filt1_m_s;    /* after speed feedback filter 1 (filter 2's output is v_fb_m_s) */
    fr_biquad_t i_filt[FR_FILTERS_PER_PATH];
    fr_biquad_t v_filt[FR_FILTERS_PER_PATH];
    double i2t_load;       /* I^2 t thermal load theta [1] (a copy of fr_axis_t.i2t_load, for the trace) */
    double i_limit_eff_a;  /* current command limit in force this tick: i_limit_a, or i2t_continuous_a when derated [A] */
} fr_cascade_t;

/* Coefficients derived from the active parameters (recomputed on apply). */
typedef struct {
    fr_lag_coef_t i_filter, v_filter;
    fr_pi_coef_t speed_pi, current_pi;
    fr_biquad_coef_t i_filt[FR_FILTERS_PER_PATH], v_filt[FR_FILTERS_PER_PATH];
    double speed_dt_s;
    double i2t_a;          /* exp(-tick_s / i2t_tau_s): the thermal load's decay per tick [1] */
    double i2t_b;          /* (1 - i2t_a) / i2t_continuous_a^2 [1/A^2]; 0 when the derating is off */
} fr_derived_t;

typedef struct {
    fr_axis_state_t state;
    uint32_t faults;          /* latched fault bits */
    uint32_t first_fault;     /* the first fault bit that latched */
    uint32_t limits;          /* limit-event bits seen this tick */
    uint32_t limits_seen;     /* limit-event bits seen since the last clear */
    uint32_t limit_ticks;     /* ticks with any limit event since the last clear */
    uint32_t tick;            /* tick of the last sensor sample handled */
    uint32_t ticks_run;       /* ticks stepped since init */
    uint32_t missing;         /* consecutive missing sensor samples */
    uint32_t missing_total;   /* missing sensor samples since init */
    uint8_t tick_synced;      /* 1 once a sensor tick was seen */
    uint32_t params_applied;  /* number of parameter sets applied */
    uint32_t params_refused;  /* number of parameter sets refused */
    /* parameters: active, and the staged set applied at the next tick */
    fr_params_t params;
    fr_params_t pending;
    uint8_t pending_valid;
    fr_derived_t d;
    /* loops */
    fr_cascade_t c;
    uint32_t speed_phase, pos_phase;
    /* test move */
    fr_move_t move;
    double move_origin_m;
    double hold_m;             /* position held while ENABLED */
    /* the set-point a port gives while ENABLED (a test move ignores it): FR_SETPOINT_POSITION
     * (0, the default) holds hold_m; FR_SETPOINT_SPEED runs the speed loop on setpoint_speed_m_s
     * with the position loop open; FR_SETPOINT_CURRENT gives setpoint_current_a to the current
     * setpoint filters with the position and speed loops open. With either of the two the
     * position reference follows the encoder (no following error) and hold_m is kept there, so
     * going back to FR_SETPOINT_POSITION holds where the axis is. */
    uint8_t setpoint_kind;     /* fr_setpoint_kind_t */
    double setpoint_speed_m_s;
    double setpoint_current_a;
    uint32_t move_start_tick;
    uint32_t move_ticks;       /* length of the move [ticks] */
    uint32_t move_elapsed;     /* ticks of the move done */
    uint32_t moves_done;       /* completed test moves */
    uint8_t start_requested;
    uint8_t enable_requested;
    /* frequency-response excitation: on during an FR_MOVE_EXCITE move */
    uint8_t ex_on;
    uint8_t ex_point;          /* fr_ex_point_t of the running measurement */
    uint8_t ex_open;           /* fr_ex_open_t of the running measurement */
    fr_excite_t ex;
    /* I^2 t derating: the motor's thermal load, kept across enable/disable (the
     * winding stays warm) and updated every tick from the measured current */
    double i2t_load;           /* theta [1]: 1 = the steady load of the continuous current */
    uint8_t i2t_derated;       /* 1 while the command is limited to i2t_continuous_a */
    /* scope: byte offsets of the traced signals in `c`, set when armed */
    uint16_t trace_offset[FR_TRACE_MAX_CHANNELS];
    fr_trace_t trace;
} fr_axis_t;

/* Initialises the axis with a parameter set (validated; on failure the axis
 * takes the defaults and the error is returned). */
fr_param_error_t fr_axis_init(fr_axis_t *ax, const fr_params_t *params);

/* Marks the function that runs every tick. GCC and Clang place such functions
 * together (.text.hot), so the tick's code keeps one layout in every program
 * that links the firmware instead of one decided by whatever else is linked
 * beside it (a simulator links it beside the plant's; see LinkedRig::run_ticks).
 * Empty for other compilers. */
#if defined(__GNUC__)
#define FR_TICK_FN __attribute__((hot))
#else
#define FR_TICK_FN
#endif

/* One tick: handle the sensors, run the state machine and the loops, write
 * the actuation (out->tick = in->tick). Pass in->valid = 0 when no sample
 * arrived this tick. */
FR_TICK_FN void fr_axis_step(fr_axis_t *ax, const fr_sensors_t *in, fr_actuation_t *out);

/* Stage a whole parameter set: validated now, applied at the next tick
 * boundary. On error nothing changes and the previous set stays active. */
fr_param_error_t fr_axis_stage_params(fr_axis_t *ax, const fr_params_t *p);
/* Stage the five gains over the current (or already staged) set. */
fr_param_error_t fr_axis_set_gains(fr_axis_t *ax, const fr_gains_t *g);
/* Stage one parameter by id. */
fr_param_error_t fr_axis_set_param(fr_axis_t *ax, int32_t id, double value);
/* The set that the next tick will run with (staged if any, else active). */
const fr_params_t *fr_axis_params(const fr_axis_t *ax);

/* Commands, taking effect at the next tick. Return FR_OK or FR_E_STATE/FR_E_*. */
int32_t fr_axis_enable(fr_axis_t *ax);
int32_t fr_axis_disable(fr_axis_t *ax);
int32_t fr_axis_start_move(fr_axis_t *ax, const fr_move_t *m);
/* FAULT -> DISABLED, the latched fault bits cleared whether or not their
 * conditions persist (a persisting one latches again when the axis is next
 * enabled, output off). No effect in other states. */
int32_t fr_axis_clear_faults(fr_axis_t *ax);
/* Latch a fault the port detected (FR_FAULT_EXTERNAL: lost link, bus-off;
 * FR_FAULT_FEEDBACK_LOST: no sensor sample within the port's wall-clock time-out). */
void fr_axis_raise_fault(fr_axis_t *ax, uint32_t fault_bits);
void fr_axis_clear_limit_events(fr_axis_t *ax);

/* Scope, on the axis' signals; triggered by the next test move's start. */
int32_t fr_axis_trace_arm(fr_axis_t *ax, const fr_trace_config_t *cfg);

/* Names for logs and host tools. */
const char *fr_state_name(fr_axis_state_t s);
const char *fr_fault_name(uint32_t fault_bit);
const char *fr_signal_name(fr_signal_t s);

#ifdef __cplusplus
}
#endif

#endif /* FEEDRIG_FR_AXIS_H */

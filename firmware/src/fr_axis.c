/* feedrig firmware: the axis — state machine, faults, cascade (see fr_axis.h). */
#include "feedrig/fr_axis.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

static uint16_t signal_offset(uint8_t sig);

/* ---- parameters ---------------------------------------------------------- */

static int same_coef(const fr_biquad_coef_t *a, const fr_biquad_coef_t *b)
{
    return a->on == b->on && a->b0 == b->b0 && a->b1 == b->b1 && a->b2 == b->b2 && a->a1 == b->a1 &&
           a->a2 == b->a2;
}

/* Kept out of the tick's hot code: it runs when a parameter set is applied. */
#if defined(__GNUC__)
__attribute__((noinline, cold))
#endif
static void derive(fr_axis_t *ax)
{
    const fr_params_t *p = &ax->params;
    fr_derived_t *d = &ax->d;
    const double dt = p->tick_s;
    d->speed_dt_s = dt * (double)p->speed_div;
    d->i_filter = fr_lag_design(p->ka, p->tif_s, dt);
    d->v_filter = fr_lag_design(p->kvf, p->tvf_s, d->speed_dt_s);
    d->speed_pi = fr_pi_design(p->kv, p->tv_s, d->speed_dt_s, -p->i_limit_a, p->i_limit_a,
                               (fr_aw_mode_t)p->aw_speed, p->aw_tt_speed_s);
    /* the current PI works in u_c units: its limit is the voltage limit / K_PWM
     * (the bus voltage is applied per tick in the modulator) */
    const double uc_lim = p->u_limit_v / p->kpwm;
    d->current_pi = fr_pi_design(p->ki, p->ti_s, dt, -uc_lim, uc_lim,
                                 (fr_aw_mode_t)p->aw_current, p->aw_tt_current_s);
    /* a filter whose coefficients change restarts at rest at its last output, so its output
     * goes on without a jump; an unchanged one keeps its state (a gain change does not disturb
     * the filters) */
    fr_cascade_t *c = &ax->c;
    for (int k = 0; k < 2 * FR_FILTERS_PER_PATH; ++k) {
        const int i = k % FR_FILTERS_PER_PATH;
        const int speed = k >= FR_FILTERS_PER_PATH;
        const fr_filter_params_t *f = speed ? &p->v_filt[i] : &p->i_filt[i];
        fr_biquad_coef_t *dst = speed ? &d->v_filt[i] : &d->i_filt[i];
        const fr_biquad_coef_t q =
            fr_biquad_design((fr_biquad_type_t)f->type, f->f_hz, f->zeta, f->width_hz, f->depth_db, d->speed_dt_s);
        if (!same_coef(&q, dst)) {
            *dst = q;
            const double last = speed ? (i == 0 ? c->v_filt1_m_s : c->v_fb_m_s) : (i == 0 ? c->i_filt1_a : c->i_filt2_a);
            fr_biquad_rest(dst, speed ? &c->v_filt[i] : &c->i_filt[i], last);
        }
    }
    /* I^2 t: theta_k+1 = a theta_k + (1 - a) i^2 / i_c^2, the exact step of
     * theta' = (i^2 / i_c^2 - theta) / tau for i held over the tick */
    d->i2t_a = exp(-dt / p->i2t_tau_s);
    d->i2t_b = isfinite(p->i2t_continuous_a) ? (1.0 - d->i2t_a) / (p->i2t_continuous_a * p->i2t_continuous_a) : 0.0;
}

/* The thermal load from this tick's measured current, and the derating state
 * (on at theta >= 1, off again at theta <= FR_I2T_RELEASE). Off (i2t_b = 0):
 * nothing to do, the load stays 0. */
static void i2t_update(fr_axis_t *ax, double current_a)
{
    if (ax->d.i2t_b == 0.0) {
        ax->i2t_load = 0.0;
        ax->i2t_derated = 0;
        return;
    }
    ax->i2t_load = ax->d.i2t_a * ax->i2t_load + ax->d.i2t_b * current_a * current_a;
    if (ax->i2t_load >= 1.0) {
        ax->i2t_derated = 1;
    } else if (ax->i2t_load <= FR_I2T_RELEASE) {
        ax->i2t_derated = 0;
    }
}

static fr_param_error_t stage(fr_axis_t *ax, const fr_params_t *p)
{
    fr_param_error_t e = fr_params_validate(p);
    if (e.code == FR_OK && ax->state != FR_STATE_DISABLED) {
        /* timing may only change while disabled */
        const fr_param_desc_t *t = fr_param_table();
        for (int i = 0; i < FR_PARAM_COUNT; ++i) {
            if ((t[i].flags & FR_PF_DISABLED_ONLY) &&
                fr_param_get(p, &t[i]) != fr_param_get(&ax->params, &t[i])) {
                e.code = FR_E_STATE;
                e.param = t[i].id;
                break;
            }
        }
    }
    if (e.code != FR_OK) {
        ++ax->params_refused;
        return e;
    }
    ax->pending = *p;
    ax->pending_valid = 1;
    return e;
}

const fr_params_t *fr_axis_params(const fr_axis_t *ax)
{
    return ax->pending_valid ? &ax->pending : &ax->params;
}

fr_param_error_t fr_axis_stage_params(fr_axis_t *ax, const fr_params_t *p)
{
    if (p == 0) {
        fr_param_error_t e = {FR_E_ARG, (fr_param_id_t)0};
        return e;
    }
    return stage(ax, p);
}

fr_param_error_t fr_axis_set_gains(fr_axis_t *ax, const fr_gains_t *g)
{
    fr_params_t p = *fr_axis_params(ax);
    fr_gains_to_params(g, &p);
    return stage(ax, &p);
}

fr_param_error_t fr_axis_set_param(fr_axis_t *ax, int32_t id, double value)
{
    const fr_param_desc_t *d = fr_param_by_id(id);
    if (d == 0) {
        fr_param_error_t e = {FR_E_UNKNOWN, (fr_param_id_t)0};
        ++ax->params_refused;
        return e;
    }
    const int32_t rc = fr_param_check(d, value);
    if (rc != FR_OK) {
        fr_param_error_t e = {rc, d->id};
        ++ax->params_refused;
        return e;
    }
    fr_params_t p = *fr_axis_params(ax);
    fr_param_put(&p, d, value);
    return stage(ax, &p);
}

fr_param_error_t fr_axis_init(fr_axis_t *ax, const fr_params_t *params)
{
    memset(ax, 0, offsetof(fr_axis_t, trace)); /* the trace storage is left alone */
    memset(&ax->trace, 0, offsetof(fr_trace_t, buf));
    fr_param_error_t e = {FR_OK, (fr_param_id_t)0};
    if (params != 0) {
        e = fr_params_validate(params);
    }
    if (params != 0 && e.code == FR_OK) {
        ax->params = *params;
    } else {
        fr_params_defaults(&ax->params);
    }
    derive(ax);
    ax->state = FR_STATE_DISABLED;
    return e;
}

/* ---- commands --------------------------------------------------------------- */

int32_t fr_axis_enable(fr_axis_t *ax)
{
    if (ax->state == FR_STATE_FAULT) {
        return FR_E_STATE;
    }
    if (ax->state == FR_STATE_DISABLED) {
        ax->enable_requested = 1;
    }
    return FR_OK;
}

int32_t fr_axis_disable(fr_axis_t *ax)
{
    if (ax->state != FR_STATE_FAULT) {
        ax->state = FR_STATE_DISABLED;
    }
    ax->enable_requested = 0;
    ax->start_requested = 0;
    return FR_OK;
}

int32_t fr_axis_start_move(fr_axis_t *ax, const fr_move_t *m)
{
    const int32_t rc = fr_move_check(m);
    if (rc != FR_OK) {
        return rc;
    }
    if (ax->state == FR_STATE_RUNNING || ax->start_requested) {
        return FR_E_BUSY;
    }
    if (ax->state != FR_STATE_ENABLED && !ax->enable_requested) {
        return FR_E_STATE;
    }
    if (m->kind == FR_MOVE_EXCITE && fr_axis_params(ax)->ex_signal == FR_EX_OFF) {
        return FR_E_ARG; /* an excitation move needs an excitation (ex_signal) */
    }
    const double ticks = floor(m->duration_s / fr_axis_params(ax)->tick_s + 0.5);
    if (!(ticks >= 1.0 && ticks <= 4.0e9)) {
        return FR_E_RANGE;
    }
    ax->move = *m;
    ax->move_ticks = (uint32_t)ticks;
    ax->start_requested = 1;
    return FR_OK;
}

int32_t fr_axis_clear_faults(fr_axis_t *ax)
{
    if (ax->state != FR_STATE_FAULT) {
        return FR_OK;
    }
    ax->faults = 0;
    ax->first_fault = 0;
    ax->state = FR_STATE_DISABLED;
    ax->missing = 0;
    return FR_OK;
}

static void latch(fr_axis_t *ax, uint32_t bits)
{
    if (bits == 0u) {
        return;
    }
    if (ax->faults == 0u) {
        ax->first_fault = bits & (~bits + 1u); /* lowest set bit */
    }
    ax->faults |= bits;
    ax->state = FR_STATE_FAULT;
    ax->start_requested = 0;
    ax->enable_requested = 0;
}

void fr_axis_raise_fault(fr_axis_t *ax, uint32_t fault_bits) { latch(ax, fault_bits); }

void fr_axis_clear_limit_events(fr_axis_t *ax)
{
    ax->limits_seen = 0;
    ax->limit_ticks = 0;
}

int32_t fr_axis_trace_arm(fr_axis_t *ax, const fr_trace_config_t *cfg)
{
    for (uint32_t c = 0; cfg != 0 && c < cfg->n_channels && c < FR_TRACE_MAX_CHANNELS; ++c) {
        if (cfg->signals[c] == FR_SIG_NONE || cfg->signals[c] >= FR_SIG_COUNT) {
            return FR_E_RANGE;
        }
    }
    const int32_t rc = fr_trace_arm(&ax->trace, cfg);
    if (rc == FR_OK) {
        for (uint32_t c = 0; c < cfg->n_channels; ++c) {
            ax->trace_offset[c] = signal_offset(cfg->signals[c]);
        }
    }
    return rc;
}

/* ---- the tick ------------------------------------------------------------------- */

/* Loops and filters restart from the measured state (bumpless enable). */
static void reset_loops(fr_axis_t *ax, const fr_sensors_t *in)
{
    fr_cascade_t *c = &ax->c;
    memset(c, 0, sizeof *c);
    c->encoder_m = in->encoder_pos_m;
    c->x_prev_m = in->encoder_pos_m;
    c->i_fb_a = ax->params.ka * in->current_a;
    ax->hold_m = in->encoder_pos_m;
    c->ref_m = ax->hold_m;
    ax->speed_phase = 0;
    ax->pos_phase = 0;
    ax->ex_on = 0;
    fr_axis_clear_limit_events(ax); /* limit events are counted per enable */
}

static void cascade(fr_axis_t *ax, const fr_sensors_t *in)
{
    const fr_params_t *p = &ax->params;
    const fr_derived_t *d = &ax->d;
    fr_cascade_t *c = &ax->c;
    uint32_t limits = 0;

    /* current feedback filter, every tick */
    fr_lag_step(&d->i_filter, &c->i_fb_a, in->current_a);

    /* a speed or current set-point from the port (ENABLED only): the position loop is open */
    const uint8_t direct = ax->state == FR_STATE_ENABLED ? ax->setpoint_kind : (uint8_t)FR_SETPOINT_POSITION;

    /* position loop */
    if (direct != FR_SETPOINT_POSITION) {
        c->pos_err_m = 0.0;
        const double v = direct == FR_SETPOINT_SPEED ? ax->setpoint_speed_m_s : 0.0;
        c->v_cmd_m_s = fr_clamp(v, -p->v_limit_m_s, p->v_limit_m_s);
        if (c->v_cmd_m_s != v) {
            limits |= FR_LIMIT_SPEED;
        }
    } else if (ax->pos_phase == 0u) {
        c->pos_err_m = c->ref_m - p->kpf * c->encoder_m;
        double v = p->kp * c->pos_err_m + p->kvff * c->ref_vel_m_s;
        if (ax->ex_on) { /* a frequency-response measurement: open or excite here */
            v = ax->ex_open != FR_EX_LOOPS_CLOSED ? 0.0 : v;
            v += ax->ex_point == FR_EX_AT_SPEED ? c->excitation : 0.0;
        }
        c->v_cmd_m_s = fr_clamp(v, -p->v_limit_m_s, p->v_limit_m_s);
        if (c->v_cmd_m_s != v) {
            limits |= FR_LIMIT_SPEED;
        }
    }
    if (++ax->pos_phase >= p->pos_div) {
        ax->pos_phase = 0;
    }

    /* the current limit in force: the peak limit, or the continuous current while derated */
    c->i2t_load = ax->i2t_load;
    c->i_limit_eff_a = ax->i2t_derated ? p->i2t_continuous_a : p->i_limit_a;

    /* speed loop: encoder difference, filtered, then PI */
    if (ax->speed_phase == 0u) {
        /* the speed PI saturates (and stops integrating) at the limit in force */
        ax->d.speed_pi.lo = -c->i_limit_eff_a;
        ax->d.speed_pi.hi = c->i_limit_eff_a;
        if (ax->i2t_derated) { /* an integral term above the derated limit would only delay recovery */
            c->speed_pi.integ = fr_clamp(c->speed_pi.integ, -c->i_limit_eff_a, c->i_limit_eff_a);
        }
        c->v_est_m_s = (c->encoder_m - c->x_prev_m) / d->speed_dt_s;
        c->x_prev_m = c->encoder_m;
        fr_lag_step(&d->v_filter, &c->v_lag_m_s, c->v_est_m_s);
        c->v_filt1_m_s = fr_biquad_step(&d->v_filt[0], &c->v_filt[0], c->v_lag_m_s);
        c->v_fb_m_s = fr_biquad_step(&d->v_filt[1], &c->v_filt[1], c->v_filt1_m_s);
        c->v_err_m_s = c->v_cmd_m_s - c->v_fb_m_s;
        const double i_ff = p->kaff_a_per_m_s2 * c->ref_acc_m_s2;
        if (direct == FR_SETPOINT_CURRENT) { /* the speed loop open; its integral restarts from the
                                                current set-point, so a change to speed is bumpless */
            c->speed_pi.integ = fr_clamp(ax->setpoint_current_a, -c->i_limit_eff_a, c->i_limit_eff_a);
            c->speed_pi.out_unsat = c->speed_pi.integ;
            c->speed_pi.out = c->speed_pi.integ;
            c->speed_pi.saturated = 0;
            c->i_sp_a = ax->setpoint_current_a;
        } else {
            fr_pi_step(&d->speed_pi, &c->speed_pi, c->v_err_m_s);
            c->i_sp_a = c->speed_pi.out + i_ff;
        }
        c->i_filt1_a = fr_biquad_step(&d->i_filt[0], &c->i_filt[0], c->i_sp_a);
        c->i_filt2_a = fr_biquad_step(&d->i_filt[1], &c->i_filt[1], c->i_filt1_a);
        double i = c->i_filt2_a;
        if (ax->ex_on) {
            i = ax->ex_open == FR_EX_OPEN_SPEED ? 0.0 : i;
            i += ax->ex_point == FR_EX_AT_CURRENT ? c->excitation : 0.0;
        }
        c->i_cmd_a = fr_clamp(i, -c->i_limit_eff_a, c->i_limit_eff_a);
        if (c->speed_pi.saturated || c->i_cmd_a != i) {
            limits |= FR_LIMIT_CURRENT;
        }
    }
    if (++ax->speed_phase >= p->speed_div) {
        ax->speed_phase = 0;
    }

    /* current loop and modulator */
    c->i_err_a = c->i_cmd_a - c->i_fb_a;
    c->uc = fr_pi_step(&d->current_pi, &c->current_pi, c->i_err_a);
    if (c->current_pi.saturated) {
        limits |= FR_LIMIT_VOLTAGE;
    }
    const double bus = in->bus_voltage_v;
    const double u = fr_clamp(p->kpwm * c->uc, -p->u_limit_v, p->u_limit_v);
    c->u_cmd_v = fr_clamp(u, -bus, bus);
    if (c->u_cmd_v != u) {
        limits |= FR_LIMIT_DUTY;
    }
    if (isinf(bus)) { /* an ideal source: no duty to form */
        c->duty = 0.0;
        c->t_on_s = 0.0;
    } else {
        const double duty = c->u_cmd_v / bus;
        c->duty = duty;
        c->t_on_s = fabs(duty) * p->tpwm_s; /* on-time per carrier period */
    }

    ax->limits = limits;
    if (limits != 0u) {
        ax->limits_seen |= limits;
        ++ax->limit_ticks;
    }
}

static uint32_t check_faults(const fr_axis_t *ax, const fr_sensors_t *in)
{
    const fr_params_t *p = &ax->params;
    const fr_cascade_t *c = &ax->c;
    uint32_t f = 0;
    if (fabs(in->current_a) > p->overcurrent_a) {
        f |= FR_FAULT_OVERCURRENT;
    }
    if (fabs(c->ref_m - c->encoder_m) > p->following_error_m) {
        f |= FR_FAULT_FOLLOWING_ERROR;
    }
    if (c->encoder_m < p->travel_min_m || c->encoder_m > p->travel_max_m) {
        f |= FR_FAULT_TRAVEL;
    }
    if (fabs(c->encoder_m) > FR_DIVERGED_POSITION_M || fabs(in->current_a) > FR_DIVERGED_CURRENT_A) {
        f |= FR_FAULT_DIVERGED;
    }
    /* a NaN anywhere in the loop reaches the output or an integrator */
    /* NaN and infinities propagate through the sum (inf - inf is NaN too) */
    /* (v_cmd, i_cmd and duty reach u_cmd_v through clamps that pass NaN on) */
    if (!isfinite(c->u_cmd_v + c->speed_pi.integ + c->current_pi.integ + c->i_fb_a + c->v_fb_m_s)) {
        f |= FR_FAULT_NONFINITE;
    }
    return f;
}

/* Takes in one sensor sample; returns 1 when it is usable (present, finite,
 * a positive bus voltage) and 0 otherwise. */
static int sensors_in(fr_axis_t *ax, const fr_sensors_t *in)
{
    const int active = ax->state == FR_STATE_ENABLED || ax->state == FR_STATE_RUNNING;
    if (!in->valid) {
        ++ax->missing;
        ++ax->missing_total;
        ++ax->tick; /* the tick passed even though its sample did not arrive */
        if (active && ax->missing >= ax->params.watchdog_ticks) {
            latch(ax, FR_FAULT_WATCHDOG);
        }
        return 0;
    }
    if (ax->tick_synced && in->tick != ax->tick + 1u && active) {
        latch(ax, FR_FAULT_SEQUENCE);
    }
    ax->missing = 0;
    ax->tick = in->tick;
    ax->tick_synced = 1;
    if (!isfinite(in->encoder_pos_m + in->current_a) || !(in->bus_voltage_v > 0.0)) {
        if (active) {
            latch(ax, FR_FAULT_NONFINITE);
        }
        return 0;
    }
    ax->c.encoder_m = in->encoder_pos_m;
    ax->c.aux_m = in->aux_pos_m;
    ax->c.i_meas_a = in->current_a;
    return 1;
}

/* Kept out of line (and out of the tick's hot code): a measurement's reference is the
 * held position, plus the excitation when it is added there. */
#if defined(__GNUC__)
__attribute__((noinline, cold))
#endif
static void reference_excite(fr_axis_t *ax)
{
    fr_cascade_t *c = &ax->c;
    c->ref_m = ax->move_origin_m;
    c->ref_vel_m_s = 0.0;
    c->ref_acc_m_s2 = 0.0;
    c->excitation = fr_excite_step(&ax->ex);
    if (ax->ex_point == FR_EX_AT_POSITION) {
        c->ref_m += c->excitation;
    }
}

static void reference(fr_axis_t *ax)
{
    fr_cascade_t *c = &ax->c;
    if (ax->state != FR_STATE_RUNNING) {
        if (ax->setpoint_kind != FR_SETPOINT_POSITION) { /* position loop open: it follows the axis */
            ax->hold_m = c->encoder_m;
        }
        c->ref_m = ax->hold_m;
        c->ref_vel_m_s = 0.0;
        c->ref_acc_m_s2 = 0.0;
        return;
    }
    if (ax->move.kind == FR_MOVE_STEP) { /* the common test: no time function to evaluate */
        c->ref_m = ax->move_origin_m + ax->move.amplitude_m;
        c->ref_vel_m_s = 0.0;
        c->ref_acc_m_s2 = 0.0;
        return;
    }
    if (ax->ex_on) {
        reference_excite(ax);
        return;
    }
    fr_ref_t r;
    fr_refgen_sample(&ax->move, ax->move_origin_m, (double)ax->move_elapsed * ax->params.tick_s,
                     &r);
    c->ref_m = r.pos_m;
    c->ref_vel_m_s = r.vel_m_s;
    c->ref_acc_m_s2 = r.acc_m_s2;
}

/* Byte offset of a signal in fr_cascade_t (signals are validated before). */
static uint16_t signal_offset(uint8_t sig)
{
    size_t off;
    switch ((fr_signal_t)sig) {
    case FR_SIG_ENCODER_M: off = offsetof(fr_cascade_t, encoder_m); break;
    case FR_SIG_AUX_M: off = offsetof(fr_cascade_t, aux_m); break;
    case FR_SIG_POS_ERR_M: off = offsetof(fr_cascade_t, pos_err_m); break;
    case FR_SIG_V_CMD_M_S: off = offsetof(fr_cascade_t, v_cmd_m_s); break;
    case FR_SIG_V_EST_M_S: off = offsetof(fr_cascade_t, v_est_m_s); break;
    case FR_SIG_V_FB_M_S: off = offsetof(fr_cascade_t, v_fb_m_s); break;
    case FR_SIG_I_CMD_A: off = offsetof(fr_cascade_t, i_cmd_a); break;
    case FR_SIG_I_MEAS_A: off = offsetof(fr_cascade_t, i_meas_a); break;
    case FR_SIG_I_FB_A: off = offsetof(fr_cascade_t, i_fb_a); break;
    case FR_SIG_U_CMD_V: off = offsetof(fr_cascade_t, u_cmd_v); break;
    case FR_SIG_DUTY: off = offsetof(fr_cascade_t, duty); break;
    case FR_SIG_SPEED_INTEG_A: off = offsetof(fr_cascade_t, speed_pi) + offsetof(fr_pi_t, integ); break;
    case FR_SIG_CURRENT_INTEG: off = offsetof(fr_cascade_t, current_pi) + offsetof(fr_pi_t, integ); break;
    case FR_SIG_REF_VEL_M_S: off = offsetof(fr_cascade_t, ref_vel_m_s); break;
    case FR_SIG_REF_ACC_M_S2: off = offsetof(fr_cascade_t, ref_acc_m_s2); break;
    case FR_SIG_V_ERR_M_S: off = offsetof(fr_cascade_t, v_err_m_s); break;
    case FR_SIG_SPEED_PI_UNSAT_A: off = offsetof(fr_cascade_t, speed_pi) + offsetof(fr_pi_t, out_unsat); break;
    case FR_SIG_SPEED_PI_OUT_A: off = offsetof(fr_cascade_t, speed_pi) + offsetof(fr_pi_t, out); break;
    case FR_SIG_I_ERR_A: off = offsetof(fr_cascade_t, i_err_a); break;
    case FR_SIG_CURRENT_PI_UNSAT: off = offsetof(fr_cascade_t, current_pi) + offsetof(fr_pi_t, out_unsat); break;
    case FR_SIG_UC: off = offsetof(fr_cascade_t, uc); break;
    case FR_SIG_X_PREV_M: off = offsetof(fr_cascade_t, x_prev_m); break;
    case FR_SIG_T_ON_S: off = offsetof(fr_cascade_t, t_on_s); break;
    case FR_SIG_EXCITATION: off = offsetof(fr_cascade_t, excitation); break;
    case FR_SIG_I_SP_A: off = offsetof(fr_cascade_t, i_sp_a); break;
    case FR_SIG_I_FILT1_A: off = offsetof(fr_cascade_t, i_filt1_a); break;
    case FR_SIG_I_FILT2_A: off = offsetof(fr_cascade_t, i_filt2_a); break;
    case FR_SIG_V_LAG_M_S: off = offsetof(fr_cascade_t, v_lag_m_s); break;
    case FR_SIG_V_FILT1_M_S: off = offsetof(fr_cascade_t, v_filt1_m_s); break;
    case FR_SIG_I2T_LOAD: off = offsetof(fr_cascade_t, i2t_load); break;
    case FR_SIG_I_LIMIT_EFF_A: off = offsetof(fr_cascade_t, i_limit_eff_a); break;
    case FR_SIG_REF_M:
    default: off = offsetof(fr_cascade_t, ref_m); break;
    }
    return (uint16_t)off;
}

_Static_assert(FR_TRACE_MAX_CHANNELS == 8, "record() copies up to 8 channels");

static void record(fr_axis_t *ax)
{
    double *row = fr_trace_next_row(&ax->trace);
    if (row == 0) {
        return;
    }
    const char *base = (const char *)&ax->c;
    const uint16_t *off = ax->trace_offset;
    /* unrolled: one load and one store per channel, no loop bookkeeping */
#define FR_COPY_CHANNEL(i) memcpy(&row[i], base + off[i], sizeof row[i])
    switch (ax->trace.cfg.n_channels) {
    case 8: FR_COPY_CHANNEL(7); /* fallthrough */
    case 7: FR_COPY_CHANNEL(6); /* fallthrough */
    case 6: FR_COPY_CHANNEL(5); /* fallthrough */
    case 5: FR_COPY_CHANNEL(4); /* fallthrough */
    case 4: FR_COPY_CHANNEL(3); /* fallthrough */
    case 3: FR_COPY_CHANNEL(2); /* fallthrough */
    case 2: FR_COPY_CHANNEL(1); /* fallthrough */
    default: FR_COPY_CHANNEL(0); break; /* 1..8 channels: checked when armed */
    }
#undef FR_COPY_CHANNEL
    fr_trace_commit(&ax->trace, ax->tick);
}

/* The measurement starts: the generator designed from the active ex_* parameters
 * (validated when staged) and rewound; the amplitude is the one of its point. */
#if defined(__GNUC__)
__attribute__((noinline, cold))
#endif
static void excite_start(fr_axis_t *ax)
{
    const fr_params_t *p = &ax->params;
    const double amp = p->ex_point == FR_EX_AT_CURRENT ? p->ex_current_a
                       : p->ex_point == FR_EX_AT_SPEED ? p->ex_speed_m_s
                                                       : p->ex_position_m;
    ax->ex_point = (uint8_t)p->ex_point;
    ax->ex_open = (uint8_t)p->ex_open;
    ax->ex_on = fr_excite_design(&ax->ex, (fr_ex_signal_t)p->ex_signal, amp, p->ex_f_lo_hz, p->ex_f_hi_hz,
                                 p->ex_period_ticks, p->tick_s) == FR_OK;
    ax->c.excitation = 0.0;
}

static void output_off(fr_axis_t *ax, fr_actuation_t *out)
{
    ax->c.u_cmd_v = 0.0;
    ax->c.duty = 0.0;
    ax->c.t_on_s = 0.0;
    out->enable = 0;
    out->voltage_cmd_v = 0.0;
    out->duty = 0.0;
}

void fr_axis_step(fr_axis_t *ax, const fr_sensors_t *in, fr_actuation_t *out)
{
    if (ax->pending_valid) { /* the staged set becomes active at this tick boundary */
        ax->params = ax->pending;
        ax->pending_valid = 0;
        ++ax->params_applied;
        derive(ax);
        /* an integral term outside a lowered limit would only delay recovery */
        ax->c.speed_pi.integ = fr_clamp(ax->c.speed_pi.integ, ax->d.speed_pi.lo, ax->d.speed_pi.hi);
        ax->c.current_pi.integ =
            fr_clamp(ax->c.current_pi.integ, ax->d.current_pi.lo, ax->d.current_pi.hi);
    }
    ++ax->ticks_run;
    const int usable = sensors_in(ax, in);
    out->tick = ax->tick;
    if (usable) { /* the winding heats and cools whatever the state (disabled: i ~ 0) */
        i2t_update(ax, in->current_a);
    }

    if (ax->state == FR_STATE_DISABLED && ax->enable_requested && usable) {
        ax->enable_requested = 0;
        reset_loops(ax, in);
        ax->state = FR_STATE_ENABLED;
    }
    if (ax->state == FR_STATE_ENABLED && ax->start_requested) {
        ax->start_requested = 0;
        ax->move_origin_m = ax->hold_m;
        ax->move_start_tick = ax->tick;
        ax->move_elapsed = 0;
        ax->state = FR_STATE_RUNNING;
        if (ax->move.kind == FR_MOVE_EXCITE) {
            excite_start(ax);
        }
        fr_trace_trigger(&ax->trace, ax->tick);
    }

    if (ax->state == FR_STATE_ENABLED || ax->state == FR_STATE_RUNNING) {
        reference(ax);
        if (usable) {
            cascade(ax, in);
        } /* a missing sample holds the previous command until the watchdog trips */
        latch(ax, check_faults(ax, in));
    }

    if (ax->state == FR_STATE_ENABLED || ax->state == FR_STATE_RUNNING) {
        out->enable = 1;
        out->voltage_cmd_v = ax->c.u_cmd_v;
        out->duty = ax->c.duty;
    } else {
        output_off(ax, out);
        ax->limits = 0;
    }

    record(ax);
    if (ax->state == FR_STATE_FAULT) {
        fr_trace_stop(&ax->trace); /* the fault ends the capture, its tick included */
    }

    if (ax->state == FR_STATE_RUNNING && ++ax->move_elapsed >= ax->move_ticks) {
        ax->hold_m = ax->ex_on ? ax->move_origin_m : ax->c.ref_m; /* hold the last reference */
        ax->ex_on = 0;
        ax->state = FR_STATE_ENABLED;
        ++ax->moves_done;
    }
}

/* ---- names -------------------------------------------------------------------------- */

const char *fr_state_name(fr_axis_state_t s)
{
    switch (s) {
    case FR_STATE_DISABLED: return "disabled";
    case FR_STATE_ENABLED: return "enabled";
    case FR_STATE_RUNNING: return "running";
    case FR_STATE_FAULT: return "fault";
    default: return "unknown";
    }
}

const char *fr_fault_name(uint32_t fault_bit)
{
    switch (fault_bit) {
    case FR_FAULT_OVERCURRENT: return "overcurrent";
    case FR_FAULT_FOLLOWING_ERROR: return "following_error";
    case FR_FAULT_TRAVEL: return "travel_limit";
    case FR_FAULT_NONFINITE: return "nonfinite";
    case FR_FAULT_WATCHDOG: return "watchdog";
    case FR_FAULT_SEQUENCE: return "tick_sequence";
    case FR_FAULT_EXTERNAL: return "external";
    case FR_FAULT_DIVERGED: return "diverged";
    case FR_FAULT_FEEDBACK_LOST: return "feedback_lost";
    default: return "unknown";
    }
}

const char *fr_signal_name(fr_signal_t s)
{
    static const char *const kNames[FR_SIG_COUNT] = {
        [FR_SIG_NONE] = "none",
        [FR_SIG_REF_M] = "ref_m",
        [FR_SIG_ENCODER_M] = "encoder_m",
        [FR_SIG_AUX_M] = "interferometer_m",
        [FR_SIG_POS_ERR_M] = "pos_err_m",
        [FR_SIG_V_CMD_M_S] = "v_cmd_m_s",
        [FR_SIG_V_EST_M_S] = "v_est_m_s",
        [FR_SIG_V_FB_M_S] = "v_fb_m_s",
        [FR_SIG_I_CMD_A] = "i_cmd_a",
        [FR_SIG_I_MEAS_A] = "i_meas_a",
        [FR_SIG_I_FB_A] = "i_fb_a",
        [FR_SIG_U_CMD_V] = "u_cmd_v",
        [FR_SIG_DUTY] = "duty",
        [FR_SIG_SPEED_INTEG_A] = "speed_integ_a",
        [FR_SIG_CURRENT_INTEG] = "current_integ",
        [FR_SIG_REF_VEL_M_S] = "ref_vel_m_s",
        [FR_SIG_REF_ACC_M_S2] = "ref_acc_m_s2",
        [FR_SIG_V_ERR_M_S] = "v_err_m_s",
        [FR_SIG_SPEED_PI_UNSAT_A] = "speed_pi_unsat_a",
        [FR_SIG_SPEED_PI_OUT_A] = "speed_pi_out_a",
        [FR_SIG_I_ERR_A] = "i_err_a",
        [FR_SIG_CURRENT_PI_UNSAT] = "current_pi_unsat",
        [FR_SIG_UC] = "uc",
        [FR_SIG_X_PREV_M] = "x_prev_m",
        [FR_SIG_T_ON_S] = "t_on_s",
        [FR_SIG_EXCITATION] = "excitation",
        [FR_SIG_I_SP_A] = "i_sp_a",
        [FR_SIG_I_FILT1_A] = "i_filt1_a",
        [FR_SIG_I_FILT2_A] = "i_filt2_a",
        [FR_SIG_V_LAG_M_S] = "v_lag_m_s",
        [FR_SIG_V_FILT1_M_S] = "v_filt1_m_s",
        [FR_SIG_I2T_LOAD] = "i2t_load",
        [FR_SIG_I_LIMIT_EFF_A] = "i_limit_eff_a"};
    /* the ids are on the wire (LCM by name, CANopen by id): appended only */
    _Static_assert(FR_SIG_CURRENT_INTEG == 14 && FR_SIG_T_ON_S == 24 && FR_SIG_EXCITATION == 25 &&
                       FR_SIG_V_FILT1_M_S == 30 && FR_SIG_I2T_LOAD == 31 && FR_SIG_COUNT == 33,
                   "signal ids keep their values; a new signal is appended and named here");
    return ((unsigned)s < (unsigned)FR_SIG_COUNT) ? kNames[s] : "unknown";
}

/* feedrig CANopen port: the CiA 402 drive (see co_drive.h, docs/cia402.md).
 *
 * The device state machine as the profile draws it (transitions 0..16), the option codes
 * of quick stop, shutdown, disable operation, halt and fault reaction, the factor group
 * (user units <-> metres), and the set-point generator of the modes: profile position,
 * profile velocity, homing (current position), cyclic synchronous position, velocity and
 * torque. The firmware core holds the position the port gives it (fr_axis_t.hold_m) while
 * ENABLED, or runs its speed / current loop on the port's set-point in the cyclic synchronous
 * velocity / torque modes (fr_axis_t.setpoint_kind); the test
 * move (mode -16) is the core's own reference generator and the port leaves it alone, so
 * a test move over CAN is the linked rig's bit for bit.
 *
 * Time: the drive's control cycle is the plant's tick (one SYNC + sensor PDO). A ramp
 * (quick stop, halt, a profile move) advances once per tick; a quick stop completes at the
 * tick its ramp reaches standstill.
 */
#include <math.h>
#include <string.h>

#include "co_internal.h"

/* ---- the factor group ------------------------------------------------------------------ */

/* A linear motor has no revolution: one "motor revolution" of 0x608F / 0x6091 is one metre
 * of travel. User units per metre = (shaft revs / motor revs) x (feed / shaft revs). */
static double user_per_m(const co_402_t *p)
{
    return ((double)p->gear_shaft * (double)p->feed) / ((double)p->gear_motor * (double)p->feed_rev);
}

static double pos_sign(const co_402_t *p) { return (p->polarity & 0x80u) ? -1.0 : 1.0; }
static double vel_sign(const co_402_t *p) { return (p->polarity & 0x40u) ? -1.0 : 1.0; }

static int32_t sat_i32(double v)
{
    if (!(v == v)) {
        return 0;
    }
    const double r = floor(v + 0.5);
    if (r >= 2147483647.0) {
        return INT32_MAX;
    }
    if (r <= -2147483648.0) {
        return INT32_MIN;
    }
    return (int32_t)r;
}

int32_t co_402_pos_user(const co_drive_t *d, double x_m)
{
    return sat_i32(pos_sign(&d->p) * (x_m - d->p.zero_m) * user_per_m(&d->p));
}

double co_402_pos_m(const co_drive_t *d, int32_t user)
{
    return d->p.zero_m + (double)user / (pos_sign(&d->p) * user_per_m(&d->p));
}

int32_t co_402_vel_user(const co_drive_t *d, double v_m_s)
{
    return sat_i32(vel_sign(&d->p) * v_m_s * user_per_m(&d->p));
}

double co_402_vel_m_s(const co_drive_t *d, int32_t user)
{
    return (double)user / (vel_sign(&d->p) * user_per_m(&d->p));
}

static double acc_m_s2(const co_drive_t *d, uint32_t user) { return (double)user / user_per_m(&d->p); }

int32_t co_402_pos_increments(const co_drive_t *d, double x_m)
{
    return sat_i32((x_m - d->p.zero_m) * (double)d->p.enc_inc / (double)d->p.enc_rev);
}

/* Torque per mille of the rated torque in amperes: the force is proportional to the current,
 * and the rated torque is the one at the rated current 0x6075. */
double co_402_torque_a(const co_drive_t *d, int32_t permille)
{
    return (double)permille * (double)d->p.rated_ma * 1.0e-6;
}

int16_t co_402_current_permille(const co_drive_t *d, double i_a)
{
    const double v = i_a * 1.0e6 / (double)d->p.rated_ma; /* A / (mA / 1000) x 1000 */
    const int32_t r = sat_i32(v);
    return (int16_t)(r > 32767 ? 32767 : (r < -32768 ? -32768 : r));
}

/* The ticks of the interpolation time period 0x60C2 (at least 1). */
static uint32_t ip_ticks(const co_drive_t *d)
{
    const double tick_s = fr_axis_params(d->ax)->tick_s;
    const double period_s = (double)d->p.ip_units * pow(10.0, (double)d->p.ip_index);
    const double n = floor(period_s / tick_s + 0.5);
    return n >= 1.0 ? (n > 1.0e6 ? 1000000u : (uint32_t)n) : 1u;
}

void co_402_reset(co_drive_t *d)
{
    co_402_t *p = &d->p;
    memset(p, 0, sizeof *p);
    p->qs_option = CO_OPT_QUICK_RAMP;
    p->shutdown_option = CO_OPT_DISABLE;
    p->disable_option = CO_OPT_DISABLE;
    p->halt_option = CO_OPT_SLOW_DOWN;
    p->fault_option = CO_OPT_DISABLE;
    p->enc_inc = 1000000000u; /* 1 nm increments */
    p->enc_rev = 1u;
    p->gear_motor = 1u;
    p->gear_shaft = 1u;
    p->feed = 1000000u;       /* user unit: 1 um */
    p->feed_rev = 1u;
    p->fe_window = 10000u;    /* 10 mm */
    p->fe_timeout_ms = 10u;
    p->pos_window = 10u;      /* 10 um */
    p->pos_window_ms = 0u;
    p->vel_window = 100u;     /* 100 um/s */
    p->vel_window_ms = 0u;
    p->max_profile_vel = 10000000u; /* 10 m/s */
    p->profile_vel = 100000u; /* 0.1 m/s */
    p->profile_acc = 1000000u; /* 1 m/s^2 */
    p->profile_dec = 1000000u;
    p->qs_dec = 10000000u;    /* 10 m/s^2 */
    p->rated_ma = 10000u;     /* 10 A */
    /* the interpolation period: one tick of the drive (SYNC every tick), in us */
    const double tick_us = floor(fr_axis_params(d->ax)->tick_s * 1.0e6 + 0.5);
    p->ip_units = (uint8_t)(tick_us >= 1.0 && tick_us <= 255.0 ? tick_us : 50.0);
    p->ip_index = -6;
    p->homing_method = 37;
}

/* ---- state names and the statusword ---------------------------------------------------- */

const char *co_402_state_name(co_402_state_t s)
{
    switch (s) {
    case CO_402_NOT_READY: return "NOT READY TO SWITCH ON";
    case CO_402_SWITCH_ON_DISABLED: return "SWITCH ON DISABLED";
    case CO_402_READY_TO_SWITCH_ON: return "READY TO SWITCH ON";
    case CO_402_SWITCHED_ON: return "SWITCHED ON";
    case CO_402_OPERATION_ENABLED: return "OPERATION ENABLED";
    case CO_402_QUICK_STOP_ACTIVE: return "QUICK STOP ACTIVE";
    case CO_402_FAULT_REACTION_ACTIVE: return "FAULT REACTION ACTIVE";
    case CO_402_FAULT: return "FAULT";
    default: return "UNKNOWN";
    }
}

static int moving(const co_drive_t *d)
{
    return d->ax->state == FR_STATE_RUNNING || d->ax->start_requested || d->p.sp_v != 0.0;
}

/* Position actual in user units. */
static int32_t pos_actual(const co_drive_t *d) { return co_402_pos_user(d, d->ax->c.encoder_m); }

uint16_t co_drive_statusword(const co_drive_t *d)
{
    static const uint16_t kPattern[] = {0x0000, 0x0040, 0x0021, 0x0023, 0x0027, 0x0007, 0x000F, 0x0008};
    const fr_axis_t *ax = d->ax;
    const co_402_t *p = &d->p;
    uint16_t sw = kPattern[d->s402];
    if (ax->state == FR_STATE_ENABLED || ax->state == FR_STATE_RUNNING) {
        sw |= 0x0010u; /* voltage enabled: the power stage switches */
    }
    if (d->error_passive || d->plant_hb_lost) {
        sw |= 0x0080u; /* warning */
    }
    sw |= 0x0200u; /* remote: the controlword is obeyed */
    if (ax->limits != 0u || p->limit_active) {
        sw |= 0x0800u; /* internal limit active: a clamp of the cascade or a software position limit */
    }
    const int oe = d->s402 == CO_402_OPERATION_ENABLED;
    const int halted = oe && (d->controlword & 0x0100u) && p->stop == CO_STOP_HALT && p->stopped;
    switch (d->mode) {
    case CO_MODE_PP:
        if (halted || (!p->pp_active && !p->pp_buffered && p->win_reached)) {
            sw |= 0x0400u; /* target reached (or halted at standstill) */
        }
        if (p->pp_ack || p->pp_buffered) {
            sw |= 0x1000u; /* set-point acknowledge */
        }
        if (p->following_error) {
            sw |= 0x2000u;
        }
        break;
    case CO_MODE_PV:
        if (halted || (p->stop != CO_STOP_HALT && p->win_reached)) {
            sw |= 0x0400u; /* target velocity reached */
        }
        if (p->sp_v == 0.0) {
            sw |= 0x1000u; /* speed is zero */
        }
        break;
    case CO_MODE_HOMING:
        if (p->homed || halted) {
            sw |= 0x0400u;
        }
        if (p->homed) {
            sw |= 0x1000u; /* homing attained */
        }
        break;
    case CO_MODE_CSP:
        if (oe && p->csp_valid && p->stop == CO_STOP_NONE) {
            sw |= 0x1000u; /* the drive follows the target position */
        }
        if (p->following_error) {
            sw |= 0x2000u;
        }
        break;
    case CO_MODE_CSV:
    case CO_MODE_CST:
        if (oe && p->cyc_valid && p->stop == CO_STOP_NONE) {
            sw |= 0x1000u; /* the drive follows the target velocity / torque */
        }
        break;
    case CO_MODE_TEST_MOVE:
        if (ax->state != FR_STATE_RUNNING && !ax->start_requested) {
            sw |= 0x0400u; /* no test move in progress */
        }
        if (oe && (ax->state == FR_STATE_RUNNING || ax->start_requested)) {
            sw |= 0x1000u; /* test move running */
        }
        break;
    default:
        sw |= 0x0400u;
        break;
    }
    if (d->s402 == CO_402_QUICK_STOP_ACTIVE && p->stopped) {
        sw |= 0x0400u; /* the quick stop reached standstill */
    }
    if (ax->faults & FR_FAULT_FOLLOWING_ERROR) {
        sw |= 0x2000u; /* the firmware's following-error trip */
    }
    return sw;
}

/* ---- the state machine ------------------------------------------------------------------ */

static void record_refusal(co_drive_t *d, int32_t code, uint32_t abort_code)
{
    d->last_code = code;
    d->last_param = 0;
    d->last_value = 0.0;
    d->last_abort = abort_code;
}

static uint32_t start_move(co_drive_t *d)
{
    const int32_t rc = fr_axis_start_move(d->ax, &d->move);
    if (rc == FR_OK) {
        return 0;
    }
    const uint32_t abort_code = (rc == FR_E_STATE || rc == FR_E_BUSY) ? CO_ABORT_STATE : CO_ABORT_VALUE;
    record_refusal(d, rc, abort_code);
    return abort_code;
}

/* Output off: the drive function disabled (the core's DISABLED); the generator forgets. */
static void drive_off(co_drive_t *d)
{
    (void)fr_axis_disable(d->ax);
    d->p.sp_valid = 0;
    d->p.sp_v = 0.0;
    d->p.stop = CO_STOP_NONE;
    d->p.stopped = 0;
    d->p.pp_active = 0;
    d->p.pp_buffered = 0;
    d->p.csp_valid = 0;
    d->p.cyc_valid = 0;
    d->p.fe_ticks = 0;
    d->p.following_error = 0;
    d->p.win_ticks = 0;
}

/* The set-point as it is now, for a ramp to start from: a running test move hands its
 * reference over (position and speed), a holding axis its hold position. */
static void take_over_setpoint(co_drive_t *d)
{
    fr_axis_t *ax = d->ax;
    co_402_t *p = &d->p;
    if (ax->state == FR_STATE_RUNNING) {
        p->sp_m = ax->c.ref_m;
        p->sp_v = ax->c.ref_vel_m_s;
        p->sp_valid = 1;
        ax->ex_on = 0;
        ax->state = FR_STATE_ENABLED; /* the move ends here; the port drives hold_m from now */
        ax->hold_m = p->sp_m;
    } else if (!p->sp_valid) {
        p->sp_m = ax->hold_m;
        p->sp_v = 0.0;
        p->sp_valid = ax->state == FR_STATE_ENABLED;
    }
    ax->start_requested = 0;
}

/* A stop ramp begins (quick stop, halt, a ramped shutdown or disable operation). */
static void begin_stop(co_drive_t *d, uint8_t why, int16_t option)
{
    co_402_t *p = &d->p;
    take_over_setpoint(d);
    p->stop = why;
    p->stop_stay = (uint8_t)(option == CO_OPT_SLOW_DOWN_STAY || option == CO_OPT_QUICK_RAMP_STAY);
    p->stopped = 0;
    if (d->ax->state != FR_STATE_ENABLED) { /* not yet switching (enable pending): nothing moves */
        (void)fr_axis_disable(d->ax);
        p->sp_v = 0.0;
    }
}

static double stop_decel(const co_drive_t *d)
{
    const co_402_t *p = &d->p;
    int16_t opt = CO_OPT_QUICK_RAMP;
    switch (p->stop) {
    case CO_STOP_QUICK: opt = p->qs_option; break;
    case CO_STOP_HALT: opt = p->halt_option; break;
    default: opt = CO_OPT_SLOW_DOWN; break;
    }
    return acc_m_s2(d, (opt == CO_OPT_QUICK_RAMP || opt == CO_OPT_QUICK_RAMP_STAY) ? p->qs_dec : p->profile_dec);
}

static uint32_t enter_operation_enabled(co_drive_t *d)
{
    if (d->ax->state != FR_STATE_ENABLED && fr_axis_enable(d->ax) != FR_OK) {
        record_refusal(d, FR_E_STATE, CO_ABORT_STATE);
        return CO_ABORT_STATE;
    }
    d->p.stop = CO_STOP_NONE;
    d->p.stopped = 0;
    d->p.csp_valid = 0; /* CSP follows a target only once one is written after enabling */
    d->p.cyc_valid = 0; /* so do CSV and CST */
    d->p.cyc_value = 0.0;
    d->p.pp_active = 0;
    d->p.pp_buffered = 0;
    d->p.win_ticks = 0;
    return 0;
}

/* Profile position: controlword bits 4 (new set-point, rising edge), 5 (change set
 * immediately), 6 (relative). */
static void pp_controlword(co_drive_t *d, uint16_t cw, uint16_t prev)
{
    co_402_t *p = &d->p;
    if (!(cw & 0x0010u)) {
        p->pp_ack = 0; /* bit 4 low: the acknowledge goes (unless a set-point is buffered) */
        return;
    }
    if (prev & 0x0010u) {
        return; /* no edge */
    }
    if (p->pp_buffered) {
        return; /* buffer full: the set-point is not taken (bit 12 stays set) */
    }
    take_over_setpoint(d);
    const double here_m = p->sp_valid ? p->sp_m : d->ax->c.encoder_m;
    const double base_m = (cw & 0x0040u) ? (p->pp_active ? p->pp_target_m : here_m) : 0.0;
    double target_m = (cw & 0x0040u) ? base_m + (co_402_pos_m(d, p->target_pos) - p->zero_m)
                                     : co_402_pos_m(d, p->target_pos);
    if (p->sw_min < p->sw_max) { /* a target outside the software position limits is clamped */
        const double lo = co_402_pos_m(d, pos_sign(p) > 0 ? p->sw_min : p->sw_max);
        const double hi = co_402_pos_m(d, pos_sign(p) > 0 ? p->sw_max : p->sw_min);
        if (target_m < lo || target_m > hi) {
            target_m = target_m < lo ? lo : hi;
            p->limit_active = 1;
        }
    }
    p->pp_ack = 1;
    if (!p->pp_active || (cw & 0x0020u)) {
        p->pp_target_m = target_m;
        p->pp_active = 1;
    } else {
        p->pp_next_m = target_m;
        p->pp_buffered = 1;
    }
    p->pp_target_user = co_402_pos_user(d, target_m);
    p->win_ticks = 0;
}

uint32_t co_402_controlword(co_drive_t *d, uint16_t cw)
{
    fr_axis_t *ax = d->ax;
    co_402_t *p = &d->p;
    const uint16_t prev = d->controlword;
    co_402_state_t s = d->s402;
    uint32_t rc = 0;

    if (s == CO_402_FAULT || s == CO_402_FAULT_REACTION_ACTIVE) {
        if (s == CO_402_FAULT && (cw & 0x0080u) && !(prev & 0x0080u)) { /* fault reset (15) */
            (void)fr_axis_clear_faults(ax);
            if (ax->state != FR_STATE_FAULT) {
                d->s402 = CO_402_SWITCH_ON_DISABLED;
                d->faults_reported = 0;
                d->cause = CO_CAUSE_NONE;
                d->error_code = 0;
                co_emcy(d, CO_EMCY_NONE, 0xFF, CO_CAUSE_NONE);
            }
        }
        d->controlword = cw;
        return 0;
    }
    if (cw & 0x0080u) { /* fault reset outside FAULT: no transition */
        d->controlword = cw;
        return 0;
    }
    const int disable_voltage = (cw & 0x0082u) == 0x0000u;
    const int quick_stop = (cw & 0x0086u) == 0x0002u;
    const int shutdown = (cw & 0x0087u) == 0x0006u;
    const int switch_on = (cw & 0x008Fu) == 0x0007u; /* also "disable operation" */
    const int enable_op = (cw & 0x008Fu) == 0x000Fu;

    switch (s) {
    case CO_402_NOT_READY:
    case CO_402_SWITCH_ON_DISABLED:
        if (shutdown) {
            s = CO_402_READY_TO_SWITCH_ON; /* 2 */
        }
        break;
    case CO_402_READY_TO_SWITCH_ON:
        if (disable_voltage || quick_stop) {
            s = CO_402_SWITCH_ON_DISABLED; /* 7 */
        } else if (switch_on) {
            s = CO_402_SWITCHED_ON; /* 3 */
        } else if (enable_op) {
            rc = enter_operation_enabled(d); /* 3 + 4 */
            s = rc == 0u ? CO_402_OPERATION_ENABLED : CO_402_SWITCHED_ON;
        }
        break;
    case CO_402_SWITCHED_ON:
        if (disable_voltage || quick_stop) {
            s = CO_402_SWITCH_ON_DISABLED; /* 10 */
        } else if (shutdown) {
            s = CO_402_READY_TO_SWITCH_ON; /* 6 */
        } else if (enable_op) {
            rc = enter_operation_enabled(d); /* 4 */
            if (rc == 0u) {
                s = CO_402_OPERATION_ENABLED;
            }
        }
        break;
    case CO_402_OPERATION_ENABLED:
        if (disable_voltage) {
            drive_off(d);
            s = CO_402_SWITCH_ON_DISABLED; /* 9 */
        } else if (quick_stop) {
            s = CO_402_QUICK_STOP_ACTIVE; /* 11 */
            if (p->qs_option == CO_OPT_DISABLE) {
                drive_off(d);
                s = CO_402_SWITCH_ON_DISABLED; /* 12 at once */
            } else {
                begin_stop(d, CO_STOP_QUICK, p->qs_option);
            }
        } else if (shutdown) {
            if (p->shutdown_option == CO_OPT_SLOW_DOWN && moving(d)) {
                begin_stop(d, CO_STOP_SHUTDOWN, CO_OPT_SLOW_DOWN); /* 8 when stopped */
            } else {
                drive_off(d);
                s = CO_402_READY_TO_SWITCH_ON; /* 8 */
            }
        } else if (switch_on) {
            if (p->disable_option == CO_OPT_SLOW_DOWN && moving(d)) {
                begin_stop(d, CO_STOP_DISABLE_OP, CO_OPT_SLOW_DOWN); /* 5 when stopped */
            } else {
                drive_off(d);
                s = CO_402_SWITCHED_ON; /* 5 */
            }
        } else if (enable_op) {
            /* mode-specific bits */
            const int halt = (cw & 0x0100u) != 0u;
            if (halt && !(prev & 0x0100u) && d->mode != CO_MODE_CSP && d->mode != CO_MODE_CSV &&
                d->mode != CO_MODE_CST && d->mode != CO_MODE_TEST_MOVE && p->stop == CO_STOP_NONE) {
                begin_stop(d, CO_STOP_HALT, p->halt_option);
            } else if (!halt && p->stop == CO_STOP_HALT) {
                p->stop = CO_STOP_NONE; /* halt released: the mode goes on */
                p->stopped = 0;
            }
            if (d->mode == CO_MODE_TEST_MOVE && (cw & 0x0010u) && !(prev & 0x0010u)) {
                rc = start_move(d); /* bit 4 rising: start the test move */
                if (rc != 0u) {
                    return rc; /* refused: nothing changed, the edge can be given again */
                }
            } else if (d->mode == CO_MODE_PP && p->stop == CO_STOP_NONE) {
                pp_controlword(d, cw, prev);
            } else if (d->mode == CO_MODE_PP && !(cw & 0x0010u)) {
                p->pp_ack = 0;
            } else if (d->mode == CO_MODE_HOMING && (cw & 0x0010u) && !(prev & 0x0010u)) {
                /* methods 35 / 37: the current position is the home position */
                p->zero_m = 0.0;
                const double x = ax->c.encoder_m;
                p->zero_m = x - (double)p->home_offset / (pos_sign(p) * user_per_m(p));
                p->homed = 1;
                p->sp_valid = 0;
            }
        }
        break;
    case CO_402_QUICK_STOP_ACTIVE:
        if (disable_voltage) {
            drive_off(d);
            s = CO_402_SWITCH_ON_DISABLED; /* 12 */
        } else if (enable_op && p->stop_stay) {
            p->stop = CO_STOP_NONE; /* 16: only with the quick stop options that stay (5, 6) */
            p->stopped = 0;
            rc = enter_operation_enabled(d);
            if (rc == 0u) {
                s = CO_402_OPERATION_ENABLED;
            }
        }
        break;
    default: break;
    }
    if (rc != 0u) {
        return rc;
    }
    if (d->mode == CO_MODE_TEST_MOVE && d->s402 != CO_402_OPERATION_ENABLED && (cw & 0x0010u) &&
        !(prev & 0x0010u)) {
        /* bit 4 rising outside OPERATION ENABLED: the test move starts only from there (3 + 4 or 4
         * with the same command enter it first); refused, nothing changes */
        if (s != CO_402_OPERATION_ENABLED) {
            record_refusal(d, FR_E_STATE, CO_ABORT_STATE);
            return CO_ABORT_STATE;
        }
        rc = start_move(d);
        if (rc != 0u) {
            return rc;
        }
    }
    if (d->s402 != CO_402_OPERATION_ENABLED && s == CO_402_OPERATION_ENABLED && d->mode == CO_MODE_PP) {
        pp_controlword(d, cw, (uint16_t)(cw | 0x0010u)); /* no edge on entering: only the ack level */
    }
    d->s402 = s;
    d->controlword = cw;
    return 0;
}

uint32_t co_402_set_mode(co_drive_t *d, int8_t mode)
{
    if (mode != CO_MODE_NONE && mode != CO_MODE_PP && mode != CO_MODE_PV && mode != CO_MODE_HOMING &&
        mode != CO_MODE_CSP && mode != CO_MODE_CSV && mode != CO_MODE_CST && mode != CO_MODE_TEST_MOVE) {
        record_refusal(d, FR_E_RANGE, CO_ABORT_VALUE);
        return CO_ABORT_VALUE;
    }
    if (mode != d->mode && (d->ax->state == FR_STATE_RUNNING || d->ax->start_requested)) {
        record_refusal(d, FR_E_BUSY, CO_ABORT_STATE);
        return CO_ABORT_STATE;
    }
    if (mode != d->mode) {
        co_402_t *p = &d->p;
        p->pp_active = 0; /* the new mode starts from standstill where the demand is */
        p->pp_buffered = 0;
        p->pp_ack = 0;
        p->csp_valid = 0;
        p->cyc_valid = 0;
        p->cyc_value = 0.0;
        p->sp_v = 0.0;
        p->win_ticks = 0;
        p->homed = mode == CO_MODE_HOMING ? 0u : p->homed;
    }
    d->mode = mode;
    return 0;
}

void co_402_target_written(co_drive_t *d, int32_t target)
{
    d->p.target_pos = target;
    if (d->mode == CO_MODE_CSP && d->s402 == CO_402_OPERATION_ENABLED) {
        d->p.csp_valid = 1;
        d->p.csp_new = 1;
    }
}

static void cyclic_written(co_drive_t *d, int8_t mode)
{
    if (d->mode == mode && d->s402 == CO_402_OPERATION_ENABLED) {
        d->p.cyc_valid = 1;
        d->p.cyc_new = 1;
    }
}

void co_402_velocity_written(co_drive_t *d, int32_t target)
{
    d->p.target_vel = target;
    cyclic_written(d, CO_MODE_CSV);
}

void co_402_torque_written(co_drive_t *d, int16_t target)
{
    d->p.target_torque = target;
    cyclic_written(d, CO_MODE_CST);
}

/* The core latched a fault: FAULT REACTION ACTIVE (13), the reaction, FAULT (14). */
void co_402_fault(co_drive_t *d)
{
    d->s402 = CO_402_FAULT_REACTION_ACTIVE; /* 13 */
    /* fault reaction option 0 (the only one: the core turns the output off on the tick it
     * detects the fault, so no ramp can follow): done, 14 */
    d->p.sp_valid = 0;
    d->p.sp_v = 0.0;
    d->p.stop = CO_STOP_NONE;
    d->p.pp_active = 0;
    d->p.pp_buffered = 0;
    d->p.pp_ack = 0;
    d->p.csp_valid = 0;
    d->p.cyc_valid = 0;
    d->s402 = CO_402_FAULT;
}

/* ---- the set-point generator, once per tick ---------------------------------------------- */

/* Travel toward target_m: accelerate with a, cruise at v_max, brake with dec to stop on it.
 * 1 when it is there. */
static int profile_to(co_402_t *p, double target_m, double v_max, double a, double dec, double dt)
{
    const double dist = target_m - p->sp_m;
    const double dir = dist >= 0.0 ? 1.0 : -1.0;
    double v = p->sp_v * dir; /* speed toward the target */
    const double rem = fabs(dist);
    double vn;
    if (v < 0.0) { /* moving away: brake first */
        vn = v + dec * dt;
        if (vn > 0.0) {
            vn = 0.0;
        }
    } else {
        vn = v + a * dt;
        if (vn > v_max) {
            vn = v_max;
        }
        const double vb = sqrt(2.0 * dec * rem); /* the fastest that still stops on the target */
        if (vn > vb) {
            vn = vb;
        }
        if (vn < v - dec * dt) {
            vn = v - dec * dt;
        }
    }
    if (vn >= 0.0 && vn * dt >= rem) {
        p->sp_m = target_m;
        p->sp_v = 0.0;
        return 1;
    }
    p->sp_v = vn * dir;
    p->sp_m += p->sp_v * dt;
    return 0;
}

/* One step of a stop ramp: 1 at standstill. */
static int ramp_down(co_402_t *p, double dec, double dt)
{
    const double v = fabs(p->sp_v);
    if (v <= dec * dt) {
        p->sp_m += 0.5 * p->sp_v * dt;
        p->sp_v = 0.0;
        return 1;
    }
    const double s = p->sp_v > 0.0 ? 1.0 : -1.0;
    p->sp_v = s * (v - dec * dt);
    p->sp_m += p->sp_v * dt;
    return 0;
}

/* Cyclic synchronous velocity / torque: the target taken over at the SYNC (or when written)
 * is reached linearly over the interpolation time period 0x60C2 from the set-point in force;
 * the core's speed / current loop runs on it with the position loop open. At a software
 * position limit a set-point driving further out is refused: the axis holds the limit
 * (bit 11) until the set-point turns back. 1: the core runs on the set-point this tick; 0:
 * it holds the position (p->sp_m). */
static int cyclic_step(co_drive_t *d)
{
    fr_axis_t *ax = d->ax;
    co_402_t *p = &d->p;
    const int velocity = d->mode == CO_MODE_CSV;
    const double to = velocity ? co_402_vel_m_s(d, p->target_vel) : co_402_torque_a(d, p->target_torque);
    if (p->cyc_new) {
        p->cyc_new = 0;
        p->cyc_from = p->cyc_value;
        p->cyc_k = 0;
    }
    const uint32_t n = ip_ticks(d);
    if (p->cyc_k < n) {
        ++p->cyc_k;
    }
    p->cyc_value = p->cyc_k >= n ? to : p->cyc_from + (to - p->cyc_from) * ((double)p->cyc_k / (double)n);
    const double x = ax->c.encoder_m;
    if (p->sw_min < p->sw_max) {
        const double a = co_402_pos_m(d, p->sw_min), b = co_402_pos_m(d, p->sw_max);
        const double lo = a < b ? a : b, hi = a < b ? b : a;
        const int out_lo = (x <= lo || p->cyc_hold < 0) && p->cyc_value < 0.0;
        const int out_hi = (x >= hi || p->cyc_hold > 0) && p->cyc_value > 0.0;
        if (out_lo || out_hi) {
            p->cyc_hold = (int8_t)(out_lo ? -1 : 1);
            p->sp_m = out_lo ? lo : hi;
            p->sp_v = 0.0;
            p->sp_valid = 1;
            p->limit_active = 1;
            ax->hold_m = p->sp_m;
            return 0;
        }
    }
    p->cyc_hold = 0;
    ax->setpoint_kind = (uint8_t)(velocity ? FR_SETPOINT_SPEED : FR_SETPOINT_CURRENT);
    ax->setpoint_speed_m_s = velocity ? p->cyc_value : 0.0;
    ax->setpoint_current_a = velocity ? 0.0 : p->cyc_value;
    /* a stop ramp (quick stop, disable operation, shutdown) takes over from where the axis is */
    p->sp_m = x;
    p->sp_v = velocity ? p->cyc_value : ax->c.v_fb_m_s;
    p->sp_valid = 1;
    ax->hold_m = x;
    return 1;
}

void co_402_before_step(co_drive_t *d)
{
    fr_axis_t *ax = d->ax;
    co_402_t *p = &d->p;
    p->limit_active = 0;
    ax->setpoint_kind = FR_SETPOINT_POSITION; /* unless CSV / CST below says otherwise */
    if (ax->state != FR_STATE_ENABLED ||
        (d->s402 != CO_402_OPERATION_ENABLED && d->s402 != CO_402_QUICK_STOP_ACTIVE)) {
        return;
    }
    const int generated = p->stop != CO_STOP_NONE || d->mode == CO_MODE_PP || d->mode == CO_MODE_PV ||
                          d->mode == CO_MODE_CSP || d->mode == CO_MODE_HOMING || d->mode == CO_MODE_CSV ||
                          d->mode == CO_MODE_CST;
    if (!generated) {
        return; /* test move / no mode: the core holds its own position */
    }
    if (!p->sp_valid) {
        p->sp_m = ax->hold_m;
        p->sp_v = 0.0;
        p->sp_valid = 1;
    }
    const double dt = fr_axis_params(ax)->tick_s;
    if (p->stop != CO_STOP_NONE) {
        if (!p->stopped && ramp_down(p, stop_decel(d), dt)) {
            p->stopped = 1;
        }
    } else if (d->mode == CO_MODE_PP) {
        if (p->pp_active) {
            const double vmax = co_402_vel_m_s(d, (int32_t)(p->profile_vel < p->max_profile_vel ? p->profile_vel
                                                                                                  : p->max_profile_vel));
            if (profile_to(p, p->pp_target_m, fabs(vmax), acc_m_s2(d, p->profile_acc), acc_m_s2(d, p->profile_dec),
                           dt)) {
                p->pp_active = 0;
                if (p->pp_buffered) { /* the buffered set-point starts now */
                    p->pp_buffered = 0;
                    p->pp_target_m = p->pp_next_m;
                    p->pp_active = 1;
                }
            }
        }
    } else if (d->mode == CO_MODE_PV) {
        const double vt = co_402_vel_m_s(d, p->target_vel);
        const double a = acc_m_s2(d, fabs(vt) > fabs(p->sp_v) ? p->profile_acc : p->profile_dec);
        if (fabs(vt - p->sp_v) <= a * dt) {
            p->sp_v = vt;
        } else {
            p->sp_v += (vt > p->sp_v ? 1.0 : -1.0) * a * dt;
        }
        p->sp_m += p->sp_v * dt;
    } else if (d->mode == CO_MODE_CSP && p->csp_valid) {
        const double to = co_402_pos_m(d, p->target_pos);
        if (p->csp_new) { /* a new target: interpolated linearly over 0x60C2 */
            p->csp_new = 0;
            p->csp_from_m = p->sp_m;
            p->csp_k = 0;
        }
        const uint32_t n = ip_ticks(d);
        if (p->csp_k < n) {
            ++p->csp_k;
        }
        const double prev = p->sp_m;
        p->sp_m = p->csp_k >= n ? to : p->csp_from_m + (to - p->csp_from_m) * ((double)p->csp_k / (double)n);
        p->sp_v = (p->sp_m - prev) / dt;
    } else if ((d->mode == CO_MODE_CSV || d->mode == CO_MODE_CST) && p->cyc_valid) {
        if (cyclic_step(d)) {
            return; /* the speed / current loop runs on the set-point; hold_m follows the axis */
        }
    }
    if (p->sw_min < p->sw_max && d->mode != CO_MODE_HOMING) { /* software position limits */
        const double a = co_402_pos_m(d, p->sw_min), b = co_402_pos_m(d, p->sw_max);
        const double lo = a < b ? a : b, hi = a < b ? b : a;
        if (p->sp_m < lo || p->sp_m > hi) {
            p->sp_m = p->sp_m < lo ? lo : hi;
            p->sp_v = 0.0;
            p->limit_active = 1;
        }
    }
    ax->hold_m = p->sp_m;
}

void co_402_after_step(co_drive_t *d)
{
    fr_axis_t *ax = d->ax;
    co_402_t *p = &d->p;
    if (ax->state != FR_STATE_ENABLED && ax->state != FR_STATE_RUNNING) {
        p->fe_ticks = 0;
        p->following_error = 0;
        p->win_ticks = 0;
        co_402_idle_tick(d);
        return;
    }
    const double tick_s = fr_axis_params(ax)->tick_s;
    /* following error: |demand - actual| over the window for longer than the time-out */
    const double demand = ax->c.ref_m;
    const double err_user = fabs((demand - ax->c.encoder_m) * user_per_m(p));
    if (p->fe_window != 0xFFFFFFFFu && err_user > (double)p->fe_window) {
        ++p->fe_ticks;
        if ((double)p->fe_ticks * tick_s * 1000.0 > (double)p->fe_timeout_ms) {
            p->following_error = 1;
        }
    } else {
        p->fe_ticks = 0;
        p->following_error = 0;
    }
    /* target reached: inside the position window (PP) or velocity window (PV) long enough */
    int inside = 0;
    uint16_t win_ms = 0;
    if (d->mode == CO_MODE_PP && !p->pp_active) {
        const double e = fabs((double)pos_actual(d) - (double)p->pp_target_user);
        inside = p->pos_window == 0xFFFFFFFFu || e <= (double)p->pos_window;
        win_ms = p->pos_window_ms;
    } else if (d->mode == CO_MODE_PV) {
        const double e = fabs((double)co_402_vel_user(d, ax->c.v_fb_m_s) - (double)p->target_vel);
        inside = e <= (double)p->vel_window && p->sp_v == co_402_vel_m_s(d, p->target_vel);
        win_ms = p->vel_window_ms;
    }
    if (inside) {
        if (p->win_ticks < 0x7FFFFFFFu) {
            ++p->win_ticks;
        }
        /* reported once inside for the window time (0x6068 / 0x606E) */
        inside = (double)(p->win_ticks - 1u) * tick_s * 1000.0 >= (double)win_ms;
    } else {
        p->win_ticks = 0;
    }
    p->win_reached = (uint8_t)inside;
    /* a stop ramp at standstill completes its transition */
    if (p->stop != CO_STOP_NONE && p->stopped) {
        switch (p->stop) {
        case CO_STOP_QUICK:
            if (!p->stop_stay) {
                drive_off(d);
                d->s402 = CO_402_SWITCH_ON_DISABLED; /* 12 */
            }
            break;
        case CO_STOP_SHUTDOWN:
            drive_off(d);
            d->s402 = CO_402_READY_TO_SWITCH_ON; /* 8 */
            break;
        case CO_STOP_DISABLE_OP:
            drive_off(d);
            d->s402 = CO_402_SWITCHED_ON; /* 5 */
            break;
        default: break;
        }
    }
}

/* A stop requested before the axis switched (enable pending, no tick yet): standstill, so
 * it completes at the next tick even without a sample. */
void co_402_idle_tick(co_drive_t *d)
{
    co_402_t *p = &d->p;
    if (p->stop != CO_STOP_NONE && d->ax->state != FR_STATE_ENABLED && d->ax->state != FR_STATE_RUNNING) {
        p->stopped = 1;
        p->sp_v = 0.0;
        if ((p->stop == CO_STOP_QUICK && p->stop_stay) || p->stop == CO_STOP_HALT) {
            return; /* halted / quick-stopped in place */
        }
        const uint8_t why = p->stop;
        drive_off(d);
        d->s402 = why == CO_STOP_QUICK      ? CO_402_SWITCH_ON_DISABLED
                  : why == CO_STOP_SHUTDOWN ? CO_402_READY_TO_SWITCH_ON
                                            : CO_402_SWITCHED_ON;
    }
}

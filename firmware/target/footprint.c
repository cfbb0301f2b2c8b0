/*
 * The firmware core as a drive would link it: every public function of the
 * core kept (referenced from a table main reads), with the libm and libc
 * functions they call, the vector table and start-up, and no semihosting or
 * stdio. Its size is the "linked" line of the size report; it is never run.
 */
#include <stdint.h>

#include "feedrig/fr_axis.h"

typedef void (*fn_t)(void);

/* Casts of function pointers to one type only to keep them (never called through). */
#define KEEP(f) ((fn_t)(uintptr_t)(f))

static const fn_t kApi[] = {
    KEEP(fr_axis_init),        KEEP(fr_axis_step),        KEEP(fr_axis_stage_params),
    KEEP(fr_axis_set_gains),   KEEP(fr_axis_set_param),   KEEP(fr_axis_params),
    KEEP(fr_axis_enable),      KEEP(fr_axis_disable),     KEEP(fr_axis_start_move),
    KEEP(fr_axis_clear_faults), KEEP(fr_axis_raise_fault), KEEP(fr_axis_clear_limit_events),
    KEEP(fr_axis_trace_arm),   KEEP(fr_state_name),       KEEP(fr_fault_name),
    KEEP(fr_signal_name),      KEEP(fr_param_table),      KEEP(fr_param_by_id),
    KEEP(fr_param_by_name),    KEEP(fr_params_defaults),  KEEP(fr_param_get),
    KEEP(fr_param_put),        KEEP(fr_param_check),      KEEP(fr_params_validate),
    KEEP(fr_gains_from_params), KEEP(fr_gains_to_params), KEEP(fr_strerror),
    KEEP(fr_move_check),       KEEP(fr_refgen_sample),    KEEP(fr_lag_design),
    KEEP(fr_pi_design),        KEEP(fr_trace_config_check), KEEP(fr_trace_arm),
    KEEP(fr_trace_disarm),     KEEP(fr_trace_trigger),    KEEP(fr_trace_stop),
    KEEP(fr_trace_sample),     KEEP(fr_trace_info),       KEEP(fr_trace_read),
    KEEP(fr_trace_read_rows),  KEEP(fr_crc32),            KEEP(fr_crc32_f64),
};

int main(void);
int main(void)
{
    uintptr_t sum = 0;
    for (unsigned i = 0; i < sizeof kApi / sizeof kApi[0]; ++i) {
        const fn_t *volatile p = &kApi[i];
        sum += (uintptr_t)*p;
    }
    return (int)(sum & 1u);
}

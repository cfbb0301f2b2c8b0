/*
 * The foreign controller as a firmware process over LCM: a minimal drive
 * (docs/firmware-api.md) that speaks the plant link alone. `feedrig rig up --link lcm
 * --firmware "fw_lcm TRACE.csv [STEP_M [STEP_TICK]]"` starts it with FEEDRIG_PREFIX and
 * FEEDRIG_TICK_URL in its environment. Each <prefix>SENSORS gets one <prefix>ACTUATION
 * echoing (epoch, run_id, tick); a new epoch (a plant reset) restarts the controller.
 * Its reference: a step of STEP_M (default 1 mm) from tick STEP_TICK (default 200).
 * TRACE.csv: tick,ref_m,encoder_m,current_a,voltage_cmd_v, flushed at each run's last tick.
 */
#include <lcm/lcm.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>

#include "cascade_f32.h"
#include "feedrig_lcm_lcmt_actuation.h"
#include "feedrig_lcm_lcmt_sensors.h"

typedef struct {
    lcm_t *lcm;
    char ch_actuation[256];
    cascade_t ctrl;
    cascade_gains_t gains;
    int32_t epoch;
    int have_epoch;
    double step_m;
    int64_t step_tick;
    FILE *trace;
} drive_t;

static volatile sig_atomic_t g_stop = 0; /* the process's own signal flag (this is a program, not the core) */
static void on_term(int sig) { (void)sig; g_stop = 1; }

static int64_t now_us(void)
{
    struct timeval tv;
    gettimeofday(&tv, NULL);
    return (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
}

static void on_sensors(const lcm_recv_buf_t *rbuf, const char *channel, const feedrig_lcm_lcmt_sensors *s, void *user)
{
    (void)rbuf;
    (void)channel;
    drive_t *d = (drive_t *)user;
    if (!d->have_epoch || s->epoch != d->epoch) { /* a reset: ticks restart at 0 */
        d->epoch = s->epoch;
        d->have_epoch = 1;
        cascade_init(&d->ctrl, &d->gains, 1.0f / 20000.0f);
    }
    const double ref = s->tick >= d->step_tick ? d->step_m : 0.0;
    const float u = cascade_step(&d->ctrl, (float)ref, (float)s->encoder_pos_m, (float)s->current_a);
    feedrig_lcm_lcmt_actuation a;
    memset(&a, 0, sizeof a);
    a.utime = now_us();
    a.epoch = s->epoch;
    a.run_id = s->run_id;
    a.tick = s->tick;
    a.enable = 1;
    a.voltage_cmd_v = (double)u;
    feedrig_lcm_lcmt_actuation_publish(d->lcm, d->ch_actuation, &a);
    fprintf(d->trace, "%lld,%.17g,%.17g,%.17g,%.17g\n", (long long)s->tick, ref, s->encoder_pos_m, s->current_a,
            (double)u);
    if (s->ticks_left == 0) {
        fflush(d->trace);
    }
}

int main(int argc, char **argv)
{
    const char *prefix = getenv("FEEDRIG_PREFIX");
    const char *url = getenv("FEEDRIG_TICK_URL");
    if (argc < 2 || prefix == NULL || url == NULL) {
        fprintf(stderr, "usage: fw_lcm TRACE.csv [STEP_M [STEP_TICK]] (with FEEDRIG_PREFIX and FEEDRIG_TICK_URL set)\n");
        return 2;
    }
    drive_t d;
    memset(&d, 0, sizeof d);
    d.gains = cascade_default_gains();
    d.step_m = argc > 2 ? atof(argv[2]) : 1e-3;
    d.step_tick = argc > 3 ? atoll(argv[3]) : 200;
    d.trace = fopen(argv[1], "w");
    if (d.trace == NULL) {
        fprintf(stderr, "fw_lcm: cannot write %s\n", argv[1]);
        return 2;
    }
    fprintf(d.trace, "tick,ref_m,encoder_m,current_a,voltage_cmd_v\n");
    d.lcm = lcm_create(url);
    if (d.lcm == NULL) {
        fprintf(stderr, "fw_lcm: cannot open LCM at %s\n", url);
        return 1;
    }
    char ch_sensors[256];
    snprintf(ch_sensors, sizeof ch_sensors, "%sSENSORS", prefix);
    snprintf(d.ch_actuation, sizeof d.ch_actuation, "%sACTUATION", prefix);
    feedrig_lcm_lcmt_sensors_subscribe(d.lcm, ch_sensors, on_sensors, &d);
    signal(SIGTERM, on_term);
    signal(SIGINT, on_term);
    while (!g_stop) {
        lcm_handle_timeout(d.lcm, 100);
    }
    fclose(d.trace);
    lcm_destroy(d.lcm);
    return 0;
}

/*
 * rt_timer: a plain C periodic loop, the floor the machine sets for real-time mode.
 * The same setup as the rig's real-time pair (transport/realtime/realtime.hpp):
 * SCHED_FIFO at --fifo PRIO (refused: a message, SCHED_OTHER), mlockall,
 * PR_SET_TIMERSLACK 1, --cpu N, and absolute clock_nanosleep(TIMER_ABSTIME) on
 * CLOCK_MONOTONIC; it counts wake-ups later than --deadline-us (default one period)
 * behind their release, and prints one JSON line.
 *
 * --spin 1 measures the floor under the timer: the same thread never sleeps but
 * reads CLOCK_MONOTONIC in a tight loop, and counts the gaps between two reads
 * longer than the deadline. A spinning SCHED_FIFO thread leaves the CPU only when
 * the kernel or the hypervisor takes it, so each such gap is a stall that no wait
 * strategy of the rig can hide. It spins in bursts of 400 ms followed by 100 ms of
 * sleep, below the kernel's real-time throttling budget (sched_rt_runtime_us, 95 %
 * of each second by default), so the throttle itself is never measured; the steal
 * time the kernel accounts (/proc/stat) over the run is printed beside it.
 *
 *   rt_timer --hz HZ --seconds S [--fifo PRIO] [--cpu N] [--deadline-us US] [--spin 0|1]
 */
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>

#define BIN_NS 100
#define N_BINS 200000 /* 0.1 us bins up to 20 ms */

static uint32_t bins[N_BINS + 1];

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static double quantile_us(uint64_t n, double q, double max_us)
{
    const uint64_t want = (uint64_t)ceil(q * (double)n);
    uint64_t seen = 0;
    for (int b = 0; b <= N_BINS; ++b) {
        seen += bins[b];
        if (seen >= (want > 0 ? want : 1)) {
            const double edge = (double)(b + 1) * BIN_NS * 1e-3;
            return b == N_BINS || edge > max_us ? max_us : edge;
        }
    }
    return max_us;
}

/* Steal time of all CPUs in ms so far (/proc/stat "cpu" line, field 8), or -1. */
static double steal_ms(void)
{
    FILE *f = fopen("/proc/stat", "r");
    if (f == NULL) return -1.0;
    unsigned long long v[8] = {0};
    const int got = fscanf(f, "cpu %llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2], &v[3], &v[4],
                           &v[5], &v[6], &v[7]);
    fclose(f);
    return got == 8 ? (double)v[7] * 10.0 : -1.0; /* USER_HZ 100 */
}

static double arg_num(const char *name, const char *v, double lo, double hi)
{
    char *end = NULL;
    errno = 0;
    const double d = strtod(v, &end);
    if (end == v || *end != '\0' || errno != 0 || !(d >= lo && d <= hi)) {
        fprintf(stderr, "rt_timer: %s: must be a number in [%g, %g] (got '%s')\n", name, lo, hi, v);
        exit(2);
    }
    return d;
}

int main(int argc, char **argv)
{
    double hz = 1000.0, seconds = 10.0, deadline_us = 0.0;
    int fifo = 0, cpu = -1, spin = 0;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--hz") == 0) hz = arg_num("--hz", argv[i + 1], 1.0, 1.0e6);
        else if (strcmp(argv[i], "--seconds") == 0) seconds = arg_num("--seconds", argv[i + 1], 0.001, 86400.0);
        else if (strcmp(argv[i], "--fifo") == 0) fifo = (int)arg_num("--fifo", argv[i + 1], 0, 99);
        else if (strcmp(argv[i], "--cpu") == 0) cpu = (int)arg_num("--cpu", argv[i + 1], 0, 4095);
        else if (strcmp(argv[i], "--deadline-us") == 0) deadline_us = arg_num("--deadline-us", argv[i + 1], 1, 1e7);
        else if (strcmp(argv[i], "--spin") == 0) spin = (int)arg_num("--spin", argv[i + 1], 0, 1);
        else {
            fprintf(stderr, "usage: rt_timer --hz HZ --seconds S [--fifo PRIO] [--cpu N] [--deadline-us US] "
                            "[--spin 0|1]\n");
            return 2;
        }
    }
    const char *sched = "SCHED_OTHER";
    char sched_buf[32];
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((size_t)cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            fprintf(stderr, "rt_timer: --cpu %d refused (%s)\n", cpu, strerror(errno));
            cpu = -1;
        }
    }
    const int locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    const int slack = prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) == 0;
    if (fifo > 0) {
        struct sched_param sp;
        memset(&sp, 0, sizeof sp);
        sp.sched_priority = fifo;
        if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
            snprintf(sched_buf, sizeof sched_buf, "SCHED_FIFO %d", fifo);
            sched = sched_buf;
        } else {
            fprintf(stderr, "rt_timer: SCHED_FIFO %d refused (%s); SCHED_OTHER\n", fifo, strerror(errno));
        }
    }
    const int64_t period = (int64_t)llround(1e9 / hz);
    const int64_t deadline = deadline_us > 0 ? (int64_t)llround(deadline_us * 1e3) : period;
    const uint64_t n = (uint64_t)llround(hz * seconds);
    if (spin) {
        const double steal0 = steal_ms();
        const int64_t burst = 400000000LL, rest = 100000000LL;
        const int64_t total = (int64_t)llround(seconds * 8e8); /* spinning time: 80 % of the run */
        int64_t spun = 0, stalled = 0, max_gap = 0;
        uint64_t stalls = 0, reads = 0;
        while (spun < total) {
            const int64_t start = now_ns();
            int64_t prev = start, t = start;
            while (t - start < burst && spun + (t - start) < total) {
                t = now_ns();
                const int64_t gap = t - prev;
                ++reads;
                if (gap > max_gap) max_gap = gap;
                if (gap > deadline) {
                    ++stalls;
                    stalled += gap;
                }
                prev = t;
            }
            spun += t - start;
            const struct timespec pause = {0, (long)rest};
            nanosleep(&pause, NULL);
        }
        const double steal1 = steal_ms();
        printf("{\"mode\": \"spin\", \"spin_seconds\": %.3f, \"sched\": \"%s\", \"memory_locked\": %s, \"cpu\": %d, "
               "\"deadline_us\": %.3f, \"reads\": %llu, \"stalls\": %llu, \"stalled_ms\": %.3f, \"stall_max_us\": %.2f, "
               "\"steal_ms\": %.1f}\n",
               (double)spun * 1e-9, sched, locked ? "true" : "false", cpu, (double)deadline * 1e-3,
               (unsigned long long)reads, (unsigned long long)stalls, (double)stalled * 1e-6, (double)max_gap * 1e-3,
               steal0 >= 0 && steal1 >= 0 ? steal1 - steal0 : -1.0);
        return 0;
    }
    const int64_t t0 = now_ns() + 1000000;
    uint64_t late = 0;
    double max_us = 0.0;
    for (uint64_t k = 0; k < n; ++k) {
        const int64_t release = t0 + (int64_t)k * period;
        struct timespec ts;
        ts.tv_sec = (time_t)(release / 1000000000LL);
        ts.tv_nsec = (long)(release % 1000000000LL);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
        }
        const int64_t l = now_ns() - release;
        const double us = (double)(l > 0 ? l : 0) * 1e-3;
        int64_t b = (l > 0 ? l : 0) / BIN_NS;
        ++bins[b < N_BINS ? b : N_BINS];
        if (us > max_us) max_us = us;
        if (l > deadline) ++late;
    }
    printf("{\"hz\": %.1f, \"seconds\": %.3f, \"ticks\": %llu, \"sched\": \"%s\", \"memory_locked\": %s, "
           "\"timer_slack_1ns\": %s, \"cpu\": %d, \"deadline_us\": %.3f, \"late\": %llu, \"lateness_p50_us\": %.2f, "
           "\"lateness_p99_us\": %.2f, \"lateness_max_us\": %.2f}\n",
           hz, seconds, (unsigned long long)n, sched, locked ? "true" : "false", slack ? "true" : "false", cpu,
           (double)deadline * 1e-3, (unsigned long long)late, quantile_us(n, 0.5, max_us),
           quantile_us(n, 0.99, max_us), max_us);
    return 0;
}

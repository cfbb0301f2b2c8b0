/* libFuzzer target: the drive node fed arbitrary frames (NMT, SYNC, sensor
 * PDO, RPDO3, SDO client requests including block upload, heartbeat) with
 * time advancing, so every decoder and the SDO server see malformed input.
 * Input: records of [id selector, length, fd flag, data..., time step]; an input of odd
 * size runs the drive in classic mode (the sensor PDO as segments). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "co_drive.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static fr_axis_t g_ax;       /* fuzz harness only: the core itself has no globals */
static co_drive_t g_node;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const uint32_t ids[] = {0x000, 0x080, 0x182, 0x401, 0x601, 0x702, 0x701, 0x6D0, 0x181};
    co_drive_config_t cfg;
    co_drive_config_defaults(&cfg);
    cfg.classic = (uint8_t)(size > 0 && (size & 1u)); /* odd-sized inputs: classic mode (segments) */
    fr_axis_init(&g_ax, &cfg.boot_params);
    uint64_t now = 1000;
    co_drive_init(&g_node, &g_ax, &cfg, now);
    /* operational and enabled, so the tick path runs */
    co_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = 0x000;
    f.len = 2;
    f.data[0] = 0x01;
    co_drive_rx(&g_node, &f, now);
    size_t i = 0;
    while (i + 3 <= size) {
        memset(&f, 0, sizeof f);
        f.id = ids[data[i] % (sizeof ids / sizeof ids[0])];
        f.fd = (uint8_t)(data[i + 1] >> 7);
        f.len = (uint8_t)(data[i + 1] & 0x7F);
        if (f.len > 64) {
            f.len = 64;
        }
        const uint8_t step = data[i + 2];
        i += 3;
        const size_t n = size - i < f.len ? size - i : f.len;
        memcpy(f.data, data + i, n);
        i += n;
        co_drive_rx(&g_node, &f, now);
        now += (uint64_t)step * 1000u;
        co_drive_poll(&g_node, now);
        co_frame_t out;
        int guard = 0;
        while (co_drive_tx_pop(&g_node, &out) && guard++ < 4096) {
            if (out.len > 64) {
                abort();
            }
        }
        /* invariants: a faulted axis drives nothing */
        if (g_ax.state == FR_STATE_FAULT && g_node.s402 != CO_402_FAULT && !g_node.bus_off) {
            /* co_after_change runs on every rx: the 402 state follows the axis */
            if (g_node.nmt != CO_NMT_STOPPED) {
                abort();
            }
        }
    }
    return 0;
}

/* libFuzzer target: the plant-link and simulator-control decoders on arbitrary
 * frames; a decoded frame re-encodes to the same bytes. Then the classic-mode
 * segment reassembler (co_seg_rx_push) on the rest of the input as a stream of
 * frames: a reassembled payload splits again into exactly the segments it was
 * taken from, and the reassembler never reads or writes out of bounds. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "co_link.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 2) {
        return 0;
    }
    co_frame_t f;
    memset(&f, 0, sizeof f);
    static const uint32_t ids[] = {0x182, 0x181, 0x6D0, 0x6D1, 0x6D2};
    f.id = ids[data[0] % 5u];
    f.fd = (uint8_t)(data[1] >> 7);
    f.len = (uint8_t)(data[1] & 0x7F);
    if (f.len > 64) {
        f.len = 64;
    }
    const size_t n = size - 2 < f.len ? size - 2 : f.len;
    memcpy(f.data, data + 2, n);
    co_frame_t g;
    co_sensor_pdo_t s;
    if (co_sensor_decode(&f, 2, &s) == 0) {
        co_sensor_encode(&s, 2, &g);
        if (memcmp(g.data, f.data, f.len) != 0) {
            abort();
        }
    }
    co_actuation_pdo_t a;
    if (co_actuation_decode(&f, 1, &a) == 0) {
        co_actuation_encode(&a, 1, &g);
        if (memcmp(g.data, f.data, f.len) != 0) {
            abort();
        }
    }
    co_sim_control_t c;
    if (co_sim_control_decode(&f, &c) == 0) {
        co_sim_control_encode(&c, &g);
        if (memcmp(g.data, f.data, 8) != 0) {
            abort();
        }
    }
    co_sim_reply_t r;
    (void)co_sim_reply_decode(&f, &r);
    co_sim_status_t st;
    (void)co_sim_status_decode(&f, &st);

    /* the segment reassembler: records of [len | fd << 7, 8 data bytes] after the first frame */
    static const uint8_t lens[] = {CO_SENSOR_PDO_LEN, CO_ACTUATION_PDO_LEN, CO_SIM_STATUS_LEN, 8u, 20u, 49u};
    co_seg_rx_t rx;
    co_seg_rx_init(&rx, f.id, lens[data[0] % 6u]);
    co_frame_t taken[CO_SEG_MAX];
    unsigned n_taken = 0;
    size_t i = 2 + n;
    while (i + 9 <= size) {
        co_frame_t s;
        memset(&s, 0, sizeof s);
        s.id = (data[i] & 0x40u) ? f.id + 1u : f.id;
        s.fd = (uint8_t)(data[i] >> 7);
        s.len = (uint8_t)(data[i] & 0x0Fu);
        if ((data[i] & 0x30u) == 0u) { /* mostly well-formed segments */
            s.fd = 0;
            s.len = 8;
        }
        if (s.len > 8) {
            s.len = 8;
        }
        memcpy(s.data, data + i + 1, s.len);
        i += 9;
        if (data[i - 9] & 0x20u) {
            (void)co_seg_rx_flush(&rx);
            n_taken = 0;
        }
        co_frame_t out;
        const co_seg_result_t rc = co_seg_rx_push(&rx, &s, &out);
        const uint8_t index = s.data[0] & CO_SEG_INDEX_MASK;
        if (rc == CO_SEG_MORE || rc == CO_SEG_DONE || (rc == CO_SEG_E_MISSING && index == 0u && s.len == 8u &&
                                                       !s.fd && s.id == f.id)) {
            if (index == 0u) {
                n_taken = 0;
            }
            if (n_taken >= CO_SEG_MAX) {
                abort(); /* more segments accepted than a payload has */
            }
            taken[n_taken++] = s;
        }
        if (rc == CO_SEG_DONE) {
            if (out.fd != 1u || out.len != rx.len || out.id != f.id) {
                abort();
            }
            co_frame_t again[CO_SEG_MAX];
            const uint8_t k = co_seg_split(&out, again);
            if (k != n_taken) {
                abort();
            }
            for (uint8_t j = 0; j < k; ++j) {
                if (memcmp(again[j].data, taken[j].data, 8) != 0) {
                    abort();
                }
            }
            n_taken = 0;
        }
    }
    return 0;
}

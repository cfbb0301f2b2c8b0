/* feedrig CANopen port: frame codecs of the plant link (see co_link.h). */
#include "co_link.h"

#include <string.h>

uint8_t co_sync_counter(uint32_t tick) { return (uint8_t)(tick % CO_SYNC_OVERFLOW + 1u); }

int co_fd_len_valid(uint8_t len)
{
    return len <= 8u || len == 12u || len == 16u || len == 20u || len == 24u || len == 32u ||
           len == 48u || len == 64u;
}

void co_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

void co_put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; ++i) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

void co_put_f64(uint8_t *p, double v)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    for (int i = 0; i < 8; ++i) {
        p[i] = (uint8_t)(bits >> (8 * i));
    }
}

uint16_t co_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (uint16_t)(p[1] << 8)); }

uint32_t co_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

double co_get_f64(const uint8_t *p)
{
    uint64_t bits = 0;
    for (int i = 7; i >= 0; --i) {
        bits = (bits << 8) | p[i];
    }
    double v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

static void frame_init(co_frame_t *f, uint32_t id, uint8_t len, uint8_t fd)
{
    memset(f, 0, sizeof *f);
    f->id = id;
    f->len = len;
    f->fd = fd;
}

/* ---- sensor PDO ----------------------------------------------------------------- */

void co_sensor_encode(const co_sensor_pdo_t *s, uint8_t plant_node, co_frame_t *f)
{
    frame_init(f, CO_ID_TPDO1 + plant_node, CO_SENSOR_PDO_LEN, 1);
    uint8_t *d = f->data;
    co_put_u32(d + 0, s->tick);
    co_put_u32(d + 4, s->ticks_left);
    co_put_u16(d + 8, s->epoch);
    d[10] = s->flags;
    d[11] = s->sync_counter;
    co_put_u32(d + 12, s->run_id);
    co_put_f64(d + 16, s->encoder_pos_m);
    co_put_f64(d + 24, s->current_a);
    co_put_f64(d + 32, s->aux_pos_m);
    co_put_f64(d + 40, s->bus_voltage_v);
}

int co_sensor_decode(const co_frame_t *f, uint8_t plant_node, co_sensor_pdo_t *s)
{
    if (f->id != CO_ID_TPDO1 + (uint32_t)plant_node || !f->fd || f->len != CO_SENSOR_PDO_LEN) {
        return -1;
    }
    const uint8_t *d = f->data;
    s->tick = co_get_u32(d + 0);
    s->ticks_left = co_get_u32(d + 4);
    s->epoch = co_get_u16(d + 8);
    s->flags = d[10];
    s->sync_counter = d[11];
    s->run_id = co_get_u32(d + 12);
    s->encoder_pos_m = co_get_f64(d + 16);
    s->current_a = co_get_f64(d + 24);
    s->aux_pos_m = co_get_f64(d + 32);
    s->bus_voltage_v = co_get_f64(d + 40);
    if ((s->flags & (uint8_t)~CO_SENSOR_STOP_ON_FAULT) != 0u ||
        s->sync_counter != co_sync_counter(s->tick)) {
        return -1;
    }
    return 0;
}

/* ---- actuation PDO -------------------------------------------------------------- */

void co_actuation_encode(const co_actuation_pdo_t *a, uint8_t drive_node, co_frame_t *f)
{
    frame_init(f, CO_ID_TPDO1 + drive_node, CO_ACTUATION_PDO_LEN, 1);
    uint8_t *d = f->data;
    co_put_u32(d + 0, a->tick);
    co_put_u32(d + 4, a->fault_bits);
    co_put_u16(d + 8, a->epoch);
    d[10] = a->flags;
    d[11] = a->sync_counter;
    co_put_u32(d + 12, a->run_id);
    co_put_f64(d + 16, a->voltage_cmd_v);
    co_put_f64(d + 24, a->duty);
}

int co_actuation_decode(const co_frame_t *f, uint8_t drive_node, co_actuation_pdo_t *a)
{
    if (f->id != CO_ID_TPDO1 + (uint32_t)drive_node || !f->fd || f->len != CO_ACTUATION_PDO_LEN) {
        return -1;
    }
    const uint8_t *d = f->data;
    a->tick = co_get_u32(d + 0);
    a->fault_bits = co_get_u32(d + 4);
    a->epoch = co_get_u16(d + 8);
    a->flags = d[10];
    a->sync_counter = d[11];
    a->run_id = co_get_u32(d + 12);
    a->voltage_cmd_v = co_get_f64(d + 16);
    a->duty = co_get_f64(d + 24);
    if ((a->flags & 0xF0u) != 0u || a->sync_counter != co_sync_counter(a->tick)) {
        return -1;
    }
    return 0;
}

/* ---- simulator control ---------------------------------------------------------- */

void co_sim_control_encode(const co_sim_control_t *c, co_frame_t *f)
{
    frame_init(f, CO_ID_SIM_CONTROL, 8, 0);
    f->data[0] = c->op;
    f->data[1] = c->seq;
    f->data[2] = c->flags;
    f->data[3] = c->kind;
    co_put_u32(f->data + 4, c->arg);
}

int co_sim_control_decode(const co_frame_t *f, co_sim_control_t *c)
{
    if (f->id != CO_ID_SIM_CONTROL || f->fd || f->len != 8u) {
        return -1;
    }
    c->op = f->data[0];
    c->seq = f->data[1];
    c->flags = f->data[2];
    c->kind = f->data[3];
    c->arg = co_get_u32(f->data + 4);
    if (c->op < CO_SIM_RESET || c->op > CO_SIM_INJECT) {
        return -1;
    }
    if ((c->flags & (uint8_t)~CO_SIM_FLAG_STOP_ON_FAULT) != 0u) {
        return -1;
    }
    if (c->op == CO_SIM_INJECT ? c->kind >= CO_INJ_KIND_COUNT : c->kind != 0u) {
        return -1;
    }
    return 0;
}

void co_sim_reply_encode(const co_sim_reply_t *r, co_frame_t *f)
{
    frame_init(f, CO_ID_SIM_REPLY, 8, 0);
    f->data[0] = r->op;
    f->data[1] = r->seq;
    f->data[2] = r->status;
    f->data[3] = r->kind;
    co_put_u32(f->data + 4, r->ticks);
}

int co_sim_reply_decode(const co_frame_t *f, co_sim_reply_t *r)
{
    if (f->id != CO_ID_SIM_REPLY || f->fd || f->len != 8u) {
        return -1;
    }
    r->op = f->data[0];
    r->seq = f->data[1];
    r->status = f->data[2];
    r->kind = f->data[3];
    r->ticks = co_get_u32(f->data + 4);
    if (r->status > CO_SIMR_STOPPED || (r->kind != CO_SIMR_PROGRESS && r->kind != CO_SIMR_DONE)) {
        return -1;
    }
    return 0;
}

void co_sim_status_encode(const co_sim_status_t *s, co_frame_t *f)
{
    frame_init(f, CO_ID_SIM_STATUS, CO_SIM_STATUS_LEN, 1);
    uint8_t *d = f->data;
    co_put_u32(d + 0, s->tick);
    co_put_u16(d + 4, s->epoch);
    d[6] = s->running;
    d[7] = s->last_status;
    co_put_u32(d + 8, s->actuation_received);
    co_put_u32(d + 12, s->actuation_stale);
    co_put_u32(d + 16, s->actuation_bad);
    co_put_u32(d + 20, s->actuation_timeouts);
    co_put_u32(d + 24, s->actuation_missing);
    co_put_u32(d + 28, s->injected);
    co_put_u32(d + 32, s->frames_malformed);
    co_put_u32(d + 36, s->bus_errors);
    co_put_f64(d + 40, s->ticks_per_s);
}

int co_sim_status_decode(const co_frame_t *f, co_sim_status_t *s)
{
    if (f->id != CO_ID_SIM_STATUS || !f->fd || f->len != CO_SIM_STATUS_LEN) {
        return -1;
    }
    const uint8_t *d = f->data;
    s->tick = co_get_u32(d + 0);
    s->epoch = co_get_u16(d + 4);
    s->running = d[6];
    s->last_status = d[7];
    s->actuation_received = co_get_u32(d + 8);
    s->actuation_stale = co_get_u32(d + 12);
    s->actuation_bad = co_get_u32(d + 16);
    s->actuation_timeouts = co_get_u32(d + 20);
    s->actuation_missing = co_get_u32(d + 24);
    s->injected = co_get_u32(d + 28);
    s->frames_malformed = co_get_u32(d + 32);
    s->bus_errors = co_get_u32(d + 36);
    s->ticks_per_s = co_get_f64(d + 40);
    return (s->running > 1u || s->last_status > CO_SIMR_STOPPED) ? -1 : 0;
}

/* ---- classic CAN: segments ------------------------------------------------------ */

enum { SEG_IDLE = 0, SEG_ASSEMBLING = 1, SEG_DISCARDING = 2 };

uint8_t co_seg_count(uint8_t payload_len)
{
    return (uint8_t)((payload_len + CO_SEG_PAYLOAD - 1u) / CO_SEG_PAYLOAD);
}

uint8_t co_seg_header(uint8_t index, uint32_t tick)
{
    return (uint8_t)((index & CO_SEG_INDEX_MASK) | ((tick & CO_SEG_TICK_MASK) << CO_SEG_TICK_SHIFT));
}

static int seg_len_ok(uint8_t len) { return len >= 8u && len <= CO_SEG_MAX * CO_SEG_PAYLOAD; }

uint8_t co_seg_split(const co_frame_t *f, co_frame_t out[CO_SEG_MAX])
{
    if (!seg_len_ok(f->len)) {
        return 0;
    }
    const uint32_t tick = co_get_u32(f->data);
    const uint8_t n = co_seg_count(f->len);
    for (uint8_t i = 0; i < n; ++i) {
        frame_init(&out[i], f->id, CO_SEG_LEN, 0);
        out[i].data[0] = co_seg_header(i, tick);
        const uint32_t off = (uint32_t)i * CO_SEG_PAYLOAD;
        const uint32_t left = f->len - off;
        memcpy(out[i].data + 1, f->data + off, left < CO_SEG_PAYLOAD ? left : CO_SEG_PAYLOAD);
    }
    return n;
}

void co_seg_rx_init(co_seg_rx_t *r, uint32_t id, uint8_t payload_len)
{
    memset(r, 0, sizeof *r);
    r->id = id;
    r->len = seg_len_ok(payload_len) ? payload_len : (uint8_t)(CO_SEG_MAX * CO_SEG_PAYLOAD);
}



/* Takes segment 0 (already checked: length, index), starting a sequence. */
static co_seg_result_t seg_start(co_seg_rx_t *r, const co_frame_t *f, uint8_t bits)
{
    if ((co_get_u32(f->data + 1) & CO_SEG_TICK_MASK) != bits) { /* header and payload disagree */
        r->state = SEG_DISCARDING;
        return CO_SEG_E_TICK;
    }
    memcpy(r->buf, f->data + 1, CO_SEG_PAYLOAD);
    r->state = SEG_ASSEMBLING;
    r->next = 1;
    r->tick_bits = bits;
    return CO_SEG_MORE;
}

co_seg_result_t co_seg_rx_push(co_seg_rx_t *r, const co_frame_t *f, co_frame_t *out)
{
    const uint8_t count = co_seg_count(r->len);
    if (f->id != r->id || f->fd || f->len != CO_SEG_LEN) {
        if (r->state == SEG_ASSEMBLING) {
            r->state = SEG_DISCARDING; /* the sequence in progress is refused with this frame */
        }
        return CO_SEG_E_LENGTH;
    }
    const uint8_t index = f->data[0] & CO_SEG_INDEX_MASK;
    const uint8_t bits = (uint8_t)(f->data[0] >> CO_SEG_TICK_SHIFT);
    if (index >= count) {
        if (r->state == SEG_ASSEMBLING) {
            r->state = SEG_DISCARDING;
        }
        return CO_SEG_E_INDEX;
    }
    if (index == count - 1u) { /* the bytes past the payload's end are zero */
        const uint32_t used = r->len - (uint32_t)index * CO_SEG_PAYLOAD;
        for (uint32_t k = 1u + used; k < CO_SEG_LEN; ++k) {
            if (f->data[k] != 0u) {
                if (r->state == SEG_ASSEMBLING) {
                    r->state = SEG_DISCARDING;
                }
                return CO_SEG_E_LENGTH;
            }
        }
    }
    if (index == 0u) {
        const int was_assembling = r->state == SEG_ASSEMBLING;
        const co_seg_result_t rc = seg_start(r, f, bits);
        return (was_assembling && rc == CO_SEG_MORE) ? CO_SEG_E_MISSING : rc;
    }
    switch (r->state) {
    case SEG_DISCARDING: return CO_SEG_IGNORED;
    case SEG_IDLE:
        if (r->have_last && bits == r->last_bits) {
            return CO_SEG_E_EXTRA; /* its sequence was complete already */
        }
        r->state = SEG_DISCARDING; /* a sequence whose first segment never came */
        return CO_SEG_E_MISSING;
    default: break;
    }
    if (bits != r->tick_bits) {
        r->state = SEG_DISCARDING;
        return CO_SEG_E_TICK;
    }
    if (index < r->next) {
        r->state = SEG_DISCARDING;
        return CO_SEG_E_INDEX;
    }
    if (index > r->next) {
        r->state = SEG_DISCARDING;
        return CO_SEG_E_MISSING;
    }
    const uint32_t off = (uint32_t)index * CO_SEG_PAYLOAD;
    memcpy(r->buf + off, f->data + 1, CO_SEG_PAYLOAD);
    ++r->next;
    if (r->next < count) {
        return CO_SEG_MORE;
    }
    r->state = SEG_IDLE;
    r->have_last = 1;
    r->last_bits = r->tick_bits;
    frame_init(out, r->id, r->len, 1);
    memcpy(out->data, r->buf, r->len);
    return CO_SEG_DONE;
}

int co_seg_rx_flush(co_seg_rx_t *r)
{
    const int lost = r->state == SEG_ASSEMBLING;
    r->state = SEG_IDLE;
    return lost;
}

/* feedrig firmware: trace (scope) buffer and CRC-32 (see fr_trace.h). */
#include "feedrig/fr_trace.h"

#include <string.h>

#include "feedrig/fr_params.h"

int32_t fr_trace_config_check(const fr_trace_config_t *cfg)
{
    if (cfg == 0 || cfg->n_channels < 1 || cfg->n_channels > FR_TRACE_MAX_CHANNELS) {
        return FR_E_RANGE;
    }
    for (uint32_t c = 0; c < cfg->n_channels; ++c) {
        if (cfg->signals[c] == 0 || cfg->signals[c] >= 64u) {
            return FR_E_RANGE;
        }
    }
    if (cfg->decimation < 1u || cfg->length < 1u || cfg->pre_trigger >= cfg->length) {
        return FR_E_RANGE;
    }
    if ((uint64_t)cfg->length * cfg->n_channels > FR_TRACE_CAPACITY) {
        return FR_E_RANGE;
    }
    return FR_OK;
}

int32_t fr_trace_arm(fr_trace_t *t, const fr_trace_config_t *cfg)
{
    const int32_t rc = fr_trace_config_check(cfg);
    if (rc != FR_OK) {
        return rc;
    }
    t->cfg = *cfg;
    t->depth = cfg->length;
    t->head = 0;
    t->held = 0;
    t->start = 0;
    t->post = 0;
    t->decim_count = 0;
    t->first_tick = 0;
    t->trigger_tick = 0;
    t->kept_pre = 0;
    t->last_tick = 0;
    t->n_captured = 0;
    t->state = FR_TRACE_ARMED;
    return FR_OK;
}

void fr_trace_disarm(fr_trace_t *t) { t->state = FR_TRACE_IDLE; }

void fr_trace_trigger(fr_trace_t *t, uint32_t tick)
{
    if (t->state != FR_TRACE_ARMED) {
        return;
    }
    t->kept_pre = t->held < t->cfg.pre_trigger ? t->held : t->cfg.pre_trigger;
    t->start = (t->head + t->depth - t->kept_pre) % t->depth;
    t->post = 0;
    t->trigger_tick = tick;
    if (t->kept_pre == 0u) {
        t->decim_count = 0; /* nothing before it: the trigger tick is sample 0 */
        t->first_tick = tick;
    } else {                /* keep the spacing of the samples already held */
        t->first_tick = t->last_tick - (t->kept_pre - 1u) * t->cfg.decimation;
    }
    t->state = FR_TRACE_TRIGGERED;
}

void fr_trace_stop(fr_trace_t *t)
{
    if (t->state == FR_TRACE_TRIGGERED) {
        t->n_captured = t->post + t->kept_pre;
        t->state = FR_TRACE_DONE;
    }
}

void fr_trace_sample(fr_trace_t *t, uint32_t tick, const double *values)
{
    double *row = fr_trace_next_row(t);
    if (row != 0) {
        memcpy(row, values, t->cfg.n_channels * sizeof *row);
        fr_trace_commit(t, tick);
    }
}

static uint32_t captured(const fr_trace_t *t)
{
    if (t->state == FR_TRACE_DONE) {
        return t->n_captured;
    }
    if (t->state == FR_TRACE_TRIGGERED) {
        return t->post + t->kept_pre;
    }
    return 0;
}

void fr_trace_info(const fr_trace_t *t, fr_trace_info_t *info)
{
    memset(info, 0, sizeof *info);
    info->state = t->state;
    info->n_channels = t->cfg.n_channels;
    memcpy(info->signals, t->cfg.signals, sizeof info->signals);
    info->n_samples = captured(t);
    info->first_tick = t->first_tick;
    info->trigger_tick = t->trigger_tick;
    info->pre_trigger = t->kept_pre;
    info->decimation = t->cfg.decimation;
}

int32_t fr_trace_read(const fr_trace_t *t, uint32_t channel, uint32_t first, uint32_t count,
                      double *out, uint32_t *crc)
{
    if (t->state != FR_TRACE_DONE) {
        return FR_E_STATE;
    }
    const uint32_t n_done = t->n_captured;
    if (channel >= t->cfg.n_channels || first > n_done || count > n_done - first ||
        count > 0x7fffffffu) {
        return FR_E_RANGE;
    }
    const size_t n = t->cfg.n_channels;
    uint32_t row = (t->start + first) % t->depth; /* start < depth and first <= depth: no wrap */
    for (uint32_t i = 0; i < count; ++i) {
        out[i] = t->buf[(size_t)row * n + channel];
        row = row + 1u == t->depth ? 0u : row + 1u;
    }
    if (crc != 0) {
        *crc = fr_crc32_f64(0u, out, count);
    }
    return (int32_t)count;
}

int32_t fr_trace_read_rows(const fr_trace_t *t, uint32_t first, uint32_t count, double *out)
{
    if (t->state != FR_TRACE_DONE) {
        return FR_E_STATE;
    }
    const uint32_t n_done = t->n_captured;
    if (first > n_done || count > n_done - first || count > 0x7fffffffu) {
        return FR_E_RANGE;
    }
    const size_t n = t->cfg.n_channels;
    const uint32_t row = (t->start + first) % t->depth;
    /* the capture is contiguous in the ring up to its end, then goes on at row 0 */
    const uint32_t head_rows = count < t->depth - row ? count : t->depth - row;
    memcpy(out, &t->buf[(size_t)row * n], (size_t)head_rows * n * sizeof *out);
    memcpy(out + (size_t)head_rows * n, &t->buf[0], (size_t)(count - head_rows) * n * sizeof *out);
    return (int32_t)count;
}

/* CRC-32, reflected polynomial 0xEDB88320, byte-wise with a 256-entry table
 * (1 KiB of const data; generated from the polynomial, checked by the tests
 * against the standard check value). */
static const uint32_t kCrcTable[256] = {
    0x00000000u, 0x77073096u, 0xEE0E612Cu, 0x990951BAu, 0x076DC419u, 0x706AF48Fu,
    0xE963A535u, 0x9E6495A3u, 0x0EDB8832u, 0x79DCB8A4u, 0xE0D5E91Eu, 0x97D2D988u,
    0x09B64C2Bu, 0x7EB17CBDu, 0xE7B82D07u, 0x90BF1D91u, 0x1DB71064u, 0x6AB020F2u,
    0xF3B97148u, 0x84BE41DEu, 0x1ADAD47Du, 0x6DDDE4EBu, 0xF4D4B551u, 0x83D385C7u,
    0x136C9856u, 0x646BA8C0u, 0xFD62F97Au, 0x8A65C9ECu, 0x14015C4Fu, 0x63066CD9u,
    0xFA0F3D63u, 0x8D080DF5u, 0x3B6E20C8u, 0x4C69105Eu, 0xD56041E4u, 0xA2677172u,
    0x3C03E4D1u, 0x4B04D447u, 0xD20D85FDu, 0xA50AB56Bu, 0x35B5A8FAu, 0x42B2986Cu,
    0xDBBBC9D6u, 0xACBCF940u, 0x32D86CE3u, 0x45DF5C75u, 0xDCD60DCFu, 0xABD13D59u,
    0x26D930ACu, 0x51DE003Au, 0xC8D75180u, 0xBFD06116u, 0x21B4F4B5u, 0x56B3C423u,
    0xCFBA9599u, 0xB8BDA50Fu, 0x2802B89Eu, 0x5F058808u, 0xC60CD9B2u, 0xB10BE924u,
    0x2F6F7C87u, 0x58684C11u, 0xC1611DABu, 0xB6662D3Du, 0x76DC4190u, 0x01DB7106u,
    0x98D220BCu, 0xEFD5102Au, 0x71B18589u, 0x06B6B51Fu, 0x9FBFE4A5u, 0xE8B8D433u,
    0x7807C9A2u, 0x0F00F934u, 0x9609A88Eu, 0xE10E9818u, 0x7F6A0DBBu, 0x086D3D2Du,
    0x91646C97u, 0xE6635C01u, 0x6B6B51F4u, 0x1C6C6162u, 0x856530D8u, 0xF262004Eu,
    0x6C0695EDu, 0x1B01A57Bu, 0x8208F4C1u, 0xF50FC457u, 0x65B0D9C6u, 0x12B7E950u,
    0x8BBEB8EAu, 0xFCB9887Cu, 0x62DD1DDFu, 0x15DA2D49u, 0x8CD37CF3u, 0xFBD44C65u,
    0x4DB26158u, 0x3AB551CEu, 0xA3BC0074u, 0xD4BB30E2u, 0x4ADFA541u, 0x3DD895D7u,
    0xA4D1C46Du, 0xD3D6F4FBu, 0x4369E96Au, 0x346ED9FCu, 0xAD678846u, 0xDA60B8D0u,
    0x44042D73u, 0x33031DE5u, 0xAA0A4C5Fu, 0xDD0D7CC9u, 0x5005713Cu, 0x270241AAu,
    0xBE0B1010u, 0xC90C2086u, 0x5768B525u, 0x206F85B3u, 0xB966D409u, 0xCE61E49Fu,
    0x5EDEF90Eu, 0x29D9C998u, 0xB0D09822u, 0xC7D7A8B4u, 0x59B33D17u, 0x2EB40D81u,
    0xB7BD5C3Bu, 0xC0BA6CADu, 0xEDB88320u, 0x9ABFB3B6u, 0x03B6E20Cu, 0x74B1D29Au,
    0xEAD54739u, 0x9DD277AFu, 0x04DB2615u, 0x73DC1683u, 0xE3630B12u, 0x94643B84u,
    0x0D6D6A3Eu, 0x7A6A5AA8u, 0xE40ECF0Bu, 0x9309FF9Du, 0x0A00AE27u, 0x7D079EB1u,
    0xF00F9344u, 0x8708A3D2u, 0x1E01F268u, 0x6906C2FEu, 0xF762575Du, 0x806567CBu,
    0x196C3671u, 0x6E6B06E7u, 0xFED41B76u, 0x89D32BE0u, 0x10DA7A5Au, 0x67DD4ACCu,
    0xF9B9DF6Fu, 0x8EBEEFF9u, 0x17B7BE43u, 0x60B08ED5u, 0xD6D6A3E8u, 0xA1D1937Eu,
    0x38D8C2C4u, 0x4FDFF252u, 0xD1BB67F1u, 0xA6BC5767u, 0x3FB506DDu, 0x48B2364Bu,
    0xD80D2BDAu, 0xAF0A1B4Cu, 0x36034AF6u, 0x41047A60u, 0xDF60EFC3u, 0xA867DF55u,
    0x316E8EEFu, 0x4669BE79u, 0xCB61B38Cu, 0xBC66831Au, 0x256FD2A0u, 0x5268E236u,
    0xCC0C7795u, 0xBB0B4703u, 0x220216B9u, 0x5505262Fu, 0xC5BA3BBEu, 0xB2BD0B28u,
    0x2BB45A92u, 0x5CB36A04u, 0xC2D7FFA7u, 0xB5D0CF31u, 0x2CD99E8Bu, 0x5BDEAE1Du,
    0x9B64C2B0u, 0xEC63F226u, 0x756AA39Cu, 0x026D930Au, 0x9C0906A9u, 0xEB0E363Fu,
    0x72076785u, 0x05005713u, 0x95BF4A82u, 0xE2B87A14u, 0x7BB12BAEu, 0x0CB61B38u,
    0x92D28E9Bu, 0xE5D5BE0Du, 0x7CDCEFB7u, 0x0BDBDF21u, 0x86D3D2D4u, 0xF1D4E242u,
    0x68DDB3F8u, 0x1FDA836Eu, 0x81BE16CDu, 0xF6B9265Bu, 0x6FB077E1u, 0x18B74777u,
    0x88085AE6u, 0xFF0F6A70u, 0x66063BCAu, 0x11010B5Cu, 0x8F659EFFu, 0xF862AE69u,
    0x616BFFD3u, 0x166CCF45u, 0xA00AE278u, 0xD70DD2EEu, 0x4E048354u, 0x3903B3C2u,
    0xA7672661u, 0xD06016F7u, 0x4969474Du, 0x3E6E77DBu, 0xAED16A4Au, 0xD9D65ADCu,
    0x40DF0B66u, 0x37D83BF0u, 0xA9BCAE53u, 0xDEBB9EC5u, 0x47B2CF7Fu, 0x30B5FFE9u,
    0xBDBDF21Cu, 0xCABAC28Au, 0x53B39330u, 0x24B4A3A6u, 0xBAD03605u, 0xCDD70693u,
    0x54DE5729u, 0x23D967BFu, 0xB3667A2Eu, 0xC4614AB8u, 0x5D681B02u, 0x2A6F2B94u,
    0xB40BBE37u, 0xC30C8EA1u, 0x5A05DF1Bu, 0x2D02EF8Du,
};

uint32_t fr_crc32(uint32_t crc, const void *data, size_t len)
{
    const uint8_t *p = (const uint8_t *)data;
    crc = ~crc;
    for (size_t i = 0; i < len; ++i) {
        crc = (crc >> 8) ^ kCrcTable[(crc ^ p[i]) & 0xFFu];
    }
    return ~crc;
}

uint32_t fr_crc32_f64(uint32_t crc, const double *v, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        uint64_t bits;
        memcpy(&bits, &v[i], sizeof bits);
        uint8_t le[8];
        for (int b = 0; b < 8; ++b) {
            le[b] = (uint8_t)(bits >> (8 * b));
        }
        crc = fr_crc32(crc, le, sizeof le);
    }
    return crc;
}

/*
 * feedrig transport, CAN: frames and the plant link.
 *
 * C11, no heap, no globals, no I/O: the SocketCAN ports (transport/socketcan)
 * move co_frame_t to and from a socket; everything here is pure encoding and
 * decoding, shared by the drive node (firmware/port/canopen/co_drive.h) and the
 * plant node (sim/port/can_plant.cpp), and fuzzed (tests/canopen/fuzz_*.c).
 * It includes no firmware and no sim header: both sides depend on it.
 *
 * Bus layout (11-bit identifiers; drive node id N = 1, plant node id P = 2 by default):
 *   0x000        NMT                          host -> all      classic, 2 bytes
 *   0x080        SYNC (one per lockstep tick) plant -> all      classic, 1 byte (counter 1..240)
 *   0x080+N      EMCY                         drive -> host    classic, 8 bytes
 *   0x180+N      TPDO1 actuation              drive -> plant   CAN FD, 32 bytes
 *   0x180+P      TPDO1 of the plant = sensors plant -> drive   CAN FD, 48 bytes (drive RPDO1)
 *   0x280+N      TPDO2 statusword, mode display (on change)  drive -> host  classic, 3 bytes
 *   0x300+N      RPDO2 controlword, mode      host -> drive    classic, 3 bytes
 *   0x380+N      TPDO3 statusword, position actual (every SYNC)  drive -> host  classic, 6 bytes
 *   0x400+N      RPDO3 target position (CSP, at the next SYNC)  host -> drive  classic, 4 bytes (INTEGER32)
 *   0x480+N      TPDO4 statusword, velocity actual (every SYNC)  drive -> host  classic, 6 bytes
 *   0x500+N      RPDO4 target velocity        host -> drive    classic, 4 bytes
 *                (the CiA 402 PDOs are the drive's defaults, remappable: docs/cia402.md)
 *   0x580+N/0x600+N  SDO server / client      classic, 8 bytes
 *   0x700+N/0x700+P  heartbeat / boot-up      classic, 1 byte
 *   0x6D0        SIM_CONTROL                  host -> plant    classic, 8 bytes
 *   0x6D1        SIM_REPLY                    plant -> host    classic, 8 bytes
 *   0x6D2        SIM_STATUS                   plant -> host    CAN FD, 48 bytes
 *                (the simulator's own frames, no CANopen object: in 0x680..0x6DF, which CiA 301
 *                neither restricts (7.3.5: 0x000-0x07F, 0x101-0x180, 0x581-0x5FF, 0x601-0x67F,
 *                0x6E0-0x6FF, 0x701-0x7FF) nor gives to the predefined connection set)
 *
 * The plant-link PDOs carry doubles as IEEE-754 little-endian bytes (bit
 * exact) and the tick number, plant reset epoch and run id, so a lost, late,
 * duplicated or stale frame is detected by number, never absorbed. They are
 * single CAN FD frames (vcan takes FD with MTU 72); see docs/can.md and
 * transport/can/feedrig.dbc.
 *
 * Classic mode (--can-mode classic; a classic-only bus, MTU 16): the three FD frames above
 * travel each as a numbered sequence of classic 8-byte frames on the same identifier, sent
 * back to back in one batch; every other frame is unchanged:
 *   0x6D2        SIM_STATUS   7 segments (48 payload bytes)
 *   0x180+N      actuation    5 segments (32 payload bytes)
 *   0x180+P      sensors      7 segments (48 payload bytes)
 * Segment byte 0: bits 0..2 the segment index (0 first), bits 3..7 the tick number & 31
 * (the payload's own tick, its bytes 0..3); bytes 1..7: payload bytes 7*index .. 7*index+6,
 * the bytes past the payload's end in the last segment zero. So per lockstep tick the bus
 * carries SYNC + 7 + 5 = 13 frames instead of 3 (co_seg_* below reassembles and refuses).
 */
#ifndef FEEDRIG_CO_LINK_H
#define FEEDRIG_CO_LINK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define CO_MAX_DATA 64u

/* One CAN frame as the protocol core sees it (no RTR, no error frames: the
 * port turns error frames into co_drive_bus_event calls). */
typedef struct {
    uint32_t id;              /* 11-bit identifier */
    uint8_t len;              /* data bytes: 0..8 classic, 0..64 FD (a valid FD length) */
    uint8_t fd;               /* 1: CAN FD frame */
    uint8_t data[CO_MAX_DATA];
} co_frame_t;

/* Fixed identifiers. */
enum {
    CO_ID_NMT = 0x000,
    CO_ID_SIM_CONTROL = 0x6D0, /* the simulator link: outside every CAN-ID CiA 301 restricts (7.3.5) */
    CO_ID_SIM_REPLY = 0x6D1,
    CO_ID_SIM_STATUS = 0x6D2,
    CO_ID_SYNC = 0x080,
    CO_ID_EMCY = 0x080,     /* + node id */
    CO_ID_TPDO1 = 0x180,    /* + node id */
    CO_ID_TPDO2 = 0x280,
    CO_ID_RPDO3 = 0x400,
    CO_ID_SDO_TX = 0x580,   /* server -> client */
    CO_ID_SDO_RX = 0x600,   /* client -> server */
    CO_ID_HEARTBEAT = 0x700
};

#define CO_DEFAULT_DRIVE_NODE 1u
#define CO_DEFAULT_PLANT_NODE 2u
#define CO_SYNC_OVERFLOW 240u /* 0x1019: the SYNC counter runs 1..240 */

/* Frame sizes of the plant link. */
#define CO_SENSOR_PDO_LEN 48u
#define CO_ACTUATION_PDO_LEN 32u
#define CO_SIM_STATUS_LEN 48u

/* The SYNC counter that belongs to a tick. */
uint8_t co_sync_counter(uint32_t tick);

/* Valid CAN FD data lengths are 0..8, 12, 16, 20, 24, 32, 48, 64. */
int co_fd_len_valid(uint8_t len);

/* Little-endian field access (no alignment assumptions). */
void co_put_u16(uint8_t *p, uint16_t v);
void co_put_u32(uint8_t *p, uint32_t v);
void co_put_f64(uint8_t *p, double v);
uint16_t co_get_u16(const uint8_t *p);
uint32_t co_get_u32(const uint8_t *p);
double co_get_f64(const uint8_t *p);

/* ---- sensor PDO (plant TPDO1 -> drive RPDO1), one per tick --------------------- */

enum {
    CO_SENSOR_STOP_ON_FAULT = 1u << 0 /* the plant ends the run after a tick the drive faulted on */
};

typedef struct {
    uint32_t tick;          /* tick this sample belongs to */
    uint32_t ticks_left;    /* ticks of the run still to come after this one */
    uint16_t epoch;         /* plant reset counter (tick numbering restarts at 0) */
    uint8_t flags;          /* CO_SENSOR_* */
    uint8_t sync_counter;   /* co_sync_counter(tick): the SYNC this sample follows */
    uint32_t run_id;        /* simulator-control run this tick belongs to */
    double encoder_pos_m;
    double current_a;
    double aux_pos_m;
    double bus_voltage_v;
} co_sensor_pdo_t;

void co_sensor_encode(const co_sensor_pdo_t *s, uint8_t plant_node, co_frame_t *f);
/* 0 when f is a well-formed sensor PDO from plant_node (FD, 48 bytes); -1 otherwise. */
int co_sensor_decode(const co_frame_t *f, uint8_t plant_node, co_sensor_pdo_t *s);

/* ---- actuation PDO (drive TPDO1 -> plant), the answer to each sensor PDO ------- */

enum {
    CO_ACT_ENABLE = 1u << 0,       /* power stage switching */
    CO_ACT_FAULT = 1u << 1,        /* the drive is in FAULT */
    CO_ACT_MISSING = 1u << 2,      /* stepped without its sensor sample (lost / malformed / late) */
    CO_ACT_RUNNING = 1u << 3       /* a test move is running */
};

typedef struct {
    uint32_t tick;          /* tick this actuation answers */
    uint32_t fault_bits;    /* the drive's latched fault bits (fr_axis.h FR_FAULT_*) */
    uint16_t epoch;         /* echo of the sensor PDO's epoch */
    uint8_t flags;          /* CO_ACT_* */
    uint8_t sync_counter;   /* echo */
    uint32_t run_id;        /* echo */
    double voltage_cmd_v;
    double duty;
} co_actuation_pdo_t;

void co_actuation_encode(const co_actuation_pdo_t *a, uint8_t drive_node, co_frame_t *f);
int co_actuation_decode(const co_frame_t *f, uint8_t drive_node, co_actuation_pdo_t *a);

/* ---- simulator control (host <-> plant) ------------------------------------------- */

enum {
    CO_SIM_RESET = 1,   /* arg: noise seed; plant at rest at tick 0, epoch + 1 */
    CO_SIM_RUN = 2,     /* arg: ticks; flags bit 0: stop on fault */
    CO_SIM_STOP = 3,    /* end a run after the current tick */
    CO_SIM_STATUS = 4,  /* answered by SIM_STATUS */
    CO_SIM_INJECT = 5   /* fault injection for tests: kind in byte 3, tick in arg */
};

/* The stall of CO_INJ_DELAY [us]. */
#define CO_INJ_DELAY_US 3000000u

enum {
    CO_INJ_CLEAR = 0,          /* no injection */
    CO_INJ_DROP_SENSOR = 1,    /* SYNC of the tick sent, its sensor PDO not */
    CO_INJ_STALE_SENSOR = 2,   /* after the tick's sensor PDO, the previous tick's again */
    CO_INJ_MALFORMED = 3,      /* the tick's sensor PDO truncated to 20 bytes */
    CO_INJ_DROP_ACTUATION = 4, /* the actuation answering the tick is ignored (as lost) */
    CO_INJ_DUPLICATE = 5,      /* the tick's sensor PDO sent twice */
    CO_INJ_CLASSIC = 6,        /* the tick's sensor PDO sent as a classic 8-byte frame (classic mode:
                                  as the one CAN FD frame; an MTU-16 bus cannot carry it) */
    CO_INJ_DROP_SEGMENT = 7,   /* classic mode only: segment 3 of the tick's sensor PDO not sent */
    CO_INJ_DELAY = 8,          /* real-time test hook: the plant stalls CO_INJ_DELAY_US before the tick */
    CO_INJ_KIND_COUNT
};

enum { CO_SIM_FLAG_STOP_ON_FAULT = 1u << 0 };

typedef struct {
    uint8_t op;      /* CO_SIM_* */
    uint8_t seq;     /* request number, echoed in the reply */
    uint8_t flags;   /* CO_SIM_FLAG_* */
    uint8_t kind;    /* INJECT: CO_INJ_* */
    uint32_t arg;    /* RESET seed, RUN ticks, INJECT tick */
} co_sim_control_t;

void co_sim_control_encode(const co_sim_control_t *c, co_frame_t *f);
/* 0 when well formed (classic, 8 bytes, known op, known inject kind), else -1. */
int co_sim_control_decode(const co_frame_t *f, co_sim_control_t *c);

enum {
    CO_SIMR_OK = 0,
    CO_SIMR_REFUSED = 1,         /* malformed or not allowed now (a run in progress) */
    CO_SIMR_ACT_TIMEOUT = 2,     /* run aborted: no actuation PDO in time */
    CO_SIMR_ACT_BAD = 3,         /* run aborted: actuation for a later tick / other epoch */
    CO_SIMR_STOPPED_FAULT = 4,   /* run ended early: the drive faulted (stop on fault) */
    CO_SIMR_STOPPED = 5,         /* run ended early by STOP */
    CO_SIMR_DEADLINE_MISS = 6,   /* real time, --miss-policy fault: a tick missed its deadline */
    CO_SIMR_SYNC_TIMEOUT = 7     /* SYNC following: no SYNC from the master within the tick timeout */
};

enum { CO_SIMR_PROGRESS = 1, CO_SIMR_DONE = 2 };

typedef struct {
    uint8_t op;       /* echo */
    uint8_t seq;      /* echo */
    uint8_t status;   /* CO_SIMR_* */
    uint8_t kind;     /* CO_SIMR_PROGRESS or CO_SIMR_DONE */
    uint32_t ticks;   /* RUN: ticks run so far */
} co_sim_reply_t;

void co_sim_reply_encode(const co_sim_reply_t *r, co_frame_t *f);
int co_sim_reply_decode(const co_frame_t *f, co_sim_reply_t *r);

typedef struct {
    uint32_t tick;                  /* the plant's current tick */
    uint16_t epoch;
    uint8_t running;
    uint8_t last_status;            /* CO_SIMR_* of the last run */
    uint32_t actuation_received;
    uint32_t actuation_stale;       /* for an earlier tick (duplicate / late): ignored */
    uint32_t actuation_bad;         /* malformed, later tick or other epoch */
    uint32_t actuation_timeouts;
    uint32_t actuation_missing;     /* answers the drive stepped without a sample */
    uint32_t injected;              /* injections carried out */
    uint32_t frames_malformed;      /* malformed frames received (any id the plant reads) */
    uint32_t bus_errors;            /* write errors and error frames */
    double ticks_per_s;             /* lockstep rate of the last run */
} co_sim_status_t;

void co_sim_status_encode(const co_sim_status_t *s, co_frame_t *f);
int co_sim_status_decode(const co_frame_t *f, co_sim_status_t *s);

/* ---- classic CAN: an FD payload as numbered classic segments ----------------------- */

#define CO_SEG_LEN 8u          /* every segment is a classic frame of 8 bytes */
#define CO_SEG_PAYLOAD 7u      /* payload bytes per segment (bytes 1..7) */
#define CO_SEG_INDEX_MASK 0x07u
#define CO_SEG_TICK_SHIFT 3u
#define CO_SEG_TICK_MASK 0x1Fu /* tick & 31 in bits 3..7 */
#define CO_SEG_MAX 7u          /* segments of the longest payload (48 bytes) */
#define CO_SENSOR_SEGS 7u
#define CO_ACTUATION_SEGS 5u
#define CO_SIM_STATUS_SEGS 7u

/* Segments of a payload of len bytes: ceil(len / 7). */
uint8_t co_seg_count(uint8_t payload_len);
/* Byte 0 of segment `index` of the payload whose tick is `tick`. */
uint8_t co_seg_header(uint8_t index, uint32_t tick);

/* Splits the FD frame f (a plant-link payload of 8..49 bytes starting with its u32 tick) into
 * classic segments out[0..n-1] on f's identifier; returns n (0 when f's length is outside
 * 8..49). */
uint8_t co_seg_split(const co_frame_t *f, co_frame_t out[CO_SEG_MAX]);

/* What co_seg_rx_push made of one frame. Refusals are < 0. */
typedef enum {
    CO_SEG_MORE = 0,       /* accepted; more segments to come */
    CO_SEG_DONE = 1,       /* accepted; the payload is complete: *out is the FD frame (fd = 1) */
    CO_SEG_IGNORED = 2,    /* a later segment of a sequence already refused: dropped, not counted */
    CO_SEG_E_LENGTH = -1,  /* not a classic 8-byte frame on this identifier, or padding not zero */
    CO_SEG_E_INDEX = -2,   /* index past the payload's last segment, or one already received */
    CO_SEG_E_TICK = -3,    /* tick bits other than the sequence's, or than the payload's own tick */
    CO_SEG_E_MISSING = -4, /* an earlier segment never came: a gap in the indices, a sequence without
                              its first segment, or a new first segment before the last one (this
                              frame then starts the next sequence) */
    CO_SEG_E_EXTRA = -5    /* a segment of a sequence that was already complete */
} co_seg_result_t;

typedef struct {
    uint32_t id;           /* the identifier reassembled */
    uint8_t len;           /* payload length */
    uint8_t state;         /* 0 idle (expects index 0), 1 assembling, 2 discarding until an index 0 */
    uint8_t next;          /* assembling: the next index expected */
    uint8_t tick_bits;     /* of the sequence in progress */
    uint8_t last_bits;     /* of the last sequence completed */
    uint8_t have_last;
    uint8_t buf[CO_SEG_MAX * CO_SEG_PAYLOAD];
} co_seg_rx_t;

/* payload_len 8..49 (the PDO's FD length). */
void co_seg_rx_init(co_seg_rx_t *r, uint32_t id, uint8_t payload_len);
co_seg_result_t co_seg_rx_push(co_seg_rx_t *r, const co_frame_t *f, co_frame_t *out);
/* The tick ends (a SYNC, a timeout): abandons a sequence in progress. 1 when one was in
 * progress (its missing segments now count as lost), 0 otherwise. */
int co_seg_rx_flush(co_seg_rx_t *r);

#ifdef __cplusplus
}
#endif

#endif /* FEEDRIG_CO_LINK_H */

/*
 * feedrig CANopen port: the drive node (CiA 301 + CiA 402 over the firmware core).
 *
 * C11, no heap, no globals, no I/O. The caller owns the co_drive_t and the
 * fr_axis_t it serves, feeds received frames to co_drive_rx, calls
 * co_drive_poll when co_drive_next_deadline_us says so, and sends what
 * co_drive_tx_pop hands out, in that order. Times are microseconds on any
 * monotonic clock.
 *
 *   NMT slave      boot-up, PRE-OPERATIONAL, OPERATIONAL, STOPPED, reset node / communication
 *   heartbeat      producer (0x1017) and one consumer (0x1016 sub 1, the plant node)
 *   EMCY           on every fault bit that latches, with the fault code; error register 0x1001,
 *                  error history 0x1003, 0x603F
 *   SYNC consumer  0x080: one per lockstep tick, counter 1..240 (0x1019)
 *   PDOs           RPDO1 sensors from the plant (CAN FD; classic mode: 7 segments), TPDO1
 *                  actuation (CAN FD; classic mode: 5 segments),
 *                  TPDO2 statusword / mode / error code (on change), RPDO3 target position (sync)
 *   SDO server     expedited, segmented and block upload; expedited and segmented download
 *   storage        0x1010 store parameters ("save"), 0x1011 restore default parameters ("load"):
 *                  the port's store_params callback writes the set to non-volatile storage;
 *                  NMT reset node (and the next start) boots with what was stored
 *   CiA 402        controlword 0x6040, statusword 0x6041, modes 0x6060/0x6061
 *                  (1 pp, 3 pv, 6 homing, 8 / 9 / 10 cyclic synchronous position / velocity /
 *                  torque, -16 feedrig test move), 0x607A, 0x60FF, 0x6071, 0x6064, 0x606C, 0x6077,
 *                  0x6078, 0x6065, gains 0x60F6/0x60F9/0x60FB (docs/cia402.md)
 *   manufacturer   0x2001..0x201D every firmware parameter, 0x2000 + id (fr_param_by_id), 0x2100
 *                  parameter transaction, 0x2101 last refusal, 0x2200 test move, 0x2300..0x2302
 *                  trace (configure, info, read-out by segmented or block upload), 0x2310/0x2320
 *                  the plant-link PDO contents, 0x2400 drive status, 0x2401 link counters
 * The object dictionary is co_od_table(); firmware/port/canopen/feedrig-drive.eds is generated
 * from it (feedrig-eds-gen) and checked against it by a test.
 */
#ifndef FEEDRIG_CO_DRIVE_H
#define FEEDRIG_CO_DRIVE_H

#include <stdint.h>

#include "co_link.h"
#include "feedrig/fr_axis.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- SDO abort codes (CiA 301) ----------------------------------------------------- */
#define CO_ABORT_TOGGLE 0x05030000u
#define CO_ABORT_TIMEOUT 0x05040000u
#define CO_ABORT_COMMAND 0x05040001u
#define CO_ABORT_BLKSIZE 0x05040002u
#define CO_ABORT_SEQNO 0x05040003u
#define CO_ABORT_CRC 0x05040004u
#define CO_ABORT_WRITE_ONLY 0x06010001u
#define CO_ABORT_READ_ONLY 0x06010002u
#define CO_ABORT_NO_OBJECT 0x06020000u
#define CO_ABORT_PARAM_INCOMPATIBLE 0x06040043u
#define CO_ABORT_LENGTH 0x06070010u
#define CO_ABORT_NO_SUB 0x06090011u
#define CO_ABORT_VALUE 0x06090030u
#define CO_ABORT_VALUE_HIGH 0x06090031u
#define CO_ABORT_VALUE_LOW 0x06090032u
#define CO_ABORT_GENERAL 0x08000000u
#define CO_ABORT_STORE 0x08000020u      /* data cannot be transferred or stored to the application */
#define CO_ABORT_STATE 0x08000022u

/* ---- EMCY error codes ----------------------------------------------------------------- */
#define CO_EMCY_NONE 0x0000u            /* error reset */
#define CO_EMCY_OVERCURRENT 0x2310u
#define CO_EMCY_SOFTWARE 0x6100u        /* a non-finite value in the loops */
#define CO_EMCY_COMM 0x8100u            /* NMT left OPERATIONAL while enabled */
#define CO_EMCY_ERROR_PASSIVE 0x8120u
#define CO_EMCY_HEARTBEAT 0x8130u
#define CO_EMCY_BUS_OFF 0x8140u         /* sent when the bus is back */
#define CO_EMCY_PROTOCOL 0x8200u        /* tick sequence: a stale, lost or late sensor PDO */
#define CO_EMCY_PDO_LENGTH 0x8210u      /* a malformed PDO */
#define CO_EMCY_SYNC_LENGTH 0x8240u
#define CO_EMCY_RPDO_TIMEOUT 0x8250u    /* watchdog: sensor samples missing */
#define CO_EMCY_FOLLOWING 0x8611u
#define CO_EMCY_TRAVEL 0x8612u
#define CO_EMCY_DIVERGED 0x8500u        /* position controller: the loop left every physical bound */
#define CO_EMCY_FEEDBACK_LOST 0x7305u   /* incremental sensor 1 fault (IEC 61800-7-201): no sensor sample
                                           within the feedback time-out while samples were expected */

/* Why the port raised a fault or an EMCY (EMCY byte 4, 0x2401 sub 16). */
typedef enum {
    CO_CAUSE_NONE = 0,
    CO_CAUSE_LOST = 1,         /* a sensor PDO did not arrive (SYNC without it, or a gap) */
    CO_CAUSE_STALE = 2,        /* a sensor PDO for an earlier tick (duplicate or late) */
    CO_CAUSE_MALFORMED = 3,    /* a PDO or SYNC of the wrong length or format */
    CO_CAUSE_BUS_OFF = 4,
    CO_CAUSE_HEARTBEAT = 5,    /* the plant node's heartbeat timed out */
    CO_CAUSE_ERROR_PASSIVE = 6,
    CO_CAUSE_STALLED = 7,      /* a run in progress and no next SYNC in time */
    CO_CAUSE_NMT = 8,          /* NMT left OPERATIONAL while the axis was enabled */
    CO_CAUSE_AXIS = 9,         /* a fault of the firmware core itself */
    CO_CAUSE_FEEDBACK = 10     /* no sensor PDO within the feedback time-out while one was expected */
} co_cause_t;

typedef enum {
    CO_NMT_INITIALISING = 0,
    CO_NMT_STOPPED = 4,
    CO_NMT_OPERATIONAL = 5,
    CO_NMT_PRE_OPERATIONAL = 127
} co_nmt_state_t;

typedef enum {
    CO_402_NOT_READY = 0,
    CO_402_SWITCH_ON_DISABLED,
    CO_402_READY_TO_SWITCH_ON,
    CO_402_SWITCHED_ON,
    CO_402_OPERATION_ENABLED,
    CO_402_QUICK_STOP_ACTIVE,
    CO_402_FAULT_REACTION_ACTIVE,
    CO_402_FAULT
} co_402_state_t;

/* Modes of operation (0x6060 / 0x6061). */
#define CO_MODE_NONE 0
#define CO_MODE_PP 1          /* profile position: set-point handshake (controlword bits 4, 5, 6) */
#define CO_MODE_PV 3          /* profile velocity */
#define CO_MODE_HOMING 6      /* homing: methods 35 and 37 (the current position) */
#define CO_MODE_CSP 8         /* cyclic synchronous position: 0x607A every SYNC */
#define CO_MODE_CSV 9         /* cyclic synchronous velocity: 0x60FF every SYNC, the speed loop on it */
#define CO_MODE_CST 10        /* cyclic synchronous torque: 0x6071 every SYNC, the current loop on it */
#define CO_MODE_TEST_MOVE (-16) /* manufacturer: the firmware's test move (0x2200), bit 4 starts it */

/* Quick stop, shutdown, disable operation, halt and fault reaction option codes (0x605A..0x605E). */
enum {
    CO_OPT_DISABLE = 0,       /* disable the drive function (output off at once) */
    CO_OPT_SLOW_DOWN = 1,     /* slow down on the slow down ramp (0x6084) */
    CO_OPT_QUICK_RAMP = 2,    /* slow down on the quick stop ramp (0x6085) */
    CO_OPT_SLOW_DOWN_STAY = 5, /* quick stop: on the slow down ramp, stay in QUICK STOP ACTIVE */
    CO_OPT_QUICK_RAMP_STAY = 6 /* quick stop: on the quick stop ramp, stay in QUICK STOP ACTIVE */
};

/* What the set-point generator is stopping for (co_402_t.stop). */
enum { CO_STOP_NONE = 0, CO_STOP_QUICK, CO_STOP_HALT, CO_STOP_SHUTDOWN, CO_STOP_DISABLE_OP };

/* The CiA 402 drive: option codes, factor group, profile objects, the set-point generator. */
typedef struct {
    int16_t qs_option;          /* 0x605A */
    int16_t shutdown_option;    /* 0x605B */
    int16_t disable_option;     /* 0x605C */
    int16_t halt_option;        /* 0x605D */
    int16_t fault_option;       /* 0x605E */
    uint32_t enc_inc, enc_rev;  /* 0x608F: increments per motor revolution (a linear motor: per metre) */
    uint32_t gear_motor, gear_shaft; /* 0x6091: motor revolutions per shaft revolutions */
    uint32_t feed, feed_rev;    /* 0x6092: feed [user units] per shaft revolutions */
    uint8_t polarity;           /* 0x607E: bit 7 position, bit 6 velocity */
    uint32_t fe_window;         /* 0x6065 [user units]; 0xFFFFFFFF: off */
    uint16_t fe_timeout_ms;     /* 0x6066 */
    uint32_t pos_window;        /* 0x6067 [user units]; 0xFFFFFFFF: off */
    uint16_t pos_window_ms;     /* 0x6068 */
    uint16_t vel_window;        /* 0x606D [user units/s] */
    uint16_t vel_window_ms;     /* 0x606E */
    int32_t sw_min, sw_max;     /* 0x607D [user units]; min == max: no limit */
    uint32_t max_profile_vel;   /* 0x607F [user units/s] */
    uint32_t profile_vel;       /* 0x6081 [user units/s] */
    uint32_t profile_acc;       /* 0x6083 [user units/s^2] */
    uint32_t profile_dec;       /* 0x6084 [user units/s^2] */
    uint32_t qs_dec;            /* 0x6085 [user units/s^2] */
    int32_t target_pos;         /* 0x607A [user units] */
    int32_t target_vel;         /* 0x60FF [user units/s] */
    uint32_t rated_ma;          /* 0x6075 motor rated current [mA] */
    int16_t target_torque;      /* 0x6071 [per mille of the rated torque = of the rated current 0x6075] */
    uint32_t rated_torque_mn;   /* 0x6076 the motor's force at the rated current [mN] (0: not given) */
    uint8_t ip_units;           /* 0x60C2 sub 1 */
    int8_t ip_index;            /* 0x60C2 sub 2 (period = sub 1 x 10^sub 2 s) */
    int8_t homing_method;       /* 0x6098 */
    int32_t home_offset;        /* 0x607C [user units] */
    double zero_m;              /* encoder position of user position 0 (set by homing) */
    /* the set-point generator (position demand), metres and m/s */
    uint8_t sp_valid;
    double sp_m, sp_v;
    uint8_t stop;               /* CO_STOP_* */
    uint8_t stop_stay;          /* quick stop: stay in QUICK STOP ACTIVE once stopped */
    uint8_t stopped;            /* the stop ramp reached standstill */
    /* profile position */
    uint8_t pp_active;          /* a set-point being travelled to */
    double pp_target_m;
    uint8_t pp_ack;             /* statusword bit 12, until controlword bit 4 falls */
    uint8_t pp_buffered;        /* a second set-point waits for the first to be reached */
    double pp_next_m;
    int32_t pp_target_user;     /* the set-point accepted last (bit 10 compares with it) */
    /* cyclic synchronous position */
    uint8_t csp_valid;          /* a target written since OPERATION ENABLED */
    uint8_t csp_new;            /* a target not yet started on */
    uint32_t csp_k;             /* ticks into the interpolation period */
    double csp_from_m;          /* the demand when the target came */
    /* cyclic synchronous velocity / torque: the set-point given to the speed / current loop */
    uint8_t cyc_valid;          /* a target written since OPERATION ENABLED (or since the mode) */
    uint8_t cyc_new;            /* a target not yet started on */
    uint32_t cyc_k;             /* ticks into the interpolation period */
    double cyc_from;            /* the set-point when the target came [m/s or A] */
    double cyc_value;           /* the set-point of the last tick [m/s or A] */
    int8_t cyc_hold;            /* -1 / 1: held at the min / max software position limit */
    /* homing */
    uint8_t homed;              /* homing attained (bit 12 in homing mode) */
    /* status */
    uint32_t fe_ticks;          /* ticks outside the following-error window in a row */
    uint32_t win_ticks;         /* ticks inside the position / velocity window in a row */
    uint8_t win_reached;        /* inside long enough: statusword bit 10 */
    uint8_t following_error;    /* statusword bit 13 */
    uint8_t limit_active;       /* a software position limit clamped the demand this tick */
} co_402_t;

/* One mapped PDO of the CiA 402 set (RPDO1..4, TPDO1..4): communication and mapping
 * parameters as written by SDO (CiA 301), and its run-time state. */
#define CO_PDO_SLOTS 4u
typedef struct {
    uint32_t cob;               /* sub 1: bit 31 not valid, bit 30 no RTR, bits 0..10 the identifier */
    uint8_t type;               /* sub 2: 0 acyclic synchronous, 1..240 every n-th SYNC, 254/255 event */
    uint16_t inhibit_100us;     /* sub 3 (TPDO) */
    uint16_t event_ms;          /* sub 5 (TPDO): 0 off */
    uint8_t sync_start;         /* sub 6 (TPDO) */
    uint8_t n;                  /* mapping sub 0 */
    uint32_t map[8];            /* index << 16 | sub << 8 | bits */
    /* run-time */
    uint8_t buf[8];             /* RPDO: the synchronous frame waiting for the SYNC; TPDO: last sent */
    uint8_t len;
    uint8_t pending;            /* RPDO: buf waits for the SYNC; TPDO: a change waits for the inhibit time */
    uint8_t sent;               /* TPDO: buf is what was sent last */
    uint8_t sync_count;         /* TPDO: SYNCs since the last transmission */
    uint64_t last_tx_us;
    uint64_t next_event_us;
} co_pdo_t;

typedef enum {
    CO_BUS_ERROR_PASSIVE = 1,  /* controller error passive (warning) */
    CO_BUS_OFF = 2,            /* bus off: nothing can be sent; fault */
    CO_BUS_RESTARTED = 3,      /* back on the bus (EMCY 0x8140 then) */
    CO_BUS_ERROR_ACTIVE = 4    /* back to error active */
} co_bus_event_t;

/* CiA 301 signatures: written to 0x1010 / 0x1011 sub 1, as UNSIGNED32 little-endian. */
#define CO_SIGNATURE_SAVE 0x65766173u /* "save" */
#define CO_SIGNATURE_LOAD 0x64616F6Cu /* "load" */

/* Non-volatile storage of the drive's parameters, provided by the port (the C core
 * does no I/O): write `p` where the drive boots from; 0 when stored, else an SDO
 * abort code (CO_ABORT_STORE), the old contents kept. */
typedef uint32_t (*co_store_fn)(void *ctx, const fr_params_t *p);

/* The SDO server's default timeout: 5 s, the host's default per-request timeout (CanLink
 * timeout_s), so that a client slow to acknowledge a block (python under emulation) is not
 * aborted before it would give up itself. */
#define CO_DEFAULT_SDO_TIMEOUT_US 5000000u

/* The default feedback time-out: 2 s, as the plant's own wait for an actuation, so that a
 * loaded machine running a normal test does not trip it (docs/realtime.md). */
#define CO_DEFAULT_FEEDBACK_TIMEOUT_US 2000000u

typedef struct {
    uint8_t node_id;             /* 1..127 */
    uint8_t plant_node_id;       /* sender of the sensor PDOs, SYNC and the consumed heartbeat */
    uint16_t heartbeat_ms;       /* 0x1017 after reset (0: off) */
    uint16_t plant_heartbeat_ms; /* 0x1016 sub 1 consumer time after reset (0: off) */
    uint32_t tick_timeout_us;    /* a SYNC without its sensor PDO / a run without its next SYNC */
    uint32_t sdo_timeout_us;     /* a segmented or block transfer abandoned by the client: how long the
                                  server waits for the client's next frame (a block's acknowledgement,
                                  the next segment, the end) before aborting with 0x05040000; keep it
                                  >= the client's own response timeout (default CO_DEFAULT_SDO_TIMEOUT_US) */
    fr_params_t boot_params;     /* NMT reset node re-initialises the axis with these: the stored set
                                    (a store or a restore of the defaults replaces them) */
    co_store_fn store_params;    /* 0x1010 / 0x1011; NULL: no storage (0x1010/0x1011 sub 1 read 0,
                                    writes are refused with CO_ABORT_STORE) */
    void *store_ctx;             /* passed to store_params */
    uint8_t classic;             /* 1: classic CAN, the plant-link PDOs as segments (co_seg_*, co_link.h);
                                    0 (default): one CAN FD frame each */
    uint32_t feedback_timeout_us; /* no sensor PDO for this long while one is expected (a run in progress,
                                     or a SYNC waiting for its PDO): the feedback_lost fault, EMCY 0x7305
                                     (default CO_DEFAULT_FEEDBACK_TIMEOUT_US) */
    uint8_t sync_external;       /* 1: the SYNC comes from a foreign master that produces it whether or
                                    not the plant runs: a SYNC asks for a sample only while a run is in
                                    progress (0, default: the plant's own SYNC, one per tick it runs) */
} co_drive_config_t;

void co_drive_config_defaults(co_drive_config_t *cfg);

/* SDO server state. */
typedef struct {
    uint8_t state;
    uint16_t index;
    uint8_t sub;
    uint8_t toggle;
    uint32_t size;           /* bytes of the transfer */
    uint32_t offset;         /* bytes done */
    uint8_t buf[64];         /* small objects are snapshotted here at the initiate */
    uint8_t buffered;        /* 1: read from buf; 0: read from the object (domains) */
    uint64_t deadline_us;
    /* block upload */
    uint8_t blksize;
    uint8_t seqno;           /* last segment sent in this block */
    uint32_t block_off;      /* offset of the first byte of the current block */
    uint8_t crc_on;
    uint16_t crc;            /* CRC-16 (XMODEM) of the bytes acknowledged */
    uint16_t crc_block;      /* CRC of the bytes up to the end of the current block */
} co_sdo_server_t;

typedef struct {
    uint8_t n_channels;
    uint8_t signals[FR_TRACE_MAX_CHANNELS];
    uint32_t decimation, pre_trigger, length;
} co_trace_cfg_t;

/* Link counters (0x2401). */
typedef struct {
    uint32_t sensor_rx, sensor_lost, sensor_stale, malformed;
    uint32_t sync_rx, sync_mismatch, tick_timeouts, heartbeat_timeouts;
    uint32_t bus_off, error_passive, sdo_aborts, emcy_sent, tx_overflow;
} co_counters_t;

#define CO_TXQ_LEN 32u

typedef struct {
    co_drive_config_t cfg;
    fr_axis_t *ax;

    /* NMT, heartbeat */
    co_nmt_state_t nmt;
    uint16_t heartbeat_ms;       /* 0x1017 */
    uint32_t consumer_hb;        /* 0x1016 sub 1: node << 16 | ms */
    uint64_t next_hb_us;
    uint64_t plant_hb_seen_us;
    uint8_t plant_hb_active;     /* 1 once a heartbeat of the consumed node was seen */
    uint8_t plant_hb_lost;       /* 1 after a timeout, until the next heartbeat */
    uint8_t plant_nmt;           /* last NMT state in its heartbeat */

    /* CiA 402 */
    co_402_state_t s402;
    uint16_t controlword;
    int8_t mode;                 /* 0x6060 */
    co_402_t p;
    co_pdo_t rpdo[CO_PDO_SLOTS]; /* RPDO1..4 */
    co_pdo_t tpdo[CO_PDO_SLOTS]; /* TPDO1..4 */
    uint64_t now_us;             /* time of the frame or poll being handled */
    uint16_t error_code;         /* 0x603F */
    uint8_t error_register;      /* 0x1001 */
    uint32_t error_history[8];   /* 0x1003, newest first */
    uint8_t error_count;
    uint32_t faults_reported;    /* fault bits already announced by EMCY */
    co_cause_t cause;            /* why the port last raised a fault */
    uint8_t bus_off;             /* 1 while bus off */
    uint8_t error_passive;

    /* manufacturer objects */
    fr_params_t edit;            /* parameter transaction */
    uint8_t edit_open;
    int32_t last_code;           /* 0x2101 */
    uint16_t last_param;
    double last_value;
    uint32_t last_abort;
    fr_move_t move;              /* 0x2200 */
    co_trace_cfg_t trace_cfg;    /* 0x2300 */
    uint8_t rd_channel;          /* 0x2302 */
    uint32_t rd_first, rd_count, rd_crc;

    /* plant link */
    uint8_t awaiting_sensor;     /* a SYNC came, its sensor PDO not yet */
    uint8_t sync_counter;
    uint64_t sync_us;
    uint8_t have_epoch;
    uint16_t epoch;
    uint32_t expected_tick;
    uint32_t run_id;
    uint8_t in_run;              /* the last sensor PDO said more ticks would come */
    uint8_t stop_on_fault;
    uint64_t last_tick_us;
    co_sensor_pdo_t last_sensor; /* 0x2310 */
    co_actuation_pdo_t last_act; /* 0x2320 */
    co_seg_rx_t sensor_seg;      /* classic mode: the sensor PDO's segments */
    /* feedback watch (the port's clock, now_us): see co_drive_config_t.feedback_timeout_us */
    uint8_t feedback_expected;   /* a sensor PDO is expected (a run in progress or a SYNC waiting) */
    uint64_t feedback_since_us;  /* the last sensor PDO, or when the expectation began */
    uint32_t feedback_losses;

    co_counters_t n;
    co_sdo_server_t sdo;

    /* transmit queue */
    co_frame_t txq[CO_TXQ_LEN];
    uint32_t tx_head, tx_count;
} co_drive_t;

/* Initialises the node over an axis already initialised with cfg->boot_params
 * (fr_axis_init), and queues the boot-up message; the node is then PRE-OPERATIONAL. */
void co_drive_init(co_drive_t *d, fr_axis_t *ax, const co_drive_config_t *cfg, uint64_t now_us);

/* One received frame. */
void co_drive_rx(co_drive_t *d, const co_frame_t *f, uint64_t now_us);
/* Timers: heartbeat producer and consumer, tick timeout, SDO timeout. */
void co_drive_poll(co_drive_t *d, uint64_t now_us);
/* When co_drive_poll next has something to do (UINT64_MAX: nothing pending). */
uint64_t co_drive_next_deadline_us(const co_drive_t *d);
/* A controller event from the port (error frames, write errors). */
void co_drive_bus_event(co_drive_t *d, co_bus_event_t ev, uint64_t now_us);
/* Next frame to send: 1 and *f filled, or 0 when nothing is queued. */
int co_drive_tx_pop(co_drive_t *d, co_frame_t *f);

/* The statusword for the current state. */
uint16_t co_drive_statusword(const co_drive_t *d);
const char *co_402_state_name(co_402_state_t s);
/* The EMCY code of a fault bit (FR_FAULT_*), given the port's cause for external faults. */
uint16_t co_emcy_code(uint32_t fault_bit, co_cause_t cause);

/* ---- the object dictionary ------------------------------------------------------------- */

enum {
    CO_T_BOOLEAN = 0x01,
    CO_T_INTEGER8 = 0x02,
    CO_T_INTEGER16 = 0x03,
    CO_T_INTEGER32 = 0x04,
    CO_T_UNSIGNED8 = 0x05,
    CO_T_UNSIGNED16 = 0x06,
    CO_T_UNSIGNED32 = 0x07,
    CO_T_REAL32 = 0x08,
    CO_T_VISIBLE_STRING = 0x09,
    CO_T_DOMAIN = 0x0F,
    CO_T_REAL64 = 0x11
};

enum { CO_A_RO = 1, CO_A_WO = 2, CO_A_RW = 3, CO_A_CONST = 5 };
enum { CO_OBJ_VAR = 7, CO_OBJ_ARRAY = 8, CO_OBJ_RECORD = 9 };
enum {
    CO_F_PDO = 1u << 0,    /* PDO mappable */
    CO_F_NODEID = 1u << 1, /* DefaultValue is $NODEID + def */
    CO_F_PARAM = 1u << 2   /* a firmware parameter: range and default are the parameter table's */
};

/* One sub-object. Entries of one index are adjacent, sub 0 first. */
typedef struct {
    uint16_t index;
    uint8_t sub;
    uint8_t objtype;        /* CO_OBJ_*: of the whole index (same on every sub) */
    uint8_t type;           /* CO_T_* */
    uint8_t access;         /* CO_A_* */
    uint8_t flags;          /* CO_F_* */
    uint16_t kind;          /* how it is read and written (co_od.c) */
    uint16_t arg;           /* kind-specific: firmware parameter id, field number, ... */
    const char *objname;    /* name of the index (on sub 0 / the VAR) */
    const char *name;       /* name of this sub-object */
    double lo, hi;          /* allowed range of a written value (numeric types) */
    double def;             /* default (EDS DefaultValue); strings: see defstr */
    const char *defstr;     /* default of a string, NULL otherwise */
    const char *unit;       /* unit or "" (EDS comment) */
} co_od_entry_t;

const co_od_entry_t *co_od_table(uint32_t *count);
const co_od_entry_t *co_od_find(uint16_t index, uint8_t sub);

/* Object access for the SDO server (and tests): CO_OK (0) or an abort code.
 * co_od_size gives the size of a readable value now (domains vary). */
uint32_t co_od_size(co_drive_t *d, uint16_t index, uint8_t sub, uint32_t *size);
uint32_t co_od_read(co_drive_t *d, uint16_t index, uint8_t sub, uint32_t offset, uint8_t *buf,
                    uint32_t n);
uint32_t co_od_write(co_drive_t *d, uint16_t index, uint8_t sub, const uint8_t *buf, uint32_t n);

#ifdef __cplusplus
}
#endif

#endif /* FEEDRIG_CO_DRIVE_H */

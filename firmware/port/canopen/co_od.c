/* feedrig CANopen port: the drive's object dictionary (see co_drive.h). */
#include <math.h>
#include <string.h>

#include "co_internal.h"

/* How an entry is read and written. */
enum {
    K_CONST = 0,   /* def / defstr */
    K_PARAM,       /* firmware parameter arg (fr_param_by_id) */
    K_COB_NODE,    /* def + node id */
    K_COB_PLANT,   /* def + plant node id */
    K_FIELD,       /* co_drive_t state, field arg */
    K_PDO          /* a PDO parameter of RPDO2..4 / TPDO2..4 (co_pdo.c), arg CO_PDO_ARG_* */
};

/* Fields (K_FIELD). */
enum {
    F_ERROR_REGISTER = 1,
    F_ERR_COUNT,
    F_ERR_1, F_ERR_2, F_ERR_3, F_ERR_4, F_ERR_5, F_ERR_6, F_ERR_7, F_ERR_8,
    F_CONSUMER_HB,
    F_PRODUCER_HB,
    F_ERROR_CODE,
    F_CONTROLWORD,
    F_STATUSWORD,
    F_MODE,
    F_MODE_DISPLAY,
    F_POS_ACTUAL,
    F_VEL_ACTUAL,
    F_CUR_ACTUAL,
    F_TARGET,
    F_TX_BEGIN,
    F_TX_COMMIT,
    F_LAST_CODE,
    F_LAST_PARAM,
    F_LAST_VALUE,
    F_LAST_ABORT,
    F_MV_KIND, F_MV_AMP, F_MV_FREQ, F_MV_VMAX, F_MV_AMAX, F_MV_DUR, F_MV_JMAX,
    F_TC_NCH,
    F_TC_S1, F_TC_S2, F_TC_S3, F_TC_S4, F_TC_S5, F_TC_S6, F_TC_S7, F_TC_S8,
    F_TC_DEC, F_TC_PRE, F_TC_LEN, F_TC_ARM,
    F_TI_STATE, F_TI_NCH, F_TI_NSAMP, F_TI_FIRST, F_TI_TRIG, F_TI_PRE, F_TI_DEC,
    F_TI_S1, F_TI_S2, F_TI_S3, F_TI_S4, F_TI_S5, F_TI_S6, F_TI_S7, F_TI_S8,
    F_RD_CH, F_RD_FIRST, F_RD_COUNT, F_RD_DATA, F_RD_CRC,
    F_SN_TICK, F_SN_LEFT, F_SN_EPOCH, F_SN_FLAGS, F_SN_SYNC, F_SN_RUN, F_SN_ENC, F_SN_CUR,
    F_SN_AUX, F_SN_BUS,
    F_AC_TICK, F_AC_FAULTS, F_AC_EPOCH, F_AC_FLAGS, F_AC_SYNC, F_AC_RUN, F_AC_U, F_AC_DUTY,
    F_ST_STATE, F_ST_FAULTS, F_ST_FIRST, F_ST_LIMITS, F_ST_LIMIT_TICKS, F_ST_TICK, F_ST_TICKS_RUN,
    F_ST_MOVES, F_ST_MISSING, F_ST_APPLIED, F_ST_REFUSED, F_ST_TRACE, F_ST_NMT, F_ST_402,
    F_LC_SENSOR_RX, F_LC_LOST, F_LC_STALE, F_LC_MALFORMED, F_LC_SYNC_RX, F_LC_SYNC_MISMATCH,
    F_LC_TICK_TIMEOUTS, F_LC_HB_TIMEOUTS, F_LC_BUS_OFF, F_LC_ERR_PASSIVE, F_LC_SDO_ABORTS,
    F_LC_EMCY, F_LC_TX_OVERFLOW, F_LC_EPOCH, F_LC_IN_RUN, F_LC_CAUSE,
    F_STORE_ALL, F_RESTORE_ALL,
    /* CiA 402 (co_402.c) */
    F_POS_DEMAND, F_POS_INTERNAL, F_VEL_DEMAND, F_FE_ACTUAL, F_TARGET_VEL,
    F_QS_OPT, F_SD_OPT, F_DO_OPT, F_HALT_OPT, F_FAULT_OPT,
    F_FE_WIN, F_FE_TO, F_POS_WIN, F_POS_WIN_T, F_VEL_WIN, F_VEL_WIN_T, F_RATED_I, F_HOME_OFF,
    F_SWL_MIN, F_SWL_MAX, F_POLARITY, F_MAX_PVEL, F_PVEL, F_PACC, F_PDEC, F_QSDEC,
    F_ENC_INC, F_ENC_REV, F_GEAR_M, F_GEAR_S, F_FEED, F_FEED_REV, F_HOMING_METHOD, F_IP_UNITS, F_IP_INDEX,
    /* manufacturer: the SI values beside the CiA 402 ones (0x2500) */
    F_SI_POS, F_SI_VEL, F_SI_CUR, F_SI_DEMAND, F_SI_TARGET,
    /* CiA 402: cyclic synchronous torque */
    F_TARGET_TQ, F_TQ_DEMAND, F_RATED_TQ, F_TQ_ACTUAL
};

#define U8 CO_T_UNSIGNED8
#define U16 CO_T_UNSIGNED16
#define U32 CO_T_UNSIGNED32
#define I8 CO_T_INTEGER8
#define I16 CO_T_INTEGER16
#define I32 CO_T_INTEGER32
#define R64 CO_T_REAL64
#define STR CO_T_VISIBLE_STRING
#define DOM CO_T_DOMAIN
#define RO CO_A_RO
#define RW CO_A_RW
#define CONST CO_A_CONST
#define VAR CO_OBJ_VAR
#define REC CO_OBJ_RECORD
#define ARR CO_OBJ_ARRAY
#define P CO_F_PDO
#define BIG 1.0e300
#define U32MAX 4294967295.0

/* index, sub, objtype, type, access, flags, kind, arg, objname, name, lo, hi, def, defstr, unit */
#define E(i, s, o, t, a, fl, k, ar, on, n, lo, hi, df, unit) \
    {i, s, o, t, a, fl, k, ar, on, n, lo, hi, df, 0, unit}
#define S0(i, o, on, count) E(i, 0, o, U8, CONST, 0, K_CONST, 0, on, "Highest sub-index supported", 0, 255, count, "")
#define CV(i, t, on, v) E(i, 0, VAR, t, CONST, 0, K_CONST, 0, on, on, 0, U32MAX, v, "")
#define FLD(i, s, o, t, a, fl, f, on, n, lo, hi, df, unit) E(i, s, o, t, a, fl, K_FIELD, f, on, n, lo, hi, df, unit)
#define PRM(i, s, o, t, id, on, n) E(i, s, o, t, RW, CO_F_PARAM, K_PARAM, id, on, n, 0, 0, 0, "")
/* A PDO parameter (co_pdo.c): RPDO/TPDO slot sl (0: PDO 2), communication or mapping. */
#define PDOE(i, sl, dir, map, s, t, on, n, lo, hi, df, nodeid) \
    E(i, s, REC, t, RW, (nodeid) ? CO_F_NODEID : 0, K_PDO, (uint16_t)((map) | (dir) | ((sl) << 8) | (s)), on, n, lo, hi, df, "")
#define I32MIN (-2147483648.0)
#define I32MAX 2147483647.0
#define PVAR(id, t, n) PRM(0x2000 + id, 0, VAR, t, id, n, n)

static const co_od_entry_t kTable[] = {
    /* ---- communication profile (CiA 301) ---- */
    CV(0x1000, U32, "Device type", (double)0x00020192u /* CiA 402 servo drive */),
    FLD(0x1001, 0, VAR, U8, RO, P, F_ERROR_REGISTER, "Error register", "Error register", 0, 255, 0, ""),
    FLD(0x1003, 0, ARR, U8, RW, 0, F_ERR_COUNT, "Pre-defined error field", "Number of errors", 0, 0, 0, ""),
    FLD(0x1003, 1, ARR, U32, RO, 0, F_ERR_1, "Pre-defined error field", "Standard error field 1", 0, U32MAX, 0, ""),
    FLD(0x1003, 2, ARR, U32, RO, 0, F_ERR_2, "Pre-defined error field", "Standard error field 2", 0, U32MAX, 0, ""),
    FLD(0x1003, 3, ARR, U32, RO, 0, F_ERR_3, "Pre-defined error field", "Standard error field 3", 0, U32MAX, 0, ""),
    FLD(0x1003, 4, ARR, U32, RO, 0, F_ERR_4, "Pre-defined error field", "Standard error field 4", 0, U32MAX, 0, ""),
    FLD(0x1003, 5, ARR, U32, RO, 0, F_ERR_5, "Pre-defined error field", "Standard error field 5", 0, U32MAX, 0, ""),
    FLD(0x1003, 6, ARR, U32, RO, 0, F_ERR_6, "Pre-defined error field", "Standard error field 6", 0, U32MAX, 0, ""),
    FLD(0x1003, 7, ARR, U32, RO, 0, F_ERR_7, "Pre-defined error field", "Standard error field 7", 0, U32MAX, 0, ""),
    FLD(0x1003, 8, ARR, U32, RO, 0, F_ERR_8, "Pre-defined error field", "Standard error field 8", 0, U32MAX, 0, ""),
    CV(0x1005, U32, "COB-ID SYNC message", 128.0),
    CV(0x1006, U32, "Communication cycle period", 0.0),
    {0x1008, 0, VAR, STR, CONST, 0, K_CONST, 0, "Manufacturer device name", "Manufacturer device name", 0, 0, 0, "feedrig drive", ""},
    {0x1009, 0, VAR, STR, CONST, 0, K_CONST, 0, "Manufacturer hardware version", "Manufacturer hardware version", 0, 0, 0, "simulated", ""},
    {0x100A, 0, VAR, STR, CONST, 0, K_CONST, 0, "Manufacturer software version", "Manufacturer software version", 0, 0, 0, FR_FIRMWARE_VERSION, ""},
    /* storage (CiA 301): read 1 = on command (0: no storage); write "save" / "load" */
    S0(0x1010, ARR, "Store parameters", 1),
    FLD(0x1010, 1, ARR, U32, RW, 0, F_STORE_ALL, "Store parameters", "Save all parameters", 0, U32MAX, 1, ""),
    S0(0x1011, ARR, "Restore default parameters", 1),
    FLD(0x1011, 1, ARR, U32, RW, 0, F_RESTORE_ALL, "Restore default parameters", "Restore all default parameters", 0, U32MAX, 1, ""),
    E(0x1014, 0, VAR, U32, RO, CO_F_NODEID, K_COB_NODE, 0, "COB-ID EMCY", "COB-ID EMCY", 0, U32MAX, 128.0, ""),
    S0(0x1016, ARR, "Consumer heartbeat time", 1),
    FLD(0x1016, 1, ARR, U32, RW, 0, F_CONSUMER_HB, "Consumer heartbeat time", "Consumer heartbeat time 1", 0, 8388607.0, 0, "node << 16 | ms"),
    FLD(0x1017, 0, VAR, U16, RW, 0, F_PRODUCER_HB, "Producer heartbeat time", "Producer heartbeat time", 0, 65535, 100, "ms"),
    S0(0x1018, REC, "Identity object", 4),
    E(0x1018, 1, REC, U32, RO, 0, K_CONST, 0, "Identity object", "Vendor-ID", 0, U32MAX, 0, ""),
    E(0x1018, 2, REC, U32, RO, 0, K_CONST, 0, "Identity object", "Product code", 0, U32MAX, (double)0xFEEDu, ""),
    E(0x1018, 3, REC, U32, RO, 0, K_CONST, 0, "Identity object", "Revision number", 0, U32MAX, (double)0x00010000u, ""),
    E(0x1018, 4, REC, U32, RO, 0, K_CONST, 0, "Identity object", "Serial number", 0, U32MAX, 1, ""),
    CV(0x1019, U8, "Synchronous counter overflow value", CO_SYNC_OVERFLOW),
    /* RPDO1..4, TPDO1..4: the CiA 402 set (classic, up to 8 bytes), remappable by SDO (co_pdo.c).
     * The simulator's plant link (sensor and actuation frames) is no PDO of this set: 0x2311 / 0x2321. */
    S0(0x1400, REC, "RPDO1 communication parameter (controlword; not valid by default)", 2),
    PDOE(0x1400, 0, 0, 0, 1, U32, "RPDO1 communication parameter (controlword; not valid by default)", "COB-ID used by RPDO", 0, U32MAX, (double)0xC0000200u, 1),
    PDOE(0x1400, 0, 0, 0, 2, U8, "RPDO1 communication parameter (controlword; not valid by default)", "Transmission type", 0, 255, (double)0xFFu, 0),
    S0(0x1401, REC, "RPDO2 communication parameter (controlword, mode)", 2),
    PDOE(0x1401, 1, 0, 0, 1, U32, "RPDO2 communication parameter (controlword, mode)", "COB-ID used by RPDO", 0, U32MAX, (double)0x40000300u, 1),
    PDOE(0x1401, 1, 0, 0, 2, U8, "RPDO2 communication parameter (controlword, mode)", "Transmission type", 0, 255, (double)0xFFu, 0),
    S0(0x1402, REC, "RPDO3 communication parameter (target position)", 2),
    PDOE(0x1402, 2, 0, 0, 1, U32, "RPDO3 communication parameter (target position)", "COB-ID used by RPDO", 0, U32MAX, (double)0x40000400u, 1),
    PDOE(0x1402, 2, 0, 0, 2, U8, "RPDO3 communication parameter (target position)", "Transmission type", 0, 255, (double)0x1u, 0),
    S0(0x1403, REC, "RPDO4 communication parameter (target velocity)", 2),
    PDOE(0x1403, 3, 0, 0, 1, U32, "RPDO4 communication parameter (target velocity)", "COB-ID used by RPDO", 0, U32MAX, (double)0x40000500u, 1),
    PDOE(0x1403, 3, 0, 0, 2, U8, "RPDO4 communication parameter (target velocity)", "Transmission type", 0, 255, (double)0xFFu, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 0, U8, "RPDO1 mapping parameter", "Number of mapped objects", 0, 8, 1.0, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 1, U32, "RPDO1 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60400010u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 2, U32, "RPDO1 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 3, U32, "RPDO1 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 4, U32, "RPDO1 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 5, U32, "RPDO1 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 6, U32, "RPDO1 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 7, U32, "RPDO1 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1600, 0, 0, CO_PDO_ARG_MAP, 8, U32, "RPDO1 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 0, U8, "RPDO2 mapping parameter", "Number of mapped objects", 0, 8, 2.0, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 1, U32, "RPDO2 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60400010u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 2, U32, "RPDO2 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x60600008u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 3, U32, "RPDO2 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 4, U32, "RPDO2 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 5, U32, "RPDO2 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 6, U32, "RPDO2 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 7, U32, "RPDO2 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1601, 1, 0, CO_PDO_ARG_MAP, 8, U32, "RPDO2 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 0, U8, "RPDO3 mapping parameter", "Number of mapped objects", 0, 8, 1.0, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 1, U32, "RPDO3 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x607A0020u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 2, U32, "RPDO3 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 3, U32, "RPDO3 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 4, U32, "RPDO3 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 5, U32, "RPDO3 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 6, U32, "RPDO3 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 7, U32, "RPDO3 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1602, 2, 0, CO_PDO_ARG_MAP, 8, U32, "RPDO3 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 0, U8, "RPDO4 mapping parameter", "Number of mapped objects", 0, 8, 1.0, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 1, U32, "RPDO4 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60FF0020u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 2, U32, "RPDO4 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 3, U32, "RPDO4 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 4, U32, "RPDO4 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 5, U32, "RPDO4 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 6, U32, "RPDO4 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 7, U32, "RPDO4 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1603, 3, 0, CO_PDO_ARG_MAP, 8, U32, "RPDO4 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    S0(0x1800, REC, "TPDO1 communication parameter (statusword; not valid by default)", 5),
    PDOE(0x1800, 0, CO_PDO_ARG_TPDO, 0, 1, U32, "TPDO1 communication parameter (statusword; not valid by default)", "COB-ID used by TPDO", 0, U32MAX, (double)0xC0000180u, 1),
    PDOE(0x1800, 0, CO_PDO_ARG_TPDO, 0, 2, U8, "TPDO1 communication parameter (statusword; not valid by default)", "Transmission type", 0, 255, (double)0xFFu, 0),
    PDOE(0x1800, 0, CO_PDO_ARG_TPDO, 0, 3, U16, "TPDO1 communication parameter (statusword; not valid by default)", "Inhibit time", 0, 65535, (double)0x0u, 0),
    PDOE(0x1800, 0, CO_PDO_ARG_TPDO, 0, 5, U16, "TPDO1 communication parameter (statusword; not valid by default)", "Event timer", 0, 65535, (double)0x0u, 0),
    S0(0x1801, REC, "TPDO2 communication parameter (statusword, mode display)", 5),
    PDOE(0x1801, 1, CO_PDO_ARG_TPDO, 0, 1, U32, "TPDO2 communication parameter (statusword, mode display)", "COB-ID used by TPDO", 0, U32MAX, (double)0x40000280u, 1),
    PDOE(0x1801, 1, CO_PDO_ARG_TPDO, 0, 2, U8, "TPDO2 communication parameter (statusword, mode display)", "Transmission type", 0, 255, (double)0xFFu, 0),
    PDOE(0x1801, 1, CO_PDO_ARG_TPDO, 0, 3, U16, "TPDO2 communication parameter (statusword, mode display)", "Inhibit time", 0, 65535, (double)0x0u, 0),
    PDOE(0x1801, 1, CO_PDO_ARG_TPDO, 0, 5, U16, "TPDO2 communication parameter (statusword, mode display)", "Event timer", 0, 65535, (double)0x0u, 0),
    S0(0x1802, REC, "TPDO3 communication parameter (statusword, position actual)", 5),
    PDOE(0x1802, 2, CO_PDO_ARG_TPDO, 0, 1, U32, "TPDO3 communication parameter (statusword, position actual)", "COB-ID used by TPDO", 0, U32MAX, (double)0x40000380u, 1),
    PDOE(0x1802, 2, CO_PDO_ARG_TPDO, 0, 2, U8, "TPDO3 communication parameter (statusword, position actual)", "Transmission type", 0, 255, (double)0x1u, 0),
    PDOE(0x1802, 2, CO_PDO_ARG_TPDO, 0, 3, U16, "TPDO3 communication parameter (statusword, position actual)", "Inhibit time", 0, 65535, (double)0x0u, 0),
    PDOE(0x1802, 2, CO_PDO_ARG_TPDO, 0, 5, U16, "TPDO3 communication parameter (statusword, position actual)", "Event timer", 0, 65535, (double)0x0u, 0),
    S0(0x1803, REC, "TPDO4 communication parameter (statusword, velocity actual)", 5),
    PDOE(0x1803, 3, CO_PDO_ARG_TPDO, 0, 1, U32, "TPDO4 communication parameter (statusword, velocity actual)", "COB-ID used by TPDO", 0, U32MAX, (double)0x40000480u, 1),
    PDOE(0x1803, 3, CO_PDO_ARG_TPDO, 0, 2, U8, "TPDO4 communication parameter (statusword, velocity actual)", "Transmission type", 0, 255, (double)0x1u, 0),
    PDOE(0x1803, 3, CO_PDO_ARG_TPDO, 0, 3, U16, "TPDO4 communication parameter (statusword, velocity actual)", "Inhibit time", 0, 65535, (double)0x0u, 0),
    PDOE(0x1803, 3, CO_PDO_ARG_TPDO, 0, 5, U16, "TPDO4 communication parameter (statusword, velocity actual)", "Event timer", 0, 65535, (double)0x0u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 0, U8, "TPDO1 mapping parameter", "Number of mapped objects", 0, 8, 1.0, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 1, U32, "TPDO1 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60410010u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 2, U32, "TPDO1 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 3, U32, "TPDO1 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 4, U32, "TPDO1 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 5, U32, "TPDO1 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 6, U32, "TPDO1 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 7, U32, "TPDO1 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A00, 0, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 8, U32, "TPDO1 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 0, U8, "TPDO2 mapping parameter", "Number of mapped objects", 0, 8, 2.0, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 1, U32, "TPDO2 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60410010u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 2, U32, "TPDO2 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x60610008u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 3, U32, "TPDO2 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 4, U32, "TPDO2 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 5, U32, "TPDO2 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 6, U32, "TPDO2 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 7, U32, "TPDO2 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A01, 1, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 8, U32, "TPDO2 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 0, U8, "TPDO3 mapping parameter", "Number of mapped objects", 0, 8, 2.0, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 1, U32, "TPDO3 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60410010u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 2, U32, "TPDO3 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x60640020u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 3, U32, "TPDO3 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 4, U32, "TPDO3 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 5, U32, "TPDO3 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 6, U32, "TPDO3 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 7, U32, "TPDO3 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A02, 2, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 8, U32, "TPDO3 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 0, U8, "TPDO4 mapping parameter", "Number of mapped objects", 0, 8, 2.0, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 1, U32, "TPDO4 mapping parameter", "Mapping entry 1", 0, U32MAX, (double)0x60410010u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 2, U32, "TPDO4 mapping parameter", "Mapping entry 2", 0, U32MAX, (double)0x606C0020u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 3, U32, "TPDO4 mapping parameter", "Mapping entry 3", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 4, U32, "TPDO4 mapping parameter", "Mapping entry 4", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 5, U32, "TPDO4 mapping parameter", "Mapping entry 5", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 6, U32, "TPDO4 mapping parameter", "Mapping entry 6", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 7, U32, "TPDO4 mapping parameter", "Mapping entry 7", 0, U32MAX, (double)0x00000000u, 0),
    PDOE(0x1A03, 3, CO_PDO_ARG_TPDO, CO_PDO_ARG_MAP, 8, U32, "TPDO4 mapping parameter", "Mapping entry 8", 0, U32MAX, (double)0x00000000u, 0),

    /* ---- manufacturer: every firmware parameter, 0x2000 + id ---- */
    PVAR(FR_P_KI, R64, "ki"),
    PVAR(FR_P_TI_S, R64, "ti_s"),
    PVAR(FR_P_KV, R64, "kv"),
    PVAR(FR_P_TV_S, R64, "tv_s"),
    PVAR(FR_P_KP, R64, "kp"),
    PVAR(FR_P_KA, R64, "ka"),
    PVAR(FR_P_TIF_S, R64, "tif_s"),
    PVAR(FR_P_KVF, R64, "kvf"),
    PVAR(FR_P_TVF_S, R64, "tvf_s"),
    PVAR(FR_P_KPF, R64, "kpf"),
    PVAR(FR_P_KPWM, R64, "kpwm"),
    PVAR(FR_P_I_LIMIT_A, R64, "i_limit_a"),
    PVAR(FR_P_U_LIMIT_V, R64, "u_limit_v"),
    PVAR(FR_P_V_LIMIT_M_S, R64, "v_limit_m_s"),
    PVAR(FR_P_AW_SPEED, U32, "aw_speed"),
    PVAR(FR_P_AW_CURRENT, U32, "aw_current"),
    PVAR(FR_P_AW_TT_SPEED_S, R64, "aw_tt_speed_s"),
    PVAR(FR_P_AW_TT_CURRENT_S, R64, "aw_tt_current_s"),
    PVAR(FR_P_KVFF, R64, "kvff"),
    PVAR(FR_P_KAFF_A_PER_M_S2, R64, "kaff_a_per_m_s2"),
    PVAR(FR_P_OVERCURRENT_A, R64, "overcurrent_a"),
    PVAR(FR_P_FOLLOWING_ERROR_M, R64, "following_error_m"),
    PVAR(FR_P_TRAVEL_MIN_M, R64, "travel_min_m"),
    PVAR(FR_P_TRAVEL_MAX_M, R64, "travel_max_m"),
    PVAR(FR_P_WATCHDOG_TICKS, U32, "watchdog_ticks"),
    PVAR(FR_P_TICK_S, R64, "tick_s"),
    PVAR(FR_P_SPEED_DIV, U32, "speed_div"),
    PVAR(FR_P_POS_DIV, U32, "pos_div"),
    PVAR(FR_P_TPWM_S, R64, "tpwm_s"),
    PVAR(FR_P_EX_SIGNAL, U32, "ex_signal"),
    PVAR(FR_P_EX_POINT, U32, "ex_point"),
    PVAR(FR_P_EX_OPEN, U32, "ex_open"),
    PVAR(FR_P_EX_CURRENT_A, R64, "ex_current_a"),
    PVAR(FR_P_EX_SPEED_M_S, R64, "ex_speed_m_s"),
    PVAR(FR_P_EX_POSITION_M, R64, "ex_position_m"),
    PVAR(FR_P_EX_F_LO_HZ, R64, "ex_f_lo_hz"),
    PVAR(FR_P_EX_F_HI_HZ, R64, "ex_f_hi_hz"),
    PVAR(FR_P_EX_PERIOD_TICKS, U32, "ex_period_ticks"),
    PVAR(FR_P_I_FILT1_TYPE, U32, "i_filt1_type"),
    PVAR(FR_P_I_FILT1_F_HZ, R64, "i_filt1_f_hz"),
    PVAR(FR_P_I_FILT1_ZETA, R64, "i_filt1_zeta"),
    PVAR(FR_P_I_FILT1_WIDTH_HZ, R64, "i_filt1_width_hz"),
    PVAR(FR_P_I_FILT1_DEPTH_DB, R64, "i_filt1_depth_db"),
    PVAR(FR_P_I_FILT2_TYPE, U32, "i_filt2_type"),
    PVAR(FR_P_I_FILT2_F_HZ, R64, "i_filt2_f_hz"),
    PVAR(FR_P_I_FILT2_ZETA, R64, "i_filt2_zeta"),
    PVAR(FR_P_I_FILT2_WIDTH_HZ, R64, "i_filt2_width_hz"),
    PVAR(FR_P_I_FILT2_DEPTH_DB, R64, "i_filt2_depth_db"),
    PVAR(FR_P_V_FILT1_TYPE, U32, "v_filt1_type"),
    PVAR(FR_P_V_FILT1_F_HZ, R64, "v_filt1_f_hz"),
    PVAR(FR_P_V_FILT1_ZETA, R64, "v_filt1_zeta"),
    PVAR(FR_P_V_FILT1_WIDTH_HZ, R64, "v_filt1_width_hz"),
    PVAR(FR_P_V_FILT1_DEPTH_DB, R64, "v_filt1_depth_db"),
    PVAR(FR_P_V_FILT2_TYPE, U32, "v_filt2_type"),
    PVAR(FR_P_V_FILT2_F_HZ, R64, "v_filt2_f_hz"),
    PVAR(FR_P_V_FILT2_ZETA, R64, "v_filt2_zeta"),
    PVAR(FR_P_V_FILT2_WIDTH_HZ, R64, "v_filt2_width_hz"),
    PVAR(FR_P_V_FILT2_DEPTH_DB, R64, "v_filt2_depth_db"),
    /* I^2 t current derating (real-axis-2) */
    PVAR(FR_P_I2T_CONTINUOUS_A, R64, "i2t_continuous_a"),
    PVAR(FR_P_I2T_TAU_S, R64, "i2t_tau_s"),

    /* parameter transaction: begin, write 0x2001.. / 0x60Fx, commit (one atomic set) */
    S0(0x2100, REC, "Parameter transaction", 4),
    FLD(0x2100, 1, REC, U8, RW, 0, F_TX_BEGIN, "Parameter transaction", "Begin (1) or abandon (0)", 0, 1, 0, ""),
    FLD(0x2100, 2, REC, U8, RW, 0, F_TX_COMMIT, "Parameter transaction", "Commit (1)", 1, 1, 0, ""),
    FLD(0x2100, 3, REC, U32, RO, 0, F_ST_APPLIED, "Parameter transaction", "Parameter sets applied", 0, U32MAX, 0, ""),
    FLD(0x2100, 4, REC, U32, RO, 0, F_ST_REFUSED, "Parameter transaction", "Parameter sets refused", 0, U32MAX, 0, ""),
    S0(0x2101, REC, "Last refusal", 4),
    FLD(0x2101, 1, REC, I32, RO, 0, F_LAST_CODE, "Last refusal", "Firmware code (FR_E_*)", -100, 0, 0, ""),
    FLD(0x2101, 2, REC, U16, RO, 0, F_LAST_PARAM, "Last refusal", "Parameter id", 0, 65535, 0, ""),
    FLD(0x2101, 3, REC, R64, RO, 0, F_LAST_VALUE, "Last refusal", "Value refused", -BIG, BIG, 0, ""),
    FLD(0x2101, 4, REC, U32, RO, 0, F_LAST_ABORT, "Last refusal", "SDO abort code", 0, U32MAX, 0, ""),

    /* the test move (mode -16): started by controlword bit 4 */
    S0(0x2200, REC, "Test move", 7),
    FLD(0x2200, 1, REC, U8, RW, 0, F_MV_KIND, "Test move", "Kind (1 step, 2 sine, 3 trapezoid, 4 excitation, 5 S-curve)", 1, 5, 1, ""),
    FLD(0x2200, 2, REC, R64, RW, 0, F_MV_AMP, "Test move", "Amplitude or distance", -10, 10, 0, "m"),
    FLD(0x2200, 3, REC, R64, RW, 0, F_MV_FREQ, "Test move", "Frequency", 0, 1.0e4, 0, "Hz"),
    FLD(0x2200, 4, REC, R64, RW, 0, F_MV_VMAX, "Test move", "Speed limit", 0, 1.0e6, 0, "m/s"),
    FLD(0x2200, 5, REC, R64, RW, 0, F_MV_AMAX, "Test move", "Acceleration limit", 0, 1.0e9, 0, "m/s^2"),
    FLD(0x2200, 6, REC, R64, RW, 0, F_MV_DUR, "Test move", "Duration", 0, 1.0e5, 0, "s"),
    FLD(0x2200, 7, REC, R64, RW, 0, F_MV_JMAX, "Test move", "Jerk limit", 0, 1.0e12, 0, "m/s^3"),

    /* the trace */
    S0(0x2300, REC, "Trace configuration", 13),
    FLD(0x2300, 1, REC, U8, RW, 0, F_TC_NCH, "Trace configuration", "Channels", 1, FR_TRACE_MAX_CHANNELS, 1, ""),
    FLD(0x2300, 2, REC, U8, RW, 0, F_TC_S1, "Trace configuration", "Signal of channel 1", 0, FR_SIG_COUNT - 1, 1, ""),
    FLD(0x2300, 3, REC, U8, RW, 0, F_TC_S2, "Trace configuration", "Signal of channel 2", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 4, REC, U8, RW, 0, F_TC_S3, "Trace configuration", "Signal of channel 3", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 5, REC, U8, RW, 0, F_TC_S4, "Trace configuration", "Signal of channel 4", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 6, REC, U8, RW, 0, F_TC_S5, "Trace configuration", "Signal of channel 5", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 7, REC, U8, RW, 0, F_TC_S6, "Trace configuration", "Signal of channel 6", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 8, REC, U8, RW, 0, F_TC_S7, "Trace configuration", "Signal of channel 7", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 9, REC, U8, RW, 0, F_TC_S8, "Trace configuration", "Signal of channel 8", 0, FR_SIG_COUNT - 1, 0, ""),
    FLD(0x2300, 10, REC, U32, RW, 0, F_TC_DEC, "Trace configuration", "Decimation", 1, U32MAX, 1, "ticks"),
    FLD(0x2300, 11, REC, U32, RW, 0, F_TC_PRE, "Trace configuration", "Pre-trigger samples", 0, FR_TRACE_CAPACITY - 1, 0, ""),
    FLD(0x2300, 12, REC, U32, RW, 0, F_TC_LEN, "Trace configuration", "Length", 1, FR_TRACE_CAPACITY, 1000, "samples"),
    FLD(0x2300, 13, REC, U8, RW, 0, F_TC_ARM, "Trace configuration", "Arm (1)", 1, 1, 0, ""),
    S0(0x2301, REC, "Trace info", 15),
    FLD(0x2301, 1, REC, U8, RO, 0, F_TI_STATE, "Trace info", "State (0 idle, 1 armed, 2 triggered, 3 done)", 0, 3, 0, ""),
    FLD(0x2301, 2, REC, U8, RO, 0, F_TI_NCH, "Trace info", "Channels", 0, 8, 0, ""),
    FLD(0x2301, 3, REC, U32, RO, 0, F_TI_NSAMP, "Trace info", "Samples per channel", 0, U32MAX, 0, ""),
    FLD(0x2301, 4, REC, U32, RO, 0, F_TI_FIRST, "Trace info", "First tick", 0, U32MAX, 0, ""),
    FLD(0x2301, 5, REC, U32, RO, 0, F_TI_TRIG, "Trace info", "Trigger tick", 0, U32MAX, 0, ""),
    FLD(0x2301, 6, REC, U32, RO, 0, F_TI_PRE, "Trace info", "Pre-trigger samples", 0, U32MAX, 0, ""),
    FLD(0x2301, 7, REC, U32, RO, 0, F_TI_DEC, "Trace info", "Decimation", 0, U32MAX, 0, ""),
    FLD(0x2301, 8, REC, U8, RO, 0, F_TI_S1, "Trace info", "Signal of channel 1", 0, 255, 0, ""),
    FLD(0x2301, 9, REC, U8, RO, 0, F_TI_S2, "Trace info", "Signal of channel 2", 0, 255, 0, ""),
    FLD(0x2301, 10, REC, U8, RO, 0, F_TI_S3, "Trace info", "Signal of channel 3", 0, 255, 0, ""),
    FLD(0x2301, 11, REC, U8, RO, 0, F_TI_S4, "Trace info", "Signal of channel 4", 0, 255, 0, ""),
    FLD(0x2301, 12, REC, U8, RO, 0, F_TI_S5, "Trace info", "Signal of channel 5", 0, 255, 0, ""),
    FLD(0x2301, 13, REC, U8, RO, 0, F_TI_S6, "Trace info", "Signal of channel 6", 0, 255, 0, ""),
    FLD(0x2301, 14, REC, U8, RO, 0, F_TI_S7, "Trace info", "Signal of channel 7", 0, 255, 0, ""),
    FLD(0x2301, 15, REC, U8, RO, 0, F_TI_S8, "Trace info", "Signal of channel 8", 0, 255, 0, ""),
    S0(0x2302, REC, "Trace read-out", 5),
    FLD(0x2302, 1, REC, U8, RW, 0, F_RD_CH, "Trace read-out", "Channel (0-based)", 0, FR_TRACE_MAX_CHANNELS - 1, 0, ""),
    FLD(0x2302, 2, REC, U32, RW, 0, F_RD_FIRST, "Trace read-out", "First sample", 0, FR_TRACE_CAPACITY - 1, 0, ""),
    FLD(0x2302, 3, REC, U32, RW, 0, F_RD_COUNT, "Trace read-out", "Samples", 1, FR_TRACE_CAPACITY, 1, ""),
    FLD(0x2302, 4, REC, DOM, RO, 0, F_RD_DATA, "Trace read-out", "Samples (REAL64 LE) then their CRC-32", 0, 0, 0, ""),
    FLD(0x2302, 5, REC, U32, RO, 0, F_RD_CRC, "Trace read-out", "CRC-32 of the window", 0, U32MAX, 0, ""),

    /* the plant-link PDO contents (last received / sent) */
    S0(0x2310, REC, "Sensor PDO", 10),
    FLD(0x2310, 1, REC, U32, RO, P, F_SN_TICK, "Sensor PDO", "Tick", 0, U32MAX, 0, "ticks"),
    FLD(0x2310, 2, REC, U32, RO, P, F_SN_LEFT, "Sensor PDO", "Ticks left in the run", 0, U32MAX, 0, "ticks"),
    FLD(0x2310, 3, REC, U16, RO, P, F_SN_EPOCH, "Sensor PDO", "Plant epoch", 0, 65535, 0, ""),
    FLD(0x2310, 4, REC, U8, RO, P, F_SN_FLAGS, "Sensor PDO", "Flags (bit 0 stop on fault)", 0, 255, 0, ""),
    FLD(0x2310, 5, REC, U8, RO, P, F_SN_SYNC, "Sensor PDO", "SYNC counter", 0, 255, 0, ""),
    FLD(0x2310, 6, REC, U32, RO, P, F_SN_RUN, "Sensor PDO", "Run id", 0, U32MAX, 0, ""),
    FLD(0x2310, 7, REC, R64, RO, P, F_SN_ENC, "Sensor PDO", "Encoder position", -BIG, BIG, 0, "m"),
    FLD(0x2310, 8, REC, R64, RO, P, F_SN_CUR, "Sensor PDO", "Winding current", -BIG, BIG, 0, "A"),
    FLD(0x2310, 9, REC, R64, RO, P, F_SN_AUX, "Sensor PDO", "Interferometer position", -BIG, BIG, 0, "m"),
    FLD(0x2310, 10, REC, R64, RO, P, F_SN_BUS, "Sensor PDO", "Bus voltage", -BIG, BIG, 0, "V"),
    S0(0x2311, REC, "Plant link sensor frame", 2),
    E(0x2311, 1, REC, U32, RO, 0, K_COB_PLANT, 0, "Plant link sensor frame", "COB-ID (the plant node's TPDO1)", 0, U32MAX, 384.0, ""),
    E(0x2311, 2, REC, U8, RO, 0, K_CONST, 0, "Plant link sensor frame", "Length (CAN FD; classic: 7 segments)", 0, 255, CO_SENSOR_PDO_LEN, "bytes"),
    S0(0x2320, REC, "Actuation PDO", 8),
    FLD(0x2320, 1, REC, U32, RO, P, F_AC_TICK, "Actuation PDO", "Tick", 0, U32MAX, 0, "ticks"),
    FLD(0x2320, 2, REC, U32, RO, P, F_AC_FAULTS, "Actuation PDO", "Fault bits", 0, U32MAX, 0, ""),
    FLD(0x2320, 3, REC, U16, RO, P, F_AC_EPOCH, "Actuation PDO", "Plant epoch", 0, 65535, 0, ""),
    FLD(0x2320, 4, REC, U8, RO, P, F_AC_FLAGS, "Actuation PDO", "Flags (enable, fault, missing, running)", 0, 255, 0, ""),
    FLD(0x2320, 5, REC, U8, RO, P, F_AC_SYNC, "Actuation PDO", "SYNC counter", 0, 255, 0, ""),
    FLD(0x2320, 6, REC, U32, RO, P, F_AC_RUN, "Actuation PDO", "Run id", 0, U32MAX, 0, ""),
    FLD(0x2320, 7, REC, R64, RO, P, F_AC_U, "Actuation PDO", "Voltage command", -BIG, BIG, 0, "V"),
    FLD(0x2320, 8, REC, R64, RO, P, F_AC_DUTY, "Actuation PDO", "Duty", -BIG, BIG, 0, ""),
    S0(0x2321, REC, "Plant link actuation frame", 2),
    E(0x2321, 1, REC, U32, RO, CO_F_NODEID, K_COB_NODE, 0, "Plant link actuation frame", "COB-ID", 0, U32MAX, 384.0, ""),
    E(0x2321, 2, REC, U8, RO, 0, K_CONST, 0, "Plant link actuation frame", "Length (CAN FD; classic: 5 segments)", 0, 255, CO_ACTUATION_PDO_LEN, "bytes"),

    /* status */
    S0(0x2400, REC, "Drive status", 14),
    FLD(0x2400, 1, REC, U8, RO, 0, F_ST_STATE, "Drive status", "Axis state (0 disabled, 1 enabled, 2 running, 3 fault)", 0, 3, 0, ""),
    FLD(0x2400, 2, REC, U32, RO, 0, F_ST_FAULTS, "Drive status", "Fault bits", 0, U32MAX, 0, ""),
    FLD(0x2400, 3, REC, U32, RO, 0, F_ST_FIRST, "Drive status", "First fault bit", 0, U32MAX, 0, ""),
    FLD(0x2400, 4, REC, U32, RO, 0, F_ST_LIMITS, "Drive status", "Limit events seen", 0, U32MAX, 0, ""),
    FLD(0x2400, 5, REC, U32, RO, 0, F_ST_LIMIT_TICKS, "Drive status", "Ticks with a limit event", 0, U32MAX, 0, ""),
    FLD(0x2400, 6, REC, U32, RO, 0, F_ST_TICK, "Drive status", "Tick", 0, U32MAX, 0, ""),
    FLD(0x2400, 7, REC, U32, RO, 0, F_ST_TICKS_RUN, "Drive status", "Ticks run", 0, U32MAX, 0, ""),
    FLD(0x2400, 8, REC, U32, RO, 0, F_ST_MOVES, "Drive status", "Moves done", 0, U32MAX, 0, ""),
    FLD(0x2400, 9, REC, U32, RO, 0, F_ST_MISSING, "Drive status", "Missing samples", 0, U32MAX, 0, ""),
    FLD(0x2400, 10, REC, U32, RO, 0, F_ST_APPLIED, "Drive status", "Parameter sets applied", 0, U32MAX, 0, ""),
    FLD(0x2400, 11, REC, U32, RO, 0, F_ST_REFUSED, "Drive status", "Parameter sets refused", 0, U32MAX, 0, ""),
    FLD(0x2400, 12, REC, U8, RO, 0, F_ST_TRACE, "Drive status", "Trace state", 0, 3, 0, ""),
    FLD(0x2400, 13, REC, U8, RO, 0, F_ST_NMT, "Drive status", "NMT state", 0, 127, 0, ""),
    FLD(0x2400, 14, REC, U8, RO, 0, F_ST_402, "Drive status", "CiA 402 state", 0, 7, 0, ""),
    S0(0x2401, REC, "Link counters", 16),
    FLD(0x2401, 1, REC, U32, RO, 0, F_LC_SENSOR_RX, "Link counters", "Sensor PDOs received", 0, U32MAX, 0, ""),
    FLD(0x2401, 2, REC, U32, RO, 0, F_LC_LOST, "Link counters", "Sensor PDOs lost", 0, U32MAX, 0, ""),
    FLD(0x2401, 3, REC, U32, RO, 0, F_LC_STALE, "Link counters", "Sensor PDOs stale or duplicate", 0, U32MAX, 0, ""),
    FLD(0x2401, 4, REC, U32, RO, 0, F_LC_MALFORMED, "Link counters", "Malformed frames", 0, U32MAX, 0, ""),
    FLD(0x2401, 5, REC, U32, RO, 0, F_LC_SYNC_RX, "Link counters", "SYNC received", 0, U32MAX, 0, ""),
    FLD(0x2401, 6, REC, U32, RO, 0, F_LC_SYNC_MISMATCH, "Link counters", "SYNC counter mismatches", 0, U32MAX, 0, ""),
    FLD(0x2401, 7, REC, U32, RO, 0, F_LC_TICK_TIMEOUTS, "Link counters", "Tick timeouts", 0, U32MAX, 0, ""),
    FLD(0x2401, 8, REC, U32, RO, 0, F_LC_HB_TIMEOUTS, "Link counters", "Heartbeat timeouts", 0, U32MAX, 0, ""),
    FLD(0x2401, 9, REC, U32, RO, 0, F_LC_BUS_OFF, "Link counters", "Bus-off events", 0, U32MAX, 0, ""),
    FLD(0x2401, 10, REC, U32, RO, 0, F_LC_ERR_PASSIVE, "Link counters", "Error-passive events", 0, U32MAX, 0, ""),
    FLD(0x2401, 11, REC, U32, RO, 0, F_LC_SDO_ABORTS, "Link counters", "SDO aborts sent", 0, U32MAX, 0, ""),
    FLD(0x2401, 12, REC, U32, RO, 0, F_LC_EMCY, "Link counters", "EMCY sent", 0, U32MAX, 0, ""),
    FLD(0x2401, 13, REC, U32, RO, 0, F_LC_TX_OVERFLOW, "Link counters", "Transmit queue overflows", 0, U32MAX, 0, ""),
    FLD(0x2401, 14, REC, U16, RO, 0, F_LC_EPOCH, "Link counters", "Plant epoch", 0, 65535, 0, ""),
    FLD(0x2401, 15, REC, U8, RO, 0, F_LC_IN_RUN, "Link counters", "In a run", 0, 1, 0, ""),
    FLD(0x2401, 16, REC, U8, RO, 0, F_LC_CAUSE, "Link counters", "Cause of the last port fault", 0, 255, 0, ""),

    /* the SI values of the rig beside the CiA 402 ones (metres, m/s, A) */
    S0(0x2500, REC, "SI values", 5),
    FLD(0x2500, 1, REC, R64, RO, P, F_SI_POS, "SI values", "Position actual", -BIG, BIG, 0, "m"),
    FLD(0x2500, 2, REC, R64, RO, P, F_SI_VEL, "SI values", "Velocity actual", -BIG, BIG, 0, "m/s"),
    FLD(0x2500, 3, REC, R64, RO, P, F_SI_CUR, "SI values", "Current actual", -BIG, BIG, 0, "A"),
    FLD(0x2500, 4, REC, R64, RO, P, F_SI_DEMAND, "SI values", "Position demand", -BIG, BIG, 0, "m"),
    FLD(0x2500, 5, REC, R64, RW, P, F_SI_TARGET, "SI values", "Target position (sets 0x607A)", -1.0e3, 1.0e3, 0, "m"),

    /* ---- device profile (CiA 402): user units through the factor group (0x608F, 0x6091, 0x6092,
     * 0x607E); by default 1 um, 1 um/s, 1 um/s^2 ---- */
    FLD(0x603F, 0, VAR, U16, RO, P, F_ERROR_CODE, "Error code", "Error code", 0, 65535, 0, ""),
    FLD(0x6040, 0, VAR, U16, RW, P, F_CONTROLWORD, "Controlword", "Controlword", 0, 65535, 0, ""),
    FLD(0x6041, 0, VAR, U16, RO, P, F_STATUSWORD, "Statusword", "Statusword", 0, 65535, 0, ""),
    FLD(0x605A, 0, VAR, I16, RW, 0, F_QS_OPT, "Quick stop option code", "Quick stop option code", 0, 6, CO_OPT_QUICK_RAMP, ""),
    FLD(0x605B, 0, VAR, I16, RW, 0, F_SD_OPT, "Shutdown option code", "Shutdown option code", 0, 1, CO_OPT_DISABLE, ""),
    FLD(0x605C, 0, VAR, I16, RW, 0, F_DO_OPT, "Disable operation option code", "Disable operation option code", 0, 1, CO_OPT_DISABLE, ""),
    FLD(0x605D, 0, VAR, I16, RW, 0, F_HALT_OPT, "Halt option code", "Halt option code", 1, 2, CO_OPT_SLOW_DOWN, ""),
    FLD(0x605E, 0, VAR, I16, RW, 0, F_FAULT_OPT, "Fault reaction option code", "Fault reaction option code", 0, 0, CO_OPT_DISABLE, ""),
    FLD(0x6060, 0, VAR, I8, RW, P, F_MODE, "Modes of operation", "Modes of operation", -128, 127, CO_MODE_TEST_MOVE, ""),
    FLD(0x6061, 0, VAR, I8, RO, P, F_MODE_DISPLAY, "Modes of operation display", "Modes of operation display", -128, 127, CO_MODE_TEST_MOVE, ""),
    FLD(0x6062, 0, VAR, I32, RO, P, F_POS_DEMAND, "Position demand value", "Position demand value", I32MIN, I32MAX, 0, "user units"),
    FLD(0x6063, 0, VAR, I32, RO, P, F_POS_INTERNAL, "Position actual internal value", "Position actual internal value", I32MIN, I32MAX, 0, "increments"),
    FLD(0x6064, 0, VAR, I32, RO, P, F_POS_ACTUAL, "Position actual value", "Position actual value", I32MIN, I32MAX, 0, "user units"),
    FLD(0x6065, 0, VAR, U32, RW, 0, F_FE_WIN, "Following error window", "Following error window", 0, U32MAX, 10000, "user units"),
    FLD(0x6066, 0, VAR, U16, RW, 0, F_FE_TO, "Following error time out", "Following error time out", 0, 65535, 10, "ms"),
    FLD(0x6067, 0, VAR, U32, RW, 0, F_POS_WIN, "Position window", "Position window", 0, U32MAX, 10, "user units"),
    FLD(0x6068, 0, VAR, U16, RW, 0, F_POS_WIN_T, "Position window time", "Position window time", 0, 65535, 0, "ms"),
    FLD(0x606B, 0, VAR, I32, RO, P, F_VEL_DEMAND, "Velocity demand value", "Velocity demand value", I32MIN, I32MAX, 0, "user units/s"),
    FLD(0x606C, 0, VAR, I32, RO, P, F_VEL_ACTUAL, "Velocity actual value", "Velocity actual value", I32MIN, I32MAX, 0, "user units/s"),
    FLD(0x606D, 0, VAR, U16, RW, 0, F_VEL_WIN, "Velocity window", "Velocity window", 0, 65535, 100, "user units/s"),
    FLD(0x606E, 0, VAR, U16, RW, 0, F_VEL_WIN_T, "Velocity window time", "Velocity window time", 0, 65535, 0, "ms"),
    FLD(0x6071, 0, VAR, I16, RW, P, F_TARGET_TQ, "Target torque", "Target torque", -32768, 32767, 0, "per mille of rated torque"),
    FLD(0x6074, 0, VAR, I16, RO, P, F_TQ_DEMAND, "Torque demand", "Torque demand", -32768, 32767, 0, "per mille of rated torque"),
    FLD(0x6075, 0, VAR, U32, RW, 0, F_RATED_I, "Motor rated current", "Motor rated current", 1, U32MAX, 10000, "mA"),
    FLD(0x6076, 0, VAR, U32, RW, 0, F_RATED_TQ, "Motor rated torque", "Motor rated torque", 0, U32MAX, 0, "mN (a linear motor: the force at the rated current; 0 not given)"),
    FLD(0x6077, 0, VAR, I16, RO, P, F_TQ_ACTUAL, "Torque actual value", "Torque actual value", -32768, 32767, 0, "per mille of rated torque"),
    FLD(0x6078, 0, VAR, I16, RO, P, F_CUR_ACTUAL, "Current actual value", "Current actual value", -32768, 32767, 0, "per mille of rated current"),
    FLD(0x607A, 0, VAR, I32, RW, P, F_TARGET, "Target position", "Target position", I32MIN, I32MAX, 0, "user units"),
    FLD(0x607C, 0, VAR, I32, RW, 0, F_HOME_OFF, "Home offset", "Home offset", I32MIN, I32MAX, 0, "user units"),
    S0(0x607D, ARR, "Software position limit", 2),
    FLD(0x607D, 1, ARR, I32, RW, 0, F_SWL_MIN, "Software position limit", "Min position limit", I32MIN, I32MAX, 0, "user units"),
    FLD(0x607D, 2, ARR, I32, RW, 0, F_SWL_MAX, "Software position limit", "Max position limit", I32MIN, I32MAX, 0, "user units"),
    FLD(0x607E, 0, VAR, U8, RW, 0, F_POLARITY, "Polarity", "Polarity", 0, 255, 0, "bit 7 position, bit 6 velocity"),
    FLD(0x607F, 0, VAR, U32, RW, 0, F_MAX_PVEL, "Max profile velocity", "Max profile velocity", 0, U32MAX, 10000000, "user units/s"),
    FLD(0x6081, 0, VAR, U32, RW, P, F_PVEL, "Profile velocity", "Profile velocity", 0, U32MAX, 100000, "user units/s"),
    FLD(0x6083, 0, VAR, U32, RW, P, F_PACC, "Profile acceleration", "Profile acceleration", 1, U32MAX, 1000000, "user units/s^2"),
    FLD(0x6084, 0, VAR, U32, RW, P, F_PDEC, "Profile deceleration", "Profile deceleration", 1, U32MAX, 1000000, "user units/s^2"),
    FLD(0x6085, 0, VAR, U32, RW, 0, F_QSDEC, "Quick stop deceleration", "Quick stop deceleration", 1, U32MAX, 10000000, "user units/s^2"),
    S0(0x608F, ARR, "Position encoder resolution", 2),
    FLD(0x608F, 1, ARR, U32, RW, 0, F_ENC_INC, "Position encoder resolution", "Encoder increments", 1, U32MAX, 1000000000, "increments"),
    FLD(0x608F, 2, ARR, U32, RW, 0, F_ENC_REV, "Position encoder resolution", "Motor revolutions", 1, U32MAX, 1, "revolutions (1 = 1 m of travel)"),
    S0(0x6091, ARR, "Gear ratio", 2),
    FLD(0x6091, 1, ARR, U32, RW, 0, F_GEAR_M, "Gear ratio", "Motor revolutions", 1, U32MAX, 1, ""),
    FLD(0x6091, 2, ARR, U32, RW, 0, F_GEAR_S, "Gear ratio", "Shaft revolutions", 1, U32MAX, 1, ""),
    S0(0x6092, ARR, "Feed constant", 2),
    FLD(0x6092, 1, ARR, U32, RW, 0, F_FEED, "Feed constant", "Feed", 1, U32MAX, 1000000, "user units"),
    FLD(0x6092, 2, ARR, U32, RW, 0, F_FEED_REV, "Feed constant", "Shaft revolutions", 1, U32MAX, 1, ""),
    FLD(0x6098, 0, VAR, I8, RW, 0, F_HOMING_METHOD, "Homing method", "Homing method", 35, 37, 37, "35, 37: the current position"),
    S0(0x60C2, REC, "Interpolation time period", 2),
    FLD(0x60C2, 1, REC, U8, RW, 0, F_IP_UNITS, "Interpolation time period", "Interpolation time period value", 1, 255, 50, ""),
    FLD(0x60C2, 2, REC, I8, RW, 0, F_IP_INDEX, "Interpolation time period", "Interpolation time index", -6, 0, -6, "period = value x 10^index s"),
    FLD(0x60F4, 0, VAR, I32, RO, P, F_FE_ACTUAL, "Following error actual value", "Following error actual value", I32MIN, I32MAX, 0, "user units"),
    S0(0x60F6, REC, "Current control parameter set", 2),
    PRM(0x60F6, 1, REC, R64, FR_P_KI, "Current control parameter set", "Current regulator gain (ki)"),
    PRM(0x60F6, 2, REC, R64, FR_P_TI_S, "Current control parameter set", "Current regulator integration time (ti_s)"),
    S0(0x60F9, REC, "Velocity control parameter set", 2),
    PRM(0x60F9, 1, REC, R64, FR_P_KV, "Velocity control parameter set", "Velocity regulator gain (kv)"),
    PRM(0x60F9, 2, REC, R64, FR_P_TV_S, "Velocity control parameter set", "Velocity regulator integration time (tv_s)"),
    S0(0x60FB, REC, "Position control parameter set", 1),
    PRM(0x60FB, 1, REC, R64, FR_P_KP, "Position control parameter set", "Position regulator gain (kp)"),
    FLD(0x60FF, 0, VAR, I32, RW, P, F_TARGET_VEL, "Target velocity", "Target velocity", I32MIN, I32MAX, 0, "user units/s"),
    CV(0x6502, U32, "Supported drive modes", (double)0x000103A5u /* pp, pv, homing, csp, csv, cst; bit 16 feedrig test move */),
};

const co_od_entry_t *co_od_table(uint32_t *count)
{
    if (count != 0) {
        *count = (uint32_t)(sizeof kTable / sizeof kTable[0]);
    }
    return kTable;
}

const co_od_entry_t *co_od_find(uint16_t index, uint8_t sub)
{
    /* the table is sorted by index then sub: binary search on (index, sub) */
    uint32_t lo = 0, hi = (uint32_t)(sizeof kTable / sizeof kTable[0]);
    const uint32_t key = ((uint32_t)index << 8) | sub;
    while (lo < hi) {
        const uint32_t mid = lo + (hi - lo) / 2u;
        const uint32_t k = ((uint32_t)kTable[mid].index << 8) | kTable[mid].sub;
        if (k == key) {
            return &kTable[mid];
        }
        if (k < key) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return 0;
}

static int index_exists(uint16_t index)
{
    for (uint32_t i = 0; i < sizeof kTable / sizeof kTable[0]; ++i) {
        if (kTable[i].index == index) {
            return 1;
        }
    }
    return 0;
}

static uint32_t type_size(uint8_t t)
{
    switch (t) {
    case CO_T_BOOLEAN:
    case CO_T_INTEGER8:
    case CO_T_UNSIGNED8: return 1;
    case CO_T_INTEGER16:
    case CO_T_UNSIGNED16: return 2;
    case CO_T_INTEGER32:
    case CO_T_UNSIGNED32:
    case CO_T_REAL32: return 4;
    case CO_T_REAL64: return 8;
    default: return 0;
    }
}

void co_od_reset_app(co_drive_t *d)
{
    d->edit_open = 0;
    d->last_code = 0;
    d->last_param = 0;
    d->last_value = 0.0;
    d->last_abort = 0;
    memset(&d->move, 0, sizeof d->move);
    d->move.kind = FR_MOVE_STEP;
    memset(&d->trace_cfg, 0, sizeof d->trace_cfg);
    d->trace_cfg.n_channels = 1;
    d->trace_cfg.signals[0] = FR_SIG_REF_M;
    d->trace_cfg.decimation = 1;
    d->trace_cfg.length = 1000;
    d->rd_channel = 0;
    d->rd_first = 0;
    d->rd_count = 1;
    d->rd_crc = 0;
    d->mode = CO_MODE_TEST_MOVE;
}

/* ---- reading ------------------------------------------------------------------------- */

/* A numeric field's value: integers in *iv, reals in *rv. */
static void field_value(const co_drive_t *d, uint16_t f, int64_t *iv, double *rv)
{
    const fr_axis_t *ax = d->ax;
    fr_trace_info_t ti;
    *iv = 0;
    *rv = 0.0;
    if (f >= F_TI_STATE && f <= F_TI_S8) {
        fr_trace_info(&ax->trace, &ti);
    } else {
        memset(&ti, 0, sizeof ti);
    }
    switch (f) {
    case F_ERROR_REGISTER: *iv = d->error_register; break;
    case F_ERR_COUNT: *iv = d->error_count; break;
    case F_CONSUMER_HB: *iv = d->consumer_hb; break;
    case F_PRODUCER_HB: *iv = d->heartbeat_ms; break;
    case F_ERROR_CODE: *iv = d->error_code; break;
    case F_CONTROLWORD: *iv = d->controlword; break;
    case F_STATUSWORD: *iv = co_drive_statusword(d); break;
    case F_MODE:
    case F_MODE_DISPLAY: *iv = d->mode; break;
    case F_POS_ACTUAL: *iv = co_402_pos_user(d, ax->c.encoder_m); break;
    case F_VEL_ACTUAL: *iv = co_402_vel_user(d, ax->c.v_fb_m_s); break;
    case F_CUR_ACTUAL:
    case F_TQ_ACTUAL: *iv = co_402_current_permille(d, ax->c.i_meas_a); break; /* force ~ current */
    case F_TQ_DEMAND: *iv = co_402_current_permille(d, ax->c.i_cmd_a); break;
    case F_TARGET_TQ: *iv = d->p.target_torque; break;
    case F_RATED_TQ: *iv = d->p.rated_torque_mn; break;
    case F_TARGET: *iv = d->p.target_pos; break;
    case F_POS_DEMAND: *iv = co_402_pos_user(d, ax->c.ref_m); break;
    case F_POS_INTERNAL: *iv = co_402_pos_increments(d, ax->c.encoder_m); break;
    case F_VEL_DEMAND: *iv = co_402_vel_user(d, ax->c.ref_vel_m_s != 0.0 ? ax->c.ref_vel_m_s : d->p.sp_v); break;
    case F_FE_ACTUAL: *iv = (int64_t)co_402_pos_user(d, ax->c.ref_m) - (int64_t)co_402_pos_user(d, ax->c.encoder_m); break;
    case F_TARGET_VEL: *iv = d->p.target_vel; break;
    case F_QS_OPT: *iv = d->p.qs_option; break;
    case F_SD_OPT: *iv = d->p.shutdown_option; break;
    case F_DO_OPT: *iv = d->p.disable_option; break;
    case F_HALT_OPT: *iv = d->p.halt_option; break;
    case F_FAULT_OPT: *iv = d->p.fault_option; break;
    case F_FE_WIN: *iv = d->p.fe_window; break;
    case F_FE_TO: *iv = d->p.fe_timeout_ms; break;
    case F_POS_WIN: *iv = d->p.pos_window; break;
    case F_POS_WIN_T: *iv = d->p.pos_window_ms; break;
    case F_VEL_WIN: *iv = d->p.vel_window; break;
    case F_VEL_WIN_T: *iv = d->p.vel_window_ms; break;
    case F_RATED_I: *iv = d->p.rated_ma; break;
    case F_HOME_OFF: *iv = d->p.home_offset; break;
    case F_SWL_MIN: *iv = d->p.sw_min; break;
    case F_SWL_MAX: *iv = d->p.sw_max; break;
    case F_POLARITY: *iv = d->p.polarity; break;
    case F_MAX_PVEL: *iv = d->p.max_profile_vel; break;
    case F_PVEL: *iv = d->p.profile_vel; break;
    case F_PACC: *iv = d->p.profile_acc; break;
    case F_PDEC: *iv = d->p.profile_dec; break;
    case F_QSDEC: *iv = d->p.qs_dec; break;
    case F_ENC_INC: *iv = d->p.enc_inc; break;
    case F_ENC_REV: *iv = d->p.enc_rev; break;
    case F_GEAR_M: *iv = d->p.gear_motor; break;
    case F_GEAR_S: *iv = d->p.gear_shaft; break;
    case F_FEED: *iv = d->p.feed; break;
    case F_FEED_REV: *iv = d->p.feed_rev; break;
    case F_HOMING_METHOD: *iv = d->p.homing_method; break;
    case F_IP_UNITS: *iv = d->p.ip_units; break;
    case F_IP_INDEX: *iv = d->p.ip_index; break;
    case F_SI_POS: *rv = ax->c.encoder_m; break;
    case F_SI_VEL: *rv = ax->c.v_fb_m_s; break;
    case F_SI_CUR: *rv = ax->c.i_meas_a; break;
    case F_SI_DEMAND: *rv = ax->c.ref_m; break;
    case F_SI_TARGET: *rv = co_402_pos_m(d, d->p.target_pos); break;
    case F_TX_BEGIN: *iv = d->edit_open; break;
    case F_TX_COMMIT: *iv = 0; break;
    case F_LAST_CODE: *iv = d->last_code; break;
    case F_LAST_PARAM: *iv = d->last_param; break;
    case F_LAST_VALUE: *rv = d->last_value; break;
    case F_LAST_ABORT: *iv = d->last_abort; break;
    case F_MV_KIND: *iv = (int64_t)d->move.kind; break;
    case F_MV_AMP: *rv = d->move.amplitude_m; break;
    case F_MV_FREQ: *rv = d->move.frequency_hz; break;
    case F_MV_VMAX: *rv = d->move.v_max_m_s; break;
    case F_MV_AMAX: *rv = d->move.a_max_m_s2; break;
    case F_MV_DUR: *rv = d->move.duration_s; break;
    case F_MV_JMAX: *rv = d->move.j_max_m_s3; break;
    case F_TC_NCH: *iv = d->trace_cfg.n_channels; break;
    case F_STORE_ALL:
    case F_RESTORE_ALL: *iv = d->cfg.store_params != 0 ? 1 : 0; break; /* bit 0: on command */
    case F_TC_DEC: *iv = d->trace_cfg.decimation; break;
    case F_TC_PRE: *iv = d->trace_cfg.pre_trigger; break;
    case F_TC_LEN: *iv = d->trace_cfg.length; break;
    case F_TC_ARM: *iv = 0; break;
    case F_TI_STATE: *iv = ti.state; break;
    case F_TI_NCH: *iv = ti.n_channels; break;
    case F_TI_NSAMP: *iv = ti.n_samples; break;
    case F_TI_FIRST: *iv = ti.first_tick; break;
    case F_TI_TRIG: *iv = ti.trigger_tick; break;
    case F_TI_PRE: *iv = ti.pre_trigger; break;
    case F_TI_DEC: *iv = ti.decimation; break;
    case F_RD_CH: *iv = d->rd_channel; break;
    case F_RD_FIRST: *iv = d->rd_first; break;
    case F_RD_COUNT: *iv = d->rd_count; break;
    case F_RD_CRC: *iv = d->rd_crc; break;
    case F_SN_TICK: *iv = d->last_sensor.tick; break;
    case F_SN_LEFT: *iv = d->last_sensor.ticks_left; break;
    case F_SN_EPOCH: *iv = d->last_sensor.epoch; break;
    case F_SN_FLAGS: *iv = d->last_sensor.flags; break;
    case F_SN_SYNC: *iv = d->last_sensor.sync_counter; break;
    case F_SN_RUN: *iv = d->last_sensor.run_id; break;
    case F_SN_ENC: *rv = d->last_sensor.encoder_pos_m; break;
    case F_SN_CUR: *rv = d->last_sensor.current_a; break;
    case F_SN_AUX: *rv = d->last_sensor.aux_pos_m; break;
    case F_SN_BUS: *rv = d->last_sensor.bus_voltage_v; break;
    case F_AC_TICK: *iv = d->last_act.tick; break;
    case F_AC_FAULTS: *iv = d->last_act.fault_bits; break;
    case F_AC_EPOCH: *iv = d->last_act.epoch; break;
    case F_AC_FLAGS: *iv = d->last_act.flags; break;
    case F_AC_SYNC: *iv = d->last_act.sync_counter; break;
    case F_AC_RUN: *iv = d->last_act.run_id; break;
    case F_AC_U: *rv = d->last_act.voltage_cmd_v; break;
    case F_AC_DUTY: *rv = d->last_act.duty; break;
    case F_ST_STATE: *iv = ax->state; break;
    case F_ST_FAULTS: *iv = ax->faults; break;
    case F_ST_FIRST: *iv = ax->first_fault; break;
    case F_ST_LIMITS: *iv = ax->limits_seen; break;
    case F_ST_LIMIT_TICKS: *iv = ax->limit_ticks; break;
    case F_ST_TICK: *iv = ax->tick; break;
    case F_ST_TICKS_RUN: *iv = ax->ticks_run; break;
    case F_ST_MOVES: *iv = ax->moves_done; break;
    case F_ST_MISSING: *iv = ax->missing_total; break;
    case F_ST_APPLIED: *iv = ax->params_applied; break;
    case F_ST_REFUSED: *iv = ax->params_refused; break;
    case F_ST_TRACE: *iv = ax->trace.state; break;
    case F_ST_NMT: *iv = d->nmt; break;
    case F_ST_402: *iv = d->s402; break;
    case F_LC_SENSOR_RX: *iv = d->n.sensor_rx; break;
    case F_LC_LOST: *iv = d->n.sensor_lost; break;
    case F_LC_STALE: *iv = d->n.sensor_stale; break;
    case F_LC_MALFORMED: *iv = d->n.malformed; break;
    case F_LC_SYNC_RX: *iv = d->n.sync_rx; break;
    case F_LC_SYNC_MISMATCH: *iv = d->n.sync_mismatch; break;
    case F_LC_TICK_TIMEOUTS: *iv = d->n.tick_timeouts; break;
    case F_LC_HB_TIMEOUTS: *iv = d->n.heartbeat_timeouts; break;
    case F_LC_BUS_OFF: *iv = d->n.bus_off; break;
    case F_LC_ERR_PASSIVE: *iv = d->n.error_passive; break;
    case F_LC_SDO_ABORTS: *iv = d->n.sdo_aborts; break;
    case F_LC_EMCY: *iv = d->n.emcy_sent; break;
    case F_LC_TX_OVERFLOW: *iv = d->n.tx_overflow; break;
    case F_LC_EPOCH: *iv = d->epoch; break;
    case F_LC_IN_RUN: *iv = d->in_run; break;
    case F_LC_CAUSE: *iv = d->cause; break;
    default:
        if (f >= F_ERR_1 && f <= F_ERR_8) {
            const uint32_t k = (uint32_t)(f - F_ERR_1);
            *iv = k < d->error_count ? d->error_history[k] : 0;
        } else if (f >= F_TC_S1 && f <= F_TC_S8) {
            *iv = d->trace_cfg.signals[f - F_TC_S1];
        } else if (f >= F_TI_S1 && f <= F_TI_S8) {
            const uint32_t k = (uint32_t)(f - F_TI_S1);
            *iv = k < ti.n_channels ? ti.signals[k] : 0;
        }
        break;
    }
}

static void encode_value(uint8_t type, int64_t iv, double rv, uint8_t *out)
{
    switch (type) {
    case CO_T_REAL64: co_put_f64(out, rv); break;
    case CO_T_REAL32: {
        const float fv = (float)rv;
        uint32_t bits;
        memcpy(&bits, &fv, sizeof bits);
        co_put_u32(out, bits);
        break;
    }
    case CO_T_INTEGER8:
    case CO_T_UNSIGNED8:
    case CO_T_BOOLEAN: out[0] = (uint8_t)(iv & 0xFF); break;
    case CO_T_INTEGER16:
    case CO_T_UNSIGNED16: co_put_u16(out, (uint16_t)(iv & 0xFFFF)); break;
    default: co_put_u32(out, (uint32_t)(iv & 0xFFFFFFFF)); break;
    }
}

/* The trace window 0x2302 as checked now: FR_OK or an abort code. */
static uint32_t trace_window_check(co_drive_t *d)
{
    /* the firmware's own rules (fr_trace_read) decide what can be read */
    double v = 0.0;
    int32_t rc = d->rd_count == 0u ? FR_E_RANGE : FR_OK;
    if (rc == FR_OK) {
        rc = fr_trace_read(&d->ax->trace, d->rd_channel, d->rd_first, 1, &v, 0);
    }
    if (rc >= 0) {
        rc = fr_trace_read(&d->ax->trace, d->rd_channel, d->rd_first + d->rd_count - 1u, 1, &v, 0);
    }
    if (rc >= 0 && d->rd_count > 0xFFFFFFFFu / 8u - 1u) {
        rc = FR_E_RANGE;
    }
    if (rc < 0) {
        d->last_code = rc;
        return rc == FR_E_STATE ? CO_ABORT_STATE : CO_ABORT_VALUE;
    }
    return 0;
}

static uint32_t trace_window_crc(co_drive_t *d)
{
    double tmp[32];
    uint32_t crc = 0;
    for (uint32_t i = 0; i < d->rd_count; i += 32u) {
        const uint32_t k = d->rd_count - i < 32u ? d->rd_count - i : 32u;
        (void)fr_trace_read(&d->ax->trace, d->rd_channel, d->rd_first + i, k, tmp, 0);
        crc = fr_crc32_f64(crc, tmp, k);
    }
    return crc;
}

uint32_t co_od_size(co_drive_t *d, uint16_t index, uint8_t sub, uint32_t *size)
{
    const co_od_entry_t *e = co_od_find(index, sub);
    if (e == 0) {
        return index_exists(index) ? CO_ABORT_NO_SUB : CO_ABORT_NO_OBJECT;
    }
    if (e->access == CO_A_WO) {
        return CO_ABORT_WRITE_ONLY;
    }
    if (e->type == CO_T_VISIBLE_STRING) {
        *size = e->defstr ? (uint32_t)strlen(e->defstr) : 0u;
        return 0;
    }
    if (e->type == CO_T_DOMAIN) { /* the trace window: samples then the CRC-32 */
        const uint32_t rc = trace_window_check(d);
        if (rc != 0u) {
            d->last_abort = rc;
            return rc;
        }
        d->rd_crc = trace_window_crc(d);
        *size = d->rd_count * 8u + 4u;
        return 0;
    }
    if (e->kind == K_PARAM) {
        const fr_param_desc_t *pd = fr_param_by_id(e->arg);
        *size = (pd != 0 && pd->type == FR_PT_U32) ? 4u : 8u;
        return 0;
    }
    *size = type_size(e->type);
    return 0;
}

uint32_t co_od_read(co_drive_t *d, uint16_t index, uint8_t sub, uint32_t offset, uint8_t *buf,
                    uint32_t n)
{
    const co_od_entry_t *e = co_od_find(index, sub);
    if (e == 0) {
        return index_exists(index) ? CO_ABORT_NO_SUB : CO_ABORT_NO_OBJECT;
    }
    if (e->access == CO_A_WO) {
        return CO_ABORT_WRITE_ONLY;
    }
    uint8_t val[8];
    memset(val, 0, sizeof val);
    uint32_t size = 0;
    if (e->type == CO_T_VISIBLE_STRING) {
        const char *s = e->defstr ? e->defstr : "";
        size = (uint32_t)strlen(s);
        if (offset > size || n > size - offset) {
            return CO_ABORT_LENGTH;
        }
        memcpy(buf, s + offset, n);
        return 0;
    }
    if (e->type == CO_T_DOMAIN) {
        const uint32_t data_bytes = d->rd_count * 8u;
        if (offset > data_bytes + 4u || n > data_bytes + 4u - offset) {
            return CO_ABORT_LENGTH;
        }
        uint8_t crc_le[4];
        co_put_u32(crc_le, d->rd_crc);
        for (uint32_t i = 0; i < n;) {
            const uint32_t pos = offset + i;
            if (pos >= data_bytes) {
                buf[i] = crc_le[pos - data_bytes];
                ++i;
                continue;
            }
            double v = 0.0;
            if (fr_trace_read(&d->ax->trace, d->rd_channel, d->rd_first + pos / 8u, 1, &v, 0) != 1) {
                return CO_ABORT_STATE;
            }
            uint8_t le[8];
            co_put_f64(le, v);
            for (uint32_t b = pos % 8u; b < 8u && i < n; ++b) {
                buf[i++] = le[b];
            }
        }
        return 0;
    }
    if (e->kind == K_PARAM) {
        const fr_param_desc_t *pd = fr_param_by_id(e->arg);
        if (pd == 0) {
            return CO_ABORT_NO_OBJECT;
        }
        const double v = fr_param_get(fr_axis_params(d->ax), pd);
        if (pd->type == FR_PT_U32) {
            size = 4;
            co_put_u32(val, (uint32_t)v);
        } else {
            size = 8;
            co_put_f64(val, v);
        }
    } else {
        int64_t iv = 0;
        double rv = 0.0;
        if (e->kind == K_CONST) {
            rv = e->def;
            iv = (int64_t)e->def;
        } else if (e->kind == K_COB_NODE) {
            iv = (int64_t)e->def + d->cfg.node_id;
        } else if (e->kind == K_COB_PLANT) {
            iv = (int64_t)e->def + d->cfg.plant_node_id;
        } else if (e->kind == K_PDO) {
            const uint32_t rc = co_pdo_od_read(d, e->arg, &iv);
            if (rc != 0u) {
                return rc;
            }
        } else {
            field_value(d, e->arg, &iv, &rv);
        }
        size = type_size(e->type);
        encode_value(e->type, iv, rv, val);
    }
    if (offset > size || n > size - offset) {
        return CO_ABORT_LENGTH;
    }
    memcpy(buf, val + offset, n);
    return 0;
}

/* ---- writing -------------------------------------------------------------------------- */

static uint32_t refuse(co_drive_t *d, uint32_t abort_code, int32_t fr_code, uint16_t param, double v)
{
    d->last_code = fr_code;
    d->last_param = param;
    d->last_value = v;
    d->last_abort = abort_code;
    return abort_code;
}

/* The abort code for a firmware check result on a value. */
static uint32_t param_abort(const fr_param_desc_t *pd, int32_t rc, double v)
{
    switch (rc) {
    case FR_OK: return 0;
    case FR_E_NAN:
        if (isinf(v)) {
            return v > 0 ? CO_ABORT_VALUE_HIGH : CO_ABORT_VALUE_LOW;
        }
        return CO_ABORT_VALUE;
    case FR_E_RANGE: return (v > pd->max) ? CO_ABORT_VALUE_HIGH : CO_ABORT_VALUE_LOW;
    case FR_E_NOT_INTEGER: return CO_ABORT_VALUE;
    case FR_E_INCONSISTENT: return CO_ABORT_PARAM_INCOMPATIBLE;
    case FR_E_STATE: return CO_ABORT_STATE;
    case FR_E_UNKNOWN: return CO_ABORT_NO_OBJECT;
    default: return CO_ABORT_VALUE;
    }
}

static uint32_t write_param(co_drive_t *d, const co_od_entry_t *e, const uint8_t *buf, uint32_t n)
{
    const fr_param_desc_t *pd = fr_param_by_id(e->arg);
    if (pd == 0) {
        return CO_ABORT_NO_OBJECT;
    }
    const uint32_t want = pd->type == FR_PT_U32 ? 4u : 8u;
    if (n != want) { /* a value of the wrong type: the set is refused like a bad value */
        ++d->ax->params_refused;
        d->edit_open = 0;
        return refuse(d, CO_ABORT_LENGTH, FR_E_ARG, (uint16_t)pd->id, 0.0);
    }
    const double v = pd->type == FR_PT_U32 ? (double)co_get_u32(buf) : co_get_f64(buf);
    const int32_t rc = fr_param_check(pd, v);
    if (rc != FR_OK) {
        ++d->ax->params_refused;
        d->edit_open = 0; /* the set being built is refused as a whole */
        return refuse(d, param_abort(pd, rc, v), rc, (uint16_t)pd->id, v);
    }
    if (d->edit_open) {
        fr_param_put(&d->edit, pd, v);
        return 0;
    }
    const fr_param_error_t pe = fr_axis_set_param(d->ax, pd->id, v);
    if (pe.code != FR_OK) {
        const fr_param_desc_t *bad = fr_param_by_id(pe.param);
        return refuse(d, param_abort(bad ? bad : pd, pe.code, v), pe.code,
                      (uint16_t)(bad ? bad->id : pd->id), (bad != 0 && bad != pd) ? fr_param_get(fr_axis_params(d->ax), bad) : v);
    }
    return 0;
}

static uint32_t commit(co_drive_t *d)
{
    if (!d->edit_open) {
        return refuse(d, CO_ABORT_STATE, FR_E_STATE, 0, 0.0);
    }
    d->edit_open = 0;
    const fr_param_error_t pe = fr_axis_stage_params(d->ax, &d->edit);
    if (pe.code != FR_OK) {
        const fr_param_desc_t *bad = fr_param_by_id(pe.param);
        const double v = bad ? fr_param_get(&d->edit, bad) : 0.0;
        return refuse(d, param_abort(bad, pe.code, v), pe.code, (uint16_t)pe.param, v);
    }
    return 0;
}

static uint32_t arm_trace(co_drive_t *d)
{
    fr_trace_config_t cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.n_channels = d->trace_cfg.n_channels;
    memcpy(cfg.signals, d->trace_cfg.signals, sizeof cfg.signals);
    cfg.decimation = d->trace_cfg.decimation;
    cfg.pre_trigger = d->trace_cfg.pre_trigger;
    cfg.length = d->trace_cfg.length;
    const int32_t rc = fr_axis_trace_arm(d->ax, &cfg);
    if (rc != FR_OK) {
        return refuse(d, CO_ABORT_VALUE, rc, 0, 0.0);
    }
    return 0;
}

/* 0x1010 / 0x1011 sub 1: the set the next tick runs with (staged, else active), or the
 * firmware defaults at this drive's tick, into storage; reset node boots with it then.
 * Refused: a wrong signature or no storage (CO_ABORT_STORE), a run in progress
 * (CO_ABORT_STATE), a failed write (the port's code); nothing changes then. */
static uint32_t store(co_drive_t *d, uint32_t signature, int defaults)
{
    if (signature != (defaults ? CO_SIGNATURE_LOAD : CO_SIGNATURE_SAVE) || d->cfg.store_params == 0) {
        return refuse(d, CO_ABORT_STORE, FR_E_ARG, 0, (double)signature);
    }
    if (d->in_run) {
        return refuse(d, CO_ABORT_STATE, FR_E_STATE, 0, 0.0);
    }
    fr_params_t p = *fr_axis_params(d->ax);
    if (defaults) {
        const double tick_s = p.tick_s; /* the drive's own tick: restoring defaults keeps it */
        fr_params_defaults(&p);
        p.tick_s = tick_s;
    }
    const uint32_t rc = d->cfg.store_params(d->cfg.store_ctx, &p);
    if (rc != 0u) {
        return refuse(d, rc, FR_E_STATE, 0, 0.0);
    }
    d->cfg.boot_params = p;
    return 0;
}

static uint32_t write_field(co_drive_t *d, const co_od_entry_t *e, int64_t iv, double rv)
{
    switch (e->arg) {
    case F_ERR_COUNT:
        d->error_count = 0; /* only 0 may be written: clears the history */
        return 0;
    case F_CONSUMER_HB: {
        const uint32_t node = (uint32_t)iv >> 16;
        if (node > 127u) {
            return refuse(d, CO_ABORT_VALUE, FR_E_RANGE, 0, (double)iv);
        }
        d->consumer_hb = (uint32_t)iv;
        d->plant_hb_active = 0;
        d->plant_hb_lost = 0;
        return 0;
    }
    case F_PRODUCER_HB: d->heartbeat_ms = (uint16_t)iv; return 0;
    case F_CONTROLWORD: return co_402_controlword(d, (uint16_t)iv);
    case F_MODE: return co_402_set_mode(d, (int8_t)iv);
    case F_TARGET: co_402_target_written(d, (int32_t)iv); return 0;
    case F_SI_TARGET: {
        const int32_t u = co_402_pos_user(d, rv);
        if (u == INT32_MAX || u == INT32_MIN) { /* not representable in the user units */
            return refuse(d, CO_ABORT_VALUE, FR_E_RANGE, 0, rv);
        }
        co_402_target_written(d, u);
        return 0;
    }
    case F_TARGET_VEL: co_402_velocity_written(d, (int32_t)iv); return 0;
    case F_TARGET_TQ: co_402_torque_written(d, (int16_t)iv); return 0;
    case F_RATED_TQ: d->p.rated_torque_mn = (uint32_t)iv; return 0;
    case F_QS_OPT:
        if (iv == 3 || iv == 4) { /* current / voltage limit: not implemented */
            return refuse(d, CO_ABORT_VALUE, FR_E_RANGE, 0, (double)iv);
        }
        d->p.qs_option = (int16_t)iv;
        return 0;
    case F_SD_OPT: d->p.shutdown_option = (int16_t)iv; return 0;
    case F_DO_OPT: d->p.disable_option = (int16_t)iv; return 0;
    case F_HALT_OPT: d->p.halt_option = (int16_t)iv; return 0;
    case F_FAULT_OPT: d->p.fault_option = (int16_t)iv; return 0;
    case F_FE_WIN: d->p.fe_window = (uint32_t)iv; return 0;
    case F_FE_TO: d->p.fe_timeout_ms = (uint16_t)iv; return 0;
    case F_POS_WIN: d->p.pos_window = (uint32_t)iv; return 0;
    case F_POS_WIN_T: d->p.pos_window_ms = (uint16_t)iv; return 0;
    case F_VEL_WIN: d->p.vel_window = (uint16_t)iv; return 0;
    case F_VEL_WIN_T: d->p.vel_window_ms = (uint16_t)iv; return 0;
    case F_RATED_I: d->p.rated_ma = (uint32_t)iv; return 0;
    case F_HOME_OFF: d->p.home_offset = (int32_t)iv; return 0;
    case F_SWL_MIN: d->p.sw_min = (int32_t)iv; return 0;
    case F_SWL_MAX: d->p.sw_max = (int32_t)iv; return 0;
    case F_MAX_PVEL: d->p.max_profile_vel = (uint32_t)iv; return 0;
    case F_PVEL: d->p.profile_vel = (uint32_t)iv; return 0;
    case F_PACC: d->p.profile_acc = (uint32_t)iv; return 0;
    case F_PDEC: d->p.profile_dec = (uint32_t)iv; return 0;
    case F_QSDEC: d->p.qs_dec = (uint32_t)iv; return 0;
    case F_HOMING_METHOD:
        if (iv != 35 && iv != 37) { /* only the current-position methods */
            return refuse(d, CO_ABORT_VALUE, FR_E_RANGE, 0, (double)iv);
        }
        d->p.homing_method = (int8_t)iv;
        return 0;
    case F_IP_UNITS: d->p.ip_units = (uint8_t)iv; return 0;
    case F_IP_INDEX: d->p.ip_index = (int8_t)iv; return 0;
    case F_POLARITY:
    case F_ENC_INC:
    case F_ENC_REV:
    case F_GEAR_M:
    case F_GEAR_S:
    case F_FEED:
    case F_FEED_REV:
        if (d->ax->state == FR_STATE_ENABLED || d->ax->state == FR_STATE_RUNNING || d->ax->enable_requested) {
            return refuse(d, CO_ABORT_STATE, FR_E_STATE, 0, (double)iv); /* the units change only while disabled */
        }
        switch (e->arg) {
        case F_POLARITY:
            if (iv & 0x3F) {
                return refuse(d, CO_ABORT_VALUE, FR_E_RANGE, 0, (double)iv); /* bits 6 and 7 only */
            }
            d->p.polarity = (uint8_t)iv;
            break;
        case F_ENC_INC: d->p.enc_inc = (uint32_t)iv; break;
        case F_ENC_REV: d->p.enc_rev = (uint32_t)iv; break;
        case F_GEAR_M: d->p.gear_motor = (uint32_t)iv; break;
        case F_GEAR_S: d->p.gear_shaft = (uint32_t)iv; break;
        case F_FEED: d->p.feed = (uint32_t)iv; break;
        default: d->p.feed_rev = (uint32_t)iv; break;
        }
        return 0;
    case F_TX_BEGIN:
        if (iv == 1) {
            d->edit = *fr_axis_params(d->ax);
            d->edit_open = 1;
        } else {
            d->edit_open = 0;
        }
        return 0;
    case F_TX_COMMIT: return commit(d);
    case F_MV_KIND: d->move.kind = (fr_move_kind_t)iv; return 0;
    case F_MV_AMP: d->move.amplitude_m = rv; return 0;
    case F_MV_FREQ: d->move.frequency_hz = rv; return 0;
    case F_MV_VMAX: d->move.v_max_m_s = rv; return 0;
    case F_MV_AMAX: d->move.a_max_m_s2 = rv; return 0;
    case F_MV_DUR: d->move.duration_s = rv; return 0;
    case F_MV_JMAX: d->move.j_max_m_s3 = rv; return 0;
    case F_TC_NCH: d->trace_cfg.n_channels = (uint8_t)iv; return 0;
    case F_TC_DEC: d->trace_cfg.decimation = (uint32_t)iv; return 0;
    case F_TC_PRE: d->trace_cfg.pre_trigger = (uint32_t)iv; return 0;
    case F_TC_LEN: d->trace_cfg.length = (uint32_t)iv; return 0;
    case F_TC_ARM: return arm_trace(d);
    case F_STORE_ALL: return store(d, (uint32_t)iv, 0);
    case F_RESTORE_ALL: return store(d, (uint32_t)iv, 1);
    case F_RD_CH: d->rd_channel = (uint8_t)iv; return 0;
    case F_RD_FIRST: d->rd_first = (uint32_t)iv; return 0;
    case F_RD_COUNT: d->rd_count = (uint32_t)iv; return 0;
    default:
        if (e->arg >= F_TC_S1 && e->arg <= F_TC_S8) {
            d->trace_cfg.signals[e->arg - F_TC_S1] = (uint8_t)iv;
            return 0;
        }
        return CO_ABORT_READ_ONLY;
    }
}

uint32_t co_od_write(co_drive_t *d, uint16_t index, uint8_t sub, const uint8_t *buf, uint32_t n)
{
    const co_od_entry_t *e = co_od_find(index, sub);
    if (e == 0) {
        return refuse(d, index_exists(index) ? CO_ABORT_NO_SUB : CO_ABORT_NO_OBJECT, FR_E_UNKNOWN, 0, 0.0);
    }
    if (e->access == CO_A_RO || e->access == CO_A_CONST) {
        return refuse(d, CO_ABORT_READ_ONLY, FR_E_ARG, 0, 0.0);
    }
    if (e->kind == K_PARAM) {
        return write_param(d, e, buf, n);
    }
    const uint32_t size = type_size(e->type);
    if (e->kind == K_PDO) {
        if (size == 0u || n != size) {
            return refuse(d, CO_ABORT_LENGTH, FR_E_ARG, 0, 0.0);
        }
        const int64_t v = size == 4u ? (int64_t)co_get_u32(buf) : (size == 2u ? (int64_t)co_get_u16(buf) : (int64_t)buf[0]);
        const uint32_t rc = co_pdo_od_write(d, e->arg, v);
        return rc != 0u ? refuse(d, rc, FR_E_RANGE, 0, (double)v) : 0u;
    }
    if (size == 0u || n != size) {
        return refuse(d, CO_ABORT_LENGTH, FR_E_ARG, 0, 0.0);
    }
    int64_t iv = 0;
    double rv = 0.0;
    switch (e->type) {
    case CO_T_REAL64: rv = co_get_f64(buf); break;
    case CO_T_INTEGER8: iv = (int8_t)buf[0]; break;
    case CO_T_UNSIGNED8:
    case CO_T_BOOLEAN: iv = buf[0]; break;
    case CO_T_INTEGER16: iv = (int16_t)co_get_u16(buf); break;
    case CO_T_UNSIGNED16: iv = co_get_u16(buf); break;
    case CO_T_INTEGER32: iv = (int32_t)co_get_u32(buf); break;
    default: iv = co_get_u32(buf); break;
    }
    if (e->type == CO_T_REAL64) {
        if (isnan(rv)) {
            return refuse(d, CO_ABORT_VALUE, FR_E_NAN, 0, rv);
        }
        if (rv > e->hi) {
            return refuse(d, CO_ABORT_VALUE_HIGH, FR_E_RANGE, 0, rv);
        }
        if (rv < e->lo) {
            return refuse(d, CO_ABORT_VALUE_LOW, FR_E_RANGE, 0, rv);
        }
    } else {
        if ((double)iv > e->hi) {
            return refuse(d, CO_ABORT_VALUE_HIGH, FR_E_RANGE, 0, (double)iv);
        }
        if ((double)iv < e->lo) {
            return refuse(d, CO_ABORT_VALUE_LOW, FR_E_RANGE, 0, (double)iv);
        }
    }
    return write_field(d, e, iv, rv);
}

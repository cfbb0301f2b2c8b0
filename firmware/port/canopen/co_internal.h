/* feedrig CANopen port: what co_od.c, co_sdo.c and co_drive.c share (not public). */
#ifndef FEEDRIG_CO_INTERNAL_H
#define FEEDRIG_CO_INTERNAL_H

#include "co_drive.h"

/* co_drive.c */
void co_tx_push(co_drive_t *d, const co_frame_t *f);
void co_emcy(co_drive_t *d, uint16_t code, uint8_t fault_bit_no, co_cause_t cause);
/* A controlword written by SDO or RPDO: 0 or an abort code (nothing changed then). */
uint32_t co_402_controlword(co_drive_t *d, uint16_t cw);
uint32_t co_402_set_mode(co_drive_t *d, int8_t mode);
/* After anything that can change the axis state: 402 state, EMCY, TPDO2. */
void co_after_change(co_drive_t *d);

/* co_402.c */
void co_402_reset(co_drive_t *d);
/* The set-point of the tick about to be stepped (fr_axis_t.hold_m) and what the tick showed. */
void co_402_before_step(co_drive_t *d);
void co_402_after_step(co_drive_t *d);
/* A tick without a sample (lost), or none at all: a stop of an axis not yet switching completes. */
void co_402_idle_tick(co_drive_t *d);
void co_402_fault(co_drive_t *d);
void co_402_target_written(co_drive_t *d, int32_t target);
/* 0x60FF / 0x6071 written (SDO, or an RPDO at reception or at the SYNC). */
void co_402_velocity_written(co_drive_t *d, int32_t target);
void co_402_torque_written(co_drive_t *d, int16_t target);
double co_402_torque_a(const co_drive_t *d, int32_t permille);
int32_t co_402_pos_user(const co_drive_t *d, double x_m);
double co_402_pos_m(const co_drive_t *d, int32_t user);
int32_t co_402_vel_user(const co_drive_t *d, double v_m_s);
double co_402_vel_m_s(const co_drive_t *d, int32_t user);
int32_t co_402_pos_increments(const co_drive_t *d, double x_m);
int16_t co_402_current_permille(const co_drive_t *d, double i_a);

/* co_pdo.c; the OD's arg of a PDO parameter object: */
#define CO_PDO_ARG_MAP 0x8000u  /* the mapping object (0x16xx / 0x1Axx), else communication */
#define CO_PDO_ARG_TPDO 0x4000u /* a TPDO, else an RPDO; bits 8..9 the slot (0: PDO 2), 0..7 the sub */
void co_pdo_defaults(co_drive_t *d);
int co_pdo_rx(co_drive_t *d, const co_frame_t *f);
void co_pdo_sync(co_drive_t *d);
void co_pdo_changed(co_drive_t *d);
void co_pdo_operational(co_drive_t *d);
void co_pdo_poll(co_drive_t *d);
uint64_t co_pdo_deadline(const co_drive_t *d);
uint32_t co_pdo_od_read(co_drive_t *d, uint16_t arg, int64_t *iv);
uint32_t co_pdo_od_write(co_drive_t *d, uint16_t arg, int64_t iv);

/* co_sdo.c */
void co_sdo_reset(co_sdo_server_t *s);
void co_sdo_rx(co_drive_t *d, const co_frame_t *f, uint64_t now_us);
void co_sdo_poll(co_drive_t *d, uint64_t now_us);
/* A block-upload segment to send now (1), or 0. */
int co_sdo_next_segment(co_drive_t *d, co_frame_t *f);
void co_sdo_abort(co_drive_t *d, uint16_t index, uint8_t sub, uint32_t code);
uint16_t co_crc16(uint16_t crc, const uint8_t *p, uint32_t n);

/* co_od.c */
void co_od_reset_app(co_drive_t *d);

#endif

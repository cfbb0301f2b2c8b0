/*
 * feedrig transport: what crosses the boundary between the drive and the power
 * stage / sensors once per tick. Shared by the firmware core (fr_axis.h) and the
 * plant (sim/), which depend on it and never on each other. The plant simulator produces fr_sensors_t and
 * consumes fr_actuation_t; a real drive would fill them from its ADCs and
 * encoder interface and write them to its PWM timer.
 *
 * Lockstep contract (all links): at tick k the plant samples its state into
 * fr_sensors_t{tick = k}, the firmware answers fr_actuation_t{tick = k}, and the
 * plant then advances its state over one tick period holding that actuation
 * (zero-order hold).
 */
#ifndef FEEDRIG_FR_IO_H
#define FEEDRIG_FR_IO_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* One sample of every sensor the drive sees. */
typedef struct {
    uint32_t tick;          /* tick number this sample belongs to */
    uint8_t valid;          /* 0: no sample arrived this tick (watchdog counts) */
    double encoder_pos_m;   /* linear encoder position, axis feedback [m] */
    double current_a;       /* measured winding (q-axis) current [A] */
    double aux_pos_m;       /* laser interferometer reading, measurement only [m] */
    double bus_voltage_v;   /* DC bus voltage [V]; +inf for an ideal source */
} fr_sensors_t;

/* What the drive commands the power stage to do for one tick. */
typedef struct {
    uint32_t tick;          /* tick number this actuation answers */
    uint8_t enable;         /* 1: power stage switching; 0: all switches off */
    double voltage_cmd_v;   /* inverter output voltage command, after limits [V] */
    double duty;            /* duty cycle in [-1, 1] for the sensed bus voltage [1] */
} fr_actuation_t;

#ifdef __cplusplus
}
#endif

#endif /* FEEDRIG_FR_IO_H */

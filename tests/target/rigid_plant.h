/*
 * The rigid Table 2 test plant of tests/firmware/rigid_plant.hpp, in plain C
 * (no Eigen, no heap), so that the same plant runs on a Cortex-M target and on
 * the host and the closed loop is compared bit for bit between the two.
 *
 * States: inverter output voltage [V], current [A], speed [m/s], position [m].
 * Discretised exactly for a zero-order-held voltage command: the matrix
 * exponential of the augmented 5x5 matrix [A B; 0 0] dt, computed here with
 * + - * / only (scaling by powers of two, a Taylor series, repeated squaring),
 * so host and target round every step alike (no libm call at all). It agrees
 * with Eigen's MatrixExponential (the C++ plant) to ~1e-16 relative; the host
 * test tests/target/test_rigid_plant_c.cpp checks that and runs both plants in
 * the same closed loop.
 */
#ifndef FEEDRIG_TEST_RIGID_PLANT_H
#define FEEDRIG_TEST_RIGID_PLANT_H

#include <stdint.h>

#include "feedrig/fr_io.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The paper's Table 2 constants (the defaults of fwtest::Table2). */
typedef struct {
    double r_ohm, l_h, kf_n_per_a, m_kg, ke_v_s_per_m, tpwm_s;
} rp_table2_t;

typedef struct {
    double ad[4][4]; /* state transition over one tick [mixed units] */
    double bd[4];    /* input column [per V] */
    double x[4];     /* voltage, current, speed, position */
    uint32_t tick;
} rp_plant_t;

void rp_table2_defaults(rp_table2_t *p);
/* Discretises the plant for tick dt_s (p: NULL for the Table 2 defaults); state at rest. */
void rp_init(rp_plant_t *pl, double dt_s, const rp_table2_t *p);
/* The sensor sample at the current tick (ideal, infinite bus). */
void rp_sense(const rp_plant_t *pl, fr_sensors_t *s);
/* Advances one tick holding the actuation (disabled: open winding). */
void rp_step(rp_plant_t *pl, const fr_actuation_t *a);

#ifdef __cplusplus
}
#endif

#endif /* FEEDRIG_TEST_RIGID_PLANT_H */

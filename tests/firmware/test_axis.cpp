// The axis state machine, fault latching and the closed loop against a rigid
// single-inertia plant from Table 2.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "feedrig/fr_axis.h"
#include "capi_plant.hpp"

namespace {

const fr_gains_t kNonOptimised{13.453, 0.005133, 261.67, 0.0012, 208.333};
const fr_gains_t kGaControl{30.625, 0.1218, 356.6174, 0.99377, 91.853};
const fr_gains_t kAgaFlexible{13.3089, 0.7258, 442.5840, 0.0251, 340.4312};

std::unique_ptr<fr_axis_t> axis(const fr_gains_t& g = kNonOptimised) {
    auto ax = std::make_unique<fr_axis_t>();
    fr_params_t p;
    fr_params_defaults(&p);
    fr_gains_to_params(&g, &p);
    REQUIRE(fr_axis_init(ax.get(), &p).code == FR_OK);
    return ax;
}

struct Loop {
    std::unique_ptr<fr_axis_t> ax;
    fwtest::CapiPlant plant{50e-6};
    fr_actuation_t out{};
    explicit Loop(const fr_gains_t& g = kNonOptimised) : ax(axis(g)) {}
    void tick() {
        const fr_sensors_t s = plant.sense();
        fr_axis_step(ax.get(), &s, &out);
        plant.step(out);
    }
    void ticks(int n) {
        for (int i = 0; i < n; ++i) tick();
    }
};

fr_trace_config_t trace_cfg(uint32_t length) {
    fr_trace_config_t c{};
    c.n_channels = 4;
    c.signals[0] = FR_SIG_REF_M;
    c.signals[1] = FR_SIG_ENCODER_M;
    c.signals[2] = FR_SIG_I_CMD_A;
    c.signals[3] = FR_SIG_U_CMD_V;
    c.decimation = 1;
    c.length = length;
    c.pre_trigger = 0;
    return c;
}

std::vector<double> read_channel(const fr_axis_t* ax, uint32_t ch) {
    fr_trace_info_t info;
    fr_trace_info(&ax->trace, &info);
    std::vector<double> v(info.n_samples);
    REQUIRE(fr_trace_read(&ax->trace, ch, 0, info.n_samples, v.data(), nullptr) == int(info.n_samples));
    return v;
}

}  // namespace

TEST_CASE("enable, run a move, return to holding", "[axis][state]") {
    Loop l;
    REQUIRE(l.ax->state == FR_STATE_DISABLED);
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.01, 0.0};
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_E_STATE);  // not enabled
    l.tick();
    REQUIRE(l.out.enable == 0);
    REQUIRE(fr_axis_enable(l.ax.get()) == FR_OK);
    l.tick();
    REQUIRE(l.ax->state == FR_STATE_ENABLED);
    REQUIRE(l.out.enable == 1);
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_E_BUSY);
    l.tick();
    REQUIRE(l.ax->state == FR_STATE_RUNNING);
    REQUIRE(l.ax->c.ref_m == 0.1);
    l.ticks(199);  // 0.01 s = 200 ticks in all
    REQUIRE(l.ax->state == FR_STATE_ENABLED);
    REQUIRE(l.ax->moves_done == 1);
    REQUIRE(l.ax->hold_m == 0.1);  // holds the final reference
    REQUIRE(fr_axis_disable(l.ax.get()) == FR_OK);
    l.tick();
    REQUIRE(l.out.enable == 0);
    REQUIRE(l.out.voltage_cmd_v == 0.0);
}

TEST_CASE("a fault zeroes the output on the same tick and latches", "[axis][fault]") {
    Loop l;
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_OVERCURRENT_A, 5.0).code == FR_OK);
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_I_LIMIT_A, 2.0).code == FR_OK);  // a limit acts too
    fr_axis_enable(l.ax.get());
    l.tick();
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
    l.tick();
    REQUIRE(l.ax->limits & FR_LIMIT_CURRENT);  // limit events are reported...
    REQUIRE(l.ax->faults == 0);                  // ...and are not faults
    // inject a current spike: the measured current exceeds the threshold
    l.plant.set_current_a(6.0);
    l.tick();
    REQUIRE(l.ax->state == FR_STATE_FAULT);
    REQUIRE(l.ax->faults == FR_FAULT_OVERCURRENT);
    REQUIRE(l.ax->first_fault == FR_FAULT_OVERCURRENT);
    REQUIRE(l.out.enable == 0);  // same tick
    REQUIRE(l.out.voltage_cmd_v == 0.0);
    // stays latched, never overwritten, refuses enable and moves
    l.ticks(100);
    REQUIRE(l.ax->state == FR_STATE_FAULT);
    REQUIRE(l.ax->first_fault == FR_FAULT_OVERCURRENT);
    REQUIRE(fr_axis_enable(l.ax.get()) == FR_E_STATE);
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_E_STATE);
    fr_axis_raise_fault(l.ax.get(), FR_FAULT_EXTERNAL);  // a second fault adds a bit
    REQUIRE(l.ax->faults == (FR_FAULT_OVERCURRENT | FR_FAULT_EXTERNAL));
    REQUIRE(l.ax->first_fault == FR_FAULT_OVERCURRENT);
    REQUIRE(fr_axis_clear_faults(l.ax.get()) == FR_OK);
    REQUIRE(l.ax->state == FR_STATE_DISABLED);
    REQUIRE(l.ax->faults == 0);
    REQUIRE(fr_axis_enable(l.ax.get()) == FR_OK);
}

TEST_CASE("travel, following-error, non-finite, watchdog and sequence faults", "[axis][fault]") {
    SECTION("travel window") {
        Loop l;
        fr_axis_set_param(l.ax.get(), FR_P_TRAVEL_MAX_M, 0.05);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
        fr_axis_start_move(l.ax.get(), &m);
        for (int i = 0; i < 2000 && l.ax->state != FR_STATE_FAULT; ++i) l.tick();
        REQUIRE(l.ax->first_fault == FR_FAULT_TRAVEL);
        REQUIRE(l.plant.position_m() < 0.06);
    }
    SECTION("following error") {
        Loop l;
        fr_axis_set_param(l.ax.get(), FR_P_FOLLOWING_ERROR_M, 0.01);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
        fr_axis_start_move(l.ax.get(), &m);
        l.tick();
        REQUIRE(l.ax->first_fault == FR_FAULT_FOLLOWING_ERROR);
        REQUIRE(l.out.enable == 0);
    }
    SECTION("non-finite sensor") {
        Loop l;
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_sensors_t s = l.plant.sense();
        s.encoder_pos_m = NAN;
        fr_axis_step(l.ax.get(), &s, &l.out);
        REQUIRE(l.ax->first_fault == FR_FAULT_NONFINITE);
        REQUIRE(l.out.enable == 0);
    }
    SECTION("watchdog on missing samples") {
        Loop l;
        fr_axis_set_param(l.ax.get(), FR_P_WATCHDOG_TICKS, 5);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_sensors_t none{};
        none.valid = 0;
        for (int i = 0; i < 4; ++i) {
            fr_axis_step(l.ax.get(), &none, &l.out);
            REQUIRE(l.ax->state == FR_STATE_ENABLED);
        }
        fr_axis_step(l.ax.get(), &none, &l.out);
        REQUIRE(l.ax->first_fault == FR_FAULT_WATCHDOG);
        REQUIRE(l.out.enable == 0);
        REQUIRE(l.ax->missing_total == 5);
    }
    SECTION("a sample for the wrong tick") {
        Loop l;
        fr_axis_enable(l.ax.get());
        l.ticks(3);
        fr_sensors_t s = l.plant.sense();
        s.tick += 2;  // two ticks ahead: one was skipped
        fr_axis_step(l.ax.get(), &s, &l.out);
        REQUIRE(l.ax->first_fault == FR_FAULT_SEQUENCE);
    }
}

TEST_CASE("closed loop: the three Table 3 gain sets settle to a 0.1 m step", "[axis][closedloop]") {
    struct Case { const char* name; fr_gains_t g; };
    for (const Case c : {Case{"non-optimised", kNonOptimised}, Case{"GA control model", kGaControl},
                         Case{"AGA rigid-flexible", kAgaFlexible}}) {
        INFO(c.name);
        Loop l(c.g);
        const uint32_t n = 8000;  // 0.4 s
        const fr_trace_config_t tc = trace_cfg(n);
        REQUIRE(fr_axis_trace_arm(l.ax.get(), &tc) == FR_OK);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, n * 50e-6, 0.0};
        REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
        l.ticks(int(n));
        REQUIRE(l.ax->trace.state == FR_TRACE_DONE);
        const std::vector<double> ref = read_channel(l.ax.get(), 0);
        const std::vector<double> x = read_channel(l.ax.get(), 1);
        REQUIRE(ref.front() == 0.1);
        // settles: inside the 2 % band over the last quarter, and at the end within 0.1 %
        for (size_t k = 3 * n / 4; k < n; ++k) REQUIRE(std::fabs(x[k] - 0.1) < 0.002);
        REQUIRE(std::fabs(x.back() - 0.1) < 1e-4);
        REQUIRE(l.ax->faults == 0);
        REQUIRE(l.ax->limits_seen == 0);  // no limits configured: none acts
    }
}

TEST_CASE("closed loop: the result does not depend on how the run is split", "[axis][closedloop]") {
    const uint32_t n = 3000;
    auto run = [&](int mode) {
        Loop l(kAgaFlexible);
        const fr_trace_config_t tc = trace_cfg(n);
        fr_axis_trace_arm(l.ax.get(), &tc);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, n * 50e-6, 0.0};
        fr_axis_start_move(l.ax.get(), &m);
        std::mt19937 rng(7);
        uint32_t done = 0;
        while (done < n) {
            uint32_t chunk = mode == 0 ? n : 1 + rng() % 97;
            chunk = std::min(chunk, n - done);
            l.ticks(int(chunk));
            done += chunk;
            if (mode >= 1) {  // between calls: queries and a no-op restage of the same gains
                fr_trace_info_t info;
                fr_trace_info(&l.ax->trace, &info);
                fr_gains_t g;
                fr_gains_from_params(fr_axis_params(l.ax.get()), &g);
                REQUIRE(fr_axis_set_gains(l.ax.get(), &g).code == FR_OK);
            }
            if (mode == 2 && done > n / 2 && done < n / 2 + 100) {
                // move the whole axis state to new storage: it is a plain value
                auto copy = std::make_unique<fr_axis_t>();
                std::memcpy(copy.get(), l.ax.get(), sizeof(fr_axis_t));
                l.ax = std::move(copy);
            }
        }
        return std::make_pair(read_channel(l.ax.get(), 1), read_channel(l.ax.get(), 3));
    };
    const auto a = run(0);
    const auto b = run(1);
    const auto c = run(2);
    REQUIRE(a.first.size() == n);
    REQUIRE(std::memcmp(a.first.data(), b.first.data(), n * sizeof(double)) == 0);
    REQUIRE(std::memcmp(a.second.data(), b.second.data(), n * sizeof(double)) == 0);
    REQUIRE(std::memcmp(a.first.data(), c.first.data(), n * sizeof(double)) == 0);
}

TEST_CASE("limits clamp the commands and report limit events", "[axis][limits]") {
    for (uint32_t aw : {0u, 1u}) {
        INFO("anti-windup mode " << aw);
        Loop l;
        fr_axis_set_param(l.ax.get(), FR_P_I_LIMIT_A, 20.0);
        fr_axis_set_param(l.ax.get(), FR_P_U_LIMIT_V, 400.0);
        fr_axis_set_param(l.ax.get(), FR_P_V_LIMIT_M_S, 0.5);
        fr_axis_set_param(l.ax.get(), FR_P_AW_SPEED, aw);
        fr_axis_set_param(l.ax.get(), FR_P_AW_CURRENT, aw);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 1.0, 0.0};
        fr_axis_start_move(l.ax.get(), &m);
        double imax = 0, umax = 0, vmax = 0, integ_max = 0, xmax = 0;
        for (int i = 0; i < 19000; ++i) {
            l.tick();
            imax = std::max(imax, std::fabs(l.ax->c.i_cmd_a));
            umax = std::max(umax, std::fabs(l.out.voltage_cmd_v));
            vmax = std::max(vmax, std::fabs(l.ax->c.v_cmd_m_s));
            integ_max = std::max(integ_max, std::fabs(l.ax->c.speed_pi.integ));
            xmax = std::max(xmax, l.plant.position_m());
        }
        REQUIRE(imax <= 20.0);
        REQUIRE(umax <= 400.0);
        REQUIRE(vmax <= 0.5);
        REQUIRE((l.ax->limits_seen & FR_LIMIT_SPEED));
        REQUIRE((l.ax->limits_seen & FR_LIMIT_CURRENT));
        REQUIRE(l.ax->faults == 0);
        // anti-windup: the integrator stays within the current limit, the axis
        // arrives with under 3 % overshoot and stays
        // (clamping: within the limit; back-calculation: bounded by its tracking,
        // against ~2e4 A that the integral K_v/T_v * 0.5 m/s * 0.2 s would reach unchecked)
        REQUIRE(integ_max <= (aw == 0 ? 20.0 + 1e-9 : 200.0));
        REQUIRE(xmax < 0.103);
        REQUIRE(l.plant.position_m() == Approx(0.1).margin(1e-4));
    }
}

TEST_CASE("PWM modulator: duty for the sensed bus, saturation reported", "[axis][pwm]") {
    Loop l;
    fr_axis_enable(l.ax.get());
    l.tick();
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
    fr_axis_start_move(l.ax.get(), &m);
    fr_sensors_t s = l.plant.sense();
    s.bus_voltage_v = 300.0;
    fr_axis_step(l.ax.get(), &s, &l.out);
    REQUIRE(std::fabs(l.out.duty) <= 1.0);
    REQUIRE(l.out.voltage_cmd_v == Approx(300.0 * l.out.duty));
    REQUIRE(l.ax->limits & FR_LIMIT_DUTY);  // a 0.1 m step asks far more than 300 V
    REQUIRE(std::fabs(l.out.voltage_cmd_v) == 300.0);
    REQUIRE(std::fabs(l.out.duty) == 1.0);
    // on-time per carrier period: |duty| T_PWM, the whole period when saturated
    REQUIRE(l.ax->c.t_on_s == l.ax->params.tpwm_s);
    l.plant.step(l.out);
    s = l.plant.sense();  // an ideal (infinite) bus: no duty, no on-time
    fr_axis_step(l.ax.get(), &s, &l.out);
    REQUIRE(l.ax->faults == 0);
    REQUIRE(l.out.enable == 1);
    REQUIRE(l.out.duty == 0.0);
    REQUIRE(l.ax->c.t_on_s == 0.0);
    l.plant.step(l.out);
    s = l.plant.sense();
    s.bus_voltage_v = 1.0e12;  // far above what the step asks: unsaturated
    fr_axis_step(l.ax.get(), &s, &l.out);
    REQUIRE(std::fabs(l.out.duty) < 1.0);
    REQUIRE(l.out.duty != 0.0);
    REQUIRE(l.ax->c.t_on_s == std::fabs(l.out.duty) * 0.1e-3);
    // output off: no on-time either
    fr_axis_disable(l.ax.get());
    l.plant.step(l.out);
    s = l.plant.sense();
    s.bus_voltage_v = 300.0;
    fr_axis_step(l.ax.get(), &s, &l.out);
    REQUIRE(l.out.enable == 0);
    REQUIRE(l.ax->c.duty == 0.0);
    REQUIRE(l.ax->c.t_on_s == 0.0);
}

TEST_CASE("loop dividers run the speed and position loops at their rates", "[axis][dividers]") {
    Loop l(kAgaFlexible);
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_SPEED_DIV, 2).code == FR_OK);
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_POS_DIV, 4).code == FR_OK);
    fr_axis_enable(l.ax.get());
    l.tick();
    REQUIRE(l.ax->d.speed_dt_s == 100e-6);  // filter and PI designed for the slower period
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.4, 0.0};
    fr_axis_start_move(l.ax.get(), &m);
    // count how often each loop's output changes over 400 ticks
    int v_changes = 0, i_changes = 0, u_changes = 0;
    double v_prev = l.ax->c.v_cmd_m_s, i_prev = l.ax->c.i_cmd_a, u_prev = l.out.voltage_cmd_v;
    for (int k = 0; k < 400; ++k) {
        l.tick();
        v_changes += l.ax->c.v_cmd_m_s != v_prev;
        i_changes += l.ax->c.i_cmd_a != i_prev;
        u_changes += l.out.voltage_cmd_v != u_prev;
        v_prev = l.ax->c.v_cmd_m_s;
        i_prev = l.ax->c.i_cmd_a;
        u_prev = l.out.voltage_cmd_v;
    }
    REQUIRE(v_changes <= 100);  // position loop every 4th tick
    REQUIRE(v_changes >= 95);
    REQUIRE(i_changes <= 200);  // speed loop every 2nd tick
    REQUIRE(i_changes >= 195);
    REQUIRE(u_changes >= 395);  // current loop every tick
    l.ticks(7600);
    REQUIRE(l.plant.position_m() == Approx(0.1).margin(2e-3));  // still settles
    REQUIRE(l.ax->faults == 0);
}

TEST_CASE("velocity feedforward cuts the following error of a profiled move", "[axis][feedforward]") {
    auto max_error = [](double kvff) {
        Loop l(kNonOptimised);
        fr_axis_set_param(l.ax.get(), FR_P_KVFF, kvff);
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_TRAPEZOID, 0.1, 0, 0.5, 10.0, 0.5, 0.0};
        REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
        double e = 0;
        for (int k = 0; k < 10000; ++k) {
            l.tick();
            e = std::max(e, std::fabs(l.ax->c.ref_m - l.plant.position_m()));
        }
        REQUIRE(l.ax->c.ref_m == Approx(0.1).margin(1e-12));
        return e;
    };
    const double without = max_error(0.0);
    const double with = max_error(1.0);
    INFO("max following error without " << without << " with " << with);
    REQUIRE(without > 1e-3);        // about v/K_p = 0.5 / 208 = 2.4 mm
    REQUIRE(with < 0.2 * without);  // feedforward removes most of it
}

TEST_CASE("a fault ends the capture on its tick; the samples so far read back", "[axis][fault][trace]") {
    Loop l;
    fr_axis_set_param(l.ax.get(), FR_P_TRAVEL_MAX_M, 0.05);
    const fr_trace_config_t tc = trace_cfg(2000);
    REQUIRE(fr_axis_trace_arm(l.ax.get(), &tc) == FR_OK);
    fr_axis_enable(l.ax.get());
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
    int k = 0;
    for (; k < 2000 && l.ax->state != FR_STATE_FAULT; ++k) l.tick();
    REQUIRE(l.ax->first_fault == FR_FAULT_TRAVEL);
    fr_trace_info_t info;
    fr_trace_info(&l.ax->trace, &info);
    REQUIRE(info.state == FR_TRACE_DONE);
    REQUIRE(info.n_samples == uint32_t(k));  // every tick up to and including the fault tick
    const std::vector<double> x = read_channel(l.ax.get(), 1);
    REQUIRE(x.back() > 0.05);  // the sample that tripped the travel window is in it
    l.ticks(10);
    fr_trace_info(&l.ax->trace, &info);
    REQUIRE(info.n_samples == uint32_t(k));  // frozen
}

TEST_CASE("enable waits for a usable sample: a bad bus voltage never switches the output on", "[axis][state]") {
    for (double bus : {-10.0, 0.0, double(NAN)}) {
        INFO("bus " << bus);
        Loop l;
        fr_axis_enable(l.ax.get());
        fr_sensors_t s = l.plant.sense();
        s.bus_voltage_v = bus;
        fr_axis_step(l.ax.get(), &s, &l.out);
        REQUIRE(l.ax->state == FR_STATE_DISABLED);
        REQUIRE(l.out.enable == 0);
        REQUIRE(l.out.voltage_cmd_v == 0.0);
        l.tick();  // the next good sample enables
        REQUIRE(l.ax->state == FR_STATE_ENABLED);
    }
}

TEST_CASE("integration times below their loop period are refused", "[params]") {
    Loop l;
    fr_param_error_t e = fr_axis_set_param(l.ax.get(), FR_P_TI_S, 1e-310);
    REQUIRE(e.code == FR_E_INCONSISTENT);
    REQUIRE(e.param == FR_P_TI_S);
    e = fr_axis_set_param(l.ax.get(), FR_P_TV_S, 40e-6);
    REQUIRE(e.code == FR_E_INCONSISTENT);
    REQUIRE(e.param == FR_P_TV_S);
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_TV_S, 50e-6).code == FR_OK);
}

TEST_CASE("lowering a limit clamps the integral term into it", "[axis][limits]") {
    Loop l;
    fr_axis_set_param(l.ax.get(), FR_P_I_LIMIT_A, 10.0);
    fr_axis_enable(l.ax.get());
    l.tick();
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 1.0, 0.0};
    fr_axis_start_move(l.ax.get(), &m);
    l.ticks(200);
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_I_LIMIT_A, 1.0).code == FR_OK);
    l.tick();
    REQUIRE(std::fabs(l.ax->c.speed_pi.integ) <= 1.0);
    REQUIRE(std::fabs(l.ax->c.i_cmd_a) <= 1.0);
}

namespace {

// Every traceable signal and the cascade field it names.
struct SignalField {
    fr_signal_t sig;
    const char* name;
    double (*get)(const fr_cascade_t&);
};

const SignalField kSignalFields[] = {
    {FR_SIG_REF_M, "ref_m", [](const fr_cascade_t& c) { return c.ref_m; }},
    {FR_SIG_ENCODER_M, "encoder_m", [](const fr_cascade_t& c) { return c.encoder_m; }},
    {FR_SIG_AUX_M, "interferometer_m", [](const fr_cascade_t& c) { return c.aux_m; }},
    {FR_SIG_POS_ERR_M, "pos_err_m", [](const fr_cascade_t& c) { return c.pos_err_m; }},
    {FR_SIG_V_CMD_M_S, "v_cmd_m_s", [](const fr_cascade_t& c) { return c.v_cmd_m_s; }},
    {FR_SIG_V_EST_M_S, "v_est_m_s", [](const fr_cascade_t& c) { return c.v_est_m_s; }},
    {FR_SIG_V_FB_M_S, "v_fb_m_s", [](const fr_cascade_t& c) { return c.v_fb_m_s; }},
    {FR_SIG_I_CMD_A, "i_cmd_a", [](const fr_cascade_t& c) { return c.i_cmd_a; }},
    {FR_SIG_I_MEAS_A, "i_meas_a", [](const fr_cascade_t& c) { return c.i_meas_a; }},
    {FR_SIG_I_FB_A, "i_fb_a", [](const fr_cascade_t& c) { return c.i_fb_a; }},
    {FR_SIG_U_CMD_V, "u_cmd_v", [](const fr_cascade_t& c) { return c.u_cmd_v; }},
    {FR_SIG_DUTY, "duty", [](const fr_cascade_t& c) { return c.duty; }},
    {FR_SIG_SPEED_INTEG_A, "speed_integ_a", [](const fr_cascade_t& c) { return c.speed_pi.integ; }},
    {FR_SIG_CURRENT_INTEG, "current_integ", [](const fr_cascade_t& c) { return c.current_pi.integ; }},
    {FR_SIG_REF_VEL_M_S, "ref_vel_m_s", [](const fr_cascade_t& c) { return c.ref_vel_m_s; }},
    {FR_SIG_REF_ACC_M_S2, "ref_acc_m_s2", [](const fr_cascade_t& c) { return c.ref_acc_m_s2; }},
    {FR_SIG_V_ERR_M_S, "v_err_m_s", [](const fr_cascade_t& c) { return c.v_err_m_s; }},
    {FR_SIG_SPEED_PI_UNSAT_A, "speed_pi_unsat_a", [](const fr_cascade_t& c) { return c.speed_pi.out_unsat; }},
    {FR_SIG_SPEED_PI_OUT_A, "speed_pi_out_a", [](const fr_cascade_t& c) { return c.speed_pi.out; }},
    {FR_SIG_I_ERR_A, "i_err_a", [](const fr_cascade_t& c) { return c.i_err_a; }},
    {FR_SIG_CURRENT_PI_UNSAT, "current_pi_unsat", [](const fr_cascade_t& c) { return c.current_pi.out_unsat; }},
    {FR_SIG_UC, "uc", [](const fr_cascade_t& c) { return c.uc; }},
    {FR_SIG_X_PREV_M, "x_prev_m", [](const fr_cascade_t& c) { return c.x_prev_m; }},
    {FR_SIG_T_ON_S, "t_on_s", [](const fr_cascade_t& c) { return c.t_on_s; }},
    {FR_SIG_EXCITATION, "excitation", [](const fr_cascade_t& c) { return c.excitation; }},
    {FR_SIG_I_SP_A, "i_sp_a", [](const fr_cascade_t& c) { return c.i_sp_a; }},
    {FR_SIG_I_FILT1_A, "i_filt1_a", [](const fr_cascade_t& c) { return c.i_filt1_a; }},
    {FR_SIG_I_FILT2_A, "i_filt2_a", [](const fr_cascade_t& c) { return c.i_filt2_a; }},
    {FR_SIG_V_LAG_M_S, "v_lag_m_s", [](const fr_cascade_t& c) { return c.v_lag_m_s; }},
    {FR_SIG_V_FILT1_M_S, "v_filt1_m_s", [](const fr_cascade_t& c) { return c.v_filt1_m_s; }},
    {FR_SIG_I2T_LOAD, "i2t_load", [](const fr_cascade_t& c) { return c.i2t_load; }},
    {FR_SIG_I_LIMIT_EFF_A, "i_limit_eff_a", [](const fr_cascade_t& c) { return c.i_limit_eff_a; }},
};

constexpr double kMass = 14.9, kForceConst = 94.9;  // Table 2 (paper-rigid)

}  // namespace

TEST_CASE("signals: ids kept, names unique, every one named", "[axis][trace]") {
    // existing ids are on the wire (CANopen 0x2300, the host's name -> id map): they keep their values
    STATIC_REQUIRE(FR_SIG_REF_M == 1);
    STATIC_REQUIRE(FR_SIG_U_CMD_V == 11);
    STATIC_REQUIRE(FR_SIG_CURRENT_INTEG == 14);
    STATIC_REQUIRE(FR_SIG_T_ON_S == 24);
    STATIC_REQUIRE(FR_SIG_EXCITATION == 25);
    STATIC_REQUIRE(FR_SIG_I_LIMIT_EFF_A == FR_SIG_COUNT - 1);
    REQUIRE(sizeof kSignalFields / sizeof kSignalFields[0] == size_t(FR_SIG_COUNT - 1));
    std::vector<std::string> seen;
    for (size_t i = 0; i < sizeof kSignalFields / sizeof kSignalFields[0]; ++i) {
        const SignalField& f = kSignalFields[i];
        REQUIRE(int(f.sig) == int(i) + 1);  // the table above is in id order, none missing
        const std::string n = fr_signal_name(f.sig);
        REQUIRE(n == f.name);
        REQUIRE(std::find(seen.begin(), seen.end(), n) == seen.end());
        seen.push_back(n);
    }
    REQUIRE(std::string(fr_signal_name(FR_SIG_COUNT)) == "unknown");
    // every signal can be armed; none beyond the last
    auto ax = axis();
    fr_trace_config_t tc = trace_cfg(16);
    tc.n_channels = 1;
    for (int s = 1; s < FR_SIG_COUNT; ++s) {
        tc.signals[0] = uint8_t(s);
        REQUIRE(fr_axis_trace_arm(ax.get(), &tc) == FR_OK);
    }
    tc.signals[0] = uint8_t(FR_SIG_COUNT);
    REQUIRE(fr_axis_trace_arm(ax.get(), &tc) == FR_E_RANGE);
}

TEST_CASE("closed loop: every signal's trace is its cascade field, and the intermediates add up",
          "[axis][trace][closedloop]") {
    const uint32_t n = 3000;
    const double bus_v = 300.0;  // a finite bus: duty and on-time are not zero
    const double kaff = kMass / kForceConst;
    const size_t n_sig = sizeof kSignalFields / sizeof kSignalFields[0];
    // traced[s][k]: sample k of signal s; field[s][k]: the cascade field after tick k
    std::vector<std::vector<double>> traced(n_sig), field(n_sig);
    fr_params_t p{};
    for (size_t first = 0; first < n_sig; first += FR_TRACE_MAX_CHANNELS) {
        const size_t count = std::min<size_t>(FR_TRACE_MAX_CHANNELS, n_sig - first);
        Loop l;
        REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_KVFF, 1.0).code == FR_OK);
        REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_KAFF_A_PER_M_S2, kaff).code == FR_OK);
        REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_I_LIMIT_A, 3.0).code == FR_OK);
        REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_U_LIMIT_V, 250.0).code == FR_OK);
        fr_trace_config_t tc = trace_cfg(n);
        tc.n_channels = uint8_t(count);
        for (size_t c = 0; c < count; ++c) tc.signals[c] = uint8_t(kSignalFields[first + c].sig);
        REQUIRE(fr_axis_trace_arm(l.ax.get(), &tc) == FR_OK);
        fr_axis_enable(l.ax.get());
        auto step = [&] {
            fr_sensors_t s = l.plant.sense();
            s.bus_voltage_v = bus_v;
            fr_axis_step(l.ax.get(), &s, &l.out);
            l.plant.step(l.out);
        };
        step();
        const fr_move_t m{FR_MOVE_TRAPEZOID, 0.05, 0, 0.5, 20.0, n * 50e-6, 0.0};
        REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
        for (uint32_t k = 0; k < n; ++k) {
            step();
            for (size_t c = 0; c < count; ++c) field[first + c].push_back(kSignalFields[first + c].get(l.ax->c));
        }
        REQUIRE(l.ax->faults == 0);
        REQUIRE(l.ax->trace.state == FR_TRACE_DONE);
        for (size_t c = 0; c < count; ++c) traced[first + c] = read_channel(l.ax.get(), uint32_t(c));
        p = l.ax->params;
    }
    for (size_t s = 0; s < n_sig; ++s) {
        INFO("signal " << kSignalFields[s].name);
        REQUIRE(traced[s].size() == n);
        REQUIRE(std::memcmp(traced[s].data(), field[s].data(), n * sizeof(double)) == 0);
    }
    auto sig = [&](fr_signal_t id) -> const std::vector<double>& { return traced[size_t(id) - 1]; };
    const auto &v_cmd = sig(FR_SIG_V_CMD_M_S), &v_fb = sig(FR_SIG_V_FB_M_S), &v_err = sig(FR_SIG_V_ERR_M_S);
    const auto &i_cmd = sig(FR_SIG_I_CMD_A), &i_fb = sig(FR_SIG_I_FB_A), &i_err = sig(FR_SIG_I_ERR_A);
    const auto &sp_unsat = sig(FR_SIG_SPEED_PI_UNSAT_A), &sp_out = sig(FR_SIG_SPEED_PI_OUT_A);
    const auto &cp_unsat = sig(FR_SIG_CURRENT_PI_UNSAT), &uc = sig(FR_SIG_UC);
    const auto &ref_vel = sig(FR_SIG_REF_VEL_M_S), &ref_acc = sig(FR_SIG_REF_ACC_M_S2);
    const auto &u_cmd = sig(FR_SIG_U_CMD_V), &duty = sig(FR_SIG_DUTY), &t_on = sig(FR_SIG_T_ON_S);
    const auto &x_prev = sig(FR_SIG_X_PREV_M), &x = sig(FR_SIG_ENCODER_M);
    const auto &i_sp = sig(FR_SIG_I_SP_A), &i_f1 = sig(FR_SIG_I_FILT1_A), &i_f2 = sig(FR_SIG_I_FILT2_A);
    const auto &v_lag = sig(FR_SIG_V_LAG_M_S), &v_f1 = sig(FR_SIG_V_FILT1_M_S);
    const double uc_lim = p.u_limit_v / p.kpwm;
    int accelerating = 0, i_clamped = 0, uc_clamped = 0, duty_nonzero = 0;
    for (uint32_t k = 0; k < n; ++k) {
        INFO("tick " << k);
        REQUIRE(v_err[k] == v_cmd[k] - v_fb[k]);
        REQUIRE(i_err[k] == i_cmd[k] - i_fb[k]);
        REQUIRE(sp_out[k] == fr_clamp(sp_unsat[k], -p.i_limit_a, p.i_limit_a));
        REQUIRE(i_cmd[k] == fr_clamp(sp_out[k] + kaff * ref_acc[k], -p.i_limit_a, p.i_limit_a));
        REQUIRE(uc[k] == fr_clamp(cp_unsat[k], -uc_lim, uc_lim));
        REQUIRE(duty[k] == u_cmd[k] / bus_v);
        REQUIRE(t_on[k] == std::fabs(duty[k]) * p.tpwm_s);
        REQUIRE(t_on[k] <= p.tpwm_s);
        REQUIRE(x_prev[k] == x[k]);  // speed loop every tick
        // the filters are off by default: each passes its input through unchanged
        REQUIRE(i_sp[k] == sp_out[k] + kaff * ref_acc[k]);
        REQUIRE(i_f1[k] == i_sp[k]);
        REQUIRE(i_f2[k] == i_f1[k]);
        REQUIRE(i_cmd[k] == fr_clamp(i_f2[k], -p.i_limit_a, p.i_limit_a));
        REQUIRE(v_f1[k] == v_lag[k]);
        REQUIRE(v_fb[k] == v_f1[k]);
        accelerating += ref_acc[k] != 0.0 && ref_vel[k] != 0.0;
        i_clamped += std::fabs(i_cmd[k]) == p.i_limit_a;
        uc_clamped += uc[k] != cp_unsat[k];
        duty_nonzero += duty[k] != 0.0;
    }
    INFO("accelerating " << accelerating << " i clamped " << i_clamped << " uc clamped " << uc_clamped);
    REQUIRE(accelerating > 100);  // the relations were checked with the feedforward acting...
    REQUIRE(duty_nonzero > int(n) / 2);
    REQUIRE(uc_clamped > 0);      // ...and with the limits acting on some ticks
}

TEST_CASE("acceleration feedforward adds kaff * d2r/dt2 to the current command; off by default",
          "[axis][feedforward]") {
    struct Run {
        double max_v_err_m_s = 0.0;
        int accelerating = 0;
    };
    auto run = [](const double* kaff) {
        Loop l(kNonOptimised);
        fr_axis_set_param(l.ax.get(), FR_P_KVFF, 1.0);
        if (kaff != nullptr) REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_KAFF_A_PER_M_S2, *kaff).code == FR_OK);
        fr_axis_enable(l.ax.get());
        l.tick();
        const double k = l.ax->params.kaff_a_per_m_s2;
        const fr_move_t m{FR_MOVE_TRAPEZOID, 0.1, 0, 0.5, 10.0, 0.5, 0.0};
        REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
        Run r;
        for (int t = 0; t < 10000; ++t) {
            l.tick();
            const fr_cascade_t& c = l.ax->c;
            INFO("tick " << t);
            // no limits: the current command is the speed PI's output plus the feedforward
            REQUIRE(c.i_cmd_a == c.speed_pi.out + k * c.ref_acc_m_s2);
            if (c.ref_acc_m_s2 != 0.0) {
                ++r.accelerating;
                if (k == 0.0) REQUIRE(c.i_cmd_a == c.speed_pi.out);
                else REQUIRE(c.i_cmd_a - c.speed_pi.out == Approx(k * c.ref_acc_m_s2).epsilon(1e-9));
            }
            r.max_v_err_m_s = std::max(r.max_v_err_m_s, std::fabs(c.v_err_m_s));
        }
        REQUIRE(l.ax->faults == 0);
        return r;
    };
    const Run by_default = run(nullptr);
    const double zero = 0.0, matched = kMass / kForceConst;  // m / K_F: the force the move needs
    const Run off = run(&zero);
    const Run on = run(&matched);
    REQUIRE(by_default.accelerating > 1000);  // 0.05 s up and 0.05 s down at 10 m/s^2
    REQUIRE(on.accelerating == off.accelerating);
    REQUIRE(by_default.max_v_err_m_s == off.max_v_err_m_s);  // default: off
    INFO("max speed error with kvff only " << off.max_v_err_m_s << ", with kaff too " << on.max_v_err_m_s);
    // with the force the accelerations need fed forward, the speed PI has less to do
    // (about 6 mm/s -> 2.7 mm/s)
    REQUIRE(on.max_v_err_m_s < 0.6 * off.max_v_err_m_s);
}

TEST_CASE("clear_faults clears unconditionally; a persisting condition re-latches when enabled, output off",
          "[axis][fault]") {
    Loop l;
    REQUIRE(fr_axis_set_param(l.ax.get(), FR_P_TRAVEL_MAX_M, 0.05).code == FR_OK);
    fr_axis_enable(l.ax.get());
    l.tick();
    fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
    for (int i = 0; i < 2000 && l.ax->state != FR_STATE_FAULT; ++i) l.tick();
    REQUIRE(l.ax->first_fault == FR_FAULT_TRAVEL);
    l.ticks(5);
    REQUIRE(l.plant.position_m() > 0.05);  // the condition persists: still outside the window
    // cleared although the condition persists
    REQUIRE(fr_axis_clear_faults(l.ax.get()) == FR_OK);
    REQUIRE(l.ax->state == FR_STATE_DISABLED);
    REQUIRE(l.ax->faults == 0);
    REQUIRE(l.ax->first_fault == 0);
    // disabled, the conditions are not checked: it stays cleared, output off
    l.ticks(3);
    REQUIRE(l.ax->state == FR_STATE_DISABLED);
    REQUIRE(l.ax->faults == 0);
    REQUIRE(l.out.enable == 0);
    // enabled, it latches again on that very tick, with the output off
    REQUIRE(fr_axis_enable(l.ax.get()) == FR_OK);
    l.tick();
    REQUIRE(l.ax->state == FR_STATE_FAULT);
    REQUIRE(l.ax->first_fault == FR_FAULT_TRAVEL);
    REQUIRE(l.out.enable == 0);
    REQUIRE(l.out.voltage_cmd_v == 0.0);
    REQUIRE(l.out.duty == 0.0);
    REQUIRE(l.ax->c.t_on_s == 0.0);
}

TEST_CASE("divergence guard: a diverging loop faults with every limit off; the bounds are exact",
          "[axis][fault]") {
    SECTION("the gains that diverge on the ideal rigs (issue 13) trip it, output off") {
        // every limit, trip and window at its default (off), as on the paper's ideal rigs
        Loop l(fr_gains_t{13.4, 0.005, 261.0, 0.001, 20000.0});
        fr_axis_enable(l.ax.get());
        l.tick();
        fr_move_t m{FR_MOVE_STEP, 0.1, 0, 0, 0, 0.1, 0.0};
        REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
        int k = 0;
        for (; k < 2000 && l.ax->state != FR_STATE_FAULT; ++k) l.tick();
        REQUIRE(l.ax->state == FR_STATE_FAULT);
        REQUIRE(l.ax->first_fault == FR_FAULT_DIVERGED);
        REQUIRE(k < 2000);  // within the 0.1 s test
        REQUIRE(l.out.enable == 0);
        REQUIRE(std::string(fr_fault_name(FR_FAULT_DIVERGED)) == "diverged");
    }
    SECTION("at the bounds: no fault; just past them: the fault") {
        for (const bool past : {false, true}) {
            for (const int which : {0, 1, 2, 3}) {
                INFO("past " << past << " which " << which);
                Loop l;
                fr_axis_enable(l.ax.get());
                l.tick();
                fr_sensors_t s = l.plant.sense();
                const double pos = past ? std::nextafter(FR_DIVERGED_POSITION_M, HUGE_VAL) : FR_DIVERGED_POSITION_M;
                const double cur = past ? std::nextafter(FR_DIVERGED_CURRENT_A, HUGE_VAL) : FR_DIVERGED_CURRENT_A;
                if (which == 0) s.encoder_pos_m = pos;
                if (which == 1) s.encoder_pos_m = -pos;
                if (which == 2) s.current_a = cur;
                if (which == 3) s.current_a = -cur;
                fr_axis_step(l.ax.get(), &s, &l.out);
                // a jump of 1 km also leaves the loop's other checks alone: all are off
                REQUIRE(l.ax->faults == (past ? uint32_t(FR_FAULT_DIVERGED) : 0u));
            }
        }
    }
}

TEST_CASE("a port's speed or current set-point opens the outer loops while ENABLED", "[axis][setpoint]") {
    Loop l;
    REQUIRE(fr_axis_enable(l.ax.get()) == FR_OK);
    l.ticks(10);
    REQUIRE(l.ax->state == FR_STATE_ENABLED);
    // speed: the speed loop follows 50 mm/s, the position reference follows the encoder
    l.ax->setpoint_kind = FR_SETPOINT_SPEED;
    l.ax->setpoint_speed_m_s = 0.05;
    l.ticks(4000);  // 0.2 s
    CHECK(l.ax->c.v_cmd_m_s == 0.05);
    CHECK(l.ax->c.v_fb_m_s == Approx(0.05).margin(5e-4));
    CHECK(l.ax->c.ref_m == l.ax->c.encoder_m);
    CHECK(l.ax->hold_m == l.ax->c.encoder_m);
    CHECK(l.ax->c.pos_err_m == 0.0);
    CHECK(l.ax->faults == 0u);  // no following error although the axis travelled ~1 cm
    CHECK(l.ax->c.encoder_m > 0.009);
    // current: the set-point goes to the current setpoint filters, the speed PI does not run
    l.ax->setpoint_kind = FR_SETPOINT_CURRENT;
    l.ax->setpoint_current_a = -0.5;
    l.ticks(200);
    CHECK(l.ax->c.i_sp_a == -0.5);
    CHECK(l.ax->c.i_cmd_a == Approx(-0.5));
    CHECK(l.ax->c.i_meas_a == Approx(-0.5).margin(0.1));  // the current loop follows, with back-EMF
    CHECK(l.ax->c.speed_pi.integ == -0.5);  // a change back to speed starts from the current in force
    // back to position: it holds where the axis is now
    l.ax->setpoint_kind = FR_SETPOINT_POSITION;
    const double here = l.ax->hold_m;
    l.ticks(4000);
    CHECK(l.ax->hold_m == here);
    CHECK(l.ax->c.encoder_m == Approx(here).margin(5e-4));
    // a test move ignores the kind: RUNNING follows the move's reference
    l.ax->setpoint_kind = FR_SETPOINT_SPEED;
    l.ax->setpoint_speed_m_s = 0.3;
    fr_move_t m{};
    m.kind = FR_MOVE_STEP;
    m.amplitude_m = 0.001;
    m.duration_s = 0.05;
    REQUIRE(fr_axis_start_move(l.ax.get(), &m) == FR_OK);
    l.ticks(500);
    CHECK(l.ax->c.ref_m == Approx(here + 0.001));
    CHECK(l.ax->c.v_cmd_m_s != 0.3);
}

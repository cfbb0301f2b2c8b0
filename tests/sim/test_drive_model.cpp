// The realistic rig's drive side (issue 16): the SVPWM voltage limit from the
// bus, a consistent K_F / K_e (energy balance), current sensing (noise, ADC
// quantisation, latency), encoder latency, ripple that scales with current.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "feedrig/sim/rig.hpp"
#include "rig_text.hpp"

using namespace feedrig::sim;

namespace {

fr_actuation_t volts(const Plant& p, double v, int enable = 1) {
  fr_actuation_t a{};
  a.tick = static_cast<std::uint32_t>(p.tick());
  a.enable = enable;
  a.voltage_cmd_v = v;
  return a;
}

std::string key_of(const std::string& text) { return test::error_key(text); }

// the minimal rig with a 300 V bus (the SVPWM limit's input)
const std::string kRig = [] {
  std::string s = test::kMinimalRig;
  const std::string lag = "lag_s = 1e-4\n";
  return s.replace(s.find(lag), lag.size(), lag + "bus_voltage_v = 300\n");
}();

using test::with;

}  // namespace

TEST_CASE("realistic: energy balance of the motor on a move (thrust work = electrical energy - copper - magnetic)",
          "[drive]") {
  const Rig rig0 = load_rig_by_name("realistic");
  REQUIRE(rig0.motor.power_factor == 1.5);
  CHECK(rig0.motor.thrust_constant_n_per_a == Approx(1.5 * rig0.motor.back_emf_v_s_per_m).epsilon(1e-4));
  // The same rig simulated at 20 x its tick rate (each command held for 20 fine
  // ticks, as the drive would hold it): the energy integrals below are sums over
  // the ticks, and the copper loss is ~35 x the thrust work, so their quadrature
  // must be fine for a 1 % balance of the difference. The physics is the rig's.
  Rig rig = rig0;
  rig.tick_hz = 20.0 * rig0.tick_hz;
  Plant p = rig.make_plant();
  const double kf = rig.motor.thrust_constant_n_per_a, dt = p.tick_s();
  double w_thrust = 0.0, e_el = 0.0, q_cu = 0.0;
  const double e_mag0 = p.magnetic_energy_j();
  // accelerate, brake, coast: one 30 ms period of a 120 V sine, then 20 ms at 0 V
  for (int k = 0; k < 20000; ++k) {
    const int coarse = k / 20;
    const double v = coarse < 600 ? 120.0 * std::sin(2.0 * 3.14159265358979323846 * coarse / 600.0) : 0.0;
    const double i0 = p.current_a(), x0 = p.motor_position_m(), pe0 = p.electrical_power_w(), pc0 = p.copper_loss_w();
    p.step(volts(p, v));
    w_thrust += kf * 0.5 * (i0 + p.current_a()) * (p.motor_position_m() - x0);  // K_F int i dx
    e_el += 0.5 * dt * (pe0 + p.electrical_power_w());
    q_cu += 0.5 * dt * (pc0 + p.copper_loss_w());
  }
  const double e_mag = p.magnetic_energy_j() - e_mag0;
  INFO("thrust work " << w_thrust << " J, electrical " << e_el << " J, copper " << q_cu << " J, magnetic " << e_mag
                      << " J, balance error " << (w_thrust - (e_el - q_cu - e_mag)) / w_thrust);
  REQUIRE(std::abs(w_thrust) > 0.5);
  CHECK(std::abs(w_thrust - (e_el - q_cu - e_mag)) < 0.01 * std::abs(w_thrust));
}

TEST_CASE("SVPWM: the winding voltage is limited to V_bus / sqrt(3) phase peak", "[drive]") {
  Plant p = parse_rig(with(kRig, "bus_voltage_v = 300", "bus_voltage_v = 300\nmodulation = \"svpwm\""), ".", "t")
                .make_plant();
  double umax = 0.0;
  for (int k = 0; k < 200; ++k) {
    p.step(volts(p, 1000.0));
    umax = std::max(umax, p.inverter_voltage_v());
  }
  CHECK(umax <= 300.0 / std::sqrt(3.0));
  CHECK(umax == Approx(300.0 / std::sqrt(3.0)).epsilon(1e-6));
  CHECK(p.sense().bus_voltage_v == 300.0);  // the sensor still reads the DC bus
  Plant q = parse_rig(with(kRig, "bus_voltage_v = 300", "bus_voltage_v = 300\nmodulation = \"spwm\""), ".", "t")
                .make_plant();
  for (int k = 0; k < 200; ++k) q.step(volts(q, -1000.0));
  CHECK(q.inverter_voltage_v() == Approx(-150.0).epsilon(1e-6));
}

TEST_CASE("current sensor: latency, ADC quantisation and noise; encoder latency", "[drive]") {
  const std::string text = kRig + "[current_sensor]\nnoise_sigma_a = 0.02\nresolution_a = 0.01\nlatency_ticks = 2\n"
                                  "[encoder]\nresolution_m = 1e-7\nlatency_ticks = 3\n";
  Plant p = parse_rig(text, ".", "t").make_plant();
  std::vector<double> i_true, x_true;
  double s2 = 0.0;
  int n = 0;
  for (int k = 0; k < 4000; ++k) {
    i_true.push_back(p.current_a());
    x_true.push_back(p.position_m("encoder"));
    const fr_sensors_t s = p.sense();
    if (k >= 3) {
      CHECK(s.encoder_pos_m == std::round(x_true[static_cast<std::size_t>(k - 3)] / 1e-7) * 1e-7);
    }
    const double lsb = s.current_a / 0.01;
    CHECK(std::abs(lsb - std::round(lsb)) < 1e-6);  // on the ADC grid
    if (k >= 2) {
      const double e = s.current_a - i_true[static_cast<std::size_t>(k - 2)];
      CHECK(std::abs(e) < 0.02 * 6.0 + 0.005);
      s2 += e * e;
      ++n;
    }
    p.step(volts(p, k < 2000 ? 30.0 * std::sin(0.01 * k) : 0.0));
  }
  const double rms = std::sqrt(s2 / n);
  CHECK(rms == Approx(std::sqrt(0.02 * 0.02 + 0.01 * 0.01 / 12.0)).epsilon(0.1));
  // reproducible from the seed
  Plant q = parse_rig(text, ".", "t").make_plant();
  Plant r = parse_rig(text, ".", "t").make_plant();
  for (int k = 0; k < 100; ++k) {
    CHECK(q.sense().current_a == r.sense().current_a);
    q.step(volts(q, 10.0));
    r.step(volts(r, 10.0));
  }
}

TEST_CASE("thrust ripple scales with the current", "[drive]") {
  // one tick from the same state with i = 10 A: k_r i is the same as a fixed amplitude of 10 k_r
  const std::string base = with(kRig, "back_emf_v_s_m = 0.2", "back_emf_v_s_m = 0.2\npole_pitch_m = 0.03");
  Plant a = parse_rig(with(base, "pole_pitch_m = 0.03", "pole_pitch_m = 0.03\nripple_per_a_n_a = 0.5"), ".", "t")
                .make_plant();
  Plant b = parse_rig(with(base, "pole_pitch_m = 0.03", "pole_pitch_m = 0.03\nripple_n = 5.0"), ".", "t").make_plant();
  StateVector x = StateVector::Zero(a.n_states());
  x[0] = 0.0071 * std::sqrt(14.9);  // motor at 7.1 mm
  x[2] = 10.0;
  a.set_state(x);
  b.set_state(x);
  a.step(volts(a, 0.0));
  b.step(volts(b, 0.0));
  CHECK(a.motor_velocity_m_s() == b.motor_velocity_m_s());
  CHECK(a.motor_position_m() == b.motor_position_m());
}

TEST_CASE("drive model keys: inconsistent constants and modulation without a bus are refused", "[drive]") {
  CHECK(key_of(with(kRig, "back_emf_v_s_m = 0.2", "back_emf_v_s_m = 0.2\nconstants = \"three_phase_peak\"")) ==
        "motor.back_emf_v_s_m");
  CHECK(key_of(with(kRig, "back_emf_v_s_m = 0.2", "back_emf_v_s_m = 63.2667\nconstants = \"three_phase_peak\"")) ==
        "<no error>");
  CHECK(key_of(with(kRig, "back_emf_v_s_m = 0.2", "back_emf_v_s_m = 0.2\nconstants = \"rms\"")) == "motor.constants");
  CHECK(key_of(with(kRig, "bus_voltage_v = 300", "modulation = \"svpwm\"")) == "power_stage.modulation");
  CHECK(key_of(with(kRig, "bus_voltage_v = 300", "bus_voltage_v = 300\nmodulation = \"foc\"")) ==
        "power_stage.modulation");
  CHECK(key_of(with(kRig, "back_emf_v_s_m = 0.2", "back_emf_v_s_m = 0.2\nripple_per_a_n_a = 1")) ==
        "motor.pole_pitch_m");
  CHECK(key_of(kRig + "[current_sensor]\nlatency_ticks = 16\n") == "current_sensor.latency_ticks");
  CHECK(key_of(kRig + "[current_sensor]\nnoise_sigma_a = -1\n") == "current_sensor.noise_sigma_a");
  CHECK(key_of(kRig + "[current_sensor]\nbogus = 1\n") == "current_sensor.bogus");
  CHECK(key_of(kRig + "[encoder]\nlatency_ticks = -1\n") == "encoder.latency_ticks");
  const Rig r = parse_rig(kRig, ".", "t");  // defaults: the paper's single-equivalent, ideal sensing
  CHECK(r.motor.power_factor == 1.0);
  CHECK(r.power_stage.modulation_factor == 1.0);
  CHECK(r.current_sensor.latency_ticks == 0u);
  CHECK(r.encoder.latency_ticks == 0u);
}

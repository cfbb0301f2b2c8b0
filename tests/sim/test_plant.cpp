// Tests of feedrig::sim::Plant: exact ZOH against fine-step RK4, energy
// conservation, sensors, power stage, friction, and no per-tick allocation.
#include <catch2/catch.hpp>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <vector>

#include "feedrig/sim/plant.hpp"

// ---- allocation counter (global operator new of this test executable) -------
namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace feedrig::sim;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
const char* const kPoints[] = {"motor", "encoder", "mirror", "payload", "guide"};

ModalModel rigid_model(double m) {
  ModalModel mm;
  mm.omega_rad_s = Eigen::VectorXd::Zero(1);
  mm.damping = Eigen::MatrixXd::Zero(1, 1);
  for (const char* p : kPoints) mm.shapes[p] = Eigen::VectorXd::Constant(1, 1.0 / std::sqrt(m));
  mm.total_mass_kg = m;
  mm.modal_mass_kg = Eigen::VectorXd::Constant(1, m);
  return mm;
}

// Rigid mode + two flexible modes (hand made, mass-normalised), optional
// modal damping with a small off-diagonal coupling.
ModalModel three_mode_model(double m, double f1_hz, double f2_hz, double zeta) {
  ModalModel mm;
  const double w1 = 2 * M_PI * f1_hz, w2 = 2 * M_PI * f2_hz;
  mm.omega_rad_s = Eigen::Vector3d(0.0, w1, w2);
  mm.damping = Eigen::MatrixXd::Zero(3, 3);
  mm.damping(1, 1) = 2 * zeta * w1;
  mm.damping(2, 2) = 2 * zeta * w2;
  mm.damping(1, 2) = mm.damping(2, 1) = 0.1 * zeta * w1;
  const double r = 1.0 / std::sqrt(m);
  mm.shapes["motor"] = Eigen::Vector3d(r, 0.10, 0.05);
  mm.shapes["encoder"] = Eigen::Vector3d(r, 0.08, -0.03);
  mm.shapes["mirror"] = Eigen::Vector3d(r, -0.12, 0.07);
  mm.shapes["payload"] = Eigen::Vector3d(r, -0.15, 0.09);
  mm.shapes["guide"] = Eigen::Vector3d(r, 0.02, 0.01);
  mm.total_mass_kg = m;
  mm.modal_mass_kg = Eigen::Vector3d(m, 100.0, 400.0);
  return mm;
}

PlantConfig paper_config(ModalModel mm) {
  PlantConfig c;  // defaults are the paper's Table 2, 20 kHz, ideal everything
  c.mechanics = std::move(mm);
  return c;
}

fr_actuation_t act(const Plant& p, double u, int enable = 1) {
  fr_actuation_t a{};
  a.tick = static_cast<std::uint32_t>(p.tick());
  a.enable = static_cast<std::uint8_t>(enable);
  a.voltage_cmd_v = u;
  return a;
}

// Piecewise-constant test voltage: steps and reversals, within +-60 V.
double test_voltage(long k) {
  const long phase = (k / 700) % 4;
  const double base = phase == 0 ? 40.0 : phase == 1 ? -25.0 : phase == 2 ? 60.0 : -50.0;
  return base + 5.0 * std::sin(0.013 * static_cast<double>(k));
}

// Independent reference: the continuous equations written out directly and
// integrated by classical RK4 with dt/200 under the same held voltage.
struct Reference {
  ModalModel mm;
  MotorConfig mo;
  double lag;
  int n;
  std::vector<double> q, qd;
  double i = 0, u = 0;

  Reference(const ModalModel& m, const MotorConfig& motor, double t_pwm)
      : mm(m), mo(motor), lag(t_pwm), n(static_cast<int>(m.omega_rad_s.size())), q(n, 0.0),
        qd(n, 0.0) {}

  void deriv(const std::vector<double>& y, double ucmd, std::vector<double>& dy) const {
    const auto& pm = mm.shapes.at("motor");
    const double ic = y[2 * n], uc = y[2 * n + 1];
    double v = 0;
    for (int j = 0; j < n; ++j) v += pm[j] * y[n + j];
    for (int j = 0; j < n; ++j) {
      dy[j] = y[n + j];
      double acc = -mm.omega_rad_s[j] * mm.omega_rad_s[j] * y[j] + pm[j] * mo.thrust_constant_n_per_a * ic;
      for (int l = 0; l < n; ++l) acc -= mm.damping(j, l) * y[n + l];
      dy[n + j] = acc;
    }
    dy[2 * n] = (uc - mo.resistance_ohm * ic - mo.back_emf_v_s_per_m * v) / mo.inductance_h;
    dy[2 * n + 1] = (ucmd - uc) / lag;
  }

  void advance(double ucmd, double dt, int substeps) {
    const int m = 2 * n + 2;
    std::vector<double> y(m), k1(m), k2(m), k3(m), k4(m), t(m);
    for (int j = 0; j < n; ++j) y[j] = q[j], y[n + j] = qd[j];
    y[2 * n] = i;
    y[2 * n + 1] = u;
    const double h = dt / substeps;
    for (int s = 0; s < substeps; ++s) {
      deriv(y, ucmd, k1);
      for (int j = 0; j < m; ++j) t[j] = y[j] + 0.5 * h * k1[j];
      deriv(t, ucmd, k2);
      for (int j = 0; j < m; ++j) t[j] = y[j] + 0.5 * h * k2[j];
      deriv(t, ucmd, k3);
      for (int j = 0; j < m; ++j) t[j] = y[j] + h * k3[j];
      deriv(t, ucmd, k4);
      for (int j = 0; j < m; ++j) y[j] += h / 6.0 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    }
    for (int j = 0; j < n; ++j) q[j] = y[j], qd[j] = y[n + j];
    i = y[2 * n];
    u = y[2 * n + 1];
  }
  double pos(const std::string& p) const {
    double x = 0;
    for (int j = 0; j < n; ++j) x += mm.shapes.at(p)[j] * q[j];
    return x;
  }
};

void compare_with_rk4(const PlantConfig& cfg, long ticks, double rel_tol) {
  Plant plant(cfg);
  Reference ref(cfg.mechanics, cfg.motor, cfg.power_stage.lag_s);
  double max_x = 0, max_i = 0, err_x = 0, err_i = 0, err_enc = 0;
  for (long k = 0; k < ticks; ++k) {
    const double u = test_voltage(k);
    plant.step(act(plant, u));
    ref.advance(u, cfg.tick_s, 200);
    max_x = std::max(max_x, std::abs(ref.pos("motor")));
    max_i = std::max(max_i, std::abs(ref.i));
    err_x = std::max(err_x, std::abs(plant.motor_position_m() - ref.pos("motor")));
    err_enc = std::max(err_enc, std::abs(plant.sense().encoder_pos_m - ref.pos("encoder")));
    err_i = std::max(err_i, std::abs(plant.current_a() - ref.i));
  }
  INFO("max|x| " << max_x << " err_x " << err_x << " max|i| " << max_i << " err_i " << err_i);
  REQUIRE(max_x > 1e-3);  // the test actually moved the axis
  REQUIRE(max_i > 1.0);
  CHECK(err_x <= rel_tol * max_x);
  CHECK(err_enc <= rel_tol * max_x);
  CHECK(err_i <= rel_tol * max_i);
}

}  // namespace

TEST_CASE("ZOH plant of paper-rigid matches fine-step RK4", "[plant]") {
  compare_with_rk4(paper_config(rigid_model(14.9)), 4000, 1e-9);
}

TEST_CASE("ZOH plant with flexible modes matches fine-step RK4", "[plant]") {
  compare_with_rk4(paper_config(three_mode_model(14.9, 180.0, 750.0, 0.02)), 3000, 1e-9);
}

TEST_CASE("default PlantConfig is the paper's Table 2 at 20 kHz, ideal", "[plant]") {
  const PlantConfig c;
  CHECK(c.tick_s == 1.0 / 20000.0);
  CHECK(c.motor.resistance_ohm == 7.5);
  CHECK(c.motor.inductance_h == 0.0385);
  CHECK(c.motor.thrust_constant_n_per_a == 94.9);
  CHECK(c.motor.back_emf_v_s_per_m == 0.2);
  CHECK(c.power_stage.lag_s == 1e-4);
  CHECK(c.power_stage.bus_voltage_v == kInf);
  CHECK(c.power_stage.dead_time_s == 0.0);
}

TEST_CASE("free undamped mechanics conserve energy over 1e6 ticks", "[plant]") {
  PlantConfig c = paper_config(three_mode_model(14.9, 180.0, 9000.0, 0.0));  // 9 kHz near Nyquist
  Plant p(c);
  StateVector x = StateVector::Zero(p.n_states());
  x << 1e-3, 2e-5, -1e-6, 0.05, -0.01, 0.02, 0.0, 0.0;
  p.set_state(x);
  const double e0 = p.mechanical_energy_j();
  REQUIRE(e0 > 0);
  double worst = 0;
  for (long k = 0; k < 1000000; ++k) {
    p.step(act(p, 0.0, 0));
    if (k % 1000 == 999) worst = std::max(worst, std::abs(p.mechanical_energy_j() - e0) / e0);
  }
  worst = std::max(worst, std::abs(p.mechanical_energy_j() - e0) / e0);
  INFO("worst relative energy drift " << worst);
  CHECK(worst < 1e-9);
  CHECK(p.tick() == 1000000u);
}

TEST_CASE("modes above the tick Nyquist frequency stay stable", "[plant]") {
  Plant p(paper_config(three_mode_model(14.9, 500.0, 60000.0, 0.01)));
  for (long k = 0; k < 20000; ++k) p.step(act(p, test_voltage(k)));
  CHECK(p.state().allFinite());
  CHECK(std::abs(p.motor_position_m()) < 10.0);
  // discrete spectral radius <= 1
  Eigen::MatrixXd ad = p.ad_enabled();
  CHECK(ad.eigenvalues().cwiseAbs().maxCoeff() <= 1.0 + 1e-12);
}

TEST_CASE("lockstep: sense samples tick k, step advances to k+1", "[plant]") {
  Plant p(paper_config(rigid_model(14.9)));
  for (int k = 0; k < 5; ++k) {
    const fr_sensors_t s = p.sense();
    CHECK(s.tick == static_cast<std::uint32_t>(k));
    CHECK(s.valid == 1);
    CHECK(s.bus_voltage_v == kInf);
    p.step(act(p, 10.0));
  }
  CHECK(p.tick_mismatches() == 0);
  fr_actuation_t a = act(p, 0.0);
  a.tick += 3;
  p.step(a);
  CHECK(p.tick_mismatches() == 1);
  p.reset(1);
  CHECK(p.tick() == 0);
  CHECK(p.motor_position_m() == 0.0);
  CHECK(p.current_a() == 0.0);
}

TEST_CASE("encoder quantisation", "[plant]") {
  PlantConfig c = paper_config(three_mode_model(14.9, 200.0, 800.0, 0.02));
  c.encoder.resolution_m = 1e-7;
  Plant p(c);
  PlantConfig ci = c;
  ci.encoder.resolution_m = 0.0;
  Plant ideal(ci);
  int distinct = 0;
  double last = 0;
  for (long k = 0; k < 3000; ++k) {
    const double xe = p.position_m("encoder");
    const double enc = p.sense().encoder_pos_m;
    CHECK(enc == std::round(xe / 1e-7) * 1e-7);
    CHECK(std::abs(enc - xe) <= 0.5e-7 * (1 + 1e-9));
    CHECK(ideal.sense().encoder_pos_m == ideal.position_m("encoder"));
    if (enc != last) ++distinct;
    last = enc;
    p.step(act(p, test_voltage(k)));
    ideal.step(act(ideal, test_voltage(k)));
  }
  CHECK(distinct > 100);
}

TEST_CASE("interferometer: rate divider, resolution, noise, determinism", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  c.interferometer.resolution_m = 1e-9;
  c.interferometer.noise_sigma_m = 5e-9;
  c.interferometer.divider = 2;
  c.interferometer.seed = 42;

  SECTION("held between updates, quantised, noise of the right size") {
    Plant p(c);
    double prev = p.sense().aux_pos_m;
    int changes_odd = 0, changes_even = 0;
    double sum = 0, sum2 = 0;
    int nsamp = 0;
    for (long k = 1; k <= 40000; ++k) {
      p.step(act(p, 0.0, 0));  // at rest at x = 0
      const double a = p.sense().aux_pos_m;
      CHECK(std::abs(a / 1e-9 - std::round(a / 1e-9)) < 1e-6);
      if (a != prev) (k % 2 ? changes_odd : changes_even)++;
      if (k % 2 == 0) {
        sum += a;
        sum2 += a * a;
        ++nsamp;
      }
      prev = a;
    }
    CHECK(changes_odd == 0);
    CHECK(changes_even > 15000);
    const double mean = sum / nsamp;
    const double sd = std::sqrt(sum2 / nsamp - mean * mean);
    CHECK(std::abs(mean) < 0.2e-9);
    CHECK(sd == Approx(std::sqrt(25e-18 + 1e-18 / 12)).epsilon(0.03));
  }
  SECTION("same seed bit-identical, different seed different, reset reseeds") {
    Plant a(c), b(c);
    PlantConfig c2 = c;
    c2.interferometer.seed = 43;
    Plant d(c2);
    std::vector<double> sa, sb, sd;
    for (long k = 0; k < 2000; ++k) {
      sa.push_back(a.sense().aux_pos_m);
      sb.push_back(b.sense().aux_pos_m);
      sd.push_back(d.sense().aux_pos_m);
      a.step(act(a, test_voltage(k)));
      b.step(act(b, test_voltage(k)));
      d.step(act(d, test_voltage(k)));
    }
    CHECK(sa == sb);
    CHECK(sa != sd);
    a.reset(42);
    std::vector<double> sr;
    for (long k = 0; k < 2000; ++k) {
      sr.push_back(a.sense().aux_pos_m);
      a.step(act(a, test_voltage(k)));
    }
    CHECK(sr == sa);
  }
  SECTION("ideal interferometer reads the mirror point exactly at every tick") {
    PlantConfig ci = paper_config(three_mode_model(14.9, 200.0, 800.0, 0.02));
    Plant p(ci);
    for (long k = 0; k < 500; ++k) {
      CHECK(p.sense().aux_pos_m == p.position_m("mirror"));
      p.step(act(p, test_voltage(k)));
    }
  }
}

TEST_CASE("NoiseSource is a fixed, portable sequence", "[plant]") {
  NoiseSource n(0);
  // xoshiro256** seeded by splitmix64(0): golden values of this implementation.
  const std::uint64_t a = n.next_u64(), b = n.next_u64();
  NoiseSource m(0);
  CHECK(m.next_u64() == a);
  CHECK(m.next_u64() == b);
  CHECK(a == 0x99EC5F36CB75F2B4ULL);
  CHECK(b == 0xBF6E1F784956452AULL);
  NoiseSource g(7);
  double s = 0, s2 = 0;
  for (int k = 0; k < 200000; ++k) {
    const double z = g.normal();
    s += z;
    s2 += z * z;
  }
  CHECK(std::abs(s / 200000) < 0.01);
  CHECK(s2 / 200000 == Approx(1.0).epsilon(0.01));
}

TEST_CASE("bus voltage clamps the command", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  c.power_stage.bus_voltage_v = 100.0;
  Plant clamped(c);
  Plant ideal(paper_config(rigid_model(14.9)));
  CHECK(clamped.sense().bus_voltage_v == 100.0);
  for (long k = 0; k < 3000; ++k) {
    const double sign = (k / 1000) % 2 ? -1.0 : 1.0;
    clamped.step(act(clamped, sign * 1000.0));
    ideal.step(act(ideal, sign * 100.0));
    REQUIRE(clamped.state() == ideal.state());
  }
  CHECK(std::abs(clamped.inverter_voltage_v()) <= 100.0);
  CHECK(clamped.inverter_voltage_v() == Approx(100.0).epsilon(1e-6));
}

TEST_CASE("dead time opposes the current", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  c.power_stage.bus_voltage_v = 300.0;
  PlantConfig cd = c;
  cd.power_stage.dead_time_s = 2e-6;
  cd.power_stage.switching_hz = 10000.0;  // 6 V average error
  Plant with(cd), without(c);
  for (int k = 0; k < 400; ++k) {
    with.step(act(with, 50.0));
    without.step(act(without, 50.0));
  }
  CHECK(with.current_a() < without.current_a());
  CHECK(with.current_a() > 0.0);
  // with the current beyond the band, the inverter sees 50 - 6 V
  Plant ref(c);
  ref.set_state(with.state());
  with.step(act(with, 50.0));
  ref.step(act(ref, 44.0));
  CHECK(with.state().isApprox(ref.state(), 1e-12));
}

TEST_CASE("enable = 0 opens the winding", "[plant]") {
  Plant p(paper_config(rigid_model(14.9)));
  for (int k = 0; k < 2000; ++k) p.step(act(p, 60.0));
  REQUIRE(p.current_a() > 1.0);
  const double v0 = p.motor_velocity_m_s();
  REQUIRE(v0 > 0.01);
  p.step(act(p, 60.0, 0));
  CHECK(p.current_a() == 0.0);
  CHECK(p.inverter_voltage_v() == 0.0);
  CHECK(p.sense().current_a == 0.0);
  const double v1 = p.motor_velocity_m_s();
  for (int k = 0; k < 1000; ++k) {
    p.step(act(p, 60.0, 0));
    CHECK(p.current_a() == 0.0);
  }
  // no friction, no current: the slide coasts at constant speed
  CHECK(p.motor_velocity_m_s() == Approx(v1).epsilon(1e-12));
  // re-enabled: the inverter starts from 0 V
  p.step(act(p, 60.0, 1));
  CHECK(p.inverter_voltage_v() > 0.0);
  CHECK(p.inverter_voltage_v() < 60.0);
}

TEST_CASE("Coulomb friction stops a coasting mass without chattering", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  c.friction.coulomb_n = 20.0;
  Plant p(c);
  StateVector x = StateVector::Zero(p.n_states());
  x[1] = 0.1 * std::sqrt(14.9);  // v = 0.1 m/s
  p.set_state(x);
  const long expected_stop = static_cast<long>(std::ceil(14.9 * 0.1 / 20.0 / c.tick_s));
  long stop = -1;
  double prev_v = p.motor_velocity_m_s();
  for (long k = 0; k < 5000; ++k) {
    p.step(act(p, 0.0, 0));
    const double v = p.motor_velocity_m_s();
    CHECK(v <= prev_v + 1e-15);
    CHECK(v >= -1e-15);
    if (stop < 0 && std::abs(v) < 1e-15) stop = k + 1;
    prev_v = v;
  }
  CHECK(std::abs(stop - expected_stop) <= 1);
  const double x_stop = p.motor_position_m();
  CHECK(x_stop == Approx(0.5 * 0.1 * 0.1 * 14.9 / 20.0).epsilon(1e-3));
  for (long k = 0; k < 20000; ++k) {
    p.step(act(p, 0.0, 0));
    REQUIRE(std::abs(p.motor_velocity_m_s()) < 1e-15);
  }
  CHECK(std::abs(p.motor_position_m() - x_stop) < 1e-15);

  SECTION("sticks under a force below F_c, slides above") {
    p.set_external_force_n(15.0);
    for (int k = 0; k < 1000; ++k) p.step(act(p, 0.0, 0));
    CHECK(std::abs(p.motor_velocity_m_s()) < 1e-15);
    CHECK(p.last_coulomb_force_n() == Approx(-15.0));
    p.set_external_force_n(30.0);
    for (int k = 0; k < 1000; ++k) p.step(act(p, 0.0, 0));
    CHECK(p.motor_velocity_m_s() == Approx(10.0 / 14.9 * 1000 * c.tick_s).epsilon(1e-9));
  }
}

TEST_CASE("viscous friction decays the velocity exponentially", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  c.friction.viscous_n_s_per_m = 50.0;
  Plant p(c);
  StateVector x = StateVector::Zero(p.n_states());
  x[1] = 0.1 * std::sqrt(14.9);
  p.set_state(x);
  for (int k = 0; k < 2000; ++k) p.step(act(p, 0.0, 0));
  CHECK(p.motor_velocity_m_s() == Approx(0.1 * std::exp(-50.0 / 14.9 * 0.1)).epsilon(1e-12));
}

TEST_CASE("thrust ripple follows the motor position", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  c.motor.ripple_amplitude_n = 3.0;
  c.motor.pole_pitch_m = 0.03;
  c.motor.ripple_phase_rad = M_PI / 2;  // full force at x = 0
  Plant p(c);
  p.step(act(p, 0.0, 0));
  CHECK(p.motor_velocity_m_s() == Approx(3.0 / 14.9 * c.tick_s).epsilon(1e-12));
}

TEST_CASE("external force acts at the payload point", "[plant]") {
  Plant p(paper_config(rigid_model(14.9)));
  p.set_external_force_n(-149.0);
  for (int k = 0; k < 100; ++k) p.step(act(p, 0.0, 0));
  CHECK(p.velocity_m_s("payload") == Approx(-10.0 * 100 * p.tick_s()).epsilon(1e-12));
}

TEST_CASE("invalid configurations are rejected", "[plant]") {
  PlantConfig c = paper_config(rigid_model(14.9));
  SECTION("missing point") {
    c.mechanics.shapes.erase("guide");
    CHECK_THROWS_AS(Plant(c), std::invalid_argument);
  }
  SECTION("too many modes") {
    c.mechanics.omega_rad_s = Eigen::VectorXd::Zero(kMaxModes + 1);
    CHECK_THROWS_AS(Plant(c), std::invalid_argument);
  }
  SECTION("negative resistance") {
    c.motor.resistance_ohm = -1;
    CHECK_THROWS_AS(Plant(c), std::invalid_argument);
  }
  SECTION("dead time on an ideal bus") {
    c.power_stage.dead_time_s = 1e-6;
    CHECK_THROWS_AS(Plant(c), std::invalid_argument);
  }
}

TEST_CASE("no heap allocation per tick", "[plant]") {
  PlantConfig c = paper_config(three_mode_model(14.9, 200.0, 800.0, 0.02));
  c.power_stage.bus_voltage_v = 300.0;
  c.power_stage.dead_time_s = 1e-6;
  c.motor.ripple_amplitude_n = 3.0;
  c.motor.pole_pitch_m = 0.03;
  c.friction.coulomb_n = 20.0;
  c.friction.viscous_n_s_per_m = 10.0;
  c.encoder.resolution_m = 1e-7;
  c.interferometer.resolution_m = 1e-9;
  c.interferometer.noise_sigma_m = 5e-9;
  c.interferometer.divider = 2;
  Plant p(c);
  PlantConfig cl = c;
  cl.friction.model = FrictionModel::kLuGre;
  cl.friction.static_n = 25.0;
  cl.friction.stiffness_n_per_m = 1e7;
  cl.friction.damping_n_s_per_m = 3800.0;
  Plant pl(cl);
  // mechanics at the table's position (a stroke schedule of four positions)
  PlantConfig cs = cl;
  for (int k = 0; k < 4; ++k) {
    cs.stroke.x_m.push_back(-0.02 + 0.02 * k);
    cs.stroke.models.push_back(three_mode_model(14.9, 200.0 + 5.0 * k, 800.0 - 7.0 * k, 0.02));
  }
  Plant ps(cs);
  double sink = 0;
  const long before = g_allocations.load();
  for (long k = 0; k < 20000; ++k) {
    const fr_sensors_t s = p.sense();
    sink += s.encoder_pos_m + s.aux_pos_m;
    p.set_external_force_n(k % 3000 < 1500 ? 0.0 : 50.0);
    p.step(act(p, test_voltage(k), (k / 5000) % 2 ? 0 : 1));
  }
  // the LuGre guide (its Newton solve and bristle state) allocates nothing either
  for (long k = 0; k < 20000; ++k) {
    sink += pl.sense().encoder_pos_m;
    pl.set_external_force_n(k % 3000 < 1500 ? 0.0 : 50.0);
    pl.step(act(pl, test_voltage(k), (k / 5000) % 2 ? 0 : 1));
  }
  sink += pl.friction_state_m();
  int segs_seen = 0, last_seg = -1;
  for (long k = 0; k < 20000; ++k) {
    sink += ps.sense().encoder_pos_m + ps.position_m("mirror");
    ps.set_external_force_n(k < 10000 ? 60.0 : -60.0);
    ps.step(act(ps, 0.0, 0));
    if (ps.stroke_segment() != last_seg) ++segs_seen, last_seg = ps.stroke_segment();
  }
  const long after = g_allocations.load();
  CHECK(segs_seen >= 2);  // the table crossed grid positions
  CHECK(after == before);
  CHECK(std::isfinite(sink));
  // the counter works
  auto* probe = new std::vector<double>(3);
  CHECK(g_allocations.load() > after);
  delete probe;
}

TEST_CASE("step applies exactly the published discrete matrices", "[plant]") {
  Plant p(paper_config(three_mode_model(14.9, 200.0, 800.0, 0.02)));
  StateVector x = StateVector::Zero(p.n_states());
  x << 1e-3, 2e-5, -1e-6, 0.05, -0.01, 0.02, 1.5, 30.0;
  for (int enable = 1; enable >= 0; --enable) {
    p.set_state(x);
    p.set_external_force_n(12.0);
    p.step(act(p, 40.0, enable));
    InputVector u(enable ? 40.0 : 0.0, 12.0, 0.0, 0.0);
    StateVector x0 = x;
    if (!enable) x0.tail(2).setZero();
    const StateVector expect = enable ? StateVector(p.ad_enabled() * x0 + p.bd_enabled() * u)
                                      : StateVector(p.ad_open() * x0 + p.bd_open() * u);
    for (int r = 0; r < p.n_states(); ++r) {
      CHECK(p.state()[r] == Approx(expect[r]).epsilon(1e-13).margin(1e-300));
    }
  }
}

TEST_CASE("every mode count 1..kMaxModes steps by its discrete matrices and reads its sensors",
          "[plant]") {
  // each mode count has its own unrolled kernel: check them all
  for (int n = 1; n <= kMaxModes; ++n) {
    ModalModel mm;
    mm.omega_rad_s = Eigen::VectorXd::Zero(n);
    mm.damping = Eigen::MatrixXd::Zero(n, n);
    mm.total_mass_kg = 14.9;
    mm.modal_mass_kg = Eigen::VectorXd::Constant(n, 1.0);
    for (const char* pt : kPoints) {
      Eigen::VectorXd s(n);
      for (int j = 0; j < n; ++j) s[j] = (j == 0 ? 1.0 / std::sqrt(14.9) : 0.01 * (j % 3 + 1)) * (pt[0] == 'm' ? 1.0 : 0.9);
      mm.shapes[pt] = s;
    }
    for (int j = 1; j < n; ++j) {
      mm.omega_rad_s[j] = 2 * M_PI * 90.0 * j;
      mm.damping(j, j) = 2 * 0.02 * mm.omega_rad_s[j];
    }
    Plant p(paper_config(mm));
    REQUIRE(p.n_states() == 2 * n + 2);
    StateVector x(p.n_states());
    for (int r = 0; r < p.n_states(); ++r) x[r] = 1e-3 * std::sin(1.0 + r);
    p.set_state(x);
    p.set_external_force_n(-3.0);
    p.step(act(p, 25.0, 1));
    const InputVector u(25.0, -3.0, 0.0, 0.0);
    const StateVector expect = p.ad_enabled() * x + p.bd_enabled() * u;
    for (int r = 0; r < p.n_states(); ++r) {
      INFO("modes " << n << ", state " << r);
      CHECK(p.state()[r] == Approx(expect[r]).epsilon(1e-13).margin(1e-300));
    }
    const fr_sensors_t s = p.sense();
    INFO("modes " << n);
    CHECK(s.encoder_pos_m == Approx(mm.shapes["encoder"].dot(expect.head(n))).epsilon(1e-13));
    CHECK(s.aux_pos_m == Approx(mm.shapes["mirror"].dot(expect.head(n))).epsilon(1e-13));
    CHECK(s.current_a == Approx(expect[2 * n]).epsilon(1e-13));
  }
}

TEST_CASE("the voltage-only kernels return bit for bit what the full kernels return with no force input",
          "[plant]") {
  // Plant::step uses the voltage-only kernel when the rig has no ripple or
  // friction and no external force is set; it must change no bit of a trace.
  std::uint64_t s = 12345;
  auto next = [&s]() {  // a spread of magnitudes and signs, exact zeros and -0 among them
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    const int pick = static_cast<int>((s >> 33) % 8);
    const double mag = std::ldexp(static_cast<double>(s >> 11) * 0x1.0p-53, static_cast<int>((s >> 20) % 40) - 20);
    if (pick == 0) return 0.0;
    if (pick == 1) return -0.0;
    return (s >> 62) & 1 ? -mag : mag;
  };
  for (int n = 1; n <= kMaxModes; ++n) {
    INFO("modes " << n);
    const detail::StepKernel one = detail::kernel_for(n, true);
    const detail::StepKernel all = detail::kernel_for(n, false);
    REQUIRE(one != nullptr);
    REQUIRE(all != nullptr);
    REQUIRE(one != all);
    const int nx = 2 * n + 2;
    detail::PackedSystem pk;  // zero padded, 64-byte aligned
    for (int c = 0; c < nx + kNumInputs; ++c) {
      for (int r = 0; r < nx; ++r) pk.m[static_cast<std::size_t>(c * detail::round4(nx) + r)] = next();
    }
    for (int trial = 0; trial < 50; ++trial) {
      alignas(32) double x[kMaxStates + 2];
      for (int r = 0; r < nx; ++r) x[r] = next();
      const double u[kNumInputs] = {next(), trial % 2 ? 0.0 : -0.0, 0.0, trial % 3 ? -0.0 : 0.0};
      alignas(32) double a[kMaxStates + 2], b[kMaxStates + 2];
      a[nx] = b[nx] = 7.0;  // past the state: must stay untouched
      one(pk.m.data(), x, u, a);
      all(pk.m.data(), x, u, b);
      for (int r = 0; r < nx; ++r) {
        INFO("state " << r);
        REQUIRE(std::memcmp(&a[r], &b[r], sizeof a[r]) == 0);
      }
      REQUIRE(a[nx] == 7.0);
      REQUIRE(b[nx] == 7.0);
      // and in place (out == x), as Plant::step calls it
      alignas(32) double y[kMaxStates + 2];
      std::memcpy(y, x, sizeof x);
      one(pk.m.data(), y, u, y);
      REQUIRE(std::memcmp(y, a, sizeof(double) * static_cast<std::size_t>(nx)) == 0);
    }
  }
  REQUIRE(detail::kernel_for(0, true) == nullptr);
  REQUIRE(detail::kernel_for(kMaxModes + 1, false) == nullptr);
}

// Payload rotary inertia and centre-of-gravity height, the thrust line offset
// and the bodies' structural (Rayleigh) damping (issue 16), each against a
// hand calculation.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <toml++/toml.h>

#include "feedrig/sim/mechanics.hpp"
#include "feedrig/sim/modal_analysis.hpp"
#include "feedrig/sim/rig.hpp"

using namespace feedrig::sim;

namespace {

// The pitch mode: the mode below 300 Hz with the largest rotation of the
// workbench at its centre, theta = (motor - encoder) / (z_e - z_motor) there
// (encoder and mover both at x = 0.20: X = u - z theta).
int pitch_mode(const ModalModel& m) {
  int best = -1;
  double tmax = 0.0;
  for (int i = 1; i < m.omega_rad_s.size(); ++i) {
    if (m.omega_rad_s[i] > 2.0 * fe::kPi * 300.0) break;
    const double t = std::abs(m.shapes.at("motor")[i] - m.shapes.at("encoder")[i]);
    if (t > tmax) {
      tmax = t;
      best = i;
    }
  }
  return best;
}

double hz(const ModalModel& m, int i) { return m.omega_rad_s[i] / (2.0 * fe::kPi); }

}  // namespace

TEST_CASE("payload inertia lowers the pitch mode as the hand calculation predicts", "[mechanics]") {
  FlexibleMechanicsConfig c;
  c.participation_tol = 0.0;
  c.modes = 8;
  const ModalModel m0 = build_flexible_modal_model(c);
  const int p0 = pitch_mode(m0);
  REQUIRE(p0 > 0);
  const double f0 = hz(m0, p0);
  CHECK(f0 == Approx(124.47).margin(0.05));
  // Hand calculation: the table pitches on the two normal joints (k_n at
  // +-d = 0.12 m from the centre, where mover and payload sit): k_theta =
  // 2 k_n d^2; the table's own pitch inertia J0 = k_theta / w0^2 (the plate, m
  // L^2 / 12 = 0.1296 kg m^2). A payload at the centre adds J_p + m z^2 about
  // the neutral axis, less (m z)^2 / M_total because the table is free along X.
  const double k_theta = 2.0 * c.bench_k_normal_n_m * 0.12 * 0.12;
  const double j0 = k_theta / std::pow(2.0 * fe::kPi * f0, 2);
  CHECK(j0 == Approx(9.72 * 0.4 * 0.4 / 12.0).epsilon(0.02));
  struct Case { double m, j, z; };
  for (const Case k : {Case{20.0, 0.5, 0.0}, Case{20.0, 0.05, 0.0}, Case{10.0, 0.02, 0.06}, Case{20.0, 0.0, 0.0}}) {
    c.payload_mass_kg = k.m;
    c.payload_inertia_kg_m2 = k.j;
    c.payload_z_m = k.z;
    const ModalModel m = build_flexible_modal_model(c);
    const int p = pitch_mode(m);
    for (int i = 1; i < m.omega_rad_s.size(); ++i)
      UNSCOPED_INFO("mode " << i << " " << hz(m, i) << " Hz enc " << m.shapes.at("encoder")[i] << " mirror "
                            << m.shapes.at("mirror")[i] << " motor " << m.shapes.at("motor")[i]);
    REQUIRE(p > 0);
    const double m_total = c.moving_mass_kg();
    const double j_add = k.j + k.m * k.z * k.z - std::pow(k.m * k.z, 2) / m_total;
    const double predicted = f0 * std::sqrt(j0 / (j0 + j_add));
    INFO("payload " << k.m << " kg, J " << k.j << " kg m^2, z " << k.z << " m: pitch " << hz(m, p)
                    << " Hz, hand calculation " << predicted << " Hz");
    CHECK(hz(m, p) == Approx(predicted).epsilon(0.05));
    if (k.j == 0.0 && k.z == 0.0) CHECK(hz(m, p) == Approx(f0).epsilon(1e-4));  // a point mass: no change
  }
  // The audit's 20 kg block of 0.21 kg m^2: predicted 76.6 Hz, where the undamped
  // pitch mixes with the slider-X modes (76-78 Hz undamped) -- which in the damped
  // system are real poles (C_x holds the sliders). So look at the damped modes:
  // the 124.4 Hz pitch pair is gone and a pair sits at the prediction.
  c.payload_mass_kg = 20.0;
  c.payload_inertia_kg_m2 = 0.21;
  c.payload_z_m = 0.0;
  const double predicted = f0 * std::sqrt(j0 / (j0 + 0.21));
  bool near_prediction = false, near_old = false;
  for (const ComplexMode& cm : complex_modes(build_flexible_modal_model(c))) {
    if (cm.kind != PoleKind::kOscillatory) continue;
    UNSCOPED_INFO("damped mode " << cm.natural_hz << " Hz zeta " << cm.damping_ratio);
    near_prediction |= std::abs(cm.natural_hz / predicted - 1.0) < 0.05;
    near_old |= std::abs(cm.natural_hz / f0 - 1.0) < 0.05;
  }
  INFO("predicted " << predicted << " Hz");
  CHECK(near_prediction);
  CHECK_FALSE(near_old);
}

TEST_CASE("a thrust line below the neutral axis drives the pitch", "[mechanics]") {
  FlexibleMechanicsConfig c;
  c.participation_tol = 0.0;
  c.modes = 8;
  const ModalModel m0 = build_flexible_modal_model(c);
  const int p = pitch_mode(m0);
  REQUIRE(p > 0);
  // on the neutral axis at the table's centre the thrust barely drives the pitch
  // (the mode's small X part, from the parallel joints at the lower surface)
  CHECK(std::abs(m0.shapes.at("motor")[p]) < 0.03 * std::abs(m0.shapes.at("mirror")[p]));
  c.mover_thrust_z_m = -0.04;
  const ModalModel m1 = build_flexible_modal_model(c);
  REQUIRE(pitch_mode(m1) == p);
  CHECK(m1.omega_rad_s[p] == Approx(m0.omega_rad_s[p]).epsilon(1e-12));  // the point moves, not the mass
  // X of the thrust point = u - z theta at the mover node, the encoder's u - z_e theta at the same node:
  // the offset adds (encoder - motor0) z / z_e, 1.3 x the encoder's pitch part
  const double u = m0.shapes.at("motor")[p], e = m1.shapes.at("encoder")[p];
  CHECK(m1.shapes.at("motor")[p] == Approx(u + (e - u) * (-0.04) / c.encoder_z_m).epsilon(1e-9));
  CHECK(std::abs(m1.shapes.at("motor")[p]) > 10.0 * std::abs(u));
}

TEST_CASE("Rayleigh structural damping gives zeta = pi f beta to the body's bending", "[mechanics]") {
  FlexibleMechanicsConfig c;
  const double beta = 2.0 * 0.02 / (2.0 * fe::kPi * 820.66);  // zeta 0.02 at 820 Hz
  const auto zeta_near = [](const ModalModel& m, double f_hz) {
    double best = 1e9, z = 0.0;
    for (const ComplexMode& cm : complex_modes(m))
      if (cm.kind == PoleKind::kOscillatory && std::abs(cm.natural_hz - f_hz) < best) {
        best = std::abs(cm.natural_hz - f_hz);
        z = cm.damping_ratio;
      }
    return z;
  };
  const double z0 = zeta_near(build_flexible_modal_model(c), 820.66);
  CHECK(z0 < 0.001);  // the joints alone barely damp the bending
  c.workbench_rayleigh_beta_s = beta;
  const ModalModel m = build_flexible_modal_model(c);
  const double z1 = zeta_near(m, 820.66);
  INFO("zeta at 820 Hz: " << z0 << " -> " << z1);
  // the workbench bending stores most of its strain energy in the plate: zeta ~ pi f beta (+ the joints' part)
  CHECK(z1 - z0 == Approx(fe::kPi * 820.66 * beta).epsilon(0.10));
  // the rigid body is not damped by it (no mass-proportional term)
  CHECK(std::abs(m.damping(0, 0) - build_flexible_modal_model(FlexibleMechanicsConfig{}).damping(0, 0)) < 1e-9);
}

TEST_CASE("payload, thrust line and Rayleigh keys parse and are range checked", "[mechanics]") {
  const auto parse = [](const std::string& text) { return parse_flexible_mechanics(toml::parse(text), "mechanics"); };
  const FlexibleMechanicsConfig c = parse(
      "[payload]\nx_m = 0.2\nz_m = 0.05\ninertia_kg_m2 = 0.2\n[mover]\nthrust_z_m = -0.04\n"
      "[workbench]\nrayleigh_beta_s = 1e-5\n[rail]\nrayleigh_beta_s = 2e-6\n");
  CHECK(c.payload_z_m == 0.05);
  CHECK(c.payload_inertia_kg_m2 == 0.2);
  CHECK(c.mover_thrust_z_m == -0.04);
  CHECK(c.workbench_rayleigh_beta_s == 1e-5);
  CHECK(c.rail_rayleigh_beta_s == 2e-6);
  const auto key = [&](const std::string& text) {
    try {
      parse(text);
    } catch (const RigError& e) {
      return e.key();
    }
    return std::string("<no error>");
  };
  CHECK(key("[payload]\ninertia_kg_m2 = -1\n") == "mechanics.payload.inertia_kg_m2");
  CHECK(key("[payload]\nz_m = 2\n") == "mechanics.payload.z_m");
  CHECK(key("[mover]\nthrust_z_m = 5\n") == "mechanics.mover.thrust_z_m");
  CHECK(key("[workbench]\nrayleigh_beta_s = -1e-6\n") == "mechanics.workbench.rayleigh_beta_s");
  CHECK(key("[rail]\nrayleigh_beta_s = 1\n") == "mechanics.rail.rayleigh_beta_s");
}

TEST_CASE("realistic: the pitch mode falls with a payload's inertia as the hand calculation predicts", "[mechanics]") {
  // The catalogue axis (sim/rigs/realistic.toml): a 0.60 m table with the 65 kg
  // primary (1.35 kg m^2) and the payload at its centre x = 0.30, carriages at
  // +-d = 0.20 m on the normal joints k_n (in series with the guide's k_z).
  FlexibleMechanicsConfig c = load_rig_by_name("realistic").flexible;
  c.participation_tol = 0.0;
  c.modes = 10;
  const ModalModel m0 = build_flexible_modal_model(c);
  const int p0 = pitch_mode(m0);
  REQUIRE(p0 > 0);
  const double f0 = hz(m0, p0);
  // hand: k_theta = 2 k d^2 with k = k_n k_z / (k_n + k_z); J0 = the plate's
  // m L^2 / 12 + the primary's inertia (its centre of mass on the neutral axis)
  const double d = 0.5 * (c.slider_x_m[1] - c.slider_x_m[0]);
  const double k = c.bench_k_normal_n_m * c.guide_k_z_n_m / (c.bench_k_normal_n_m + c.guide_k_z_n_m);
  const double k_theta = 2.0 * k * d * d;
  const double m_plate = c.workbench.density_kg_m3 * c.workbench.length_m * c.workbench.width_m * c.workbench.height_m;
  const double j0_hand = m_plate * c.workbench.length_m * c.workbench.length_m / 12.0 + c.mover_inertia_kg_m2;
  const double f0_hand = std::sqrt(k_theta / j0_hand) / (2.0 * fe::kPi);
  std::printf("realistic pitch: model %.2f Hz, hand %.2f Hz (J0 %.3f kg m^2, k_theta %.4g N m/rad)\n", f0, f0_hand,
              j0_hand, k_theta);
  CHECK(f0 == Approx(f0_hand).epsilon(0.05));
  struct Case { double m, j, z; };
  for (const Case q : {Case{20.0, 0.3, 0.0}, Case{50.0, 1.0, 0.05}, Case{10.0, 0.1, 0.15}, Case{200.0, 10.0, 0.0}}) {
    c.payload_mass_kg = q.m;
    c.payload_inertia_kg_m2 = q.j;
    c.payload_z_m = q.z;
    const ModalModel m = build_flexible_modal_model(c);
    const int p = pitch_mode(m);
    REQUIRE(p > 0);
    const double j_add = q.j + q.m * q.z * q.z - std::pow(q.m * q.z, 2) / c.moving_mass_kg();
    // the fall by hand: f = f0 sqrt(J0 / (J0 + J_add)), J0 the hand's (not fitted to f0)
    const double predicted = f0 * std::sqrt(j0_hand / (j0_hand + j_add));
    std::printf("realistic pitch: payload %.0f kg, J %.2f kg m^2, z %.2f m: model %.2f Hz, hand %.2f Hz (%+.2f %%)\n",
                q.m, q.j, q.z, hz(m, p), predicted, 100.0 * (hz(m, p) / predicted - 1.0));
    CHECK(hz(m, p) == Approx(predicted).epsilon(0.05));
    CHECK(hz(m, p) < f0);  // it falls
  }
}

// LuGre guide friction (issue 16): a rolling guide is a pre-rolling spring at
// small amplitudes and gives way to sliding friction of tens of N, never a
// viscous kN drag. Each claim against an independent computation.
#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include "feedrig/sim/modal_analysis.hpp"
#include "feedrig/sim/rig.hpp"
#include "rig_text.hpp"

using namespace feedrig::sim;

namespace {

constexpr double kPi = 3.14159265358979323846;

fr_actuation_t open_winding(const Plant& p) {
  fr_actuation_t a{};
  a.tick = static_cast<std::uint32_t>(p.tick());
  a.enable = 0;
  return a;
}

// Drive the open-winding plant from rest with F0 cos(w t) at the payload point
// (held over each tick); fit [1, t, cos, sin] to the motor position over
// periods [skip, periods) and return the complex amplitude X (x ~ Re(X e^{jwt})).
std::complex<double> forced_response(Plant& p, double f_hz, double f0_n, int skip, int periods) {
  p.reset(0);
  const double w = 2.0 * kPi * f_hz, dt = p.tick_s();
  const long n = std::lround(periods / (f_hz * dt));
  const long n0 = std::lround(skip / (f_hz * dt));
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (long k = 0; k < n; ++k) {
    p.set_external_force_n(f0_n * std::cos(w * (static_cast<double>(k) + 0.5) * dt));
    p.step(open_winding(p));
    if (k + 1 < n0) continue;
    const double t = static_cast<double>(k + 1) * dt;
    const Eigen::Vector4d row(1.0, t, std::cos(w * t), std::sin(w * t));
    ata += row * row.transpose();
    atb += row * p.motor_position_m();
  }
  const Eigen::Vector4d c = ata.ldlt().solve(atb);
  return {c[2], -c[3]};  // a cos + b sin = Re((a - j b) e^{jwt})
}

// The linear receptance (motor position per force at the payload) of the modal
// model with k_g and c_g to ground at the guide point, solved directly.
std::complex<double> linear_receptance(const ModalModel& m, double w, double k_g, double c_g) {
  const Eigen::Index n = m.omega_rad_s.size();
  const Eigen::VectorXd& pg = m.shapes.at("guide");
  Eigen::MatrixXcd z = Eigen::MatrixXcd::Zero(n, n);
  const std::complex<double> jw(0.0, w);
  for (Eigen::Index i = 0; i < n; ++i) z(i, i) = m.omega_rad_s[i] * m.omega_rad_s[i] - w * w;
  z += (k_g * pg * pg.transpose()).cast<std::complex<double>>();
  z += jw * (m.damping + c_g * pg * pg.transpose()).cast<std::complex<double>>();
  const Eigen::VectorXcd q = z.partialPivLu().solve(m.shapes.at("payload").cast<std::complex<double>>());
  return m.shapes.at("motor").cast<std::complex<double>>().dot(q);  // dot conjugates the first: shapes are real
}

double db(double r) { return 20.0 * std::log10(r); }

}  // namespace

TEST_CASE("realistic: the guides are a LuGre rolling guide, not a viscous drag", "[friction]") {
  const Rig rig = load_rig_by_name("realistic");
  REQUIRE(rig.friction.model == FrictionModel::kLuGre);
  REQUIRE(rig.flexible.guide_c_x_n_s_m == 0.0);
  const FrictionConfig fr = rig.plant_config().friction;
  CHECK(fr.coulomb_n > 5.0);
  CHECK(fr.coulomb_n < 200.0);  // tens of N: mu W + seals
  CHECK(fr.viscous_n_s_per_m < 100.0);
}

TEST_CASE("normal load: F_c = mu (m g + attraction + preload) + seals, a payload adds its weight", "[friction]") {
  const Rig rig = load_rig_by_name("realistic");
  const Rig::GuideLoad& gl = rig.guide_load;
  REQUIRE(gl.friction_coefficient > 0.0);
  REQUIRE(gl.attraction_n > 0.0);
  // hand: the moving mass from the rig's parts, not from the modal builder
  const FlexibleMechanicsConfig& c = rig.flexible;
  const double m = c.workbench.density_kg_m3 * c.workbench.length_m * c.workbench.width_m * c.workbench.height_m +
                   c.mover_mass_kg + static_cast<double>(c.slider_x_m.size()) * c.slider_mass_kg;
  for (double payload : {0.0, 50.0}) {
    const Rig r = rig.with_payload(payload);
    const double hand = gl.friction_coefficient * ((m + payload) * 9.80665 + gl.attraction_n + gl.preload_n) +
                        gl.seal_drag_n;
    const FrictionConfig fr = r.plant_config().friction;
    INFO("payload " << payload << " kg: F_c " << fr.coulomb_n << " N, hand " << hand << " N");
    CHECK(fr.coulomb_n == Approx(hand).epsilon(1e-12));
    CHECK(fr.static_n == fr.coulomb_n);
    CHECK(r.guide_normal_load_n() == Approx((m + payload) * 9.80665 + gl.attraction_n + gl.preload_n).epsilon(1e-12));
  }
  // the attraction is most of the load: without it the friction would be a third
  Rig no_pull = rig;
  no_pull.guide_load.attraction_n = 0.0;
  CHECK(no_pull.plant_config().friction.coulomb_n < 0.5 * rig.plant_config().friction.coulomb_n);
}

TEST_CASE("normal load: mixed or misplaced keys are refused with the key named", "[friction][rig]") {
  const std::string base = test::kMinimalRig + "[friction]\n";
  auto key_of = [&](const std::string& fr) { return test::error_key(base + fr); };
  CHECK(key_of("friction_coefficient = 0.003\ncoulomb_n = 10\n") == "friction.coulomb_n");
  CHECK(key_of("attraction_n = 1000\n") == "friction.attraction_n");
  CHECK(key_of("preload_n = 1000\n") == "friction.preload_n");
  CHECK(key_of("coulomb_n = 5\nseal_drag_n = 3\n") == "friction.seal_drag_n");
  CHECK(key_of("friction_coefficient = 0.2\n") == "friction.friction_coefficient");
  CHECK(key_of("friction_coefficient = 0\n") == "friction.friction_coefficient");
  CHECK(key_of("friction_coefficient = 0.003\nattraction_n = -1\n") == "friction.attraction_n");
  CHECK(key_of("model = \"lugre\"\nfriction_coefficient = 0.003\nstatic_n = 30\nstiffness_n_m = 1e7\n") ==
        "friction.static_n");
  CHECK(key_of("model = \"lugre\"\nstiffness_n_m = 1e7\n") == "friction.coulomb_n");  // F_c still required
  // a rigid rig with the law: 14.9 kg x g x 0.003 + 2 N
  const Rig r = parse_rig(base + "friction_coefficient = 0.003\nseal_drag_n = 2\n", ".", "t.toml");
  CHECK(r.plant_config().friction.coulomb_n == Approx(0.003 * 14.9 * 9.80665 + 2.0).epsilon(1e-12));
}

TEST_CASE("sliding: force to position is a mass line within 1 dB from 1 to 5 Hz", "[friction]") {
  const Rig rig = load_rig_by_name("realistic");
  Plant p = rig.make_plant();
  // the same axis without the motor's detent (a position-dependent force the
  // describing function below does not model: 40 N over 23 mm at |X| ~ 15 mm)
  Rig no_detent = rig;
  no_detent.motor.ripple_amplitude_n = 0.0;
  Plant q = no_detent.make_plant();
  const ModalModel& mm = p.config().mechanics;
  const double m = mm.total_mass_kg, fc = p.config().friction.coulomb_n;
  const double f0 = 10.0 * fc;  // 4 F_c / (pi F0) = 0.13: the guides slide but for short stops
  for (double f : {1.0, 2.0, 3.5, 5.0}) {
    const double w = 2.0 * kPi * f;
    const std::complex<double> x = forced_response(p, f, f0, 1, 5);
    const std::complex<double> xq = forced_response(q, f, f0, 1, 5);
    const double mass_line = f0 / (m * w * w);
    INFO("f = " << f << " Hz, |X| = " << std::abs(x) << " m, mass line " << mass_line << " m, phase "
                << std::arg(x) * 180.0 / kPi << " deg, F_c " << fc << " N");
    CHECK(std::abs(db(std::abs(x) / mass_line)) < 1.0);
    CHECK(std::abs(std::abs(std::arg(x)) - kPi) < 30.0 * kPi / 180.0);  // near -180 deg: a mass, not a damper (-90)
    // independent: the describing function of Coulomb friction (an equivalent
    // damper 4 F_c / (pi w |X|)) plus sigma2 on the mass, solved for |X|
    const double c2 = p.config().friction.viscous_n_s_per_m;
    double a = mass_line;
    std::complex<double> xd;
    for (int it = 0; it < 100; ++it) {
      xd = f0 / std::complex<double>(-m * w * w, w * (c2 + 4.0 * fc / (kPi * w * a)));
      a = std::abs(xd);
    }
    INFO("describing function: " << xd << " (|X| " << a << " m, phase " << std::arg(xd) * 180.0 / kPi
                                   << " deg); without the detent " << xq << " m");
    CHECK(std::abs(db(std::abs(xq) / mass_line)) < 1.0);
    CHECK(std::abs(xq) == Approx(a).epsilon(0.02));
    CHECK(std::abs(std::arg(xq / xd)) < 3.0 * kPi / 180.0);
    CHECK(std::abs(x) == Approx(a).epsilon(0.05));  // the detent moves it by a few % at most
  }
}

TEST_CASE("pre-rolling: small forces see the LuGre spring the linearised model predicts", "[friction]") {
  Plant p = load_rig_by_name("realistic").make_plant();
  const ModalModel& mm = p.config().mechanics;
  const FrictionConfig& fr = p.config().friction;
  const double m = mm.total_mass_kg;
  const double f0 = 0.01 * fr.coulomb_n;  // bristle deflection ~1 % of F_c / sigma0: linear pre-rolling
  for (double f : {1.0, 5.0, 40.0}) {
    const double w = 2.0 * kPi * f;
    const std::complex<double> x = forced_response(p, f, f0, 2 + static_cast<int>(f), 4 + static_cast<int>(2 * f));
    const std::complex<double> h = f0 * linear_receptance(mm, w, fr.stiffness_n_per_m,
                                                          fr.damping_n_s_per_m + fr.viscous_n_s_per_m);
    INFO("f = " << f << " Hz, X = " << x << " m, linearised LuGre " << h << " m, mass line "
                << f0 / (m * w * w) << " m");
    CHECK(std::abs(x - h) < 0.05 * std::abs(h));
    if (f <= 5.0) CHECK(db(std::abs(x) / (f0 / (m * w * w))) < -20.0);  // a spring, far below the mass line
  }
}

TEST_CASE("LuGre: steady sliding force is F_c + sigma2 v, the bristle at F_c / sigma0", "[friction]") {
  Plant p = load_rig_by_name("realistic").make_plant();
  const FrictionConfig& fr = p.config().friction;
  // a constant push well above F_c: the table accelerates; the friction on it
  // approaches -(g(v) + ...) with the viscous part in the linear model
  p.set_external_force_n(3.0 * fr.coulomb_n);
  for (int k = 0; k < 4000; ++k) p.step(open_winding(p));
  const double v = p.velocity_m_s("guide");
  REQUIRE(v > 0.0);
  const double fs = fr.static_n > 0.0 ? fr.static_n : fr.coulomb_n;
  const double g = fr.coulomb_n + (fs - fr.coulomb_n) * std::exp(-std::pow(v / fr.stribeck_velocity_m_s, 2));
  CHECK(p.last_coulomb_force_n() == Approx(-g).epsilon(1e-3));
  CHECK(p.friction_state_m() == Approx(g / fr.stiffness_n_per_m).epsilon(1e-3));
  CHECK(p.last_friction_iterations() <= 10);
  // the run is deterministic: the same again bit for bit
  const double x1 = p.motor_position_m();
  p.reset(0);
  p.set_external_force_n(3.0 * fr.coulomb_n);
  for (int k = 0; k < 4000; ++k) p.step(open_winding(p));
  CHECK(p.motor_position_m() == x1);
}

TEST_CASE("LuGre: a push below the break-away force only deflects the pre-rolling spring", "[friction]") {
  Plant p = load_rig_by_name("realistic").make_plant();
  const FrictionConfig& fr = p.config().friction;
  p.set_external_force_n(0.5 * fr.coulomb_n);
  for (int k = 0; k < 40000; ++k) p.step(open_winding(p));  // 2 s: the transient has died out
  // LuGre creeps (z' = v - sigma0 |v| z / g never quite stops): it settles
  // where sigma0 z = F, the guide having moved z (tiny), the table the joints' deflection
  CHECK(std::abs(p.velocity_m_s("guide")) < 1e-5);
  CHECK(std::abs(p.motor_position_m()) < 1e-4);
  CHECK(-p.last_coulomb_force_n() == Approx(0.5 * fr.coulomb_n).epsilon(0.02));
}

// Tests of the rig file format (feedrig::sim::load_rig & co.) and the shipped rigs.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "feedrig/sim/modal_io.hpp"
#include "feedrig/sim/rig.hpp"
#include "rig_text.hpp"

using namespace feedrig::sim;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

const std::string& kMinimal = test::kMinimalRig;
using test::error_key;
using test::with;

}  // namespace

TEST_CASE("the shipped rigs load", "[rig]") {
  const auto names = list_rigs();
  CHECK(std::find(names.begin(), names.end(), "paper-rigid") != names.end());
  CHECK(std::find(names.begin(), names.end(), "paper-flexible") != names.end());
  CHECK(std::find(names.begin(), names.end(), "realistic") != names.end());
  for (const auto& n : names) {
    INFO(n);
    const Rig r = load_rig_by_name(n);
    CHECK(r.name == n);
    CHECK(r.version == 1);
    CHECK(!r.description.empty());
    Plant p = r.make_plant();
    CHECK(p.sense().valid == 1);
    CHECK(p.tick_s() == 1.0 / 20000.0);
    // the paper's 14.9 kg; `realistic` is a catalogue axis of 103.4 kg (test below)
    CHECK(r.build_modal_model().total_mass_kg == Approx(n == "realistic" ? 103.4 : 14.9).epsilon(1e-12));
  }
}

TEST_CASE("paper-rigid is exactly the paper's Table 2 single-inertia model", "[rig]") {
  const Rig r = load_rig_by_name("paper-rigid");
  CHECK(r.path == std::string(FEEDRIG_RIG_DIR) + "/paper-rigid.toml");
  CHECK(r.mechanics_kind == MechanicsKind::kRigid);
  CHECK(r.rigid_mass_kg == 14.9);
  CHECK(r.payload_kg == 0.0);
  CHECK(r.motor.resistance_ohm == 7.5);
  CHECK(r.motor.inductance_h == 0.0385);
  CHECK(r.motor.thrust_constant_n_per_a == 94.9);
  CHECK(r.motor.back_emf_v_s_per_m == 0.2);
  CHECK(r.motor.ripple_amplitude_n == 0.0);
  CHECK(r.power_stage.lag_s == 1e-4);
  CHECK(r.power_stage.bus_voltage_v == kInf);
  CHECK(r.power_stage.dead_time_s == 0.0);
  CHECK(r.friction.coulomb_n == 0.0);
  CHECK(r.friction.viscous_n_s_per_m == 0.0);
  CHECK(r.encoder.resolution_m == 0.0);
  CHECK(r.interferometer.resolution_m == 0.0);
  CHECK(r.interferometer.noise_sigma_m == 0.0);
  CHECK(r.interferometer.divider == 1u);
  REQUIRE(r.drive.size() == 2);
  CHECK(r.drive[0].first == "i_limit_a");
  CHECK(r.drive[0].second == kInf);
  CHECK(r.drive[1].first == "u_limit_v");
  CHECK(r.drive_param("u_limit_v") == kInf);
  const ModalModel m = r.build_modal_model();
  REQUIRE(m.omega_rad_s.size() == 1);
  CHECK(m.omega_rad_s[0] == 0.0);
  CHECK(m.shapes.at("motor")[0] == Approx(1.0 / std::sqrt(14.9)).epsilon(1e-15));
}

TEST_CASE("paper-flexible and realistic", "[rig]") {
  const Rig f = load_rig_by_name("paper-flexible");
  CHECK(f.mechanics_kind == MechanicsKind::kFlexible);
  CHECK(f.power_stage.bus_voltage_v == kInf);
  CHECK(f.drive_param("i_limit_a") == kInf);
  const ModalModel m = f.build_modal_model();
  CHECK(m.omega_rad_s.size() > 1);
  CHECK(m.omega_rad_s.size() <= kMaxModes);
  CHECK(m.omega_rad_s[0] == 0.0);

  const Rig r = load_rig_by_name("realistic");
  CHECK(r.mechanics_kind == MechanicsKind::kFlexible);
  CHECK(r.power_stage.bus_voltage_v == 600.0);
  CHECK(r.power_stage.dead_time_s > 0.0);
  CHECK(r.encoder.resolution_m == 1e-7);
  CHECK(r.interferometer.resolution_m == 1e-9);
  CHECK(r.interferometer.noise_sigma_m == 5e-9);
  CHECK(r.interferometer.divider == 2u);
  CHECK(r.guide_load.friction_coefficient == 0.0025);  // F_c from the normal load (test_friction.cpp)
  CHECK(r.motor.ripple_amplitude_n > 0.0);
  CHECK(r.motor.pole_pitch_m == 0.023);               // half the 1FN3's 46 mm electrical period
  // the catalogue motor's rated current 49.4 A rms, in phase peak: I^2 t to it, the peak limit twice it
  CHECK(r.drive_param("i2t_continuous_a") == Approx(49.4 * std::sqrt(2.0)).epsilon(1e-4));
  CHECK(r.drive_param("i_limit_a") == Approx(2.0 * 49.4 * std::sqrt(2.0)).epsilon(1e-4));
  CHECK(r.drive_param("u_limit_v") <= 600.0 / std::sqrt(3.0));
  Plant p = r.make_plant();
  CHECK(p.sense().bus_voltage_v == 600.0);
  CHECK(p.config().mechanics.total_mass_kg == Approx(103.4).epsilon(1e-12));
}

TEST_CASE("a minimal rig takes the documented defaults", "[rig]") {
  const Rig r = parse_rig(kMinimal, ".", "min");
  CHECK(r.tick_hz == 20000.0);
  CHECK(r.description.empty());
  CHECK(r.power_stage.bus_voltage_v == kInf);
  CHECK(r.power_stage.switching_hz == 10000.0);
  CHECK(r.payload_kg == 0.0);
  CHECK(r.encoder.point == "encoder");
  CHECK(r.interferometer.point == "mirror");
  CHECK(r.interferometer.divider == 1u);
  CHECK(r.drive.empty());
  CHECK_THROWS_AS(r.drive_param("x"), RigError);
}

TEST_CASE("rig errors name the key", "[rig]") {
  std::string msg;
  SECTION("unknown keys") {
    CHECK(error_key("colour = 3\n" + kMinimal) == "colour");
    CHECK(error_key(with(kMinimal, "lag_s = 1e-4", "lag_s = 1e-4\nlagg_s = 2")) == "power_stage.lagg_s");
    CHECK(error_key(kMinimal + "[encoder]\nresolution = 1e-7\n") == "encoder.resolution");
    CHECK(error_key(with(kMinimal, "mass_kg = 14.9", "mass_kg = 14.9\nlength_m = 1")) ==
          "mechanics.length_m");
    CHECK(error_key(kMinimal + "[sensors]\nx = 1\n") == "sensors");
  }
  SECTION("wrong types") {
    CHECK(error_key(with(kMinimal, "resistance_ohm = 7.5", "resistance_ohm = \"7.5\""), &msg) ==
          "motor.resistance_ohm");
    CHECK_THAT(msg, Catch::Contains("must be a number"));
    CHECK(error_key(with(kMinimal, "resistance_ohm = 7.5", "resistance_ohm = true")) ==
          "motor.resistance_ohm");
    CHECK(error_key(kMinimal + "[interferometer]\ndivider = 2.0\n") == "interferometer.divider");
    CHECK(error_key(with(kMinimal, "version = 1", "version = \"1\"")) == "version");
    CHECK(error_key(kMinimal + "[drive]\nmode = \"fast\"\n", &msg) == "drive.mode");
    CHECK(error_key(with(kMinimal, "[timing]\ntick_hz = 20000", "timing = 20000")) == "timing");
  }
  SECTION("missing required values") {
    CHECK(error_key(with(kMinimal, "inductance_h = 0.0385\n", "")) == "motor.inductance_h");
    CHECK(error_key(with(kMinimal, "mass_kg = 14.9\n", "")) == "mechanics.mass_kg");
    CHECK(error_key(with(kMinimal, "schema = \"feedrig-rig\"\n", "")) == "schema");
    CHECK(error_key(with(kMinimal, "name = \"t\"\n", "")) == "name");
    CHECK(error_key(with(kMinimal, "[timing]\ntick_hz = 20000\n", ""), &msg) == "timing");
    CHECK(error_key(kMinimal + "[motor.x]\n") == "motor.x");  // sub-table in [motor]: unknown
    CHECK(error_key(with(kMinimal, "thrust_constant_n_a = 94.9", "thrust_constant_n_a = 94.9\nripple_n = 2")) ==
          "motor.pole_pitch_m");
  }
  SECTION("out of range") {
    CHECK(error_key(with(kMinimal, "resistance_ohm = 7.5", "resistance_ohm = -7.5"), &msg) ==
          "motor.resistance_ohm");
    CHECK_THAT(msg, Catch::Contains("(0, 1000]"));
    CHECK(error_key(with(kMinimal, "mass_kg = 14.9", "mass_kg = 0")) == "mechanics.mass_kg");
    CHECK(error_key(with(kMinimal, "tick_hz = 20000", "tick_hz = nan")) == "timing.tick_hz");
    CHECK(error_key(kMinimal + "[power_stage.x]\n") == "power_stage.x");
    CHECK(error_key(with(kMinimal, "lag_s = 1e-4", "lag_s = 1e-4\nbus_voltage_v = -300")) ==
          "power_stage.bus_voltage_v");
    CHECK(error_key(with(kMinimal, "lag_s = 1e-4", "lag_s = 1e-4\ndead_time_s = 1e-6"), &msg) ==
          "power_stage.dead_time_s");  // needs a finite bus
    CHECK(error_key(kMinimal + "[interferometer]\ndivider = 0\n", &msg) == "interferometer.divider");
    CHECK_THAT(msg, Catch::Contains("[1, 1000000]"));
    CHECK(error_key(kMinimal + "[friction]\ncoulomb_n = -1\n") == "friction.coulomb_n");
    CHECK(error_key(kMinimal + "[payload]\nmass_kg = -1\n") == "payload.mass_kg");
    CHECK(error_key(with(kMinimal, "version = 1", "version = 2"), &msg) == "version");
    CHECK(error_key(with(kMinimal, "feedrig-rig", "feedrig-modal")) == "schema");
    CHECK(error_key(with(kMinimal, "\"rigid\"", "\"elastic\"")) == "mechanics.model");
    CHECK(error_key(kMinimal + "[drive]\nx = nan\n") == "drive.x");
  }
  SECTION("flexible mechanics errors come back with the mechanics prefix") {
    const std::string flex = with(kMinimal, "model = \"rigid\"\nmass_kg = 14.9",
                                  "model = \"flexible\"\n[mechanics.workbench]\nlength_m = -1");
    CHECK(error_key(flex) == "mechanics.workbench.length_m");
    CHECK(error_key(with(kMinimal, "model = \"rigid\"\nmass_kg = 14.9", "model = \"flexible\"\nbogus = 1")) ==
          "mechanics.bogus");
    CHECK(error_key(with(kMinimal, "model = \"rigid\"\nmass_kg = 14.9",
                         "model = \"flexible\"\n[mechanics.payload]\nmass_kg = 3")) ==
          "mechanics.payload.mass_kg");
  }
  SECTION("friction model keys: inconsistent mixes are refused with the key named") {
    const std::string lugre = "[friction]\nmodel = \"lugre\"\ncoulomb_n = 20\nstiffness_n_m = 1e7\n";
    CHECK(error_key(kMinimal + lugre) == "<no error>");
    CHECK(error_key(kMinimal + "[friction]\nmodel = \"dahl\"\n", &msg) == "friction.model");
    CHECK_THAT(msg, Catch::Contains("\"lugre\""));
    CHECK(error_key(kMinimal + "[friction]\ncoulomb_n = 20\nstiffness_n_m = 1e7\n", &msg) ==
          "friction.stiffness_n_m");  // a LuGre key under the Coulomb model
    CHECK_THAT(msg, Catch::Contains("only with friction.model = \"lugre\""));
    CHECK(error_key(kMinimal + "[friction]\ndamping_n_s_m = 100\n") == "friction.damping_n_s_m");
    CHECK(error_key(kMinimal + "[friction]\nmodel = \"lugre\"\ncoulomb_n = 20\n") == "friction.stiffness_n_m");
    CHECK(error_key(kMinimal + "[friction]\nmodel = \"lugre\"\nstiffness_n_m = 1e7\n") == "friction.coulomb_n");
    CHECK(error_key(kMinimal + lugre + "static_n = 10\n", &msg) == "friction.static_n");  // below F_c
    CHECK(error_key(kMinimal + lugre + "stribeck_velocity_m_s = 0\n") == "friction.stribeck_velocity_m_s");
    // the flexible guide's viscous C_x would drag in gross sliding beside LuGre
    const std::string flex = with(kMinimal, "model = \"rigid\"\nmass_kg = 14.9", "model = \"flexible\"");
    CHECK(error_key(flex + lugre, &msg) == "mechanics.guide_joint.c_x_n_s_m");
    CHECK_THAT(msg, Catch::Contains("friction.damping_n_s_m"));
    const std::string flex0 = with(flex, "model = \"flexible\"", "model = \"flexible\"\n[mechanics.guide_joint]\nc_x_n_s_m = 0");
    CHECK(error_key(flex0 + lugre) == "<no error>");
    const Rig r = parse_rig(kMinimal + lugre, ".", "t.toml");
    CHECK(r.friction.model == FrictionModel::kLuGre);
    CHECK(r.friction.static_n == 20.0);  // default: F_s = F_c
    CHECK(r.friction.stribeck_velocity_m_s == 1e-3);
    CHECK(r.friction.damping_n_s_per_m == 0.0);
    CHECK(parse_rig(kMinimal, ".", "t.toml").friction.model == FrictionModel::kCoulomb);  // the default
  }
  SECTION("bad TOML, missing files") {
    CHECK(error_key(kMinimal + "[[[", &msg).empty());
    CHECK_THAT(msg, Catch::Contains("line"));
    CHECK_THROWS_AS(load_rig("/nonexistent/rig.toml"), RigError);
    CHECK_THROWS_AS(load_rig_by_name("no-such-rig"), RigError);
    CHECK(error_key(with(kMinimal, "model = \"rigid\"\nmass_kg = 14.9",
                         "model = \"modal_file\"\npath = \"nope.toml\"")) == "mechanics.path");
  }
}

TEST_CASE("drive parameters keep file order; booleans are 0/1; inf is allowed", "[rig]") {
  const Rig r = parse_rig(kMinimal + "[drive]\nzeta = 0.7\nalpha = true\nmid = 3\noff = false\nlim = inf\n", ".");
  REQUIRE(r.drive.size() == 5);
  CHECK(r.drive[0] == std::make_pair(std::string("zeta"), 0.7));
  CHECK(r.drive[1] == std::make_pair(std::string("alpha"), 1.0));
  CHECK(r.drive[2] == std::make_pair(std::string("mid"), 3.0));
  CHECK(r.drive[3] == std::make_pair(std::string("off"), 0.0));
  CHECK(r.drive[4].second == kInf);
  CHECK(r.has_drive_param("mid"));
  CHECK(!r.has_drive_param("nope"));
}

TEST_CASE("payload override changes the total mass", "[rig]") {
  SECTION("rigid") {
    const Rig r = load_rig_by_name("paper-rigid");
    const Rig h = r.with_payload(5.0);
    CHECK(h.payload_kg == 5.0);
    CHECK(r.payload_kg == 0.0);
    CHECK(h.build_modal_model().total_mass_kg == Approx(19.9).epsilon(1e-14));
    // the plant feels it: same force -> acceleration F/(14.9+5)
    Plant p = h.make_plant();
    p.set_external_force_n(19.9);
    fr_actuation_t a{};
    p.step(a);
    CHECK(p.motor_velocity_m_s() == Approx(p.tick_s()).epsilon(1e-12));
    CHECK_THROWS_AS(r.with_payload(-1.0), RigError);
    try {
      r.with_payload(kInf);
    } catch (const RigError& e) {
      CHECK(e.key() == "payload.mass_kg");
    }
    CHECK(parse_rig(kMinimal + "[payload]\nmass_kg = 2.5\n", ".").build_modal_model().total_mass_kg ==
          Approx(17.4).epsilon(1e-14));
  }
  SECTION("flexible") {
    const Rig r = load_rig_by_name("paper-flexible").with_payload(5.0);
    const ModalModel m = r.build_modal_model();
    CHECK(m.total_mass_kg == Approx(19.9).epsilon(1e-12));
    CHECK(m.shapes.at("motor")[0] == Approx(1.0 / std::sqrt(19.9)).epsilon(1e-9));
  }
  SECTION("modal file, path relative to the rig file") {
    const auto dir = std::filesystem::temp_directory_path() / "feedrig_test_rig_modal";
    std::filesystem::create_directories(dir / "data");
    const ModalModel base = load_rig_by_name("paper-flexible").build_modal_model();
    write_modal_file(base, (dir / "data" / "m.toml").string());
    {
      std::ofstream f(dir / "r.toml");
      f << with(kMinimal, "model = \"rigid\"\nmass_kg = 14.9",
                "model = \"modal_file\"\npath = \"data/m.toml\"");
    }
    const Rig r = load_rig((dir / "r.toml").string());
    CHECK(r.mechanics_kind == MechanicsKind::kModalFile);
    CHECK(r.modal_file == (dir / "data" / "m.toml").lexically_normal().string());
    const ModalModel m0 = r.build_modal_model();
    CHECK(m0.omega_rad_s.size() == base.omega_rad_s.size());
    CHECK(m0.total_mass_kg == Approx(14.9));
    const ModalModel m5 = r.with_payload(5.0).build_modal_model();
    CHECK(m5.total_mass_kg == Approx(19.9).epsilon(1e-14));
    CHECK(m5.shapes.at("payload")[0] == Approx(1.0 / std::sqrt(19.9)).epsilon(1e-14));
    // added mass lowers every flexible frequency (Rayleigh)
    for (Eigen::Index j = 1; j < m5.omega_rad_s.size(); ++j) {
      CHECK(m5.omega_rad_s[j] <= m0.omega_rad_s[j] * (1 + 1e-12));
    }
    CHECK_NOTHROW(validate_modal_model(m5));
    r.with_payload(5.0).make_plant();
    std::filesystem::remove_all(dir);
  }
}

TEST_CASE("add_point_mass on a rigid model is the heavier rigid model", "[rig]") {
  const ModalModel m = add_point_mass(build_rigid_modal_model(14.9), "payload", 5.1);
  const ModalModel ref = build_rigid_modal_model(20.0);
  CHECK(m.total_mass_kg == Approx(20.0).epsilon(1e-15));
  CHECK(m.omega_rad_s[0] == 0.0);
  for (const auto& [p, s] : ref.shapes) CHECK(m.shapes.at(p)[0] == Approx(s[0]).epsilon(1e-15));
  CHECK(m.modal_mass_kg[0] == Approx(20.0).epsilon(1e-14));
}

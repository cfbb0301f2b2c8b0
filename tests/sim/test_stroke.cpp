// Mechanics at the table's position (issue 16): the modal model rebuilt at the
// positions of [mechanics.stroke] and interpolated as the table moves, checked
// against the model built from the FE afresh at positions between the grid
// points (docs/mechanics.md "Along the stroke").
#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <cstdio>
#include <string>
#include <vector>

#include "feedrig/sim/joint_id.hpp"
#include "feedrig/sim/mechanics.hpp"
#include "feedrig/sim/rig.hpp"

using namespace feedrig::sim;

namespace {

// Stated errors of the interpolated model (docs/mechanics.md), with the
// measured values beside them.
constexpr double kFreqRel = 2e-4;   // vs the unreduced FE at the position: 1.03e-4 measured (CB alone 6e-5)
constexpr double kRecDb = 0.08;     // vs the model reduced at the position, 10 Hz - 2 kHz, 20 mm grid: 0.044 measured
constexpr double kPlantRel = 0.01;  // plant response vs the plant of the model reduced there: 8.4e-4 measured

// The blend the plant applies: (1 - a) m0 + a m1 in omega^2, damping and shapes.
ModalModel blend(const ModalModel& m0, const ModalModel& m1, double a) {
  ModalModel m = m0;
  m.omega_rad_s = ((1.0 - a) * m0.omega_rad_s.array().square() + a * m1.omega_rad_s.array().square()).sqrt().matrix();
  m.damping = (1.0 - a) * m0.damping + a * m1.damping;
  for (auto& [p, s] : m.shapes) s = (1.0 - a) * m0.shapes.at(p) + a * m1.shapes.at(p);
  return m;
}

double max_db(const std::vector<std::complex<double>>& h, const std::vector<std::complex<double>>& r) {
  double e = 0.0;
  for (std::size_t i = 0; i < h.size(); ++i) e = std::max(e, std::abs(20.0 * std::log10(std::abs(h[i] / r[i]))));
  return e;
}

Rig realistic_with_stroke() {
  Rig rig = load_rig_by_name("realistic");
  REQUIRE(rig.mechanics_kind == MechanicsKind::kFlexible);
  REQUIRE(rig.flexible.stroke_positions >= 2);  // the shipped rig uses the schedule
  return rig;
}

}  // namespace

TEST_CASE("stroke: the interpolated modes against the FE rebuilt between grid positions", "[mechanics][stroke]") {
  const Rig rig = realistic_with_stroke();
  const FlexibleMechanicsConfig& c = rig.flexible;
  const StrokeSchedule st = build_flexible_stroke_schedule(c);
  REQUIRE(st.x_m.size() == static_cast<std::size_t>(c.stroke_positions));
  const ModalModel here = build_flexible_modal_model(c);
  const double h = st.x_m[1] - st.x_m[0];
  std::vector<double> f;
  for (double x = 10.0; x <= 2000.0; x *= 1.02) f.push_back(x);

  double worst_f = 0.0, worst_f_one = 0.0, worst_db = 0.0, worst_db_one = 0.0;
  // between grid points (a = 0.5 is the worst place for a linear blend), over
  // more than one bolt pitch, carriages on a bolt and between two
  for (int j : {1, 4, 6, 12, 15, 19}) {
    for (double a : {0.25, 0.5}) {
      const double xd = st.x_m[static_cast<std::size_t>(j)] + a * h;  // table displacement
      FlexibleMechanicsConfig cp = c;
      cp.rail_workbench_x_m = c.rail_workbench_x_m + xd;
      cp.stroke_positions = 0;
      const ModalModel at = build_flexible_modal_model(cp);  // reduced afresh at the position
      const std::vector<double> full = flexible_frequencies_hz(cp, Reduction::kFull);
      const ModalModel ip = blend(st.models[static_cast<std::size_t>(j)], st.models[static_cast<std::size_t>(j + 1)], a);
      REQUIRE(at.omega_rad_s.size() == ip.omega_rad_s.size());
      double df = 0.0, df_one = 0.0;
      for (Eigen::Index i = 1; i < ip.omega_rad_s.size(); ++i) {
        const double fi = ip.omega_rad_s[i] / (2.0 * fe::kPi), f1 = here.omega_rad_s[i] / (2.0 * fe::kPi);
        double best = 1e300, best1 = 1e300;  // the nearest mode of the unreduced FE
        for (double g : full) {
          best = std::min(best, std::abs(fi / g - 1.0));
          best1 = std::min(best1, std::abs(f1 / g - 1.0));
        }
        df = std::max(df, best);
        df_one = std::max(df_one, best1);
      }
      double db = 0.0, db_one = 0.0;
      for (const char* p : {"encoder", "mirror"}) {
        const auto r = receptance_m_per_n(at, p, "motor", f);
        db = std::max(db, max_db(receptance_m_per_n(ip, p, "motor", f), r));
        db_one = std::max(db_one, max_db(receptance_m_per_n(here, p, "motor", f), r));
      }
      std::printf("stroke_interp x_m=%+.4f freq_err_interp=%.2e freq_err_one_position=%.2e "
                  "max_db_interp_10_2000hz=%.4f max_db_one_position=%.4f\n",
                  xd, df, df_one, db, db_one);
      worst_f = std::max(worst_f, df);
      worst_f_one = std::max(worst_f_one, df_one);
      worst_db = std::max(worst_db, db);
      worst_db_one = std::max(worst_db_one, db_one);
    }
  }
  std::printf("stroke_interp worst freq_err=%.2e (one position %.2e) max_db=%.4f (one position %.4f)\n", worst_f,
              worst_f_one, worst_db, worst_db_one);
  CHECK(worst_f < kFreqRel);
  CHECK(worst_db < kRecDb);
  // the schedule is worth having: the one-position model is off by much more
  CHECK(worst_db_one > 4.0 * worst_db);
}

TEST_CASE("stroke: the plant between grid positions against the plant of the FE rebuilt there", "[mechanics][stroke]") {
  const Rig rig = realistic_with_stroke();
  Rig nofr = rig;
  nofr.friction = FrictionConfig{};  // no friction, no guide-load law: the mechanics alone
  nofr.guide_load = Rig::GuideLoad{};
  nofr.motor.ripple_amplitude_n = 0.0;
  nofr.motor.ripple_per_a_n_per_a = 0.0;
  nofr.interferometer.noise_sigma_m = 0.0;
  nofr.interferometer.resolution_m = 0.0;
  nofr.interferometer.divider = 1;
  const PlantConfig sched_cfg = nofr.plant_config();
  REQUIRE(!sched_cfg.stroke.empty());
  const double h = sched_cfg.stroke.x_m[1] - sched_cfg.stroke.x_m[0];
  double worst = 0.0, worst_one = 0.0;
  for (int j : {1, 7, 15}) {
    const double xd = sched_cfg.stroke.x_m[static_cast<std::size_t>(j)] + 0.5 * h;
    // the plant of the model reduced at the position, its table at displacement 0
    Rig at = nofr;
    at.flexible.rail_workbench_x_m += xd;
    at.flexible.stroke_positions = 0;
    Plant exact(at.plant_config());
    Plant one(PlantConfig([&] {
      PlantConfig p = sched_cfg;
      p.stroke = StrokeSchedule{};
      return p;
    }()));
    Plant blended(sched_cfg);
    // the scheduled plant's table put at xd (rigid mode only, at rest)
    StateVector x0 = StateVector::Zero(blended.n_states());
    x0[0] = xd * std::sqrt(sched_cfg.mechanics.total_mass_kg);
    blended.set_state(x0);
    REQUIRE(blended.stroke_segment() == j);
    REQUIRE(blended.stroke_weight() == Approx(0.5).margin(1e-9));
    // open winding, a 2 kN force pulse at the payload point for 2 ms, 20 ms of
    // ringing: the mirror's motion relative to the encoder (the flexible part,
    // what a position-dependent model changes)
    fr_actuation_t act{};
    double se = 0.0, se_one = 0.0, sr = 0.0;
    for (int k = 0; k < 400; ++k) {
      const double fext = k < 40 ? 2000.0 : 0.0;
      for (Plant* p : {&exact, &one, &blended}) {
        act.tick = static_cast<std::uint32_t>(p->tick());
        p->set_external_force_n(fext);
        p->step(act);
      }
      const double r = exact.position_m("mirror") - exact.position_m("encoder");
      const double b = blended.position_m("mirror") - blended.position_m("encoder");
      const double o = one.position_m("mirror") - one.position_m("encoder");
      se += (b - r) * (b - r);
      se_one += (o - r) * (o - r);
      sr += r * r;
    }
    REQUIRE(blended.stroke_segment() == j);  // stayed in the segment (0.4 mm of travel)
    const double e = std::sqrt(se / sr), e1 = std::sqrt(se_one / sr);
    std::printf("stroke_plant x_m=%+.4f rel_rms_err_interp=%.2e rel_rms_err_one_position=%.2e\n", xd, e, e1);
    worst = std::max(worst, e);
    worst_one = std::max(worst_one, e1);
  }
  CHECK(worst < kPlantRel);
  CHECK(worst_one > 2.0 * worst);
}

TEST_CASE("stroke: the paper rigs keep one position, bad stroke keys are refused by name", "[mechanics][stroke]") {
  for (const char* name : {"paper-rigid", "paper-flexible"}) {
    const Rig r = load_rig_by_name(name);
    CHECK(r.flexible.stroke_positions == 0);
    CHECK(r.plant_config().stroke.empty());
  }
  const Rig rig = realistic_with_stroke();
  const auto refused = [&](void (*edit)(FlexibleMechanicsConfig&), const std::string& key) {
    FlexibleMechanicsConfig c = rig.flexible;
    edit(c);
    try {
      validate_flexible_mechanics(c, "mechanics");
      FAIL("accepted");
    } catch (const RigError& e) {
      CHECK(e.key() == key);
    }
  };
  refused([](FlexibleMechanicsConfig& c) { c.stroke_positions = 1; }, "mechanics.stroke.positions");
  refused([](FlexibleMechanicsConfig& c) { c.stroke_to_m = c.stroke_from_m; }, "mechanics.stroke.to_m");
  refused([](FlexibleMechanicsConfig& c) { c.stroke_to_m = 0.9; }, "mechanics.stroke.to_m");
  refused([](FlexibleMechanicsConfig& c) { c.stroke_from_m = 0.3; }, "mechanics.rail.workbench_x_m");
  // a rail so soft that its modes mix with the table's along the stroke: no
  // one modal state fits every position, refused rather than interpolated
  FlexibleMechanicsConfig soft = rig.flexible;
  soft.rail.youngs_modulus_pa = 2e8;
  try {
    (void)build_flexible_stroke_schedule(soft);
    FAIL("a soft rail's schedule was accepted");
  } catch (const RigError& e) {
    CHECK(e.key() == "mechanics.stroke.positions");
    CHECK(std::string(e.what()).find("MAC") != std::string::npos);
  }
}

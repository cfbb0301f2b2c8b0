// How many modes are enough (issue 16): the truncation error the mode count
// leaves in the force-to-encoder receptance, against the model with every mode
// the FE model has visible at a point (max_flexible_modes: 22 flexible), on the
// paper-flexible mechanics. The rule documented in docs/mechanics.md ("Mode count") is checked here.
#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <cstdio>
#include <vector>

#include "feedrig/sim/joint_id.hpp"
#include "feedrig/sim/mechanics.hpp"
#include "feedrig/sim/rig.hpp"

using namespace feedrig::sim;

namespace {

constexpr double E6_REALISTIC_DB = 0.15, E6_5K_REALISTIC_DB = 3.0, E12_REALISTIC_DB = 0.01;  // measured 0.105, 2.54, 0.0024
constexpr double STROKE_MODE_SHIFT = 0.002, STROKE_ENC_DB = 0.5, STROKE_MIR_DB = 0.5;  // measured 0.00082, 0.30, 0.36

// max over f in [f_lo, f_hi] of |20 log10 |H_k / H_ref|| [dB]
double max_db_error(const ModalModel& m, const ModalModel& ref, double f_lo, double f_hi) {
  std::vector<double> f;
  for (double x = f_lo; x <= f_hi; x *= 1.01) f.push_back(x);
  const auto h = receptance_m_per_n(m, "encoder", "motor", f);
  const auto r = receptance_m_per_n(ref, "encoder", "motor", f);
  double e = 0.0;
  for (std::size_t i = 0; i < f.size(); ++i) e = std::max(e, std::abs(20.0 * std::log10(std::abs(h[i] / r[i]))));
  return e;
}

}  // namespace

TEST_CASE("mode count: the truncation error the retained modes leave below 1 kHz", "[mechanics]") {
  FlexibleMechanicsConfig c = load_rig_by_name("paper-flexible").flexible;
  c.modes = max_flexible_modes(c);  // every mode the FE model has visible (22 here)
  const ModalModel ref = build_flexible_modal_model(c);
  REQUIRE(ref.omega_rad_s.size() >= 20);  // every mode the selection keeps (visible at a point)
  double e6 = 0.0, e12 = 0.0;
  for (int k : {6, 8, 10, 12, 16}) {
    c.modes = k;
    const ModalModel m = build_flexible_modal_model(c);
    const double top_hz = m.omega_rad_s[m.omega_rad_s.size() - 1] / (2.0 * fe::kPi);
    const double e_1k = max_db_error(m, ref, 10.0, 1000.0);
    const double e_5k = max_db_error(m, ref, 1000.0, 5000.0);
    std::printf("mode_count flexible=%d top_mode_hz=%.1f max_err_db_10_1000hz=%.4f max_err_db_1_5khz=%.4f\n", k,
                top_hz, e_1k, e_5k);
    if (k == 6) e6 = e_1k;
    if (k == 12) e12 = e_1k;
  }
  // the rule (docs/mechanics.md "Mode count"): the default 6 flexible modes leave
  // a quasi-static (residual-flexibility) error of ~0.12 dB below 1 kHz; 12 modes
  // bring it under 0.02 dB. Above 1 kHz the antiresonances move by more.
  CHECK(e6 < 0.15);
  CHECK(e12 < 0.02);
}

TEST_CASE("mode count: the error the default rule leaves on the realistic axis", "[mechanics]") {
  // the same measure on the catalogue axis (103.4 kg table, 65 kg primary, HG35
  // rails); its numbers are stated in docs/mechanics.md ("Mode count")
  FlexibleMechanicsConfig c = load_rig_by_name("realistic").flexible;
  c.modes = max_flexible_modes(c);  // every mode the FE model has visible
  const ModalModel ref = build_flexible_modal_model(c);
  REQUIRE(ref.omega_rad_s.size() >= 20);
  double e6 = 0.0, e6_5k = 0.0, e12 = 0.0;
  for (int k : {6, 8, 10, 12, 16}) {
    c.modes = k;
    const ModalModel m = build_flexible_modal_model(c);
    const double top_hz = m.omega_rad_s[m.omega_rad_s.size() - 1] / (2.0 * fe::kPi);
    const double e_1k = max_db_error(m, ref, 10.0, 1000.0);
    const double e_5k = max_db_error(m, ref, 1000.0, 5000.0);
    std::printf("mode_count realistic flexible=%d top_mode_hz=%.1f max_err_db_10_1000hz=%.4f max_err_db_1_5khz=%.4f\n",
                k, top_hz, e_1k, e_5k);
    if (k == 6) e6 = e_1k, e6_5k = e_5k;
    if (k == 12) e12 = e_1k;
  }
  CHECK(e6 < E6_REALISTIC_DB);
  CHECK(e6_5k < E6_5K_REALISTIC_DB);
  CHECK(e12 < E12_REALISTIC_DB);
}

TEST_CASE("along the stroke: how much the modes the table sees change with its position", "[mechanics]") {
  // The mechanics are linearised at one table position (rail.workbench_x_m).
  // Rebuilt at positions over 0.28 m of stroke (the carriages from on a bolt to
  // mid-way between two), the receptances the loop sees move by the figures
  // below (docs/mechanics.md "Along the stroke"), which bound the error of the
  // one-position model.
  const Rig rig = load_rig_by_name("realistic");
  FlexibleMechanicsConfig c = rig.flexible;
  const ModalModel here = build_flexible_modal_model(c);
  double worst_enc = 0.0, worst_mir = 0.0, worst_f = 0.0;
  std::vector<double> f;
  for (double x = 10.0; x <= 2000.0; x *= 1.01) f.push_back(x);
  const auto h_enc = receptance_m_per_n(here, "encoder", "motor", f);
  const auto h_mir = receptance_m_per_n(here, "mirror", "motor", f);
  for (double wx : {0.06, 0.08, 0.10, 0.14, 0.18, 0.24, 0.26, 0.30, 0.34}) {
    c.rail_workbench_x_m = wx;
    const ModalModel m = build_flexible_modal_model(c);
    REQUIRE(m.omega_rad_s.size() == here.omega_rad_s.size());
    double df = 0.0;
    for (Eigen::Index i = 1; i < m.omega_rad_s.size(); ++i) {
      df = std::max(df, std::abs(m.omega_rad_s[i] / here.omega_rad_s[i] - 1.0));
    }
    const auto e = receptance_m_per_n(m, "encoder", "motor", f);
    const auto r = receptance_m_per_n(m, "mirror", "motor", f);
    double ee = 0.0, em = 0.0;
    for (std::size_t i = 0; i < f.size(); ++i) {
      ee = std::max(ee, std::abs(20.0 * std::log10(std::abs(e[i] / h_enc[i]))));
      em = std::max(em, std::abs(20.0 * std::log10(std::abs(r[i] / h_mir[i]))));
    }
    std::printf("stroke workbench_x_m=%.2f max_mode_shift=%.5f max_db_encoder_10_2000hz=%.4f max_db_mirror_10_2000hz=%.4f\n",
                wx, df, ee, em);
    worst_f = std::max(worst_f, df);
    worst_enc = std::max(worst_enc, ee);
    worst_mir = std::max(worst_mir, em);
  }
  CHECK(worst_f < STROKE_MODE_SHIFT);
  CHECK(worst_enc < STROKE_ENC_DB);
  CHECK(worst_mir < STROKE_MIR_DB);
}

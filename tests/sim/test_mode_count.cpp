// How many modes are enough (issue 16): the truncation error the mode count
// leaves in the force-to-encoder receptance, against the model with every mode
// the plant can take (23 flexible), on the paper-flexible mechanics. The rule
// documented in docs/mechanics.md ("Mode count") is checked here.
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
  c.modes = 23;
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

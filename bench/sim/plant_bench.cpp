// Nanoseconds per Plant::sense + Plant::step with 10 retained modes.
// Mechanics: the paper-flexible rig with its flexible mode count raised until
// exactly 10 modes (rigid + 9 flexible) are retained; a synthetic 10-mode model
// if that is not possible. Median of several repetitions of 1e6 ticks.
//
//   plant_bench [reps=7] [ticks=1000000]
// prints  plant_ns_per_tick modes=10 <ns>   (and the same for the realistic rig)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "feedrig/sim/rig.hpp"

using namespace feedrig::sim;

namespace {

ModalModel synthetic_model(int n) {
  ModalModel m;
  m.omega_rad_s = Eigen::VectorXd::Zero(n);
  m.damping = Eigen::MatrixXd::Zero(n, n);
  m.total_mass_kg = 14.9;
  m.modal_mass_kg = Eigen::VectorXd::Constant(n, 1.0);
  for (const char* p : {"motor", "encoder", "mirror", "payload", "guide"}) {
    m.shapes[p] = Eigen::VectorXd::Constant(n, 0.01);
    m.shapes[p][0] = 1.0 / std::sqrt(14.9);
  }
  for (int j = 1; j < n; ++j) {
    m.omega_rad_s[j] = 2 * 3.14159265358979 * 150.0 * j;
    m.damping(j, j) = 2 * 0.02 * m.omega_rad_s[j];
  }
  return m;
}

// The rig with the flexible mode count chosen so that `want` modes are kept.
bool tune_modes(Rig& rig, int want) {
  if (rig.mechanics_kind != MechanicsKind::kFlexible) return false;
  for (int k = want - 1; k <= want + 12; ++k) {
    rig.flexible.modes = k;
    try {
      if (rig.build_modal_model().omega_rad_s.size() == want) return true;
    } catch (const RigError&) {
      return false;
    }
  }
  return false;
}

double run(Plant plant, long ticks) {
  fr_actuation_t a{};
  a.enable = 1;
  double sink = 0.0;
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < ticks; ++k) {
    const fr_sensors_t s = plant.sense();
    sink += s.encoder_pos_m;
    a.tick = s.tick;
    // square wave with a little position feedback keeps the axis bounded
    a.voltage_cmd_v = ((k >> 9) & 1 ? 20.0 : -20.0) - 2000.0 * s.encoder_pos_m;
    plant.step(a);
  }
  const auto t1 = std::chrono::steady_clock::now();
  if (!std::isfinite(sink)) std::fprintf(stderr, "plant_bench: non-finite state\n");
  return std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(ticks);
}

double median_ns(const PlantConfig& cfg, int reps, long ticks) {
  const Plant plant(cfg);
  run(plant, ticks / 10);  // warm up
  std::vector<double> v;
  for (int r = 0; r < reps; ++r) v.push_back(run(plant, ticks));
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::max(1, std::atoi(argv[1])) : 7;
  const long ticks = argc > 2 ? std::max(1L, std::atol(argv[2])) : 1000000L;
  constexpr int kModes = 10;

  const char* source = "paper-flexible";
  PlantConfig cfg;
  Rig flex = load_rig_by_name("paper-flexible");
  if (tune_modes(flex, kModes)) {
    cfg = flex.plant_config();
  } else {
    source = "synthetic";
    cfg.mechanics = synthetic_model(kModes);
  }
  std::printf("# mechanics: %s, %d modes, %d states, %d reps x %ld ticks\n", source,
              static_cast<int>(cfg.mechanics.omega_rad_s.size()),
              2 * static_cast<int>(cfg.mechanics.omega_rad_s.size()) + 2, reps, ticks);
  std::printf("plant_ns_per_tick modes=%d %.1f\n", kModes, median_ns(cfg, reps, ticks));

  Rig real = load_rig_by_name("realistic");
  if (tune_modes(real, kModes)) {
    std::printf("# realistic rig (friction, ripple, dead time, noise, quantisation)\n");
    std::printf("plant_ns_per_tick_realistic modes=%d %.1f\n", kModes,
                median_ns(real.plant_config(), reps, ticks));
    // A/B of the mechanics at the table's position (issue 16): the same rig with
    // [mechanics.stroke] off (one position); and the schedule's own cost at the
    // paper-flexible 10-mode plant (no friction, ripple or sensors: two kernels
    // and the blend against one kernel)
    if (real.flexible.stroke_positions > 0) {
      Rig one = real;
      one.flexible.stroke_positions = 0;
      std::printf("plant_ns_per_tick_realistic_one_position modes=%d %.1f\n", kModes,
                  median_ns(one.plant_config(), reps, ticks));
    }
    if (!cfg.stroke.empty() || source == std::string("paper-flexible")) {
      Rig fs = flex;
      fs.flexible.stroke_positions = 9;
      fs.flexible.stroke_from_m = fs.flexible.rail_workbench_x_m - 0.04;
      fs.flexible.stroke_to_m = fs.flexible.rail_workbench_x_m + 0.04;
      std::printf("plant_ns_per_tick_stroke modes=%d %.1f (paper-flexible with a 9-position stroke schedule)\n",
                  kModes, median_ns(fs.plant_config(), reps, ticks));
    }
    // A/B of the guide law: the same rig with the Karnopp Coulomb law instead
    // of LuGre (issue 16), and the LuGre solve's mean Newton iterations
    if (real.friction.model == FrictionModel::kLuGre) {
      PlantConfig coul = real.plant_config();
      coul.friction.model = FrictionModel::kCoulomb;
      std::printf("plant_ns_per_tick_realistic_coulomb modes=%d %.1f\n", kModes, median_ns(coul, reps, ticks));
      Plant p(real.plant_config());
      fr_actuation_t a{};
      a.enable = 1;
      long iters = 0;
      const long n = std::min(ticks, 200000L);
      for (long k = 0; k < n; ++k) {
        const fr_sensors_t s = p.sense();
        a.tick = s.tick;
        a.voltage_cmd_v = ((k >> 9) & 1 ? 20.0 : -20.0) - 2000.0 * s.encoder_pos_m;
        p.step(a);
        iters += p.last_friction_iterations();
      }
      std::printf("# realistic: LuGre Newton iterations per tick, mean %.2f\n",
                  static_cast<double>(iters) / static_cast<double>(n));
    }
  }
  return 0;
}

// Nanoseconds per lockstep tick of the linked rig (firmware core + plant, one
// process): the loop behind `feedrig.open_rig(..., link="linked").run(...)`.
// A 0.1 s step of the paper's Table 3 "non-optimized" gains on the given rig,
// with the host's default 7-channel trace armed, repeated from rest; the time of
// each whole test (set-up included, about 1 us) divided by its 2000 ticks.
//
//   linked_bench RIG.toml [reps=200]
// prints  linked_ns_per_tick <rig> <ns>  (median over reps of 2000-tick steps)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "linked_rig.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: linked_bench RIG.toml [reps]\n");
    return 2;
  }
  const int reps = argc > 2 ? std::atoi(argv[2]) : 200;
  feedrig::LinkedRig r(feedrig::sim::load_rig(argv[1]), 0);
  auto& d = r.drive();
  const std::vector<std::pair<std::string, double>> gains = {
      {"ki", 13.453}, {"ti_s", 0.005133}, {"kv", 261.67}, {"tv_s", 0.0012}, {"kp", 208.333}};
  if (!d.write_params(gains).ok()) return 1;
  const std::vector<std::string> ch = {"ref_m", "encoder_m", "interferometer_m", "v_fb_m_s",
                                       "i_cmd_a", "i_meas_a", "u_cmd_v"};
  const std::uint32_t n = 2000;
  std::vector<double> ns;
  fr_move_t mv{};
  mv.kind = FR_MOVE_STEP;
  mv.amplitude_m = 0.1;
  mv.duration_s = 0.1;
  for (int k = 0; k < reps; ++k) {
    // the whole test as the Python API runs it in process (LinkedRig::run_test:
    // disable ... arm the trace ... run the move), timed as one
    const auto t0 = std::chrono::steady_clock::now();
    const feedrig::LinkedRig::TestRun run = r.run_test(ch, 1, 0, n, 0, mv, n, true);
    const auto t1 = std::chrono::steady_clock::now();
    if (!run.refusal.ok() || run.ticks_run != n) return 1;
    ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
  }
  std::nth_element(ns.begin(), ns.begin() + static_cast<long>(ns.size() / 2), ns.end());
  std::string name = argv[1];
  name = name.substr(name.find_last_of('/') + 1);
  std::printf("linked_ns_per_tick %s %.1f (firmware + plant, 7-channel trace)\n", name.c_str(),
              ns[ns.size() / 2]);
  return 0;
}

// Raw LCM ping-pong between two processes, with messages of exactly the sizes
// and channel names of the lockstep tick (an encoded lcmt_sensors one way, an
// encoded lcmt_actuation back), over the same wait (ppoll + lcm.handle) the
// ports use: the transport's own round-trip rate, to which the lockstep rate of
// feedrig-plant + feedrig-fw is compared (bench/lcm/lcm_bench.py).
//
//   lcm_pingpong pong --url URL --prefix P            echo until SIGTERM
//   lcm_pingpong ping --url URL --prefix P [--n N]    N round trips, one JSON line
//   lcm_pingpong timer --hz HZ --n N                  the bare tick timer, no LCM: how
//                      late clock_nanosleep wakes up here (the machine's own floor)
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "feedrig_lcm/lcmt_actuation.hpp"
#include "feedrig_lcm/lcmt_sensors.hpp"
#include "lcm_port.hpp"

using namespace feedrig;
using namespace feedrig_lcm;

namespace {

template <class Msg>
std::vector<uint8_t> encoded(const Msg& msg) {
  std::vector<uint8_t> b(static_cast<size_t>(msg.getEncodedSize()));
  msg.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

struct Echo {
  lcm::LCM* lcm;
  std::string out;
  std::vector<uint8_t> reply;
  void on(const lcm::ReceiveBuffer*, const std::string&) {
    lcm->publish(out, reply.data(), static_cast<unsigned>(reply.size()));
  }
};

struct Catch {
  bool got = false;
  void on(const lcm::ReceiveBuffer*, const std::string&) { got = true; }
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: lcm_pingpong ping|pong --url URL --prefix P [--n N]\n");
    return 2;
  }
  const std::string mode = argv[1];
  std::string url = lcmport::kDefaultUrl, prefix = "PINGPONG_";
  long n = 100000;
  double hz = 1000.0;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--url") url = argv[i + 1];
    else if (a == "--prefix") prefix = argv[i + 1];
    else if (a == "--n") n = std::strtol(argv[i + 1], nullptr, 10);
    else if (a == "--hz") hz = std::strtod(argv[i + 1], nullptr);
    else {
      std::fprintf(stderr, "lcm_pingpong: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  lcmport::install_stop_handlers();
  if (mode == "timer") {
    const int64_t period = static_cast<int64_t>(1e9 / hz), t0 = lcmport::mono_ns() + 1000000;
    lcmport::LatencyHistogram late;
    long missed = 0;
    for (long k = 0; k < n && !lcmport::g_stop; ++k) {
      const int64_t release = t0 + k * period;
      lcmport::sleep_until_ns(release);
      const int64_t l = lcmport::mono_ns() - release;
      late.add_ns(l);
      if (l > period) ++missed;
    }
    std::printf("{\"hz\": %.1f, \"ticks\": %ld, \"late_by_more_than_a_period\": %ld, \"lateness_p50_us\": %.2f, "
                "\"lateness_p99_us\": %.2f, \"lateness_max_us\": %.2f}\n",
                hz, n, missed, late.quantile_us(0.5), late.quantile_us(0.99), late.max_us());
    return 0;
  }
  lcm::LCM lcm(url);
  lcmport::check_lcm(lcm, "lcm_pingpong", url);
  lcmt_sensors s{};
  lcmt_actuation a{};
  const std::vector<uint8_t> ping = encoded(s), pong = encoded(a);
  const std::string ch_ping = prefix + "SENSORS", ch_pong = prefix + "ACTUATION";

  if (mode == "pong") {
    Echo e{&lcm, ch_pong, pong};
    lcm.subscribe(ch_ping, &Echo::on, &e);
    while (!lcmport::g_stop) lcmport::wait_and_handle(lcm, 100000000);
    return 0;
  }
  if (mode != "ping") return 2;
  Catch c;
  lcm.subscribe(ch_pong, &Catch::on, &c);
  // wait for the echo to be there
  const int64_t give_up = lcmport::mono_ns() + 10000000000LL;
  while (!c.got && lcmport::mono_ns() < give_up && !lcmport::g_stop) {
    lcm.publish(ch_ping, ping.data(), static_cast<unsigned>(ping.size()));
    const int64_t t = lcmport::mono_ns() + 100000000;
    while (!c.got && lcmport::mono_ns() < t) lcmport::wait_and_handle(lcm, t - lcmport::mono_ns());
  }
  if (!c.got) {
    std::fprintf(stderr, "lcm_pingpong: no echo within 10 s\n");
    return 1;
  }
  lcmport::LatencyHistogram rtt;
  long lost = 0;
  const int64_t t0 = lcmport::mono_ns();
  for (long k = 0; k < n && !lcmport::g_stop; ++k) {
    c.got = false;
    const int64_t ts = lcmport::mono_ns();
    lcm.publish(ch_ping, ping.data(), static_cast<unsigned>(ping.size()));
    const int64_t deadline = ts + 1000000000;
    while (!c.got) {
      const int64_t now = lcmport::mono_ns();
      if (now >= deadline) break;
      lcmport::wait_and_handle(lcm, deadline - now);
    }
    if (!c.got) ++lost;
    rtt.add_ns(lcmport::mono_ns() - ts);
  }
  const double dt = static_cast<double>(lcmport::mono_ns() - t0) * 1e-9;
  std::printf("{\"round_trips\": %ld, \"lost\": %ld, \"seconds\": %.6f, \"round_trips_per_s\": %.1f, "
              "\"rtt_p50_us\": %.2f, \"rtt_p99_us\": %.2f, \"rtt_max_us\": %.2f, \"ping_bytes\": %zu, "
              "\"pong_bytes\": %zu}\n",
              n, lost, dt, static_cast<double>(n) / dt, rtt.quantile_us(0.5), rtt.quantile_us(0.99),
              rtt.max_us(), ping.size(), pong.size());
  return lost ? 1 : 0;
}

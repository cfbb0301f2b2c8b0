// feedrig LCM ports (Linux, C++17): what feedrig-fw and feedrig-plant share —
// clocks, a wait on the LCM socket with a nanosecond timeout, allocation-free
// encode/publish, a latency histogram for percentiles, command-line options and
// signal handling. Port code only: the firmware core (firmware/src) knows
// nothing of this.
#pragma once

#include <poll.h>
#include <sched.h>
#include <sys/mman.h>
#include <signal.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "realtime.hpp"

namespace feedrig::lcmport {

inline constexpr const char* kDefaultUrl = "udpm://239.255.76.67:7667?ttl=0";
inline constexpr const char* kDefaultPrefix = "FEEDRIG_";

// Reply codes of the plant (lcmt_sim_reply.code). A malformed request is the
// firmware's FR_E_ARG (-7, fr_params.h; feedrig_fw.cpp asserts they agree), the
// plant's own codes lie beyond the firmware's FR_E_*.
inline constexpr int32_t kCodeBadArgument = -7;
inline constexpr int32_t kCodeActuationTimeout = -100;
inline constexpr int32_t kCodeActuationOutOfOrder = -101;
inline constexpr int32_t kCodeStopped = -102;
inline constexpr int32_t kCodeDeadlineMiss = -103;  // --miss-policy fault: a tick missed its deadline

// The drive's default feedback time-out [ms]: samples stopped this long during a run
// fault the drive (feedback_lost). As long as the plant's own wait for an actuation
// (2000 ms), so that a loaded machine that runs a normal test does not trip it.
inline constexpr double kDefaultFeedbackTimeoutMs = 2000.0;

// ---- clocks ---------------------------------------------------------------------

inline int64_t mono_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

inline int64_t wall_us() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000LL + ts.tv_nsec / 1000;
}

// Sleep until an absolute CLOCK_MONOTONIC time (returns early on a signal).
inline void sleep_until_ns(int64_t t_ns) {
  timespec ts;
  ts.tv_sec = static_cast<time_t>(t_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t_ns % 1000000000LL);
  (void)clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);  // EINTR: caller checks g_stop
}

// ---- stop on SIGTERM / SIGINT ------------------------------------------------------

inline volatile std::sig_atomic_t g_stop = 0;

inline void on_stop_signal(int) { g_stop = 1; }

inline void install_stop_handlers() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking poll returns EINTR
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGHUP, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

// ---- waiting on LCM ------------------------------------------------------------------

// Waits up to timeout_ns for the LCM socket, then dispatches one message.
// Returns 1 when a message was handled, 0 on timeout, -1 on error or signal.
inline int wait_and_handle(lcm::LCM& lcm, int64_t timeout_ns) {
  pollfd pfd{lcm.getFileno(), POLLIN, 0};
  if (timeout_ns < 0) timeout_ns = 0;
  timespec ts;
  ts.tv_sec = static_cast<time_t>(timeout_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(timeout_ns % 1000000000LL);
  const int rc = ppoll(&pfd, 1, &ts, nullptr);
  if (rc < 0) return -1;
  if (rc == 0) return 0;
  if (pfd.revents & (POLLERR | POLLNVAL)) return -1;
  return lcm.handle() == 0 ? 1 : -1;
}

// Waits up to timeout_ns for either of two LCM sockets, then dispatches one
// message from each that is readable. Returns as wait_and_handle.
inline int wait_and_handle2(lcm::LCM& a, lcm::LCM& b, int64_t timeout_ns) {
  pollfd pfd[2] = {{a.getFileno(), POLLIN, 0}, {b.getFileno(), POLLIN, 0}};
  if (timeout_ns < 0) timeout_ns = 0;
  timespec ts;
  ts.tv_sec = static_cast<time_t>(timeout_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(timeout_ns % 1000000000LL);
  const int rc = ppoll(pfd, 2, &ts, nullptr);
  if (rc < 0) return -1;
  if (rc == 0) return 0;
  int handled = 0;
  if (pfd[0].revents & POLLIN) handled |= a.handle() == 0;
  if (pfd[1].revents & POLLIN) handled |= b.handle() == 0;
  return handled ? 1 : -1;
}

// The plant link's URL when none is given: the drive link's udpm URL with the
// port + 1 (udpm://239.255.76.67:7667?ttl=0 -> ...:7668?ttl=0), so that the
// tick traffic never reaches the host's socket. Other providers: the same URL.
inline std::string default_tick_url(const std::string& url) {
  const std::string scheme = "udpm://";
  if (url.compare(0, scheme.size(), scheme) != 0) return url;
  const size_t colon = url.find(':', scheme.size());
  if (colon == std::string::npos) return url;
  size_t end = colon + 1;
  while (end < url.size() && url[end] >= '0' && url[end] <= '9') ++end;
  if (end == colon + 1) return url;
  const long port = std::strtol(url.substr(colon + 1, end - colon - 1).c_str(), nullptr, 10);
  if (port <= 0 || port >= 65535) return url;
  return url.substr(0, colon + 1) + std::to_string(port + 1) + url.substr(end);
}

// ---- publishing without allocation ------------------------------------------------------

class Publisher {
 public:
  explicit Publisher(lcm::LCM& lcm) : lcm_(lcm) { buf_.resize(1 << 16); }
  template <class Msg>
  int publish(const std::string& channel, const Msg& msg) {
    const int n = msg.getEncodedSize();
    if (n < 0) return -1;
    if (static_cast<size_t>(n) > buf_.size()) buf_.resize(static_cast<size_t>(n));
    if (msg.encode(buf_.data(), 0, n) < 0) return -1;
    return lcm_.publish(channel, buf_.data(), static_cast<unsigned>(n));
  }

 private:
  lcm::LCM& lcm_;
  std::vector<uint8_t> buf_;
};

// ---- latency histogram --------------------------------------------------------------------

// The latency histogram of real-time mode (realtime.hpp: 0.1 us bins up to 20 ms, O(1) add).
using LatencyHistogram = rt::Histogram;

// ---- options ------------------------------------------------------------------------------

// Which program parses: the drive (feedrig-fw) reads its parameter file, the plant
// (feedrig-plant) its rig file; neither reads the other's.
enum class Program { kDrive, kPlant };

struct Options {
  std::string rig;     // the plant's rig file (--rig)
  std::string params;  // the drive's parameter file (--params; "": firmware defaults, no storage)
  std::string url = kDefaultUrl;
  std::string tick_url;  // "" : default_tick_url(url)
  std::string prefix = kDefaultPrefix;
  bool have_payload = false;
  double payload_kg = 0.0;
  uint64_t seed = 0;
  double realtime_hz = 0.0;     // 0: lockstep
  double tick_timeout_ms = -1;  // < 0: the program's default
  int rt_priority = 0;          // > 0: SCHED_FIFO at this priority, memory locked
  bool quiet = false;
  // the drive: no sensor sample for this long while samples are expected is a
  // feedback_lost fault (< 0: kDefaultFeedbackTimeoutMs)
  double feedback_timeout_ms = -1;
  rt::Options rt;               // real-time mode: CPU, deadline, miss policy (realtime.hpp)
};

[[noreturn]] inline void usage_exit(const char* prog, const char* extra, int rc, Program who = Program::kPlant) {
  std::FILE* f = rc == 0 ? stdout : stderr;
  const bool drive = who == Program::kDrive;
  std::fprintf(f,
               "usage: %s %s [--lcm-url URL] [--tick-url URL] [--prefix PREFIX]%s\n"
               "          [--realtime-hz HZ] [--tick-timeout-ms MS] [--quiet]\n"
               "%s",
               prog, drive ? "[--params FILE]" : "--rig FILE", drive ? "" : " [--payload-kg KG] [--seed N]",
               drive ? "  --params FILE       the drive's parameter storage (docs/drive-params.md): read at start\n"
                       "                      (missing: the firmware defaults), written on STORE_PARAMS /\n"
                       "                      RESTORE_DEFAULTS; without it the drive runs on the defaults, unstored\n"
                     : "  --rig FILE          rig file (feedrig-rig v1 TOML), or a shipped rig's name\n");
  std::fprintf(f,
               ""
               "  --lcm-url URL       LCM provider of the drive link and simulator control (default %s)\n"
               "  --tick-url URL      LCM provider of the plant link, sensors and actuation\n"
               "                      (default: the --lcm-url with its port + 1)\n"
               "  --prefix PREFIX     channel prefix, so that several rigs share a network (default %s)\n"
               "%s"
               "  --realtime-hz HZ    real-time mode: ticks paced by CLOCK_MONOTONIC at HZ (default: lockstep)\n"
               "  --rt-priority N     SCHED_FIFO priority 1..99 and locked memory (needs root or\n"
               "                      CAP_SYS_NICE; default 0: normal scheduling)\n"
               "  --tick-timeout-ms MS  %s\n"
               "%s"
               "  --cpu N             real-time mode: pin this process to CPU N (default: not pinned)\n"
               "  --deadline-us US    real-time mode: a tick's actuation is due this long after its release\n"
               "                      (default: one period)\n"
               "  --miss-policy P     real-time mode: count (default: count a missed deadline and go on) or\n"
               "                      fault (the plant ends the run, the drive takes an external fault)\n",
               kDefaultUrl, kDefaultPrefix,
               drive ? "" : "  --payload-kg KG     payload mass override [kg]\n"
                            "  --seed N            interferometer noise seed at start (the host reseeds on reset)\n",
               extra,
               drive ? "  --feedback-timeout-ms MS  no sensor sample for MS while a run is in progress: the\n"
                       "                      feedback_lost fault (default 2000; lockstep and real time alike)\n"
                     : "  --stats-file FILE   real-time mode: append each run's statistics to FILE (JSON lines)\n");
  std::exit(rc);
}

inline double parse_double(const char* prog, const char* opt, const char* v, const char* extra,
                           Program who = Program::kPlant) {
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v, &end);
  if (end == v || *end != '\0' || errno != 0 || !std::isfinite(d)) {
    std::fprintf(stderr, "%s: %s: not a finite number: '%s'\n", prog, opt, v);
    usage_exit(prog, extra, 2, who);
  }
  return d;
}

inline Options parse_options(int argc, char** argv, const char* prog, const char* timeout_doc, Program who) {
  const bool drive = who == Program::kDrive;
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s: %s needs a value\n", prog, a.c_str());
        usage_exit(prog, timeout_doc, 2, who);
      }
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      usage_exit(prog, timeout_doc, 0, who);
    } else if (a == "--rig" && drive) {
      std::fprintf(stderr, "%s: --rig: the drive does not read rig files; give it its parameter file with\n"
                           "  --params FILE (feedrig rig up derives one from the rig's [drive] section)\n", prog);
      std::exit(2);
    } else if (a == "--rig") {
      o.rig = value();
    } else if (a == "--params" && drive) {
      o.params = value();
    } else if ((a == "--payload-kg" || a == "--seed") && drive) {
      std::fprintf(stderr, "%s: %s: a plant option (feedrig-plant); the drive has no payload and no noise\n",
                   prog, a.c_str());
      std::exit(2);
    } else if (a == "--lcm-url") {
      o.url = value();
    } else if (a == "--tick-url") {
      o.tick_url = value();
    } else if (a == "--prefix") {
      o.prefix = value();
    } else if (a == "--payload-kg") {
      o.payload_kg = parse_double(prog, "--payload-kg", value(), timeout_doc, who);
      if (!(o.payload_kg >= 0.0 && o.payload_kg <= 1000.0)) {
        std::fprintf(stderr, "%s: --payload-kg: must be in [0, 1000] kg (got %g)\n", prog, o.payload_kg);
        std::exit(2);
      }
      o.have_payload = true;
    } else if (a == "--seed") {
      const double s = parse_double(prog, "--seed", value(), timeout_doc, who);
      if (!(s >= 0.0 && s <= 9007199254740992.0) || s != std::floor(s)) {
        std::fprintf(stderr, "%s: --seed: must be an integer in [0, 2^53] (got %g)\n", prog, s);
        std::exit(2);
      }
      o.seed = static_cast<uint64_t>(s);
    } else if (a == "--realtime-hz") {
      o.realtime_hz = parse_double(prog, "--realtime-hz", value(), timeout_doc, who);
      if (!(o.realtime_hz > 0.0 && o.realtime_hz <= 1.0e6)) {
        std::fprintf(stderr, "%s: --realtime-hz: must be in (0, 1e6] Hz (got %g)\n", prog, o.realtime_hz);
        std::exit(2);
      }
    } else if (a == "--tick-timeout-ms") {
      o.tick_timeout_ms = parse_double(prog, "--tick-timeout-ms", value(), timeout_doc, who);
      if (!(o.tick_timeout_ms >= 0.1 && o.tick_timeout_ms <= 600000.0)) {
        std::fprintf(stderr, "%s: --tick-timeout-ms: must be in [0.1, 600000] ms (got %g)\n", prog,
                     o.tick_timeout_ms);
        std::exit(2);
      }
    } else if (a == "--rt-priority") {
      const double pr = parse_double(prog, "--rt-priority", value(), timeout_doc, who);
      if (!(pr >= 0 && pr <= 99) || pr != std::floor(pr)) {
        std::fprintf(stderr, "%s: --rt-priority: must be an integer in [0, 99] (got %g)\n", prog, pr);
        std::exit(2);
      }
      o.rt_priority = static_cast<int>(pr);
    } else if (a == "--feedback-timeout-ms" && drive) {
      o.feedback_timeout_ms = parse_double(prog, "--feedback-timeout-ms", value(), timeout_doc, who);
      if (!(o.feedback_timeout_ms >= 1.0 && o.feedback_timeout_ms <= 600000.0)) {
        std::fprintf(stderr, "%s: --feedback-timeout-ms: must be in [1, 600000] ms (got %g)\n", prog,
                     o.feedback_timeout_ms);
        std::exit(2);
      }
    } else if (a == "--feedback-timeout-ms") {
      std::fprintf(stderr, "%s: --feedback-timeout-ms: a drive option (feedrig-fw): the drive watches its feedback\n",
                   prog);
      std::exit(2);
    } else if (a == "--stats-file" && !drive) {
      o.rt.stats_file = value();
    } else if (a == "--cpu" || a == "--deadline-us" || a == "--miss-policy") {
      rt::parse_option(prog, a, value(), o.rt);
    } else if (a == "--quiet" || a == "-q") {
      o.quiet = true;
    } else {
      std::fprintf(stderr, "%s: unknown option '%s'\n", prog, a.c_str());
      usage_exit(prog, timeout_doc, 2, who);
    }
  }
  if (!drive && o.rig.empty()) {
    std::fprintf(stderr, "%s: --rig FILE is required\n", prog);
    usage_exit(prog, timeout_doc, 2, who);
  }
  if (o.realtime_hz <= 0.0 && (o.rt.deadline_us > 0.0 || o.rt.miss_policy != rt::MissPolicy::kCount)) {
    std::fprintf(stderr, "%s: --deadline-us and --miss-policy are real-time options: give --realtime-hz HZ too\n",
                 prog);
    std::exit(2);
  }
  if (o.tick_url.empty()) o.tick_url = default_tick_url(o.url);
  if (o.prefix.find_first_of(" \t\n") != std::string::npos) {
    std::fprintf(stderr, "%s: --prefix must not contain white space\n", prog);
    std::exit(2);
  }
  return o;
}

// SCHED_FIFO, locked memory, timer slack and CPU (realtime.hpp): what the process got.
inline rt::Setup apply_rt_priority(const char* prog, const Options& o) {
  return rt::apply(prog, o.rt_priority, o.realtime_hz > 0.0, o.rt.cpu, o.quiet);
}

// ---- a received message --------------------------------------------------------------

// The LCM package of lcm_types/*.lcm (their `package` line).
inline constexpr const char* kTypesPackage = "feedrig_lcm";

// Decodes rb into m. False when it does not decode, with `why` set to the reason both
// programs give (the caller counts it and refuses it: FR_E_ARG / kCodeBadArgument).
template <class M>
bool decode(const lcm::ReceiveBuffer* rb, const std::string& chan, M& m, std::string& why) {
  if (m.decode(rb->data, 0, static_cast<int>(rb->data_size)) >= 0) return true;
  why = "message: " + std::to_string(rb->data_size) + " bytes on channel " + chan + " do not decode as " +
        kTypesPackage + "." + M::getTypeName() + " (wrong type, truncated or corrupt); ignored";
  return false;
}

// ---- what both status messages carry ------------------------------------------------

// The counters both programs keep for `rig status` (lcmt_drive_status from the drive,
// lcmt_sim_reply from the plant: the same field names in both types).
struct PortCounters {
  int64_t decode_errors = 0;     // messages that did not decode (each also refused)
  int64_t requests_refused = 0;  // requests answered with an error code
  int64_t deadline_misses = 0;   // real-time ticks that missed their deadline, since start
};

// Fills the fields both status messages share: the counters, the real-time rate [Hz],
// the tick jitter's p50/p99/max [us] and the scheduling the program runs with.
template <class M, class Setup>
void fill_port_status(M& m, const PortCounters& c, double realtime_hz, const LatencyHistogram& jitter,
                      const Setup& setup) {
  m.decode_errors = c.decode_errors;
  m.requests_refused = c.requests_refused;
  m.realtime_hz = realtime_hz;
  m.deadline_misses = c.deadline_misses;
  m.jitter_p50_us = jitter.quantile_us(0.50);
  m.jitter_p99_us = jitter.quantile_us(0.99);
  m.jitter_max_us = jitter.max_us();
  m.sched = setup.sched();
  m.memory_locked = setup.memory_locked;
  m.cpu = setup.cpu;
}

// Opens LCM or exits 3 with a message that points at the multicast route.
inline void check_lcm(lcm::LCM& lcm, const char* prog, const std::string& url) {
  if (!lcm.good()) {
    std::fprintf(stderr,
                 "%s: cannot open LCM at '%s' (UDP multicast needs a route: as root run\n"
                 "  ip link set lo multicast on && ip route add 239.255.76.67/32 dev lo\n"
                 "see docs/lcm.md)\n",
                 prog, url.c_str());
    std::exit(3);
  }
}

}  // namespace feedrig::lcmport

// feedrig-plant: the plant simulator on Linux, talking LCM, with the simulator
// control. It owns simulated time: paused, except while a RUN asked for by the
// host is in progress. Per tick k of a run it publishes the sensors of tick k,
// waits for the drive's actuation of tick k (nothing else on the critical
// path), then advances the plant one tick holding it (zero-order hold).
//
// Lockstep (default): the next tick starts as soon as the actuation is in.
// Real-time (--realtime-hz HZ): tick k is released at t0 + k/HZ on
// CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME); an actuation that arrives
// after release + deadline (--deadline-us, default one period) is a deadline
// miss: with --miss-policy count (default) counted, the run goes on and the
// schedule is not shifted; with --miss-policy fault the run ends there (DONE,
// ok = false, code kCodeDeadlineMiss), which the drive takes as an external
// fault. Each real-time run's statistics (lateness of the wake-ups, period
// jitter, round trip, misses) are in the replies and, with --stats-file, one
// JSON line per run (docs/realtime.md).
//
// An actuation for an earlier tick is counted (duplicate / stale) and ignored;
// one for a later tick, or none within --tick-timeout-ms, aborts the run with a
// reason (DONE, ok = false).
//
//   feedrig-plant [--link lcm] --rig FILE [--lcm-url URL] [--prefix P] [--payload-kg KG] [--seed N]
//                 [--realtime-hz HZ] [--tick-timeout-ms MS] [--rt-priority N] [--cpu N]
//                 [--deadline-us US] [--miss-policy count|fault] [--stats-file FILE]
//   feedrig-plant --link can --rig FILE [--can-if IF] ...   (the SocketCAN port, can_options.hpp)
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <string>
#include <vector>

#include "feedrig_lcm/lcmt_actuation.hpp"
#include "feedrig_lcm/lcmt_rig_info.hpp"
#include "feedrig_lcm/lcmt_sensors.hpp"
#include "feedrig_lcm/lcmt_sim_control.hpp"
#include "feedrig_lcm/lcmt_sim_reply.hpp"
#include "feedrig/sim/plant.hpp"
#include "feedrig/sim/rig.hpp"
#include "lcm_port.hpp"
#include "link_select.hpp"

namespace feedrig {

// the LCM message types (lcm_types/*.lcm, package feedrig_lcm)
using namespace ::feedrig_lcm;
namespace {

using lcmport::mono_ns;
using lcmport::wall_us;

constexpr const char* kProg = "feedrig-plant";
constexpr double kDefaultTickTimeoutMs = 2000.0;
constexpr int64_t kProgressNs = 250000000;  // a PROGRESS reply about every 0.25 s of a run

class PlantNode {
 public:
  PlantNode(const lcmport::Options& opt, sim::Rig rig, const rt::Setup& setup)
      : opt_(opt), setup_(setup), rig_(std::move(rig)), plant_(rig_.make_plant()), lcm_(opt.url), tick_lcm_(opt.tick_url),
        pub_(lcm_), tick_pub_(tick_lcm_) {
    lcmport::check_lcm(lcm_, kProg, opt.url);
    lcmport::check_lcm(tick_lcm_, kProg, opt.tick_url);
    plant_.reset(opt.seed);
    timeout_ns_ = static_cast<int64_t>(
        (opt.tick_timeout_ms > 0 ? opt.tick_timeout_ms : kDefaultTickTimeoutMs) * 1e6);
    period_ns_ = opt.realtime_hz > 0 ? static_cast<int64_t>(std::llround(1e9 / opt.realtime_hz)) : 0;
    deadline_ns_ = period_ns_ == 0 ? 0
                   : opt.rt.deadline_us > 0 ? static_cast<int64_t>(std::llround(opt.rt.deadline_us * 1e3))
                                            : period_ns_;
    const std::string& p = opt.prefix;
    ch_sensors_ = p + "SENSORS";
    ch_reply_ = p + "SIM_REPLY";
    ch_rig_info_ = p + "RIG_INFO";
    tick_lcm_.subscribe(p + "ACTUATION", &PlantNode::on_actuation, this);
    lcm_.subscribe(p + "SIM_CONTROL", &PlantNode::on_control, this);
  }

  int run() {
    if (!opt_.quiet) {
      std::fprintf(stderr, "%s: ready, rig %s, prefix %s, url %s, tick url %s, %s\n", kProg,
                   rig_.name.c_str(), opt_.prefix.c_str(), opt_.url.c_str(), opt_.tick_url.c_str(),
                   period_ns_ ? ("real-time " + std::to_string(opt_.realtime_hz) + " Hz").c_str()
                              : "lockstep");
    }
    int64_t next_heartbeat = mono_ns();
    while (!lcmport::g_stop) {
      if (run_pending_) {
        run_pending_ = false;
        do_run();
        continue;
      }
      const int rc = lcmport::wait_and_handle2(tick_lcm_, lcm_, 100000000);
      if (rc < 0 && lcmport::g_stop) break;
      const int64_t t = mono_ns();
      if (!run_pending_ && t >= next_heartbeat) {
        reply(0, lcmt_sim_control::STATUS, lcmt_sim_reply::STATUS, true, 0, "");
        next_heartbeat = t + 1000000000;
      }
    }
    if (!opt_.quiet) std::fprintf(stderr, "%s: stopping\n", kProg);
    return 0;
  }

 private:
  // ---- a run ------------------------------------------------------------------------

  void do_run() {
    const int64_t id = run_id_;
    const int64_t n = run_n_;
    running_ = true;
    stop_requested_ = false;
    abort_code_ = 0;
    ticks_run_ = 0;
    stopped_on_fault_ = false;
    rtt_.clear();
    jitter_.clear();
    stats_.clear();
    deadline_misses_run_ = 0;
    const int64_t t_start = mono_ns();
    const int64_t t0 = t_start + (period_ns_ ? 1000000 : 0);  // first release 1 ms ahead
    int64_t next_progress = t_start + kProgressNs;
    int32_t code = 0;
    std::string reason;
    for (int64_t k = 0; k < n; ++k) {
      if (lcmport::g_stop) {
        code = lcmport::kCodeStopped;
        reason = "run: the plant process was asked to stop";
        break;
      }
      if (stop_requested_) {
        code = lcmport::kCodeStopped;
        reason = "run: stopped by a STOP request after " + std::to_string(k) + " ticks";
        break;
      }
      int64_t release = 0;
      if (period_ns_) {
        release = t0 + k * period_ns_;
        rt::sleep_until_ns(release);
        const int64_t woke = mono_ns();
        jitter_.add_ns(woke - release);
        stats_.woke(release, woke, period_ns_);
      }
      const fr_sensors_t s = plant_.sense();
      const int64_t tick = static_cast<int64_t>(plant_.tick());
      msg_.utime = wall_us();
      msg_.epoch = epoch_;
      msg_.run_id = id;
      msg_.tick = tick;
      msg_.ticks_left = n - 1 - k;
      msg_.stop_on_fault = stop_on_fault_;
      msg_.release_ns = release;
      msg_.period_ns = period_ns_;
      msg_.deadline_ns = deadline_ns_;
      msg_.encoder_pos_m = s.encoder_pos_m;
      msg_.current_a = s.current_a;
      msg_.interferometer_m = s.aux_pos_m;
      msg_.bus_voltage_v = s.bus_voltage_v;
      awaited_ = tick;
      got_ = false;
      if (tick == inj_delay_tick_ && inj_delay_us_ > 0) {  // test hook: a stall, as if descheduled
        inj_delay_tick_ = -1;
        ++injected_delays_;
        rt::sleep_until_ns(mono_ns() + inj_delay_us_ * 1000);
      }
      const int64_t t_send = mono_ns();
      if (tick >= inj_drop_from_ && tick < inj_drop_from_ + inj_drop_count_) {
        ++injected_drops_;  // "lost": not published
      } else {
        tick_pub_.publish(ch_sensors_, msg_);
        if (tick == inj_dup_tick_) {
          ++injected_duplicates_;
          tick_pub_.publish(ch_sensors_, msg_);
        }
        if (tick == inj_stale_tick_ && have_prev_) {
          ++injected_duplicates_;
          tick_pub_.publish(ch_sensors_, prev_);
        }
      }
      prev_ = msg_;
      have_prev_ = true;
      const int64_t deadline = t_send + timeout_ns_;
      while (!got_ && abort_code_ == 0 && !lcmport::g_stop) {
        const int64_t now = mono_ns();
        if (now >= deadline) break;
        lcmport::wait_and_handle2(tick_lcm_, lcm_, deadline - now);
      }
      if (abort_code_ != 0) {
        code = abort_code_;
        reason = abort_reason_;
        break;
      }
      if (!got_) {
        if (lcmport::g_stop) continue;  // reported at the top of the loop
        ++actuation_timeouts_;
        code = lcmport::kCodeActuationTimeout;
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "run: no actuation for tick %" PRId64 " within %.4g ms (feedrig-fw not answering, "
                      "or the messages were lost); run aborted after %" PRId64 " ticks",
                      tick, static_cast<double>(timeout_ns_) * 1e-6, k);
        reason = buf;
        break;
      }
      const int64_t t_back = mono_ns();
      rtt_.add_ns(t_back - t_send);
      bool missed = false;
      if (period_ns_ && stats_.answered(tick, t_send, t_back, release, deadline_ns_)) {
        ++counters_.deadline_misses;
        ++deadline_misses_run_;
        missed = true;
      }
      fr_actuation_t a{};
      a.tick = static_cast<uint32_t>(tick);
      a.enable = act_.enable ? 1 : 0;
      a.voltage_cmd_v = act_.voltage_cmd_v;
      a.duty = act_.duty;
      last_enable_ = act_.enable;
      drive_fault_bits_ = act_.fault_bits;
      if (act_.sample_missing) ++actuation_sample_missing_;
      plant_.step(a);
      ticks_run_ = k + 1;
      if (stop_on_fault_ && act_.drive_fault) {
        stopped_on_fault_ = true;
        break;
      }
      if (missed && opt_.rt.miss_policy == rt::MissPolicy::kFault) {
        code = lcmport::kCodeDeadlineMiss;
        char buf[240];
        std::snprintf(buf, sizeof buf,
                      "run: tick %" PRId64 "'s actuation came %.1f us after its release, past the deadline of "
                      "%.1f us (--miss-policy fault); run ended after %" PRId64 " ticks",
                      tick, static_cast<double>(t_back - release) * 1e-3, static_cast<double>(deadline_ns_) * 1e-3,
                      k + 1);
        reason = buf;
        break;
      }
      if (t_back >= next_progress) {
        last_rate_ = rate(t_start, t_back);
        reply(id, lcmt_sim_control::RUN, lcmt_sim_reply::PROGRESS, true, 0, "");
        next_progress = t_back + kProgressNs;
      }
    }
    last_rate_ = rate(t_start, mono_ns());
    running_ = false;
    last_error_ = reason;
    if (period_ns_) {
      const char* end = code == 0 ? (stopped_on_fault_ ? "drive_fault" : "ok")
                        : code == lcmport::kCodeDeadlineMiss ? "deadline_miss"
                        : code == lcmport::kCodeStopped ? "stopped" : "aborted";
      rt::append_line(kProg, opt_.rt.stats_file,
                      stats_.json("lcm", id, opt_.realtime_hz, static_cast<double>(deadline_ns_) * 1e-3,
                                  opt_.rt.miss_policy, setup_, n, end));
    }
    reply(id, lcmt_sim_control::RUN, lcmt_sim_reply::DONE, code == 0, code, reason);
  }

  double rate(int64_t t_start, int64_t t_end) const {
    const double dt = static_cast<double>(t_end - t_start) * 1e-9;
    return dt > 0 ? static_cast<double>(ticks_run_) / dt : 0.0;
  }

  void on_actuation(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    if (!decoded(rb, chan, in_)) return;
    ++actuation_received_;
    const lcmt_actuation& m = in_;
    if (!running_ || got_ || m.epoch != epoch_ || m.run_id != run_id_ || m.tick < awaited_) {
      ++actuation_duplicates_;  // an earlier tick, another run, or already answered
      return;
    }
    if (m.tick > awaited_) {
      ++actuation_out_of_order_;
      abort_code_ = lcmport::kCodeActuationOutOfOrder;
      if (m.sample_missing) {  // the drive timed out waiting for the next sample: ours was lost
        abort_reason_ = "run: no actuation for tick " + std::to_string(awaited_) +
                        " arrived (lost); the drive already stepped tick " + std::to_string(m.tick) +
                        " without its sample; run aborted";
      } else {
        abort_reason_ = "run: actuation for tick " + std::to_string(m.tick) + " while waiting for tick " +
                        std::to_string(awaited_) + " (out of order); run aborted";
      }
      return;
    }
    if (m.tick == inj_drop_act_tick_) {
      inj_drop_act_tick_ = -1;
      ++injected_drops_;
      return;  // "lost"
    }
    act_ = m;
    got_ = true;
  }

  // ---- simulator control ----------------------------------------------------------------

  void on_control(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_sim_control m{};
    if (!decoded(rb, chan, m)) return;
    const bool busy = running_ || run_pending_;
    switch (m.op) {
      case lcmt_sim_control::RESET:
        if (busy) {
          refuse(m, "reset: a run is in progress (STOP it first)");
          return;
        }
        if (m.seed < 0) {
          refuse(m, "seed: must be >= 0 (got " + std::to_string(m.seed) + ")");
          return;
        }
        plant_.reset(static_cast<uint64_t>(m.seed));
        ++epoch_;
        have_prev_ = false;
        reply(m.request_id, m.op, lcmt_sim_reply::DONE, true, 0, "");
        return;
      case lcmt_sim_control::RUN:
        if (busy) {
          refuse(m, "run: a run is in progress");
          return;
        }
        if (m.n_ticks < 0 || m.n_ticks > 4000000000LL) {
          refuse(m, "n_ticks: must be in [0, 4e9] ticks (got " + std::to_string(m.n_ticks) + ")");
          return;
        }
        run_id_ = m.request_id;
        run_n_ = m.n_ticks;
        stop_on_fault_ = m.stop_on_fault;
        run_pending_ = true;  // runs from the main loop, not inside this handler
        ticks_run_ = 0;
        return;
      case lcmt_sim_control::STOP:
        if (running_ || run_pending_) stop_requested_ = true;
        if (run_pending_) {  // never started
          run_pending_ = false;
          reply(run_id_, lcmt_sim_control::RUN, lcmt_sim_reply::DONE, false, lcmport::kCodeStopped,
                "run: stopped by a STOP request before it started");
        }
        reply(m.request_id, m.op, lcmt_sim_reply::DONE, true, 0, "");
        return;
      case lcmt_sim_control::STATUS:
        reply(m.request_id, m.op, lcmt_sim_reply::STATUS, true, 0, "");
        return;
      case lcmt_sim_control::RIG_INFO:
        publish_rig_info(m.request_id);
        return;
      case lcmt_sim_control::INJECT:
        inj_drop_from_ = m.inject_drop_sensors_count > 0 ? m.inject_drop_sensors_from : -1;
        inj_drop_count_ = std::max<int64_t>(0, m.inject_drop_sensors_count);
        inj_drop_act_tick_ = m.inject_drop_actuation_tick;
        inj_dup_tick_ = m.inject_duplicate_sensors_tick;
        inj_stale_tick_ = m.inject_stale_sensors_tick;
        inj_delay_tick_ = m.inject_delay_us > 0 ? m.inject_delay_tick : -1;
        inj_delay_us_ = std::max<int64_t>(0, m.inject_delay_us);
        reply(m.request_id, m.op, lcmt_sim_reply::DONE, true, 0, "");
        return;
      default:
        refuse(m, "op: unknown simulator-control op " + std::to_string(m.op) +
                      " (1 reset, 2 run, 3 stop, 4 status, 5 rig_info, 6 inject)");
    }
  }

  void refuse(const lcmt_sim_control& m, const std::string& reason) {
    ++counters_.requests_refused;
    reply(m.request_id, m.op, lcmt_sim_reply::REFUSED, false, lcmport::kCodeBadArgument, reason);
  }

  void reply(int64_t request_id, int8_t op, int8_t kind, bool ok, int32_t code, const std::string& reason) {
    lcmt_sim_reply r{};
    r.utime = wall_us();
    r.request_id = request_id;
    r.op = op;
    r.kind = kind;
    r.ok = ok;
    r.code = code;
    r.reason = reason;
    r.epoch = epoch_;
    r.tick = static_cast<int64_t>(plant_.tick());
    r.ticks_requested = run_n_;
    r.ticks_run = ticks_run_;
    r.stopped_on_fault = stopped_on_fault_;
    r.last_enable = last_enable_;
    r.drive_fault_bits = drive_fault_bits_;
    r.running = running_ || run_pending_;
    r.actuation_received = actuation_received_;
    r.actuation_duplicates = actuation_duplicates_;
    r.actuation_out_of_order = actuation_out_of_order_;
    r.actuation_timeouts = actuation_timeouts_;
    r.actuation_sample_missing = actuation_sample_missing_;
    lcmport::fill_port_status(r, counters_, opt_.realtime_hz, jitter_, setup_);
    r.injected_drops = injected_drops_;
    r.injected_duplicates = injected_duplicates_;
    r.rtt_p50_us = rtt_.quantile_us(0.50);
    r.rtt_p99_us = rtt_.quantile_us(0.99);
    r.rtt_max_us = rtt_.max_us();
    r.ticks_per_s = last_rate_;
    r.deadline_us = static_cast<double>(deadline_ns_) * 1e-3;
    r.miss_policy = rt::policy_name(opt_.rt.miss_policy);
    r.run_deadline_misses = stats_.misses;
    r.first_miss_tick = stats_.first_miss_tick;
    r.worst_miss_us = stats_.worst_miss_us;
    r.period_jitter_p50_us = stats_.jitter.quantile_us(0.50);
    r.period_jitter_p99_us = stats_.jitter.quantile_us(0.99);
    r.period_jitter_max_us = stats_.jitter.max_us();
    pub_.publish(ch_reply_, r);
  }

  void publish_rig_info(int64_t request_id) {
    lcmt_rig_info m{};
    m.utime = wall_us();
    m.request_id = request_id;
    m.name = rig_.name;
    m.description = rig_.description;
    m.version = rig_.version;
    m.path = rig_.path;
    m.tick_hz = rig_.tick_hz;
    m.payload_kg = rig_.payload_kg;
    static const char* const kinds[] = {"rigid", "flexible", "modal_file"};
    m.mechanics = kinds[static_cast<int>(rig_.mechanics_kind)];
    m.num_drive = static_cast<int32_t>(rig_.drive.size());
    for (const auto& [k, v] : rig_.drive) {
      m.drive_name.push_back(k);
      m.drive_value.push_back(v);
    }
    m.seed = static_cast<int64_t>(opt_.seed);
    m.payload_override_kg = opt_.have_payload ? opt_.payload_kg : std::numeric_limits<double>::quiet_NaN();
    m.realtime_hz = opt_.realtime_hz;
    pub_.publish(ch_rig_info_, m);
  }

  // rb decoded into m, or false once it is counted and refused (undecodable).
  template <class M>
  bool decoded(const lcm::ReceiveBuffer* rb, const std::string& chan, M& m) {
    std::string why;
    if (lcmport::decode(rb, chan, m, why)) return true;
    undecodable(why);
    return false;
  }

  // A message that does not decode: counted, and refused with a reason.
  void undecodable(const std::string& reason) {
    ++counters_.decode_errors;
    ++counters_.requests_refused;
    reply(-1, 0, lcmt_sim_reply::REFUSED, false, lcmport::kCodeBadArgument, reason);
    if (!opt_.quiet) std::fprintf(stderr, "%s: %s\n", kProg, reason.c_str());
  }

  lcmport::Options opt_;
  rt::Setup setup_;
  sim::Rig rig_;
  sim::Plant plant_;
  lcm::LCM lcm_;       // simulator control (--lcm-url)
  lcm::LCM tick_lcm_;  // plant link: sensors out, actuation in (--tick-url)
  lcmport::Publisher pub_, tick_pub_;
  int64_t timeout_ns_ = 0;
  int64_t period_ns_ = 0;
  int64_t deadline_ns_ = 0;
  rt::RunStats stats_;
  std::string ch_sensors_, ch_reply_, ch_rig_info_;

  // run state
  int32_t epoch_ = 0;
  int64_t run_id_ = 0;
  int64_t run_n_ = 0;
  bool stop_on_fault_ = true;
  bool run_pending_ = false;
  bool running_ = false;
  bool stop_requested_ = false;
  int32_t abort_code_ = 0;
  std::string abort_reason_;
  std::string last_error_;
  int64_t ticks_run_ = 0;
  bool stopped_on_fault_ = false;
  int64_t awaited_ = -1;
  bool got_ = false;
  lcmt_sensors msg_{};
  lcmt_sensors prev_{};
  bool have_prev_ = false;
  lcmt_actuation in_{};
  lcmt_actuation act_{};
  bool last_enable_ = false;
  int32_t drive_fault_bits_ = 0;
  double last_rate_ = 0.0;

  // fault injection (tests)
  int64_t inj_drop_from_ = -1, inj_drop_count_ = 0, inj_drop_act_tick_ = -1, inj_dup_tick_ = -1,
          inj_stale_tick_ = -1, inj_delay_tick_ = -1, inj_delay_us_ = 0, injected_delays_ = 0;

  // counters
  int64_t actuation_received_ = 0, actuation_duplicates_ = 0, actuation_out_of_order_ = 0,
          actuation_timeouts_ = 0, actuation_sample_missing_ = 0, injected_drops_ = 0,
          injected_duplicates_ = 0, deadline_misses_run_ = 0;
  lcmport::PortCounters counters_;  // the ones the drive keeps too
  lcmport::LatencyHistogram rtt_, jitter_;
};

}  // namespace
}  // namespace feedrig

extern "C" int feedrig_can_plant_main(int argc, char** argv);  // the SocketCAN port (--link can)

int main(int argc, char** argv) {
  using namespace feedrig;
  std::vector<char*> lcm_argv;
  if (linksel::select(argc, argv, kProg, lcm_argv) == linksel::Link::kCan) return feedrig_can_plant_main(argc, argv);
  const lcmport::Options opt = lcmport::parse_options(
      static_cast<int>(lcm_argv.size()) - 1, lcm_argv.data(), kProg, "a run waits this long for each actuation before aborting (default 2000)",
      lcmport::Program::kPlant);
  lcmport::install_stop_handlers();
  const rt::Setup setup = lcmport::apply_rt_priority(kProg, opt);
  try {
    sim::Rig rig = sim::load_rig_spec(opt.rig);  // a file, or a name in the rig directory found at run time
    if (opt.have_payload) rig = rig.with_payload(opt.payload_kg);
    PlantNode node(opt, std::move(rig), setup);
    return node.run();
  } catch (const sim::RigError& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 1;
  }
}

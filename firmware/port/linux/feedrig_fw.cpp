// feedrig-fw: the firmware on Linux, talking LCM. It steps the C core
// (fr_axis_step) exactly once per sensor message and answers each with an
// actuation for the same tick, and it serves the drive link (parameters by
// name, trace arm and read-back, test moves, enable/disable/clear, status)
// through the shared port::DriveService.
//
// Sequence rules (per plant reset counter `epoch`; a new epoch resynchronises):
//   * sample for the expected tick   -> stepped, answered;
//   * sample for an earlier tick     -> counted (duplicate: the last tick again;
//                                       out of order: older), not stepped, and a
//                                       tick_sequence fault while a run is in progress;
//   * sample for a later tick        -> the ticks in between are stepped as missing
//                                       (counted, the watchdog counts them), then it;
//   * the plant aborts a run (lcmt_sim_reply DONE, ok = false: no actuation in
//     time) -> external fault (a lost link), PWM off;
//   * no sample within --tick-timeout-ms while a run is in progress (the last sample
//     said more would come) -> the tick is stepped as missing (valid = 0) and its
//     actuation published; watchdog_ticks of them in a row latch the watchdog fault
//     (PWM off). While the plant is paused nothing is expected: no ticks, no watchdog.
//   * feedback lost: no sample at all for --feedback-timeout-ms of wall-clock time
//     while samples are expected (the last real sample announced more, and no DONE
//     from the plant since) -> the feedback_lost fault (FR_FAULT_FEEDBACK_LOST, told
//     to the core by the port, which owns the clock), the tick stepped without its
//     sample (PWM off) and published, and a status event on DRIVE_STATUS. In lockstep
//     as in real time: lockstep time may stand still, the wall clock does not.
//
// Parameters: the drive starts from its own storage, the parameter file of
// --params (param_store.hpp; the firmware defaults when the file does not exist
// yet or no --params is given), never from the simulator's rig file; it takes
// new parameters over the link (PARAM_WRITE) and, on STORE_PARAMS, writes the
// set it runs with to the file (atomically), or on RESTORE_DEFAULTS the firmware
// defaults (at its tick), which it then starts with next time.
//
//   feedrig-fw [--link lcm] [--params FILE] [--lcm-url URL] [--prefix P]
//              [--realtime-hz HZ] [--tick-timeout-ms MS] [--feedback-timeout-ms MS]
//              [--rt-priority N] [--cpu N] [--deadline-us US] [--miss-policy count|fault]
//   feedrig-fw --link can [--params FILE] [--can-if IF] ...   (the SocketCAN port, can_options.hpp)
#include <cinttypes>
#include <cstdio>
#include <exception>
#include <string>
#include <utility>
#include <vector>

#include "drive_service.hpp"
#include "feedrig_lcm/lcmt_actuation.hpp"
#include "feedrig_lcm/lcmt_drive_ack.hpp"
#include "feedrig_lcm/lcmt_drive_command.hpp"
#include "feedrig_lcm/lcmt_drive_status.hpp"
#include "feedrig_lcm/lcmt_param_ack.hpp"
#include "feedrig_lcm/lcmt_param_values.hpp"
#include "feedrig_lcm/lcmt_param_write.hpp"
#include "feedrig_lcm/lcmt_sensors.hpp"
#include "feedrig_lcm/lcmt_sim_control.hpp"
#include "feedrig_lcm/lcmt_sim_reply.hpp"
#include "feedrig_lcm/lcmt_test_move.hpp"
#include "feedrig_lcm/lcmt_trace_arm.hpp"
#include "feedrig_lcm/lcmt_trace_chunk.hpp"
#include "feedrig_lcm/lcmt_trace_info.hpp"
#include "feedrig_lcm/lcmt_trace_request.hpp"
#include "lcm_port.hpp"
#include "link_select.hpp"
#include "param_store.hpp"

namespace feedrig {

// the LCM message types (lcm_types/*.lcm, package feedrig_lcm)
using namespace ::feedrig_lcm;
namespace {

using lcmport::mono_ns;
using lcmport::wall_us;
using port::code_refusal;
using port::Refusal;

constexpr const char* kProg = "feedrig-fw";
static_assert(lcmport::kCodeBadArgument == FR_E_ARG, "the plant's reply code of a malformed request");
constexpr double kDefaultTickTimeoutMs = 500.0;
constexpr int32_t kMaxChunk = 8192;

const char* trace_state_name(fr_trace_state_t s) {
  static const char* const kNames[] = {"idle", "armed", "triggered", "done"};
  return static_cast<unsigned>(s) < 4 ? kNames[s] : "?";
}

class FirmwareNode {
 public:
  FirmwareNode(const lcmport::Options& opt, const port::ParamStorage& storage, const fr_params_t& boot,
               const rt::Setup& setup)
      : opt_(opt), setup_(setup), storage_(storage), lcm_(opt.url), tick_lcm_(opt.tick_url), pub_(lcm_), tick_pub_(tick_lcm_) {
    lcmport::check_lcm(lcm_, kProg, opt.url);
    lcmport::check_lcm(tick_lcm_, kProg, opt.tick_url);
    const Refusal r = drive_.init(boot);
    if (!r.ok()) throw port::ParamFileError(storage.path() + ": " + r.reason);
    timeout_ns_ = static_cast<int64_t>(
        (opt.tick_timeout_ms > 0 ? opt.tick_timeout_ms : kDefaultTickTimeoutMs) * 1e6);
    feedback_timeout_ns_ = static_cast<int64_t>(
        (opt.feedback_timeout_ms > 0 ? opt.feedback_timeout_ms : lcmport::kDefaultFeedbackTimeoutMs) * 1e6);
    const std::string& p = opt.prefix;
    ch_sensors_ = p + "SENSORS";
    ch_actuation_ = p + "ACTUATION";
    ch_status_ = p + "DRIVE_STATUS";
    ch_ack_ = p + "DRIVE_ACK";
    ch_param_ack_ = p + "PARAM_ACK";
    ch_param_values_ = p + "PARAM_VALUES";
    ch_trace_info_ = p + "TRACE_INFO";
    ch_trace_chunk_ = p + "TRACE_CHUNK";
    tick_lcm_.subscribe(ch_sensors_, &FirmwareNode::on_sensors, this);
    lcm_.subscribe(p + "PARAM_WRITE", &FirmwareNode::on_param_write, this);
    lcm_.subscribe(p + "DRIVE_COMMAND", &FirmwareNode::on_command, this);
    lcm_.subscribe(p + "TEST_MOVE", &FirmwareNode::on_test_move, this);
    lcm_.subscribe(p + "TRACE_ARM", &FirmwareNode::on_trace_arm, this);
    lcm_.subscribe(p + "TRACE_REQUEST", &FirmwareNode::on_trace_request, this);
    lcm_.subscribe(p + "SIM_REPLY", &FirmwareNode::on_sim_reply, this);
    chunk_.samples.reserve(kMaxChunk);
  }

  int run() {
    if (!opt_.quiet) {
      std::fprintf(stderr, "%s: ready, prefix %s, url %s, tick url %s, tick timeout %.3g ms, feedback timeout %.6g ms\n",
                   kProg, opt_.prefix.c_str(), opt_.url.c_str(), opt_.tick_url.c_str(),
                   static_cast<double>(timeout_ns_) * 1e-6, static_cast<double>(feedback_timeout_ns_) * 1e-6);
    }
    int64_t next_heartbeat = mono_ns();
    while (!lcmport::g_stop) {
      const int64_t now = mono_ns();
      int64_t wait = 100000000;  // idle: wake every 100 ms for the heartbeat and signals
      if (in_run_) wait = std::max<int64_t>(0, last_rx_ns_ + timeout_ns_ - now);
      if (feedback_expected_) wait = std::min(wait, std::max<int64_t>(0, last_sample_ns_ + feedback_timeout_ns_ - now));
      const int rc = lcmport::wait_and_handle2(tick_lcm_, lcm_, wait);
      if (rc < 0 && lcmport::g_stop) break;
      const int64_t t = mono_ns();
      if (feedback_expected_ && t >= last_sample_ns_ + feedback_timeout_ns_) on_feedback_lost(t);
      if (in_run_ && t >= last_rx_ns_ + timeout_ns_) on_sample_timeout(t);
      if (!in_run_ && t >= next_heartbeat) {
        publish_status(0);
        next_heartbeat = t + 1000000000;
      }
    }
    if (!opt_.quiet) std::fprintf(stderr, "%s: stopping\n", kProg);
    return 0;
  }

 private:
  // ---- the tick -------------------------------------------------------------------

  void on_sensors(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    const int64_t rx = mono_ns();
    if (!decoded(rb, chan, sensors_)) return;
    const lcmt_sensors& m = sensors_;
    ++sensors_received_;
    if (!have_epoch_ || m.epoch != epoch_) {  // plant reset: tick numbering restarts
      have_epoch_ = true;
      epoch_ = m.epoch;
      expected_ = m.tick;
    }
    if (m.run_id != run_id_) {  // a new run: its own real-time statistics
      run_id_ = m.run_id;
      jitter_.clear();
      deadline_misses_run_ = 0;
    }
    if (m.tick < expected_) {
      if (m.tick == expected_ - 1) {
        ++sensor_duplicates_;
      } else {
        ++sensor_out_of_order_;
      }
      if (in_run_) sequence_fault();
      return;
    }
    while (m.tick > expected_ && !lcmport::g_stop) {  // ticks skipped: stepped as missing
      ++sensor_gaps_;
      step_missing(false);
    }
    fr_sensors_t s{};
    s.tick = static_cast<uint32_t>(m.tick);
    s.valid = 1;
    s.encoder_pos_m = m.encoder_pos_m;
    s.current_a = m.current_a;
    s.aux_pos_m = m.interferometer_m;
    s.bus_voltage_v = m.bus_voltage_v;
    const uint32_t faults_before = drive_.axis().faults;
    drive_.step(s, act_);
    expected_ = m.tick + 1;
    const fr_axis_t& ax = drive_.axis();
    in_run_ = m.ticks_left > 0 && !(m.stop_on_fault && ax.state == FR_STATE_FAULT);
    run_end_tick_ = m.tick + m.ticks_left;
    stop_on_fault_ = m.stop_on_fault;
    publish_actuation(m.epoch, m.run_id, m.tick, false);
    last_rx_ns_ = rx;
    last_sample_ns_ = rx;
    feedback_expected_ = in_run_;  // a real sample said whether more will come
    if (m.period_ns > 0 && m.release_ns > 0) {
      jitter_.add_ns(rx - m.release_ns);
      const int64_t deadline = m.deadline_ns > 0 ? m.deadline_ns : m.period_ns;
      if (mono_ns() > m.release_ns + deadline) {
        ++counters_.deadline_misses;
        ++deadline_misses_run_;
      }
    }
    if (ax.faults != faults_before) publish_status(0);  // a fault event
  }

  // No sample at all for the feedback time-out while samples were expected: the
  // feedback is lost. The core is told (it has no clock), the tick is stepped
  // without its sample (PWM off) and published, and the fault is reported.
  void on_feedback_lost(int64_t now) {
    const double after_ms = static_cast<double>(now - last_sample_ns_) * 1e-6;
    ++feedback_losses_;
    feedback_lost_after_ms_ = after_ms;
    feedback_expected_ = false;
    fr_axis_raise_fault(&drive_.axis(), FR_FAULT_FEEDBACK_LOST);
    if (!opt_.quiet) {
      std::fprintf(stderr, "%s: no sensor sample for %.1f ms (feedback time-out %.6g ms) while a run was in "
                   "progress, tick %" PRId64 " expected: feedback lost -> fault, PWM off\n", kProg, after_ms,
                   static_cast<double>(feedback_timeout_ns_) * 1e-6, expected_);
    }
    in_run_ = true;  // step this tick without its sample (PWM off) and publish it, then expect nothing more
    step_missing(true);
    in_run_ = false;
    last_rx_ns_ = now;
    publish_status(0);  // the fault event (also when another fault had latched first)
  }

  // No sample for the expected tick in time: the tick passes without one.
  void on_sample_timeout(int64_t now) {
    ++sensor_timeouts_;
    step_missing(true);
    last_rx_ns_ = now;
  }

  void step_missing(bool publish) {
    const uint32_t faults_before = drive_.axis().faults;
    fr_sensors_t s{};
    s.valid = 0;
    drive_.step(s, act_);
    const int64_t tick = expected_;
    ++expected_;
    const fr_axis_t& ax = drive_.axis();
    if (publish) publish_actuation(epoch_, run_id_, tick, true);
    if (ax.state == FR_STATE_FAULT && (stop_on_fault_ || (ax.faults & FR_FAULT_WATCHDOG))) {
      in_run_ = false;  // the plant stops, or nothing is coming: stop expecting samples
    }
    if (ax.faults & FR_FAULT_WATCHDOG) feedback_expected_ = false;  // the loss is reported (once): by the watchdog
    if (expected_ > run_end_tick_) in_run_ = false;
    if (ax.faults != faults_before) publish_status(0);
  }

  void sequence_fault() {
    const uint32_t before = drive_.axis().faults;
    fr_axis_raise_fault(&drive_.axis(), FR_FAULT_SEQUENCE);
    if (stop_on_fault_) in_run_ = false;
    if (drive_.axis().faults != before) publish_status(0);
  }

  void publish_actuation(int32_t epoch, int64_t run_id, int64_t tick, bool missing) {
    const fr_axis_t& ax = drive_.axis();
    out_.utime = wall_us();
    out_.epoch = epoch;
    out_.run_id = run_id;
    out_.tick = tick;
    out_.enable = act_.enable != 0;
    out_.voltage_cmd_v = act_.voltage_cmd_v;
    out_.duty = act_.duty;
    out_.drive_fault = ax.state == FR_STATE_FAULT;
    out_.fault_bits = static_cast<int32_t>(ax.faults);
    out_.sample_missing = missing;
    tick_pub_.publish(ch_actuation_, out_);
  }

  // The plant ended a run (DONE): nothing more is coming.
  void on_sim_reply(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_sim_reply m{};
    if (!decoded(rb, chan, m)) return;
    if (m.kind == lcmt_sim_reply::DONE && m.op == lcmt_sim_control::RUN && m.request_id == run_id_) {
      in_run_ = false;
      feedback_expected_ = false;  // the plant says the run is over: no more samples
      // an aborted run (no actuation reached the plant in time, or out of order) is a
      // lost link: fault, power stage off, until the host clears it
      if (!m.ok && m.code != lcmport::kCodeStopped) {
        const uint32_t before = drive_.axis().faults;
        fr_axis_raise_fault(&drive_.axis(), FR_FAULT_EXTERNAL);
        if (!opt_.quiet) std::fprintf(stderr, "%s: %s -> external fault\n", kProg, m.reason.c_str());
        if (drive_.axis().faults != before) publish_status(0);
      }
    }
  }

  // ---- the drive link ------------------------------------------------------------------

  void on_param_write(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_param_write m{};
    if (!decoded(rb, chan, m)) return;
    ++requests_handled_;
    std::vector<std::pair<std::string, double>> values;
    values.reserve(static_cast<size_t>(m.num_params));
    for (int i = 0; i < m.num_params; ++i) values.emplace_back(m.name[static_cast<size_t>(i)], m.value[static_cast<size_t>(i)]);
    Refusal r;
    if (values.empty()) {
      r.code = FR_E_ARG;
      r.param = "params";
      r.reason = "params: an empty parameter set";
    } else {
      r = drive_.write_params(values);
    }
    if (!r.ok()) ++counters_.requests_refused;
    lcmt_param_ack a{};
    a.utime = wall_us();
    a.request_id = m.request_id;
    a.applied = r.ok();
    a.code = r.code;
    a.param = r.param;
    a.reason = r.reason;
    a.params_applied = drive_.axis().params_applied;
    a.params_refused = drive_.axis().params_refused;
    pub_.publish(ch_param_ack_, a);
  }

  void ack(int64_t request_id, int8_t command, const Refusal& r) {
    if (!r.ok()) ++counters_.requests_refused;
    lcmt_drive_ack a{};
    a.utime = wall_us();
    a.request_id = request_id;
    a.command = command;
    a.ok = r.ok();
    a.code = r.code;
    a.param = r.param;
    a.reason = r.reason;
    pub_.publish(ch_ack_, a);
  }

  void on_command(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_drive_command m{};
    if (!decoded(rb, chan, m)) return;
    ++requests_handled_;
    switch (m.command) {
      case lcmt_drive_command::ENABLE:
        ack(m.request_id, m.command, code_refusal(drive_.enable(), "enable"));
        break;
      case lcmt_drive_command::DISABLE:
        ack(m.request_id, m.command, code_refusal(drive_.disable(), "disable"));
        break;
      case lcmt_drive_command::CLEAR_FAULTS:
        ack(m.request_id, m.command, code_refusal(drive_.clear_faults(), "clear_faults"));
        break;
      case lcmt_drive_command::STATUS:
        publish_status(m.request_id);
        break;
      case lcmt_drive_command::TRACE_INFO:
        publish_trace_info(m.request_id);
        break;
      case lcmt_drive_command::READ_PARAMS:
        publish_params(m.request_id);
        break;
      case lcmt_drive_command::STORE_PARAMS:
      case lcmt_drive_command::RESTORE_DEFAULTS:
        ack(m.request_id, m.command, store(m.command == lcmt_drive_command::STORE_PARAMS));
        break;
      default: {
        Refusal r;
        r.code = FR_E_ARG;
        r.param = "command";
        r.reason = "command: unknown drive command " + std::to_string(m.command) +
                   " (1 enable, 2 disable, 3 clear_faults, 4 status, 5 trace_info, 6 read_params,"
                   " 7 store_params, 8 restore_defaults)";
        ack(m.request_id, m.command, r);
      }
    }
  }

  // STORE_PARAMS: the set the next tick runs with (staged, else active) into the
  // parameter file; RESTORE_DEFAULTS: the firmware defaults at this drive's tick,
  // for its next start (CiA 301 0x1011: defaults apply after a reset). Not during a
  // run: writing a file is no business of the tick.
  Refusal store(bool params) {
    const char* what = params ? "store" : "restore";
    if (in_run_) {
      Refusal r = code_refusal(FR_E_STATE, what);
      r.reason += " (not while a run is in progress)";
      return r;
    }
    const Refusal r = params ? storage_.store(*fr_axis_params(&drive_.axis()))
                             : storage_.restore_defaults(drive_.axis().params.tick_s);
    if (!opt_.quiet) {
      std::fprintf(stderr, "%s: %s\n", kProg,
                   r.ok() ? (std::string(params ? "parameters stored in " : "firmware defaults stored in ") +
                             storage_.path() + (params ? "" : " (they apply at the next start)")).c_str()
                          : r.reason.c_str());
    }
    return r;
  }

  void on_test_move(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_test_move m{};
    if (!decoded(rb, chan, m)) return;
    ++requests_handled_;
    fr_move_t mv{};
    switch (m.kind) {
      case lcmt_test_move::STEP: mv.kind = FR_MOVE_STEP; break;
      case lcmt_test_move::SINE: mv.kind = FR_MOVE_SINE; break;
      case lcmt_test_move::TRAPEZOID: mv.kind = FR_MOVE_TRAPEZOID; break;
      case lcmt_test_move::EXCITE: mv.kind = FR_MOVE_EXCITE; break;
      case lcmt_test_move::SCURVE: mv.kind = FR_MOVE_SCURVE; break;
      default:
        ack(m.request_id, lcmt_drive_ack::START_MOVE, code_refusal(FR_E_ARG, "move.kind"));
        return;
    }
    mv.amplitude_m = m.amplitude_m;
    mv.duration_s = m.duration_s;
    mv.frequency_hz = m.frequency_hz;
    mv.v_max_m_s = m.v_max_m_s;
    mv.a_max_m_s2 = m.a_max_m_s2;
    mv.j_max_m_s3 = m.j_max_m_s3;
    ack(m.request_id, lcmt_drive_ack::START_MOVE, drive_.start_move(mv));
  }

  void on_trace_arm(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_trace_arm m{};
    if (!decoded(rb, chan, m)) return;
    ++requests_handled_;
    Refusal r;
    if (m.decimation < 1 || m.pre_trigger < 0 || m.length < 1) {
      r.code = FR_E_RANGE;
      r.param = "trace";
      r.reason = "trace: decimation >= 1, pre_trigger >= 0 and length >= 1 (got decimation " +
                 std::to_string(m.decimation) + ", pre_trigger " + std::to_string(m.pre_trigger) +
                 ", length " + std::to_string(m.length) + ")";
    } else {
      r = drive_.arm_trace(m.signal, static_cast<uint32_t>(m.decimation),
                           static_cast<uint32_t>(m.pre_trigger), static_cast<uint32_t>(m.length));
    }
    ack(m.request_id, lcmt_drive_ack::ARM_TRACE, r);
  }

  void on_trace_request(const lcm::ReceiveBuffer* rb, const std::string& chan) {
    lcmt_trace_request m{};
    if (!decoded(rb, chan, m)) return;
    ++requests_handled_;
    lcmt_trace_chunk& c = chunk_;
    c.utime = wall_us();
    c.request_id = m.request_id;
    c.channel = m.channel;
    c.first = m.first;
    c.count = 0;
    c.samples.clear();
    c.crc32 = 0;
    c.code = FR_OK;
    c.reason.clear();
    const fr_trace_t& t = drive_.axis().trace;
    fr_trace_info_t info;
    fr_trace_info(&t, &info);
    const std::string have = std::to_string(info.n_channels) + " channel(s) x " +
                             std::to_string(info.n_samples) + " sample(s), state " +
                             trace_state_name(info.state);
    if (m.count < 1 || m.count > kMaxChunk || m.first < 0 || m.channel < 0) {
      c.code = FR_E_RANGE;
      c.reason = "trace: channel >= 0, first >= 0 and count 1.." + std::to_string(kMaxChunk) +
                 " (got channel " + std::to_string(m.channel) + ", first " + std::to_string(m.first) +
                 ", count " + std::to_string(m.count) + "; the capture has " + have + ")";
    } else {
      c.samples.resize(static_cast<size_t>(m.count));
      uint32_t crc = 0;
      const int32_t n = fr_trace_read(&t, static_cast<uint32_t>(m.channel), static_cast<uint32_t>(m.first),
                                      static_cast<uint32_t>(m.count), c.samples.data(), &crc);
      if (n < 0) {
        c.samples.clear();
        c.code = n;
        c.reason = std::string("trace: ") + fr_strerror(n) + " (asked channel " +
                   std::to_string(m.channel) + " samples [" + std::to_string(m.first) + ", " +
                   std::to_string(static_cast<int64_t>(m.first) + m.count) + "); the capture has " +
                   have + ")";
      } else {
        c.count = n;
        c.samples.resize(static_cast<size_t>(n));
        c.crc32 = static_cast<int64_t>(crc);
      }
    }
    if (c.code != FR_OK) ++counters_.requests_refused;
    pub_.publish(ch_trace_chunk_, c);
  }

  void publish_trace_info(int64_t request_id) {
    fr_trace_info_t info;
    fr_trace_info(&drive_.axis().trace, &info);
    lcmt_trace_info m{};
    m.utime = wall_us();
    m.request_id = request_id;
    m.state = trace_state_name(info.state);
    m.num_channels = info.n_channels;
    for (int c = 0; c < info.n_channels; ++c)
      m.channel.emplace_back(fr_signal_name(static_cast<fr_signal_t>(info.signals[c])));
    m.n_samples = static_cast<int32_t>(info.n_samples);
    m.first_tick = info.first_tick;
    m.trigger_tick = info.trigger_tick;
    m.pre_trigger = static_cast<int32_t>(info.pre_trigger);
    m.decimation = static_cast<int32_t>(info.decimation);
    m.tick_s = drive_.axis().params.tick_s;
    pub_.publish(ch_trace_info_, m);
  }

  void publish_params(int64_t request_id) {
    lcmt_param_values m{};
    m.utime = wall_us();
    m.request_id = request_id;
    const fr_params_t* p = fr_axis_params(&drive_.axis());
    const fr_param_desc_t* t = fr_param_table();
    m.num_params = FR_PARAM_COUNT;
    for (int i = 0; i < FR_PARAM_COUNT; ++i) {
      m.name.emplace_back(t[i].name);
      m.unit.emplace_back(t[i].unit);
      m.value.push_back(fr_param_get(p, &t[i]));
    }
    pub_.publish(ch_param_values_, m);
  }

  void publish_status(int64_t request_id) {
    const port::DriveStatus s = drive_.status();
    lcmt_drive_status m{};
    m.utime = wall_us();
    m.request_id = request_id;
    m.tick = s.tick;
    m.state = static_cast<int8_t>(s.state);
    m.state_name = fr_state_name(s.state);
    m.fault_bits = static_cast<int32_t>(s.faults);
    m.fault_names = port::fault_names(s.faults);
    m.num_faults = static_cast<int32_t>(m.fault_names.size());
    m.first_fault_bit = static_cast<int32_t>(s.first_fault);
    m.first_fault = s.first_fault ? fr_fault_name(s.first_fault) : "";
    m.limit_bits = static_cast<int32_t>(s.limits_seen);
    m.limit_names = port::limit_names(s.limits_seen);
    m.num_limits = static_cast<int32_t>(m.limit_names.size());
    m.limit_ticks = s.limit_ticks;
    m.ticks_run = s.ticks_run;
    m.moves_done = s.moves_done;
    m.missing_samples = s.missing_total;
    m.params_applied = s.params_applied;
    m.params_refused = s.params_refused;
    m.trace_state = trace_state_name(s.trace_state);
    m.in_run = in_run_;
    m.epoch = epoch_;
    m.run_id = run_id_;
    m.sensors_received = sensors_received_;
    m.sensor_duplicates = sensor_duplicates_;
    m.sensor_out_of_order = sensor_out_of_order_;
    m.sensor_gaps = sensor_gaps_;
    m.sensor_timeouts = sensor_timeouts_;
    lcmport::fill_port_status(m, counters_, opt_.realtime_hz, jitter_, setup_);
    m.requests_handled = requests_handled_;
    m.jitter_samples = jitter_.count();
    m.feedback_timeout_ms = static_cast<double>(feedback_timeout_ns_) * 1e-6;
    m.feedback_expected = feedback_expected_;
    m.feedback_losses = feedback_losses_;
    m.feedback_lost_after_ms = feedback_lost_after_ms_;
    m.run_deadline_misses = deadline_misses_run_;
    pub_.publish(ch_status_, m);
  }

  // rb decoded into m, or false once it is counted and refused (undecodable).
  template <class M>
  bool decoded(const lcm::ReceiveBuffer* rb, const std::string& chan, M& m) {
    std::string why;
    if (lcmport::decode(rb, chan, m, why)) return true;
    undecodable(chan, why);
    return false;
  }

  // A message that does not decode: counted, and refused with a reason.
  void undecodable(const std::string& chan, const std::string& why) {
    ++counters_.decode_errors;
    ++counters_.requests_refused;
    Refusal r;
    r.code = FR_E_ARG;
    r.param = "message";
    r.reason = why;
    if (chan == opt_.prefix + "PARAM_WRITE") {
      lcmt_param_ack a{};
      a.utime = wall_us();
      a.request_id = -1;
      a.applied = false;
      a.code = r.code;
      a.param = r.param;
      a.reason = r.reason;
      a.params_applied = drive_.axis().params_applied;
      a.params_refused = drive_.axis().params_refused;
      pub_.publish(ch_param_ack_, a);
    } else {
      --counters_.requests_refused;  // ack() counts it
      ack(-1, lcmt_drive_ack::UNDECODABLE, r);
    }
    if (!opt_.quiet) std::fprintf(stderr, "%s: %s\n", kProg, r.reason.c_str());
  }

  lcmport::Options opt_;
  rt::Setup setup_;
  port::ParamStorage storage_;
  lcm::LCM lcm_;       // drive link + simulator replies (--lcm-url)
  lcm::LCM tick_lcm_;  // plant link: sensors in, actuation out (--tick-url)
  lcmport::Publisher pub_, tick_pub_;
  port::DriveService drive_;
  int64_t timeout_ns_ = 0;
  std::string ch_sensors_, ch_actuation_, ch_status_, ch_ack_, ch_param_ack_, ch_param_values_,
      ch_trace_info_, ch_trace_chunk_;

  // per-tick storage, reused (no allocation on the tick path)
  lcmt_sensors sensors_{};
  lcmt_actuation out_{};
  fr_actuation_t act_{};
  lcmt_trace_chunk chunk_{};

  // sequence
  bool have_epoch_ = false;
  int32_t epoch_ = 0;
  int64_t run_id_ = 0;
  int64_t expected_ = 0;
  int64_t run_end_tick_ = 0;
  bool in_run_ = false;
  bool stop_on_fault_ = true;
  int64_t last_rx_ns_ = 0;
  // feedback watch (wall clock): the last real sample, and whether more are expected
  int64_t feedback_timeout_ns_ = 0;
  int64_t last_sample_ns_ = 0;
  bool feedback_expected_ = false;
  int64_t feedback_losses_ = 0;
  double feedback_lost_after_ms_ = 0.0;

  // counters
  int64_t sensors_received_ = 0, sensor_duplicates_ = 0, sensor_out_of_order_ = 0, sensor_gaps_ = 0,
          sensor_timeouts_ = 0, requests_handled_ = 0, deadline_misses_run_ = 0;
  lcmport::PortCounters counters_;  // the ones the plant keeps too
  lcmport::LatencyHistogram jitter_;
};

}  // namespace
}  // namespace feedrig

extern "C" int feedrig_can_fw_main(int argc, char** argv);  // the SocketCAN port (--link can)

int main(int argc, char** argv) {
  using namespace feedrig;
  std::vector<char*> lcm_argv;
  if (linksel::select(argc, argv, kProg, lcm_argv) == linksel::Link::kCan) return feedrig_can_fw_main(argc, argv);
  const lcmport::Options opt = lcmport::parse_options(
      static_cast<int>(lcm_argv.size()) - 1, lcm_argv.data(), kProg,
      "a run's missing-sample timeout: a tick without its sample after MS counts as missing (default 500)",
      lcmport::Program::kDrive);
  lcmport::install_stop_handlers();
  const rt::Setup setup = lcmport::apply_rt_priority(kProg, opt);
  try {
    const port::ParamStorage storage(opt.params);
    bool stored = false;
    const fr_params_t boot = storage.boot(&stored);
    if (!opt.quiet) {
      std::fprintf(stderr, "%s: parameters: %s\n", kProg,
                   stored ? ("stored in " + opt.params).c_str()
                          : opt.params.empty() ? "the firmware defaults (no --params: nothing is stored)"
                                               : ("the firmware defaults (" + opt.params + " holds none yet)").c_str());
    }
    FirmwareNode node(opt, storage, boot, setup);
    return node.run();
  } catch (const port::ParamFileError& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 1;
  }
}

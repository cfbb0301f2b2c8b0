// feedrig-plant --link can: the plant simulator on a SocketCAN bus, with the
// simulator control. It owns simulated time: paused, except while a RUN asked
// for by the host (SIM_CONTROL 0x6D0) is in progress. Per tick k of a run it
// sends SYNC(k) and its sensor PDO for tick k in one batch, waits for the
// drive's actuation PDO for tick k, then advances the plant one tick holding
// it. An actuation for an earlier tick is counted and ignored; one for a later
// tick or another epoch, or none within --tick-timeout-ms, ends the run with a
// reason (SIM_REPLY status). It is also a CANopen NMT slave (boot-up,
// heartbeat, node 2 by default) so the drive can watch it. With --can-mode classic
// the sensor PDO and SIM_STATUS go out as classic segments and the actuation PDO
// is reassembled from its segments (co_seg_*, co_link.h): a refused or incomplete
// actuation counts as a malformed one.
//
// Real time (--realtime-hz HZ, docs/realtime.md): tick k's SYNC and sensor PDO go out at
// t0 + k/HZ (absolute clock_nanosleep); an actuation later than release + deadline
// (--deadline-us, default one period) is a miss: counted (--miss-policy count) or the end of
// the run (fault: SIM_REPLY status CO_SIMR_DEADLINE_MISS; the drive, left without its next
// SYNC, faults when its tick timeout finds the run stalled). Each run's statistics go to
// --stats-file (JSON lines).
//
// SYNC following (--sync external): a foreign master (a PLC, a CNC, a CiA 402 master) produces
// the SYNC and this plant sends none: each tick of a run starts at the master's next SYNC (the
// plant advances one tick per SYNC; between runs the SYNCs pass it by). With --sync-period-us
// P a SYNC later than the previous one + P + the deadline (--deadline-us, default P) is a miss,
// handled by --miss-policy as in real time; no SYNC within --tick-timeout-ms ends the run
// (SIM_REPLY status CO_SIMR_SYNC_TIMEOUT). All of it is in wait_for_sync().
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>

#include "can_options.hpp"
#include "co_link.h"
#include "feedrig/sim/plant.hpp"
#include "feedrig/sim/rig.hpp"
#include "socketcan.hpp"

namespace feedrig::canport {
namespace {

constexpr const char* kProg = "feedrig-plant";

struct Injection {
  uint8_t kind = CO_INJ_CLEAR;
  uint32_t tick = 0;
};

class PlantNode {
 public:
  PlantNode(const Options& o, sim::Rig rig)
      : o_(o), rig_(std::move(rig)), plant_(rig_.make_plant()) {
    node_ = static_cast<uint8_t>(o.node_id ? o.node_id : CO_DEFAULT_PLANT_NODE);
    drive_ = static_cast<uint8_t>(o.peer_node ? o.peer_node : CO_DEFAULT_DRIVE_NODE);
    timeout_us_ = static_cast<uint64_t>((o.tick_timeout_ms > 0 ? o.tick_timeout_ms : 2000.0) * 1000.0);
    hb_us_ = static_cast<uint64_t>(o.heartbeat_ms * 1000.0);
    plant_.reset(o.seed);
    sock_ = std::make_unique<CanSocket>(
        o.can_if,
        filters(o), true,
        !o.classic);
    co_seg_rx_init(&act_seg_, CO_ID_TPDO1 + drive_, CO_ACTUATION_PDO_LEN);
  }

  // The frames this node reads; with --sync external the master's SYNC too.
  std::vector<can_filter> filters(const Options& o) const {
    std::vector<can_filter> f{exact(CO_ID_NMT), exact(CO_ID_SIM_CONTROL), exact(CO_ID_TPDO1 + drive_)};
    if (o.sync_external) f.push_back(exact(CO_ID_SYNC));
    return f;
  }

  int run() {
    send_heartbeat(0x00);  // boot-up
    nmt_ = 127;
    next_hb_ = mono_us() + hb_us_;
    if (!o_.quiet) {
      std::fprintf(stderr, "%s: rig %s, CANopen node %d on %s (drive node %d), %s, actuation timeout %.0f ms%s\n",
                   kProg, rig_.name.c_str(), node_, o_.can_if.c_str(), drive_,
                   o_.sync_external ? "following the master's SYNC"
                   : o_.realtime_hz > 0 ? ("real time " + std::to_string(o_.realtime_hz) + " Hz").c_str() : "lockstep",
                   timeout_us_ / 1000.0,
                   o_.classic ? ", classic CAN: PDOs as segments" : "");
    }
    while (!g_stop) {
      const uint64_t now = mono_us();
      const int64_t wait = hb_us_ ? static_cast<int64_t>(next_hb_ > now ? next_hb_ - now : 0) : 100000;
      if (sock_->wait(wait) < 0 && g_stop) break;
      sock_->receive([&](const co_frame_t& f) { idle_frame(f); }, [&](BusEvent) { ++st_.bus_errors; });
      heartbeat(mono_us());
    }
    if (!o_.quiet) std::fprintf(stderr, "%s: stopping\n", kProg);
    return 0;
  }

 private:
  void send_heartbeat(uint8_t state) {
    co_frame_t f{};
    f.id = CO_ID_HEARTBEAT + node_;
    f.len = 1;
    f.data[0] = state;
    if (sock_->send(f) != 0) ++st_.bus_errors;
  }
  void heartbeat(uint64_t now) {
    if (hb_us_ && now >= next_hb_) {
      send_heartbeat(nmt_);
      next_hb_ = now + hb_us_;
    }
  }
  // Queues an FD-layout plant-link frame: as it is, or (classic) as its segments.
  // skip: the index of a segment not to queue (CO_SEG_MAX: none).
  void queue_pdo(const co_frame_t& f, unsigned skip = CO_SEG_MAX) {
    if (!o_.classic) {
      sock_->queue(f);
      return;
    }
    co_frame_t seg[CO_SEG_MAX];
    const uint8_t n = co_seg_split(&f, seg);
    for (uint8_t i = 0; i < n; ++i) {
      if (i != skip) sock_->queue(seg[i]);
    }
  }
  // An actuation frame outside the wait for one: counted once per PDO (its first segment).
  bool first_of_pdo(const co_frame_t& f) const { return !o_.classic || f.fd || f.len == 0 || (f.data[0] & CO_SEG_INDEX_MASK) == 0; }

  void reply(const co_sim_control_t& c, uint8_t status, uint8_t kind, uint32_t ticks) {
    co_sim_reply_t r{c.op, c.seq, status, kind, ticks};
    co_frame_t f;
    co_sim_reply_encode(&r, &f);
    if (sock_->send(f) != 0) ++st_.bus_errors;
  }

  void nmt(const co_frame_t& f) {
    if (f.len != 2 || f.fd) {
      ++st_.frames_malformed;
      return;
    }
    if (f.data[1] != 0 && f.data[1] != node_) return;
    switch (f.data[0]) {
      case 0x01: nmt_ = 5; break;
      case 0x02: nmt_ = 4; break;
      case 0x80: nmt_ = 127; break;
      case 0x81:
      case 0x82:
        nmt_ = 127;
        send_heartbeat(0x00);
        break;
      default: ++st_.frames_malformed; break;
    }
  }

  void idle_frame(const co_frame_t& f) {
    if (f.id == CO_ID_SYNC) return;  // SYNC following: the master's SYNC while no run is in progress
    if (f.id == CO_ID_NMT) {
      nmt(f);
      return;
    }
    if (f.id != CO_ID_SIM_CONTROL) {
      if (f.id == CO_ID_TPDO1 + drive_u()) {
        if (first_of_pdo(f)) ++st_.actuation_stale;  // an answer after its run ended
      }
      else ++st_.frames_malformed;
      return;
    }
    co_sim_control_t c{};
    if (co_sim_control_decode(&f, &c) != 0) {
      ++st_.frames_malformed;
      c.op = f.len > 0 ? f.data[0] : 0;
      c.seq = f.len > 1 ? f.data[1] : 0;
      reply(c, CO_SIMR_REFUSED, CO_SIMR_DONE, 0);
      return;
    }
    switch (c.op) {
      case CO_SIM_RESET:
        plant_.reset(c.arg);
        ++epoch_;
        reply(c, CO_SIMR_OK, CO_SIMR_DONE, 0);
        break;
      case CO_SIM_RUN:
        if (nmt_ == 4) {  // STOPPED
          reply(c, CO_SIMR_REFUSED, CO_SIMR_DONE, 0);
          break;
        }
        do_run(c);
        break;
      case CO_SIM_STOP: reply(c, CO_SIMR_OK, CO_SIMR_DONE, 0); break;
      case CO_SIM_STATUS: {
        st_.tick = static_cast<uint32_t>(plant_.tick());
        st_.epoch = epoch_;
        st_.running = 0;
        co_frame_t s;
        co_sim_status_encode(&st_, &s);
        queue_pdo(s);
        if (sock_->send_queued() != 0) ++st_.bus_errors;
        reply(c, CO_SIMR_OK, CO_SIMR_DONE, 0);
        break;
      }
      case CO_SIM_INJECT:
        if (c.kind == CO_INJ_CLEAR) {
          n_inj_ = 0;
        } else if (c.kind == CO_INJ_DROP_SEGMENT && !o_.classic) {  // no segments on an FD bus
          reply(c, CO_SIMR_REFUSED, CO_SIMR_DONE, 0);
          break;
        } else if (n_inj_ < kMaxInj) {
          inj_[n_inj_++] = Injection{c.kind, c.arg};
        } else {
          reply(c, CO_SIMR_REFUSED, CO_SIMR_DONE, 0);
          break;
        }
        reply(c, CO_SIMR_OK, CO_SIMR_DONE, 0);
        break;
      default: break;
    }
  }
  uint32_t drive_u() const { return drive_; }

  // ---- SYNC following (--sync external) ------------------------------------------------------

  void note_sync(const co_frame_t& f) {
    sync_pending_ = true;
    sync_ns_ = rt::now_ns();
    sync_counter_ = f.len == 1 ? f.data[0] : 0;
  }

  // Waits for the master's SYNC that starts the next tick (one may already have come). A SYNC
  // later than the previous one + period + deadline (--sync-period-us given) is a miss:
  // counted, or (--miss-policy fault) the end of the run; none within the tick timeout ends it.
  uint8_t wait_for_sync(const co_sim_control_t& c, uint32_t ran, bool& stop_requested) {
    const int64_t period = static_cast<int64_t>(std::llround(o_.sync_period_us * 1e3));
    const int64_t deadline = o_.rt.deadline_us > 0 ? static_cast<int64_t>(std::llround(o_.rt.deadline_us * 1e3))
                                                   : period;
    const int64_t expected = have_sync_ && period > 0 ? last_sync_ns_ + period : 0;
    const int64_t late_at = expected ? expected + deadline : 0;
    const int64_t give_up = rt::now_ns() + static_cast<int64_t>(timeout_us_) * 1000;
    bool late = false;
    while (!sync_pending_ && !g_stop) {
      heartbeat(mono_us());  // the drive watches this node while the master is slow
      const int64_t now = rt::now_ns();
      if (now >= give_up) return CO_SIMR_SYNC_TIMEOUT;
      if (late_at && !late && now > late_at) {
        late = true;
        if (stats_.late_sync(now - late_at) && o_.rt.miss_policy == rt::MissPolicy::kFault) return CO_SIMR_DEADLINE_MISS;
      }
      int64_t until = late_at && !late ? std::min(give_up, late_at + 1000) : give_up;
      if (hb_us_) until = std::min(until, static_cast<int64_t>(next_hb_) * 1000);  // mono_us and now_ns: one clock
      if (sock_->wait((until - now) / 1000 + 1) <= 0) continue;
      sock_->receive(
          [&](const co_frame_t& f) {
            if (f.id == CO_ID_SYNC) {
              note_sync(f);
            } else if (f.id == CO_ID_SIM_CONTROL) {
              co_sim_control_t cc{};
              if (co_sim_control_decode(&f, &cc) == 0 && cc.op == CO_SIM_STOP) {
                stop_requested = true;
                reply(cc, CO_SIMR_OK, CO_SIMR_DONE, ran);
              } else {
                reply(cc, CO_SIMR_REFUSED, CO_SIMR_DONE, ran);
              }
            } else if (f.id == CO_ID_NMT) {
              nmt(f);
            } else if (f.id == CO_ID_TPDO1 + drive_u() && first_of_pdo(f)) {
              ++st_.actuation_stale;
            }
          },
          [&](BusEvent) { ++st_.bus_errors; });
    }
    (void)c;
    if (stop_requested) return CO_SIMR_STOPPED;
    if (g_stop) return CO_SIMR_STOPPED;
    sync_pending_ = false;
    if (late) stats_.late_sync_came(sync_ns_ - late_at);
    if (expected) stats_.woke(expected, sync_ns_, period);
    last_sync_ns_ = sync_ns_;
    have_sync_ = true;
    return CO_SIMR_OK;
  }

  bool injected(uint8_t kind, uint32_t tick) {
    for (int i = 0; i < n_inj_; ++i) {
      if (inj_[i].kind == kind && inj_[i].tick == tick) {
        ++st_.injected;
        return true;
      }
    }
    return false;
  }

  void do_run(const co_sim_control_t& c) {
    const uint32_t n = c.arg;
    const bool stop_on_fault = (c.flags & CO_SIM_FLAG_STOP_ON_FAULT) != 0;
    uint32_t ran = 0;
    uint8_t status = CO_SIMR_OK;
    bool stop_requested = false;
    const uint64_t t0 = mono_us();
    uint64_t next_progress = t0 + 250000;
    const int64_t period_ns = o_.sync_external ? static_cast<int64_t>(std::llround(o_.sync_period_us * 1e3))
                              : o_.realtime_hz > 0 ? static_cast<int64_t>(std::llround(1e9 / o_.realtime_hz)) : 0;
    const int64_t deadline_ns = o_.rt.deadline_us > 0 ? static_cast<int64_t>(std::llround(o_.rt.deadline_us * 1e3))
                                                      : period_ns;
    const int64_t rt0 = rt::now_ns() + 1000000;  // the first release 1 ms ahead
    stats_.clear();
    int64_t release = 0, t_send = 0;
    sync_pending_ = false;
    have_sync_ = false;
    co_frame_t prev_sensor{};
    bool have_prev = false;
    for (uint32_t k = 0; k < n && status == CO_SIMR_OK; ++k) {
      const uint32_t tick = static_cast<uint32_t>(plant_.tick());
      const fr_sensors_t s = plant_.sense();
      co_sensor_pdo_t p{};
      p.tick = tick;
      p.ticks_left = n - 1 - k;
      p.epoch = epoch_;
      p.flags = stop_on_fault ? CO_SENSOR_STOP_ON_FAULT : 0;
      p.sync_counter = co_sync_counter(tick);
      p.run_id = c.seq;
      p.encoder_pos_m = s.encoder_pos_m;
      p.current_a = s.current_a;
      p.aux_pos_m = s.aux_pos_m;
      p.bus_voltage_v = s.bus_voltage_v;
      if (n_inj_ != 0 && injected(CO_INJ_DELAY, tick)) {  // test hook: a stall, as if descheduled
        rt::sleep_until_ns(rt::now_ns() + static_cast<int64_t>(CO_INJ_DELAY_US) * 1000);
      }
      if (o_.sync_external) {
        status = wait_for_sync(c, ran, stop_requested);
        if (status != CO_SIMR_OK) break;
        release = sync_ns_;  // the PDO keeps the tick's own counter (co_sensor_decode checks it)
      } else if (period_ns) {
        release = rt0 + static_cast<int64_t>(k) * period_ns;
        rt::sleep_until_ns(release);
        stats_.woke(release, rt::now_ns(), period_ns);
      }
      co_frame_t sync{};
      sync.id = CO_ID_SYNC;
      sync.len = 1;
      sync.data[0] = p.sync_counter;
      co_frame_t sensor;
      co_sensor_encode(&p, node_, &sensor);
      if (!o_.sync_external) sock_->queue(sync);
      const bool dropped = n_inj_ != 0 && injected(CO_INJ_DROP_SENSOR, tick);
      if (n_inj_ == 0) {
        queue_pdo(sensor);
      } else if (!dropped && !o_.classic) {
        co_frame_t out = sensor;
        if (injected(CO_INJ_MALFORMED, tick)) out.len = 20;
        if (injected(CO_INJ_CLASSIC, tick)) {
          out.fd = 0;
          out.len = 8;
        }
        sock_->queue(out);
        if (injected(CO_INJ_DUPLICATE, tick)) sock_->queue(out);
        if (have_prev && injected(CO_INJ_STALE_SENSOR, tick)) sock_->queue(prev_sensor);
      } else if (!dropped) {  // classic: the same faults on segments
        co_frame_t seg[CO_SEG_MAX];
        const uint8_t nseg = co_seg_split(&sensor, seg);
        if (injected(CO_INJ_MALFORMED, tick)) seg[2].len = 5;  // one segment truncated
        if (injected(CO_INJ_CLASSIC, tick)) {
          sock_->queue(sensor);  // the one FD frame instead (cannot leave an MTU-16 bus)
        } else {
          const unsigned skip = injected(CO_INJ_DROP_SEGMENT, tick) ? 3u : CO_SEG_MAX;
          for (uint8_t i = 0; i < nseg; ++i) {
            if (i != skip) sock_->queue(seg[i]);
          }
        }
        if (injected(CO_INJ_DUPLICATE, tick)) queue_pdo(sensor);
        if (have_prev && injected(CO_INJ_STALE_SENSOR, tick)) queue_pdo(prev_sensor);
      }
      prev_sensor = sensor;
      have_prev = true;
      const uint64_t now0 = mono_us();
      if (hb_us_ && now0 >= next_hb_) {
        co_frame_t hb{};
        hb.id = CO_ID_HEARTBEAT + node_;
        hb.len = 1;
        hb.data[0] = nmt_;
        sock_->queue(hb);
        next_hb_ = now0 + hb_us_;
      }
      t_send = rt::now_ns();
      if (const int err = sock_->send_queued(); err != 0) {
        ++st_.bus_errors;
        if (!o_.quiet && st_.bus_errors <= 10)
          std::fprintf(stderr, "%s: tick %" PRIu32 ": send on %s: %s (the tick's frames are lost)\n", kProg, tick,
                       o_.can_if.c_str(), std::strerror(err));
      }
      // wait for the actuation of this tick
      const uint64_t deadline = mono_us() + timeout_us_;
      bool got = false;
      co_actuation_pdo_t a{};
      const bool drop_act = n_inj_ != 0 && injected(CO_INJ_DROP_ACTUATION, tick);
      if (co_seg_rx_flush(&act_seg_)) ++st_.actuation_bad;  // classic: a previous answer left incomplete
      while (!got && status == CO_SIMR_OK && !g_stop) {
        const uint64_t now = mono_us();
        if (now >= deadline) {
          ++st_.actuation_timeouts;
          status = CO_SIMR_ACT_TIMEOUT;
          break;
        }
        if (sock_->wait(static_cast<int64_t>(deadline - now)) <= 0) continue;
        sock_->receive(
            [&](const co_frame_t& f) {
              if (f.id == CO_ID_SYNC) {  // SYNC following: the next tick's SYNC, already
                note_sync(f);
                return;
              }
              if (got || status != CO_SIMR_OK) {
                if (f.id == CO_ID_TPDO1 + drive_u() && first_of_pdo(f)) ++st_.actuation_stale;
                return;
              }
              if (f.id == CO_ID_TPDO1 + drive_u()) {
                co_frame_t whole = f;
                if (o_.classic) {  // reassemble; a refused segment is a malformed actuation
                  const co_seg_result_t rc = co_seg_rx_push(&act_seg_, &f, &whole);
                  if (rc == CO_SEG_MORE || rc == CO_SEG_IGNORED) return;
                  if (rc != CO_SEG_DONE) {
                    ++st_.actuation_bad;
                    return;
                  }
                }
                co_actuation_pdo_t x{};
                if (co_actuation_decode(&whole, drive_, &x) != 0) {
                  ++st_.actuation_bad;
                  return;
                }
                if (x.epoch != epoch_) {
                  ++st_.actuation_bad;
                  return;
                }
                if (x.tick < tick) {
                  ++st_.actuation_stale;
                  return;
                }
                if (x.tick > tick) {
                  ++st_.actuation_bad;
                  status = CO_SIMR_ACT_BAD;
                  return;
                }
                if (drop_act) return;  // as if lost on the bus
                a = x;
                got = true;
                ++st_.actuation_received;
              } else if (f.id == CO_ID_SIM_CONTROL) {
                co_sim_control_t cc{};
                if (co_sim_control_decode(&f, &cc) == 0 && cc.op == CO_SIM_STOP) {
                  stop_requested = true;
                  reply(cc, CO_SIMR_OK, CO_SIMR_DONE, ran);
                } else {
                  reply(cc, CO_SIMR_REFUSED, CO_SIMR_DONE, ran);  // a run is in progress
                }
              } else if (f.id == CO_ID_NMT) {
                nmt(f);
              }
            },
            [&](BusEvent) { ++st_.bus_errors; });
      }
      if (!got) break;
      const bool missed = period_ns && stats_.answered(tick, t_send, rt::now_ns(), release, deadline_ns);
      if (a.flags & CO_ACT_MISSING) ++st_.actuation_missing;
      fr_actuation_t act{};
      act.tick = a.tick;
      act.enable = (a.flags & CO_ACT_ENABLE) ? 1 : 0;
      act.voltage_cmd_v = a.voltage_cmd_v;
      act.duty = a.duty;
      plant_.step(act);
      ++ran;
      if (stop_on_fault && (a.flags & CO_ACT_FAULT)) status = CO_SIMR_STOPPED_FAULT;
      else if (stop_requested) status = CO_SIMR_STOPPED;
      else if (missed && o_.rt.miss_policy == rt::MissPolicy::kFault) status = CO_SIMR_DEADLINE_MISS;
      const uint64_t now = mono_us();
      if (now >= next_progress) {
        reply(c, CO_SIMR_OK, CO_SIMR_PROGRESS, ran);
        next_progress = now + 250000;
      }
    }
    const double dt = static_cast<double>(mono_us() - t0) * 1e-6;
    st_.ticks_per_s = dt > 0 ? ran / dt : 0.0;
    st_.last_status = status;
    if (period_ns || o_.sync_external) {
      static const char* const kEnd[] = {"ok", "refused", "aborted", "aborted", "drive_fault", "stopped",
                                         "deadline_miss", "sync_timeout"};
      rt::append_line(kProg, o_.rt.stats_file,
                      stats_.json(o_.sync_external ? "can-sync" : "can", c.seq,
                                  o_.sync_external ? (o_.sync_period_us > 0 ? 1e6 / o_.sync_period_us : 0.0)
                                                   : o_.realtime_hz, static_cast<double>(deadline_ns) * 1e-3,
                                  o_.rt.miss_policy, setup_, n, status <= 7 ? kEnd[status] : "?"));
    }
    reply(c, status, CO_SIMR_DONE, ran);
  }

  Options o_;
  sim::Rig rig_;
  sim::Plant plant_;
  std::unique_ptr<CanSocket> sock_;
  uint8_t node_ = CO_DEFAULT_PLANT_NODE, drive_ = CO_DEFAULT_DRIVE_NODE;
  uint8_t nmt_ = 0;
  uint16_t epoch_ = 0;
  uint64_t timeout_us_ = 0, hb_us_ = 0, next_hb_ = 0;
  static constexpr int kMaxInj = 16;
  Injection inj_[kMaxInj];
  int n_inj_ = 0;
  co_sim_status_t st_{};
  co_seg_rx_t act_seg_{};
  rt::RunStats stats_;
  // SYNC following
  bool sync_pending_ = false, have_sync_ = false;
  int64_t sync_ns_ = 0, last_sync_ns_ = 0;
  uint8_t sync_counter_ = 0;

 public:
  rt::Setup setup_;
};

}  // namespace

int plant_main(int argc, char** argv) {
  const Options o = parse(argc, argv, kProg, "drive");
  install_stop_handlers();
  const rt::Setup setup = rt::apply(kProg, o.rt_priority, o.realtime_hz > 0, o.rt.cpu, o.quiet);
  try {
    sim::Rig rig = sim::load_rig_spec(o.rig);  // a file, or a name in the rig directory found at run time
    if (o.have_payload) rig = rig.with_payload(o.payload_kg);
    PlantNode node(o, std::move(rig));
    node.setup_ = setup;
    return node.run();
  } catch (const CanError& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 3;
  } catch (const sim::RigError& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", kProg, e.what());
    return 1;
  }
}

}  // namespace feedrig::canport

extern "C" int feedrig_can_plant_main(int argc, char** argv) { return feedrig::canport::plant_main(argc, argv); }

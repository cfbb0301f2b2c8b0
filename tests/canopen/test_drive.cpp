// The drive node: NMT, heartbeat, SDO (expedited, segmented, block), abort
// codes, the parameter table mapping, CiA 402, EMCY, and the plant link.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>

#include "harness.hpp"
#include "rigid_plant.hpp"

using cotest::Harness;

TEST_CASE("boot-up, heartbeat and NMT states", "[canopen][nmt]") {
  Harness h;
  auto boot = h.take(0x701);
  REQUIRE(boot.size() == 1);
  CHECK(boot[0].data[0] == 0x00);
  CHECK(h.d().nmt == CO_NMT_PRE_OPERATIONAL);
  h.advance_us(350000);  // 100 ms heartbeat
  auto hb = h.take(0x701);
  CHECK(hb.size() == 3);
  CHECK(hb.back().data[0] == 127);
  h.nmt(0x01, 1);
  CHECK(h.d().nmt == CO_NMT_OPERATIONAL);
  CHECK(h.take(0x281).size() == 1);  // statusword on entering OPERATIONAL
  h.nmt(0x01, 5);                    // another node: ignored
  h.nmt(0x02, 0);                    // all nodes: stopped
  CHECK(h.d().nmt == CO_NMT_STOPPED);
  // no SDO while stopped
  co_frame_t req = Harness::frame(0x601, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0});
  h.rx(req);
  CHECK(h.take(0x581).empty());
  h.nmt(0x80, 1);
  CHECK(h.d().nmt == CO_NMT_PRE_OPERATIONAL);
  // reset node: boot-up again, parameters back to the boot set
  REQUIRE(h.download_f64(0x2005, 0, 100.0) == 0);
  h.nmt(0x81, 1);
  CHECK(h.take(0x701).size() == 1);
  CHECK(h.upload_f64(0x2005, 0) == Approx(208.333));
  // malformed NMT: counted, ignored
  h.rx(Harness::frame(0x000, {0x01}));
  CHECK(h.d().n.malformed == 1);
  CHECK(h.d().nmt == CO_NMT_PRE_OPERATIONAL);
}

TEST_CASE("SDO expedited, segmented and block upload", "[canopen][sdo]") {
  Harness h;
  CHECK(h.upload_uint(0x1000, 0) == 0x00020192u);
  CHECK(h.upload_uint(0x1014, 0) == 0x81u);
  const cotest::SdoResult name = h.upload(0x1008, 0);
  CHECK(std::string(name.data.begin(), name.data.end()) == "feedrig drive");
  CHECK(h.upload_f64(0x60F6, 1) == 13.453);
  CHECK(h.upload_uint(0x60F6, 0) == 2);
  CHECK(h.upload_uint(0x6502, 0) == 0x000103A5u);  // pp, pv, homing, csp; bit 16 the test move
  CHECK(static_cast<int8_t>(h.upload_uint(0x6060, 0)) == CO_MODE_TEST_MOVE);
  const cotest::SdoResult blk = h.block_upload(0x1008, 0);
  CHECK(std::string(blk.data.begin(), blk.data.end()) == "feedrig drive");
  SECTION("toggle error aborts") {
    uint8_t init[8] = {0x40, 0x08, 0x10, 0, 0, 0, 0, 0};
    h.sdo_request(init);
    uint8_t seg[8] = {0x70, 0, 0, 0, 0, 0, 0, 0};  // toggle 1 first: wrong
    const co_frame_t r = h.sdo_request(seg);
    CHECK(r.data[0] == 0x80);
    CHECK(co_get_u32(r.data + 4) == CO_ABORT_TOGGLE);
  }
  SECTION("an abandoned transfer times out") {
    uint8_t init[8] = {0x40, 0x08, 0x10, 0, 0, 0, 0, 0};
    h.sdo_request(init);
    h.advance_us(CO_DEFAULT_SDO_TIMEOUT_US - 1000);  // a slow client: still waited for
    CHECK(h.take(0x581).empty());
    h.advance_us(2000);
    auto r = h.take(0x581);
    REQUIRE(r.size() == 1);
    CHECK(co_get_u32(r[0].data + 4) == CO_ABORT_TIMEOUT);
  }
  SECTION("unknown command specifier") {
    uint8_t bad[8] = {0xE0, 0, 0x10, 0, 0, 0, 0, 0};
    CHECK(co_get_u32(h.sdo_request(bad).data + 4) == CO_ABORT_COMMAND);
  }
}

namespace {
co_frame_t sdo_frame(std::initializer_list<uint8_t> bytes) {
  co_frame_t f = Harness::frame(0x601, bytes);
  f.len = 8;
  return f;
}
}  // namespace

TEST_CASE("SDO server timeout: 5 s by default, configurable, back to idle after an abort", "[canopen][sdo]") {
  co_drive_config_t def;
  co_drive_config_defaults(&def);
  CHECK(def.sdo_timeout_us == CO_DEFAULT_SDO_TIMEOUT_US);
  CHECK(CO_DEFAULT_SDO_TIMEOUT_US == 5000000u);  // the host's default per-request timeout (CanLink timeout_s)

  co_drive_config_t cfg = def;
  cfg.sdo_timeout_us = 200000u;
  Harness h(&cfg);
  // block upload of 0x1008 ("feedrig drive", 13 bytes) in blocks of one segment: each needs an ack
  uint8_t init[8] = {0xA4, 0x08, 0x10, 0, 1, 0, 0, 0};
  const co_frame_t ir = h.sdo_request(init);
  REQUIRE((ir.data[0] & 0xE3) == 0xC2);
  h.rx(sdo_frame({0xA3, 0, 0, 0, 0, 0, 0, 0}));  // start: the first block (one segment) goes out
  REQUIRE(h.take(0x581).size() == 1);
  CHECK(co_drive_next_deadline_us(&h.d()) <= h.now() + cfg.sdo_timeout_us);

  SECTION("a block not acknowledged within the configured timeout is aborted; the server is idle") {
    h.advance_us(cfg.sdo_timeout_us - 1000);  // not yet
    CHECK(h.take(0x581).empty());
    h.advance_us(2000);
    auto r = h.take(0x581);
    REQUIRE(r.size() == 1);
    CHECK(r[0].data[0] == 0x80);
    CHECK(co_get_u16(r[0].data + 1) == 0x1008);
    CHECK(co_get_u32(r[0].data + 4) == CO_ABORT_TIMEOUT);
    CHECK(h.d().sdo.state == 0u);
    CHECK(h.d().n.sdo_aborts == 1u);
    // nothing more is pending for the SDO server, and nothing more is sent
    h.advance_us(10u * cfg.sdo_timeout_us);
    CHECK(h.take(0x581).empty());
    // the client's late acknowledgement does not resume the transfer
    uint8_t late[8] = {0xA2, 1, 1, 0, 0, 0, 0, 0};
    CHECK(co_get_u32(h.sdo_request(late).data + 4) == CO_ABORT_COMMAND);
    CHECK(h.d().sdo.state == 0u);
    // and the re-request is served whole
    const cotest::SdoResult again = h.block_upload(0x1008, 0, 1);
    REQUIRE(again.abort == 0u);
    CHECK(std::string(again.data.begin(), again.data.end()) == "feedrig drive");
  }
  SECTION("each acknowledgement restarts the timeout") {
    h.advance_us(cfg.sdo_timeout_us * 3 / 4);
    h.rx(sdo_frame({0xA2, 1, 1, 0, 0, 0, 0, 0}));  // ack: the second (last) block goes out
    REQUIRE(h.take(0x581).size() == 1);
    h.advance_us(cfg.sdo_timeout_us * 3 / 4);  // 1.5 timeouts since the start: still alive
    CHECK(h.take(0x581).empty());
    h.rx(sdo_frame({0xA2, 1, 1, 0, 0, 0, 0, 0}));
    auto end = h.take(0x581);
    REQUIRE(end.size() == 1);
    CHECK((end[0].data[0] & 0xE3) == 0xC1);  // end of the upload
    h.rx(sdo_frame({0xA1, 0, 0, 0, 0, 0, 0, 0}));
    CHECK(h.d().sdo.state == 0u);
    CHECK(h.d().n.sdo_aborts == 0u);
  }
  SECTION("a client abort puts the server back to idle at once, silently") {
    h.rx(sdo_frame({0x80, 0x08, 0x10, 0, 0x00, 0x00, 0x04, 0x05}));  // 0x05040000 from the client
    CHECK(h.take(0x581).empty());
    CHECK(h.d().sdo.state == 0u);
    h.advance_us(10u * cfg.sdo_timeout_us);
    CHECK(h.take(0x581).empty());  // no timeout abort follows
    CHECK(h.d().n.sdo_aborts == 0u);
    CHECK(h.upload_uint(0x1000, 0) == 0x00020192u);
  }
}

TEST_CASE("every written value is range-checked against the firmware table", "[canopen][sdo]") {
  Harness h;
  const fr_params_t before = h.ax().params;
  // gains in the standard parameter-set objects
  CHECK(h.download_f64(0x60F9, 1, 300.0) == 0);
  CHECK(fr_axis_params(&h.ax())->kv == 300.0);
  CHECK(h.download_f64(0x60FB, 1, 150.0) == 0);
  CHECK(fr_axis_params(&h.ax())->kp == 150.0);
  CHECK(h.upload_f64(0x2005, 0) == 150.0);  // same parameter, manufacturer object
  // too high, too low (the low end of a time constant is excluded), NaN, inf where none is allowed
  const uint32_t refused0 = h.ax().params_refused;
  CHECK(h.download_f64(0x60FB, 1, 1.0e6) == CO_ABORT_VALUE_HIGH);
  CHECK(h.download_f64(0x60F6, 2, 0.0) == CO_ABORT_VALUE_LOW);
  CHECK(h.download_f64(0x60F6, 2, -1.0) == CO_ABORT_VALUE_LOW);
  CHECK(h.download_f64(0x2001, 0, std::nan("")) == CO_ABORT_VALUE);
  CHECK(h.download_f64(0x2005, 0, HUGE_VAL) == CO_ABORT_VALUE_HIGH);
  CHECK(h.ax().params_refused == refused0 + 5);
  CHECK(h.d().last_code == FR_E_NAN);
  CHECK(fr_axis_params(&h.ax())->kp == 150.0);  // unchanged
  // off by infinity is allowed where the table says so
  CHECK(h.download_f64(0x2016, 0, HUGE_VAL) == 0);
  CHECK(h.download_f64(0x2016, 0, 0.002) == 0);
  CHECK(fr_axis_params(&h.ax())->following_error_m == 0.002);
  // integer parameters are UNSIGNED32
  CHECK(h.download_u32(0x2019, 0, 0) == CO_ABORT_VALUE_LOW);
  CHECK(h.download_u32(0x2019, 0, 50) == 0);
  // length mismatch, missing object and sub-index, read-only
  CHECK(h.download_u32(0x2005, 0, 1) == CO_ABORT_LENGTH);
  CHECK(h.download_f64(0x2019, 0, 5.0) == CO_ABORT_LENGTH);
  CHECK(h.download_u32(0x2999, 0, 1) == CO_ABORT_NO_OBJECT);
  CHECK(h.upload(0x5555, 0).abort == CO_ABORT_NO_OBJECT);
  CHECK(h.upload(0x60F6, 9).abort == CO_ABORT_NO_SUB);
  CHECK(h.download_u16(0x6041, 0, 1) == CO_ABORT_READ_ONLY);
  CHECK(h.download_u32(0x1000, 0, 1) == CO_ABORT_READ_ONLY);
  // mode out of range, move value out of range
  CHECK(h.download_u8(0x6060, 0, 2) == CO_ABORT_VALUE);  // velocity mode: not supported
  CHECK(h.download_f64(0x2200, 2, 11.0) == CO_ABORT_VALUE_HIGH);
  CHECK(h.download_u8(0x2300, 1, 9) == CO_ABORT_VALUE_HIGH);
  // state: the tick period may change only while disabled
  h.operational();
  REQUIRE(h.enable_operation() == 0);
  fwtest::RigidPlant plant(before.tick_s);
  auto a = h.tick(plant.sense(), 10);  // the enable takes effect at the first tick
  REQUIRE(a);
  CHECK(h.ax().state == FR_STATE_ENABLED);
  CHECK(h.download_f64(0x201A, 0, 1e-4) == CO_ABORT_STATE);
  CHECK(h.d().last_code == FR_E_STATE);
  CHECK(h.d().last_param == FR_P_TICK_S);
}

TEST_CASE("parameter transaction: one atomic set", "[canopen][sdo]") {
  Harness h;
  REQUIRE(h.download_u8(0x2100, 1, 1) == 0);
  CHECK(h.download_f64(0x2017, 0, 0.5) == 0);   // travel_min 0.5 ...
  CHECK(h.download_f64(0x2018, 0, 0.2) == 0);   // ... above travel_max: each in range
  CHECK(fr_axis_params(&h.ax())->travel_min_m == -HUGE_VAL);  // nothing staged yet
  const uint32_t refused = h.ax().params_refused;
  CHECK(h.download_u8(0x2100, 2, 1) == CO_ABORT_PARAM_INCOMPATIBLE);
  CHECK(h.d().last_code == FR_E_INCONSISTENT);
  CHECK(h.ax().params_refused == refused + 1);
  CHECK(fr_axis_params(&h.ax())->travel_min_m == -HUGE_VAL);
  // a consistent set is staged whole
  REQUIRE(h.download_u8(0x2100, 1, 1) == 0);
  CHECK(h.download_f64(0x2017, 0, -0.5) == 0);
  CHECK(h.download_f64(0x2018, 0, 0.5) == 0);
  CHECK(h.download_f64(0x60F6, 1, 20.0) == 0);
  CHECK(h.download_u8(0x2100, 2, 1) == 0);
  CHECK(fr_axis_params(&h.ax())->travel_min_m == -0.5);
  CHECK(fr_axis_params(&h.ax())->ki == 20.0);
  // a bad value inside a transaction refuses the set and closes it
  REQUIRE(h.download_u8(0x2100, 1, 1) == 0);
  CHECK(h.download_f64(0x60F6, 1, -1.0) == CO_ABORT_VALUE_LOW);
  CHECK(h.download_u8(0x2100, 2, 1) == CO_ABORT_STATE);
}

namespace {

// Runs the same step test through the node (SDO + PDOs) and directly through
// the core, returning both traces.
struct Runs {
  std::vector<double> node, direct;
};

Runs step_both(uint32_t n_ticks) {
  Runs out;
  co_drive_config_t cfg;
  co_drive_config_defaults(&cfg);
  {
    Harness h(&cfg);
    h.operational();
    REQUIRE(h.download_u8(0x2300, 1, 2) == 0);
    REQUIRE(h.download_u8(0x2300, 2, FR_SIG_ENCODER_M) == 0);
    REQUIRE(h.download_u8(0x2300, 3, FR_SIG_U_CMD_V) == 0);
    REQUIRE(h.download_u32(0x2300, 12, n_ticks) == 0);
    REQUIRE(h.download_u8(0x2300, 13, 1) == 0);
    REQUIRE(h.download_f64(0x2200, 2, 0.01) == 0);
    REQUIRE(h.download_f64(0x2200, 6, n_ticks * cfg.boot_params.tick_s) == 0);
    REQUIRE(h.enable_operation() == 0);
    REQUIRE(h.download_u16(0x6040, 0, 0x1F) == 0);  // bit 4: start the move
    fwtest::RigidPlant plant(cfg.boot_params.tick_s);
    for (uint32_t k = 0; k < n_ticks; ++k) {
      auto a = h.tick(plant.sense(), n_ticks - 1 - k);
      REQUIRE(a);
      REQUIRE(a->tick == k);
      fr_actuation_t act{};
      act.tick = a->tick;
      act.enable = (a->flags & CO_ACT_ENABLE) ? 1 : 0;
      act.voltage_cmd_v = a->voltage_cmd_v;
      act.duty = a->duty;
      plant.step(act);
    }
    CHECK(h.ax().moves_done == 1);
    CHECK(h.upload_uint(0x2301, 1) == FR_TRACE_DONE);
    CHECK(h.upload_uint(0x2301, 3) == n_ticks);
    REQUIRE(h.download_u8(0x2302, 1, 0) == 0);
    REQUIRE(h.download_u32(0x2302, 2, 0) == 0);
    REQUIRE(h.download_u32(0x2302, 3, n_ticks) == 0);
    const cotest::SdoResult blk = h.block_upload(0x2302, 4, 127, 5);  // one segment lost: retransmitted
    REQUIRE(blk.abort == 0);
    REQUIRE(blk.data.size() == n_ticks * 8 + 4);
    for (uint32_t i = 0; i < n_ticks; ++i) out.node.push_back(co_get_f64(blk.data.data() + 8 * i));
    const uint32_t crc = co_get_u32(blk.data.data() + 8 * n_ticks);
    CHECK(crc == fr_crc32_f64(0, out.node.data(), out.node.size()));
    CHECK(h.upload_uint(0x2302, 5) == crc);
    // segmented upload of a window gives the same bytes
    REQUIRE(h.download_u32(0x2302, 2, 3) == 0);
    REQUIRE(h.download_u32(0x2302, 3, 4) == 0);
    const cotest::SdoResult seg = h.upload(0x2302, 4);
    REQUIRE(seg.data.size() == 36);
    CHECK(std::memcmp(seg.data.data(), blk.data.data() + 24, 32) == 0);
    // a window outside the capture
    REQUIRE(h.download_u32(0x2302, 2, n_ticks - 1) == 0);
    CHECK(h.upload(0x2302, 4).abort == CO_ABORT_VALUE);
  }
  {
    auto ax = std::make_unique<fr_axis_t>();
    fr_axis_init(ax.get(), &cfg.boot_params);
    fr_trace_config_t tc{};
    tc.n_channels = 2;
    tc.signals[0] = FR_SIG_ENCODER_M;
    tc.signals[1] = FR_SIG_U_CMD_V;
    tc.decimation = 1;
    tc.length = n_ticks;
    REQUIRE(fr_axis_trace_arm(ax.get(), &tc) == FR_OK);
    fr_axis_enable(ax.get());
    fr_move_t m{};
    m.kind = FR_MOVE_STEP;
    m.amplitude_m = 0.01;
    m.duration_s = n_ticks * cfg.boot_params.tick_s;
    REQUIRE(fr_axis_start_move(ax.get(), &m) == FR_OK);
    fwtest::RigidPlant plant(cfg.boot_params.tick_s);
    for (uint32_t k = 0; k < n_ticks; ++k) {
      const fr_sensors_t s = plant.sense();
      fr_actuation_t act{};
      fr_axis_step(ax.get(), &s, &act);
      plant.step(act);
    }
    out.direct.resize(n_ticks);
    uint32_t crc = 0;
    REQUIRE(fr_trace_read(&ax->trace, 0, 0, n_ticks, out.direct.data(), &crc) == static_cast<int32_t>(n_ticks));
  }
  return out;
}

}  // namespace

TEST_CASE("a step over the node equals the core bit for bit; trace by block upload", "[canopen][lockstep]") {
  const Runs r = step_both(600);
  REQUIRE(r.node.size() == r.direct.size());
  CHECK(std::memcmp(r.node.data(), r.direct.data(), 8 * r.node.size()) == 0);
  CHECK(r.node.back() > 0.005);  // it moved
}

TEST_CASE("CiA 402 state machine and statusword", "[canopen][402]") {
  Harness h;
  h.operational();
  h.take(0x281);
  auto sw = [&] { return static_cast<uint16_t>(h.upload_uint(0x6041, 0)); };
  CHECK((sw() & 0x4F) == 0x40);  // switch on disabled
  REQUIRE(h.download_u16(0x6040, 0, 0x06) == 0);
  CHECK((sw() & 0x6F) == 0x21);
  auto tp = h.take(0x281);
  REQUIRE(tp.size() == 1);  // the statusword TPDO on the change
  CHECK((co_get_u16(tp[0].data) & 0x6F) == 0x21);
  REQUIRE(h.download_u16(0x6040, 0, 0x07) == 0);
  CHECK((sw() & 0x6F) == 0x23);
  REQUIRE(h.download_u16(0x6040, 0, 0x0F) == 0);
  CHECK((sw() & 0x6F) == 0x27);
  CHECK(h.ax().enable_requested == 1);
  // the move needs a duration: refused, nothing changes
  CHECK(h.download_u16(0x6040, 0, 0x1F) == CO_ABORT_VALUE);
  CHECK(h.d().controlword == 0x0F);
  // quick stop, then disable voltage
  REQUIRE(h.download_u16(0x6040, 0, 0x0B) == 0);
  CHECK((sw() & 0x6F) == 0x07);
  CHECK(h.ax().enable_requested == 0);
  REQUIRE(h.download_u16(0x6040, 0, 0x00) == 0);
  CHECK((sw() & 0x4F) == 0x40);
  // a fault: FAULT, EMCY with the code, fault reset on the rising edge of bit 7
  fr_axis_raise_fault(&h.ax(), FR_FAULT_OVERCURRENT);
  h.download_u16(0x6040, 0, 0x00);  // any access notices
  CHECK((sw() & 0x4F) == 0x08);
  auto em = h.emcy_codes();
  REQUIRE(em.size() == 1);
  CHECK(em[0] == CO_EMCY_OVERCURRENT);
  CHECK(h.upload_uint(0x603F, 0) == CO_EMCY_OVERCURRENT);
  CHECK((h.upload_uint(0x1001, 0) & 0x03) == 0x03);
  CHECK(h.upload_uint(0x1003, 0) == 1);
  CHECK(h.upload_uint(0x1003, 1) == CO_EMCY_OVERCURRENT);
  CHECK(h.enable_operation() == 0);  // ignored in FAULT (no transition)
  CHECK((sw() & 0x4F) == 0x08);
  REQUIRE(h.download_u16(0x6040, 0, 0x80) == 0);
  CHECK((sw() & 0x4F) == 0x40);
  CHECK(h.ax().state == FR_STATE_DISABLED);
  em = h.emcy_codes();
  REQUIRE(em.size() == 1);
  CHECK(em[0] == CO_EMCY_NONE);  // error reset
}

namespace {
void enabled_run(Harness& h, fwtest::RigidPlant& plant, uint32_t ticks, uint32_t total) {
  for (uint32_t k = 0; k < ticks; ++k) {
    auto a = h.tick(plant.sense(), total - 1 - k);
    REQUIRE(a);
    fr_actuation_t act{};
    act.enable = (a->flags & CO_ACT_ENABLE) ? 1 : 0;
    act.voltage_cmd_v = a->voltage_cmd_v;
    plant.step(act);
  }
}
}  // namespace

TEST_CASE("a diverged axis reaches the host as fault bit 7 and EMCY 0x8500", "[canopen][faults]") {
  Harness h;
  h.operational();
  h.emcy_codes();
  fr_axis_raise_fault(&h.ax(), FR_FAULT_DIVERGED);
  h.download_u16(0x6040, 0, 0x00);  // any access notices
  const auto em = h.emcy_codes();
  REQUIRE(em.size() == 1);
  CHECK(em[0] == CO_EMCY_DIVERGED);
  CHECK(h.upload_uint(0x603F, 0) == CO_EMCY_DIVERGED);
  CHECK((h.upload_uint(0x1001, 0) & 0x21) == 0x21);  // generic + device profile
  CHECK(h.upload_uint(0x2400, 2) == (1u << 7));       // the fault bits the host names ("diverged")
  CHECK(h.upload_uint(0x2400, 3) == FR_FAULT_DIVERGED);
}

TEST_CASE("plant link faults: lost, stale, malformed, stalled, heartbeat, bus-off", "[canopen][faults]") {
  Harness h;
  h.operational();
  REQUIRE(h.enable_operation() == 0);
  fwtest::RigidPlant plant(h.cfg_.boot_params.tick_s);
  enabled_run(h, plant, 5, 100);
  REQUIRE(h.ax().state == FR_STATE_ENABLED);
  h.emcy_codes();

  SECTION("a SYNC without its sensor PDO, then the next SYNC") {
    h.sync(5);
    h.sync(6);  // tick 5's sample never came
    auto a = h.actuation();
    REQUIRE(a);
    CHECK(a->tick == 5);
    CHECK((a->flags & CO_ACT_MISSING) != 0);
    CHECK((a->flags & CO_ACT_ENABLE) == 0);  // PWM off on that tick
    CHECK((a->flags & CO_ACT_FAULT) != 0);
    CHECK(h.ax().faults & FR_FAULT_SEQUENCE);
    CHECK(h.d().n.sensor_lost == 1);
    const auto em = h.emcy_codes();
    REQUIRE(em.size() == 1);
    CHECK(em[0] == CO_EMCY_PROTOCOL);
  }
  SECTION("a SYNC without its sensor PDO times out") {
    h.sync(5);
    h.advance_us(300000);
    auto a = h.actuation();
    REQUIRE(a);
    CHECK((a->flags & CO_ACT_MISSING) != 0);
    CHECK(h.d().n.tick_timeouts == 1);
    CHECK(h.ax().state == FR_STATE_FAULT);
  }
  SECTION("a gap in the tick numbers") {
    fr_sensors_t s = plant.sense();
    s.tick = 8;
    h.sync(8);
    h.rx(h.sensor_frame(s, 50));
    CHECK(h.d().n.sensor_lost == 3);
    CHECK(h.ax().faults & FR_FAULT_SEQUENCE);
  }
  SECTION("a stale (late or duplicate) sensor PDO") {
    fr_sensors_t s = plant.sense();
    s.tick = 3;
    h.rx(h.sensor_frame(s, 50));
    CHECK(h.d().n.sensor_stale == 1);
    CHECK(h.ax().state == FR_STATE_FAULT);
    CHECK(h.emcy_codes() == std::vector<uint16_t>{CO_EMCY_PROTOCOL});
    CHECK(h.upload_uint(0x2401, 16) == CO_CAUSE_STALE);
  }
  SECTION("a malformed sensor PDO") {
    co_frame_t f = h.sensor_frame(plant.sense(), 50);
    f.len = 20;
    h.sync(5);
    h.rx(f);
    CHECK(h.d().n.malformed == 1);
    CHECK(h.ax().state == FR_STATE_FAULT);
    CHECK(h.emcy_codes() == std::vector<uint16_t>{CO_EMCY_PDO_LENGTH});
    f.fd = 0;
    f.len = 8;
    h.rx(f);  // classic frame on the sensor id
    CHECK(h.d().n.malformed == 2);
  }
  SECTION("a malformed SYNC") {
    h.rx(Harness::frame(CO_ID_SYNC, {1, 2}));
    CHECK(h.emcy_codes() == std::vector<uint16_t>{CO_EMCY_SYNC_LENGTH});
  }
  SECTION("the plant stalls in a run") {
    h.advance_us(300000);
    CHECK(h.ax().state == FR_STATE_FAULT);
    CHECK(h.upload_uint(0x2401, 16) == CO_CAUSE_STALLED);
  }
  SECTION("the plant's heartbeat stops") {
    h.rx(Harness::frame(0x702, {5}));
    enabled_run(h, plant, 1, 100);
    h.advance_us(100000);
    CHECK(h.ax().state != FR_STATE_FAULT);
    // ticks keep the run alive; only the heartbeat goes quiet
    for (int i = 0; i < 12; ++i) {
      enabled_run(h, plant, 1, 100);
      h.advance_us(100000);
    }
    CHECK(h.ax().state == FR_STATE_FAULT);
    CHECK(h.d().n.heartbeat_timeouts == 1);
    CHECK(h.emcy_codes().back() == CO_EMCY_HEARTBEAT);
  }
  SECTION("bus-off: fault, nothing sent, EMCY when back") {
    co_drive_bus_event(&h.d(), CO_BUS_OFF, h.now());
    h.drain();
    CHECK(h.ax().state == FR_STATE_FAULT);
    h.sent().clear();
    h.advance_us(300000);
    CHECK(h.sent().empty());  // not even the heartbeat
    co_drive_bus_event(&h.d(), CO_BUS_RESTARTED, h.now());
    h.drain();
    CHECK(h.emcy_codes() == std::vector<uint16_t>{CO_EMCY_BUS_OFF});
  }
  SECTION("error passive: warning and EMCY, no fault") {
    co_drive_bus_event(&h.d(), CO_BUS_ERROR_PASSIVE, h.now());
    h.drain();
    CHECK(h.ax().state == FR_STATE_ENABLED);
    CHECK(h.emcy_codes() == std::vector<uint16_t>{CO_EMCY_ERROR_PASSIVE});
    CHECK((h.upload_uint(0x6041, 0) & 0x80) != 0);
  }
  SECTION("NMT stop while enabled faults the drive") {
    h.nmt(0x02, 1);
    CHECK(h.ax().state == FR_STATE_FAULT);
  }
}

TEST_CASE("CSP: the target position is followed from the next SYNC", "[canopen][402]") {
  Harness h;
  h.operational();
  REQUIRE(h.download_u8(0x6060, 0, static_cast<uint8_t>(CO_MODE_CSP)) == 0);
  CHECK(static_cast<int8_t>(h.upload_uint(0x6061, 0)) == CO_MODE_CSP);
  REQUIRE(h.enable_operation() == 0);
  fwtest::RigidPlant plant(h.cfg_.boot_params.tick_s);
  enabled_run(h, plant, 2, 10000);
  co_frame_t t{};
  t.id = 0x401;  // RPDO3: 0x607A, INTEGER32 in user units (1 um by default), synchronous
  t.len = 4;
  co_put_u32(t.data, 2000u);
  h.rx(t);
  CHECK(h.d().p.target_pos == 0);  // applied at the SYNC, not before
  enabled_run(h, plant, 4000, 10000);
  CHECK(h.d().p.target_pos == 2000);
  CHECK(plant.position_m() == Approx(0.002).margin(1e-5));
  CHECK(std::abs(static_cast<int32_t>(h.upload_uint(0x6064, 0)) - 2000) <= 10);
  CHECK(h.upload_f64(0x2500, 1) == Approx(0.002).margin(1e-5));
}

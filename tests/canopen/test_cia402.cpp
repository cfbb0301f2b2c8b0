// CiA 402 on the drive node: every transition of the device state machine, the option
// codes and their behaviour, the statusword bits, the factor group and units, the modes
// (profile position with its handshake, profile velocity, homing, CSP, CSV and CST with
// SYNC-driven targets and 0x60C2) and the remappable PDOs (CiA 301).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>

#include "harness.hpp"
#include "rigid_plant.hpp"

using cotest::Harness;

namespace {

constexpr uint16_t kShutdown = 0x06, kSwitchOn = 0x07, kEnableOp = 0x0F, kDisableVoltage = 0x00,
                   kQuickStop = 0x02, kFaultReset = 0x80;

uint16_t sw(Harness& h) { return static_cast<uint16_t>(h.upload_uint(0x6041, 0)); }
// The state bits as canopen's BaseNode402 reads them (State402.SW_MASK).
const char* state(Harness& h) {
  const uint16_t s = sw(h);
  if ((s & 0x4F) == 0x00) return "NOT READY TO SWITCH ON";
  if ((s & 0x4F) == 0x40) return "SWITCH ON DISABLED";
  if ((s & 0x6F) == 0x21) return "READY TO SWITCH ON";
  if ((s & 0x6F) == 0x23) return "SWITCHED ON";
  if ((s & 0x6F) == 0x27) return "OPERATION ENABLED";
  if ((s & 0x4F) == 0x08) return "FAULT";
  if ((s & 0x4F) == 0x0F) return "FAULT REACTION ACTIVE";
  if ((s & 0x6F) == 0x07) return "QUICK STOP ACTIVE";
  return "UNKNOWN";
}
uint32_t cw(Harness& h, uint16_t v) { return h.download_u16(0x6040, 0, v); }
int32_t i32(Harness& h, uint16_t index, uint8_t sub = 0) { return static_cast<int32_t>(h.upload_uint(index, sub)); }
uint32_t put_i32(Harness& h, uint16_t index, uint8_t sub, int32_t v) {
  return h.download_u32(index, sub, static_cast<uint32_t>(v));
}

// A drive with a rigid plant stepping in lockstep (SYNC + sensor PDO per tick).
struct Rig {
  Harness h;
  fwtest::RigidPlant plant;
  uint32_t left = 1000000;
  Rig() : plant(h.cfg_.boot_params.tick_s) { h.operational(); }
  void ticks(uint32_t n) {
    for (uint32_t k = 0; k < n; ++k) {
      auto a = h.tick(plant.sense(), --left);
      REQUIRE(a);
      fr_actuation_t act{};
      act.enable = (a->flags & CO_ACT_ENABLE) ? 1 : 0;
      act.voltage_cmd_v = a->voltage_cmd_v;
      plant.step(act);
    }
  }
  void enable(int8_t mode) {
    REQUIRE(h.download_u8(0x6060, 0, static_cast<uint8_t>(mode)) == 0);
    REQUIRE(h.enable_operation() == 0);
    ticks(2);
    REQUIRE(h.ax().state == FR_STATE_ENABLED);
  }
};

}  // namespace

TEST_CASE("402: transitions 0, 1 (power on) and 2, 3, 4 (the enable walk)", "[canopen][402]") {
  Harness h;
  h.operational();
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");  // 0 and 1 pass at once
  REQUIRE(cw(h, kShutdown) == 0);                            // 2
  CHECK(std::string(state(h)) == "READY TO SWITCH ON");
  CHECK(h.ax().enable_requested == 0);
  REQUIRE(cw(h, kSwitchOn) == 0);  // 3
  CHECK(std::string(state(h)) == "SWITCHED ON");
  CHECK(h.ax().enable_requested == 0);  // switched on: the power stage does not switch yet
  REQUIRE(cw(h, kEnableOp) == 0);       // 4
  CHECK(std::string(state(h)) == "OPERATION ENABLED");
  CHECK(h.ax().enable_requested == 1);
  // commands that are not transitions from a state leave it
  Harness g;
  g.operational();
  CHECK(cw(g, kEnableOp | 0x10) == CO_ABORT_STATE);  // test move start outside OPERATION ENABLED: refused
  CHECK(g.d().last_code == FR_E_STATE);
  REQUIRE(cw(g, kSwitchOn) == 0);
  CHECK(std::string(state(g)) == "SWITCH ON DISABLED");
  REQUIRE(cw(g, kEnableOp) == 0);
  CHECK(std::string(state(g)) == "SWITCH ON DISABLED");
  // 3 + 4: enable operation from READY TO SWITCH ON
  REQUIRE(cw(g, kShutdown) == 0);
  REQUIRE(cw(g, kEnableOp) == 0);
  CHECK(std::string(state(g)) == "OPERATION ENABLED");
}

TEST_CASE("402: transitions 5, 6, 7, 8, 9, 10 (and their commands' alternatives)", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_PP);
  REQUIRE(cw(h, kSwitchOn) == 0);  // 5: disable operation (option 0: at once)
  CHECK(std::string(state(h)) == "SWITCHED ON");
  CHECK(h.ax().state == FR_STATE_DISABLED);
  REQUIRE(cw(h, kShutdown) == 0);  // 6
  CHECK(std::string(state(h)) == "READY TO SWITCH ON");
  REQUIRE(cw(h, kDisableVoltage) == 0);  // 7 by disable voltage
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  REQUIRE(cw(h, kShutdown) == 0);
  REQUIRE(cw(h, kQuickStop) == 0);  // 7 by quick stop
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  r.enable(CO_MODE_PP);
  REQUIRE(cw(h, kShutdown) == 0);  // 8
  CHECK(std::string(state(h)) == "READY TO SWITCH ON");
  CHECK(h.ax().state == FR_STATE_DISABLED);
  r.enable(CO_MODE_PP);
  REQUIRE(cw(h, kDisableVoltage) == 0);  // 9
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  CHECK(h.ax().state == FR_STATE_DISABLED);
  REQUIRE(cw(h, kShutdown) == 0);
  REQUIRE(cw(h, kSwitchOn) == 0);
  REQUIRE(cw(h, kDisableVoltage) == 0);  // 10 by disable voltage
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  REQUIRE(cw(h, kShutdown) == 0);
  REQUIRE(cw(h, kSwitchOn) == 0);
  REQUIRE(cw(h, kQuickStop) == 0);  // 10 by quick stop
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
}

TEST_CASE("402: quick stop 11, 12 and 16 with every option code", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  auto moving_pp = [&](int16_t option) {
    REQUIRE(h.download_u16(0x605A, 0, static_cast<uint16_t>(option)) == 0);
    r.enable(CO_MODE_PP);
    REQUIRE(put_i32(h, 0x607A, 0, 50000) == 0);  // 50 mm
    REQUIRE(cw(h, kEnableOp | 0x10) == 0);
    r.ticks(2000);  // 0.1 s: at the profile velocity (0.1 m/s) by now
    REQUIRE(h.d().p.sp_v > 0.09);
  };
  SECTION("option 2: quick stop ramp, then SWITCH ON DISABLED (12)") {
    moving_pp(CO_OPT_QUICK_RAMP);
    REQUIRE(cw(h, kQuickStop) == 0);  // 11
    CHECK(std::string(state(h)) == "QUICK STOP ACTIVE");
    CHECK((sw(h) & 0x0020) == 0);  // bit 5 quick stop: active low
    // 0.1 m/s at 10 m/s^2: 10 ms = 200 ticks of ramp
    r.ticks(150);
    CHECK(std::string(state(h)) == "QUICK STOP ACTIVE");
    CHECK(h.ax().state == FR_STATE_ENABLED);
    CHECK(h.d().p.sp_v > 0.0);
    r.ticks(60);
    CHECK(std::string(state(h)) == "SWITCH ON DISABLED");  // 12
    CHECK(h.ax().state == FR_STATE_DISABLED);
  }
  SECTION("option 1: slow down ramp (0x6084, 1 m/s^2: 100 ms)") {
    moving_pp(CO_OPT_SLOW_DOWN);
    REQUIRE(cw(h, kQuickStop) == 0);
    r.ticks(1900);
    CHECK(std::string(state(h)) == "QUICK STOP ACTIVE");
    r.ticks(200);
    CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  }
  SECTION("option 6: quick stop ramp, stay in QUICK STOP ACTIVE; 16 back to OPERATION ENABLED") {
    moving_pp(CO_OPT_QUICK_RAMP_STAY);
    REQUIRE(cw(h, kQuickStop) == 0);
    r.ticks(400);
    CHECK(std::string(state(h)) == "QUICK STOP ACTIVE");
    CHECK((sw(h) & 0x0400) != 0);  // at standstill
    CHECK(h.ax().state == FR_STATE_ENABLED);  // holding
    const double held = h.ax().hold_m;
    r.ticks(100);
    CHECK(h.ax().hold_m == held);
    REQUIRE(cw(h, kEnableOp) == 0);  // 16
    CHECK(std::string(state(h)) == "OPERATION ENABLED");
    REQUIRE(cw(h, kDisableVoltage) == 0);
  }
  SECTION("option 2 refuses 16: enable operation is ignored while the ramp runs") {
    moving_pp(CO_OPT_QUICK_RAMP);
    REQUIRE(cw(h, kQuickStop) == 0);
    REQUIRE(cw(h, kEnableOp) == 0);
    CHECK(std::string(state(h)) == "QUICK STOP ACTIVE");
  }
  SECTION("option 0: disable drive function, SWITCH ON DISABLED at once") {
    moving_pp(CO_OPT_DISABLE);
    REQUIRE(cw(h, kQuickStop) == 0);
    CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
    CHECK(h.ax().state == FR_STATE_DISABLED);
  }
  SECTION("12 by disable voltage during the ramp") {
    moving_pp(CO_OPT_QUICK_RAMP);
    REQUIRE(cw(h, kQuickStop) == 0);
    REQUIRE(cw(h, kDisableVoltage) == 0);
    CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
    CHECK(h.ax().state == FR_STATE_DISABLED);
  }
  SECTION("current and voltage limit options are refused") {
    CHECK(h.download_u16(0x605A, 0, 3) == CO_ABORT_VALUE);
    CHECK(h.download_u16(0x605A, 0, 7) == CO_ABORT_VALUE_HIGH);
    CHECK(h.upload_uint(0x605A, 0) == CO_OPT_QUICK_RAMP);
  }
}

TEST_CASE("402: a quick stop ends a running test move on its ramp", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_TEST_MOVE);
  REQUIRE(h.download_u8(0x2200, 1, 3) == 0);  // trapezoid
  REQUIRE(h.download_f64(0x2200, 2, 0.05) == 0);
  REQUIRE(h.download_f64(0x2200, 4, 0.1) == 0);
  REQUIRE(h.download_f64(0x2200, 5, 1.0) == 0);
  REQUIRE(h.download_f64(0x2200, 6, 1.0) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);
  r.ticks(3000);
  REQUIRE(h.ax().state == FR_STATE_RUNNING);
  REQUIRE(cw(h, kQuickStop) == 0);
  CHECK(h.ax().state == FR_STATE_ENABLED);  // the port's ramp takes over from the move
  const double x0 = h.ax().hold_m;
  r.ticks(250);
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  CHECK(r.plant.position_m() > x0);  // it slowed down forward, not with a jump back
  CHECK(r.plant.position_m() < x0 + 0.002);
}

TEST_CASE("402: shutdown and disable operation option 1 ramp down before 8 and 5", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  REQUIRE(h.download_u16(0x605B, 0, 1) == 0);
  REQUIRE(h.download_u16(0x605C, 0, 1) == 0);
  CHECK(h.download_u16(0x605B, 0, 2) == CO_ABORT_VALUE_HIGH);
  r.enable(CO_MODE_PV);
  REQUIRE(put_i32(h, 0x60FF, 0, 50000) == 0);  // 50 mm/s
  r.ticks(2000);
  REQUIRE(h.d().p.sp_v == Approx(0.05));
  REQUIRE(cw(h, kShutdown) == 0);
  CHECK(std::string(state(h)) == "OPERATION ENABLED");  // ramping (1 m/s^2: 50 ms)
  r.ticks(900);
  CHECK(std::string(state(h)) == "OPERATION ENABLED");
  r.ticks(200);
  CHECK(std::string(state(h)) == "READY TO SWITCH ON");  // 8
  REQUIRE(cw(h, kEnableOp) == 0);
  r.ticks(2000);
  REQUIRE(cw(h, kSwitchOn) == 0);
  r.ticks(1100);
  CHECK(std::string(state(h)) == "SWITCHED ON");  // 5
  // standing still: at once
  REQUIRE(put_i32(h, 0x60FF, 0, 0) == 0);
  r.enable(CO_MODE_PV);
  REQUIRE(cw(h, kShutdown) == 0);
  CHECK(std::string(state(h)) == "READY TO SWITCH ON");
}

TEST_CASE("402: 13, 14 fault and 15 fault reset; fault reaction option 0", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_CSP);
  CHECK(h.download_u16(0x605E, 0, 1) == CO_ABORT_VALUE_HIGH);  // only "disable drive"
  fr_axis_raise_fault(&h.ax(), FR_FAULT_OVERCURRENT);
  r.ticks(1);
  CHECK(std::string(state(h)) == "FAULT");  // 13 then 14 on the same tick: output off
  auto a = h.tick(r.plant.sense(), 10);
  REQUIRE(a);
  CHECK((a->flags & CO_ACT_ENABLE) == 0);
  CHECK((sw(h) & 0x0008) != 0);
  REQUIRE(cw(h, kEnableOp) == 0);  // no transition out of FAULT but 15
  CHECK(std::string(state(h)) == "FAULT");
  REQUIRE(cw(h, kFaultReset) == 0);  // 15 on the rising edge
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  REQUIRE(cw(h, kFaultReset) == 0);  // a level is no edge; outside FAULT no transition
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
}

TEST_CASE("402: profile position, the set-point handshake, target reached, relative and buffered",
          "[canopen][402][pp]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_PP);
  CHECK(static_cast<int8_t>(h.upload_uint(0x6061, 0)) == CO_MODE_PP);
  REQUIRE(put_i32(h, 0x607A, 0, 5000) == 0);  // 5 mm
  CHECK((sw(h) & 0x1000) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);  // new set-point
  CHECK((sw(h) & 0x1000) != 0);          // acknowledged
  CHECK((sw(h) & 0x0400) == 0);          // not reached
  REQUIRE(cw(h, kEnableOp) == 0);         // bit 4 down: ready for the next
  CHECK((sw(h) & 0x1000) == 0);
  r.ticks(3000);  // 5 mm at 0.1 m/s, 1 m/s^2: 0.15 s
  CHECK((sw(h) & 0x0400) != 0);
  CHECK(std::abs(i32(h, 0x6064) - 5000) <= 10);
  CHECK(r.plant.position_m() == Approx(0.005).margin(1e-5));
  // relative: +2 mm from the last target
  REQUIRE(put_i32(h, 0x607A, 0, 2000) == 0);
  REQUIRE(cw(h, kEnableOp | 0x50) == 0);
  REQUIRE(cw(h, kEnableOp | 0x40) == 0);
  r.ticks(3000);
  CHECK(std::abs(i32(h, 0x6064) - 7000) <= 10);
  // buffered (bit 5 = 0): the second set-point waits for the first, the ack stays up meanwhile
  REQUIRE(put_i32(h, 0x607A, 0, 20000) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);
  REQUIRE(cw(h, kEnableOp) == 0);
  r.ticks(100);
  REQUIRE(put_i32(h, 0x607A, 0, 0) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);
  REQUIRE(cw(h, kEnableOp) == 0);
  CHECK((sw(h) & 0x1000) != 0);  // buffer full
  r.ticks(3000);
  CHECK(h.d().p.sp_m > 0.015);  // went on to 20 mm first
  r.ticks(8000);
  CHECK(std::abs(i32(h, 0x6064)) <= 10);
  CHECK((sw(h) & 0x1400) == 0x0400);
  // change set immediately (bit 5): the new target replaces the one in progress
  REQUIRE(put_i32(h, 0x607A, 0, 30000) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);
  REQUIRE(cw(h, kEnableOp) == 0);
  r.ticks(500);
  REQUIRE(put_i32(h, 0x607A, 0, 1000) == 0);
  REQUIRE(cw(h, kEnableOp | 0x30) == 0);
  REQUIRE(cw(h, kEnableOp) == 0);
  r.ticks(6000);
  CHECK(std::abs(i32(h, 0x6064) - 1000) <= 10);
}

TEST_CASE("402: halt (bit 8) stops a profile move and target reached shows standstill; release goes on",
          "[canopen][402][pp]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_PP);
  REQUIRE(put_i32(h, 0x607A, 0, 40000) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);
  REQUIRE(cw(h, kEnableOp) == 0);
  r.ticks(2000);
  REQUIRE(cw(h, kEnableOp | 0x100) == 0);  // halt: slow down ramp (option 1)
  r.ticks(2100);
  CHECK(h.d().p.sp_v == 0.0);
  CHECK(std::string(state(h)) == "OPERATION ENABLED");
  CHECK((sw(h) & 0x0400) != 0);
  const double x = h.d().p.sp_m;
  CHECK(x < 0.035);
  REQUIRE(cw(h, kEnableOp) == 0);  // release
  r.ticks(12000);
  CHECK(std::abs(i32(h, 0x6064) - 40000) <= 10);
}

TEST_CASE("402: CSP follows SYNC-driven targets, interpolates over 0x60C2, shows following error",
          "[canopen][402][csp]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_CSP);
  CHECK((sw(h) & 0x1000) == 0);  // no target yet: not following
  // RPDO3 (0x401, 607A INTEGER32, synchronous): taken over at the next SYNC
  co_frame_t t{};
  t.id = 0x401;
  t.len = 4;
  co_put_u32(t.data, 1000u);
  h.rx(t);
  CHECK(h.d().p.target_pos == 0);
  r.ticks(1);
  CHECK(h.d().p.target_pos == 1000);
  CHECK(h.ax().hold_m == Approx(0.001));  // period = one tick: the target at once
  CHECK((sw(h) & 0x1000) != 0);
  r.ticks(2000);
  CHECK(r.plant.position_m() == Approx(0.001).margin(1e-5));
  // a 10-tick interpolation period: the demand goes there in 10 equal steps
  REQUIRE(h.download_u8(0x60C2, 1, 5) == 0);
  REQUIRE(h.download_u8(0x60C2, 2, static_cast<uint8_t>(-4)) == 0);  // 500 us
  co_put_u32(t.data, 2000u);
  h.rx(t);
  r.ticks(1);
  CHECK(h.ax().hold_m == Approx(0.0011));
  r.ticks(4);
  CHECK(h.ax().hold_m == Approx(0.0015));
  r.ticks(5);
  CHECK(h.ax().hold_m == Approx(0.002));
  // following error: a window of 1 um and 0 ms flags the jump at once
  REQUIRE(h.download_u32(0x6065, 0, 1) == 0);
  REQUIRE(h.download_u16(0x6066, 0, 0) == 0);
  co_put_u32(t.data, 4000u);
  h.rx(t);
  r.ticks(2);
  CHECK((sw(h) & 0x2000) != 0);
  r.ticks(3000);
  CHECK((sw(h) & 0x2000) == 0);
  CHECK(std::abs(i32(h, 0x6064) - 4000) <= 1);
  // a short RPDO is not processed (EMCY 0x8210)
  h.emcy_codes();
  t.len = 2;
  h.rx(t);
  CHECK(h.emcy_codes() == std::vector<uint16_t>{CO_EMCY_PDO_LENGTH});
}

namespace {
// RPDO4 synchronous (type 1), mapped as given: the master's configuration in PRE-OPERATIONAL.
void rpdo4_sync(Harness& h, std::initializer_list<uint32_t> map) {
  h.nmt(0x80, 1);
  REQUIRE(h.download_u32(0x1403, 1, 0x80000501u) == 0);
  REQUIRE(h.download_u8(0x1603, 0, 0) == 0);
  uint8_t sub = 1;
  for (uint32_t m : map) REQUIRE(h.download_u32(0x1603, sub++, m) == 0);
  REQUIRE(h.download_u8(0x1603, 0, static_cast<uint8_t>(map.size())) == 0);
  REQUIRE(h.download_u8(0x1403, 2, 1) == 0);
  REQUIRE(h.download_u32(0x1403, 1, 0x00000501u) == 0);
  h.operational();
}
co_frame_t rpdo4(std::initializer_list<uint8_t> bytes) { return Harness::frame(0x501, bytes); }
}  // namespace

TEST_CASE("402: CSV runs the speed loop on SYNC-driven target velocities, interpolated over 0x60C2",
          "[canopen][402][csv]") {
  Rig r;
  auto& h = r.h;
  CHECK((h.upload_uint(0x6502, 0) & 0x0300u) == 0x0300u);  // csv and cst supported
  rpdo4_sync(h, {0x60FF0020u});
  r.enable(CO_MODE_CSV);
  CHECK(static_cast<int8_t>(h.upload_uint(0x6061, 0)) == CO_MODE_CSV);  // modes display
  CHECK((sw(h) & 0x1000) == 0);  // no target yet: not following, the position held
  r.ticks(10);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_POSITION);
  // 20 mm/s by RPDO4: taken over at the next SYNC, not at reception
  h.rx(rpdo4({0x20, 0x4E, 0x00, 0x00}));
  CHECK(h.d().p.target_vel == 0);
  r.ticks(1);
  CHECK(h.d().p.target_vel == 20000);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_SPEED);
  CHECK(h.ax().setpoint_speed_m_s == Approx(0.02));  // 0x60C2 = one tick: at once
  CHECK((sw(h) & 0x1000) != 0);  // the drive follows the target velocity
  r.ticks(2000);
  CHECK(i32(h, 0x606C) == Approx(20000).margin(200));
  CHECK(r.plant.velocity_m_s() == Approx(0.02).margin(2e-4));
  const double x0 = r.plant.position_m();
  r.ticks(2000);  // 0.1 s at 20 mm/s: 2 mm
  CHECK(r.plant.position_m() - x0 == Approx(0.002).margin(2e-5));
  CHECK(std::abs(h.ax().c.ref_m - h.ax().c.encoder_m) < 1e-12);  // the position loop open: no following error
  // a 10-tick interpolation period: from 20 to -20 mm/s in 10 equal steps
  REQUIRE(h.download_u8(0x60C2, 1, 5) == 0);
  REQUIRE(h.download_u8(0x60C2, 2, static_cast<uint8_t>(-4)) == 0);  // 500 us
  h.rx(rpdo4({0xE0, 0xB1, 0xFF, 0xFF}));  // -20000
  r.ticks(1);
  CHECK(h.ax().setpoint_speed_m_s == Approx(0.016));
  r.ticks(4);
  CHECK(h.ax().setpoint_speed_m_s == Approx(0.0));
  r.ticks(5);
  CHECK(h.ax().setpoint_speed_m_s == Approx(-0.02));
  r.ticks(2000);
  CHECK(r.plant.velocity_m_s() == Approx(-0.02).margin(2e-4));
  // quick stop (option 2): the quick-stop ramp from the speed the axis has, then 12
  REQUIRE(cw(h, kQuickStop) == 0);
  CHECK(std::string(state(h)) == "QUICK STOP ACTIVE");
  r.ticks(1);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_POSITION);
  r.ticks(200);  // 20 mm/s at 10 m/s^2: 2 ms
  CHECK(std::string(state(h)) == "SWITCH ON DISABLED");
  CHECK(std::abs(r.plant.velocity_m_s()) < 2e-3);
}

TEST_CASE("402: CST gives SYNC-driven target torques to the current loop; torque actual and demand",
          "[canopen][402][cst]") {
  Rig r;
  auto& h = r.h;
  rpdo4_sync(h, {0x60710010u});  // RPDO4: target torque (INTEGER16)
  r.enable(CO_MODE_CST);
  CHECK(static_cast<int8_t>(h.upload_uint(0x6061, 0)) == CO_MODE_CST);
  CHECK(h.upload_uint(0x6075, 0) == 10000u);  // rated current 10 A: 1000 per mille
  h.rx(rpdo4({100, 0}));  // 100 per mille: 1 A
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_POSITION);  // not before the SYNC
  r.ticks(1);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_CURRENT);
  CHECK(h.ax().setpoint_current_a == Approx(1.0));
  CHECK((sw(h) & 0x1000) != 0);
  r.ticks(199);
  CHECK(static_cast<int16_t>(h.upload_uint(0x6074, 0)) == 100);  // torque demand
  CHECK(static_cast<int16_t>(h.upload_uint(0x6077, 0)) == Approx(100).margin(2));  // torque actual
  // no friction on the rigid plant: 1 A accelerates 14.9 kg at 94.9 N / 14.9 kg for the next 0.02 s
  const double v0 = r.plant.velocity_m_s();
  r.ticks(400);
  CHECK(r.plant.velocity_m_s() - v0 == Approx(94.9 / 14.9 * 0.02).epsilon(0.01));
  h.rx(rpdo4({0, 0}));  // no torque: it coasts
  r.ticks(20);
  const double v1 = r.plant.velocity_m_s();
  r.ticks(200);
  CHECK(r.plant.velocity_m_s() == Approx(v1).epsilon(0.01));
  CHECK(h.ax().setpoint_current_a == 0.0);
  // disable operation (5): output off, the set-point is the position hold's again
  REQUIRE(cw(h, kSwitchOn) == 0);
  CHECK(std::string(state(h)) == "SWITCHED ON");
  CHECK((sw(h) & 0x1000) == 0);
  r.ticks(1);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_POSITION);
}

TEST_CASE("402: CSV / CST at a software position limit hold the limit (bit 11) until the set-point turns",
          "[canopen][402][cst]") {
  Rig r;
  auto& h = r.h;
  rpdo4_sync(h, {0x60710010u});
  REQUIRE(put_i32(h, 0x607D, 1, -100000) == 0);
  REQUIRE(put_i32(h, 0x607D, 2, 50) == 0);  // 50 um
  r.enable(CO_MODE_CST);
  h.rx(rpdo4({50, 0}));  // 0.5 A outward
  r.ticks(6000);
  CHECK((sw(h) & 0x0800) != 0);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_POSITION);
  CHECK(std::abs(i32(h, 0x6064) - 50) <= 5);
  CHECK(h.ax().state == FR_STATE_ENABLED);
  h.rx(rpdo4({0xCE, 0xFF}));  // -50 per mille: back inside, the current loop again
  r.ticks(2);
  CHECK(h.ax().setpoint_kind == FR_SETPOINT_CURRENT);
  CHECK((sw(h) & 0x0800) == 0);
}

TEST_CASE("402: software position limits clamp the demand and show internal limit active", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  REQUIRE(put_i32(h, 0x607D, 1, -1000) == 0);
  REQUIRE(put_i32(h, 0x607D, 2, 3000) == 0);
  r.enable(CO_MODE_CSP);
  REQUIRE(put_i32(h, 0x607A, 0, 5000) == 0);
  r.ticks(1);
  CHECK(h.ax().hold_m == Approx(0.003));
  CHECK((sw(h) & 0x0800) != 0);
  REQUIRE(put_i32(h, 0x607A, 0, 2000) == 0);
  r.ticks(1);
  CHECK((sw(h) & 0x0800) == 0);
}

TEST_CASE("402: the factor group, polarity, current per mille and the SI objects", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  // defaults: 1 nm increments, user unit 1 um
  CHECK(h.upload_uint(0x608F, 1) == 1000000000u);
  CHECK(h.upload_uint(0x6092, 1) == 1000000u);
  // user unit 0.1 mm: feed 10000 per "revolution" (1 m), gear 2:1 halves it again
  REQUIRE(h.download_u32(0x6092, 1, 10000) == 0);
  REQUIRE(h.download_u32(0x6091, 1, 2) == 0);
  REQUIRE(h.download_u8(0x607E, 0, 0x80) == 0);  // position polarity reversed
  CHECK(h.download_u8(0x607E, 0, 0x01) == CO_ABORT_VALUE);
  r.enable(CO_MODE_CSP);
  CHECK(h.download_u32(0x6092, 1, 1000) == CO_ABORT_STATE);  // not while enabled
  REQUIRE(put_i32(h, 0x607A, 0, -20) == 0);  // -20 x 0.2 mm, reversed: +4 mm
  r.ticks(3000);
  CHECK(r.plant.position_m() == Approx(0.004).margin(1e-5));
  CHECK(i32(h, 0x6064) == -20);
  CHECK(i32(h, 0x6063) == Approx(4000000).margin(20));  // increments, no polarity
  CHECK(h.upload_f64(0x2500, 1) == Approx(0.004).margin(1e-5));
  // current: 0x6078 per mille of 0x6075 (10 A)
  const double i = h.ax().c.i_meas_a;
  CHECK(static_cast<int16_t>(h.upload_uint(0x6078, 0)) == static_cast<int16_t>(std::lround(i * 100.0)));
  // SI target by 0x2500 sub 5 sets 0x607A in user units
  REQUIRE(h.download_f64(0x2500, 5, 0.002) == 0);
  CHECK(i32(h, 0x607A) == -10);
}

TEST_CASE("402: profile velocity and homing on the current position", "[canopen][402]") {
  Rig r;
  auto& h = r.h;
  r.enable(CO_MODE_PV);
  REQUIRE(put_i32(h, 0x60FF, 0, 20000) == 0);  // 20 mm/s
  CHECK((sw(h) & 0x1000) != 0);                // speed zero
  r.ticks(400);                                // 20 ms: accelerating at 1 m/s^2 takes 20 ms
  r.ticks(2000);
  CHECK((sw(h) & 0x1400) == 0x0400);  // target velocity reached, moving
  CHECK(i32(h, 0x606C) == Approx(20000).margin(200));
  REQUIRE(put_i32(h, 0x60FF, 0, 0) == 0);
  r.ticks(1000);
  CHECK((sw(h) & 0x1000) != 0);
  // homing, method 37: the current position becomes the home offset
  REQUIRE(put_i32(h, 0x607C, 0, 1234) == 0);
  REQUIRE(h.download_u8(0x6060, 0, CO_MODE_HOMING) == 0);
  CHECK((sw(h) & 0x1400) == 0);
  REQUIRE(cw(h, kEnableOp | 0x10) == 0);
  CHECK((sw(h) & 0x3400) == 0x1400);  // homing attained, target reached
  CHECK(i32(h, 0x6064) == 1234);
  CHECK(h.download_u8(0x6098, 0, 1) == CO_ABORT_VALUE_LOW);
  r.ticks(100);
  CHECK(h.ax().state == FR_STATE_ENABLED);
  CHECK(std::abs(i32(h, 0x6064) - 1234) <= 2);  // it holds where it was
}

TEST_CASE("PDOs: the CiA 402 defaults, remapping by SDO as CiA 301 says, transmission types",
          "[canopen][pdo]") {
  Harness h;
  // defaults
  CHECK(h.upload_uint(0x1401, 1) == 0x40000301u);
  CHECK(h.upload_uint(0x1601, 0) == 2);
  CHECK(h.upload_uint(0x1601, 1) == 0x60400010u);
  CHECK(h.upload_uint(0x1601, 2) == 0x60600008u);
  CHECK(h.upload_uint(0x1A01, 1) == 0x60410010u);
  CHECK(h.upload_uint(0x1802, 2) == 1);
  // the mapping of a valid PDO cannot change; sub 0 must be 0 while entries are written
  CHECK(h.download_u8(0x1A03, 0, 0) == 0x06010000u);
  REQUIRE(h.download_u32(0x1803, 1, 0x80000483u) == 0);  // not valid
  CHECK(h.download_u32(0x1A03, 1, 0x60640020u) == 0x06010000u);
  REQUIRE(h.download_u8(0x1A03, 0, 0) == 0);
  CHECK(h.download_u32(0x1A03, 1, 0x60400011u) == 0x06040041u);  // wrong length
  CHECK(h.download_u32(0x1A03, 1, 0x22000108u) == 0x06040041u);  // not mappable
  REQUIRE(h.download_u32(0x1A03, 1, 0x60640020u) == 0);
  REQUIRE(h.download_u32(0x1A03, 2, 0x25000140u) == 0);  // + the SI position (64 bits): too long
  CHECK(h.download_u8(0x1A03, 0, 2) == 0x06040042u);
  REQUIRE(h.download_u32(0x1A03, 2, 0x60780010u) == 0);
  REQUIRE(h.download_u8(0x1A03, 0, 2) == 0);
  REQUIRE(h.download_u8(0x1803, 2, 2) == 0);  // every 2nd SYNC
  CHECK(h.download_u8(0x1803, 2, 252) == CO_ABORT_VALUE);  // RTR: not supported
  REQUIRE(h.download_u32(0x1803, 1, 0x40000483u) == 0);  // valid again
  CHECK(h.download_u32(0x1803, 1, 0x40000484u) == CO_ABORT_VALUE);  // identifier of a valid PDO
  h.operational();
  h.take(0x281);
  h.sync(0);
  CHECK(h.take(0x483).empty());
  h.sync(1);
  auto f = h.take(0x483);
  REQUIRE(f.size() == 1);
  CHECK(f[0].len == 6);
  CHECK(h.take(0x381).size() == 2);  // TPDO3: every SYNC
  // an RPDO remapped: RPDO4 carries the controlword alone, processed at reception
  h.nmt(0x80, 1);
  REQUIRE(h.download_u32(0x1403, 1, 0x80000501u) == 0);
  REQUIRE(h.download_u8(0x1603, 0, 0) == 0);
  REQUIRE(h.download_u32(0x1603, 1, 0x60400010u) == 0);
  REQUIRE(h.download_u8(0x1603, 0, 1) == 0);
  CHECK(h.download_u32(0x1603, 1, 0x60410010u) == 0x06010000u);
  REQUIRE(h.download_u32(0x1403, 1, 0x40000501u) == 0);
  CHECK(h.download_u32(0x1603, 0, 0) == CO_ABORT_LENGTH);
  h.operational();
  h.take(0x281);
  h.rx(Harness::frame(0x501, {0x06, 0x00}));
  CHECK(std::string(state(h)) == "READY TO SWITCH ON");
  auto st = h.take(0x281);
  REQUIRE(st.size() == 1);  // the statusword TPDO on the change
  CHECK((co_get_u16(st[0].data) & 0x6F) == 0x21);
  CHECK(st[0].len == 3);
  CHECK(static_cast<int8_t>(st[0].data[2]) == CO_MODE_TEST_MOVE);
  // inhibit time: a second change within 10 ms waits for it
  h.nmt(0x80, 1);
  REQUIRE(h.download_u32(0x1801, 1, 0xC0000281u) == 0);
  REQUIRE(h.download_u16(0x1801, 3, 100) == 0);  // 100 x 100 us
  REQUIRE(h.download_u32(0x1801, 1, 0x40000281u) == 0);
  CHECK(h.download_u16(0x1801, 3, 50) == CO_ABORT_VALUE);  // not while valid
  h.operational();
  CHECK(h.take(0x281).size() == 1);  // on entering OPERATIONAL
  h.rx(Harness::frame(0x501, {0x07, 0x00}));
  CHECK(h.take(0x281).empty());  // within 10 ms of the last one
  h.advance_us(10000);
  CHECK(h.take(0x281).size() == 1);
  h.advance_us(20000);
  h.rx(Harness::frame(0x501, {0x06, 0x00}));
  CHECK(h.take(0x281).size() == 1);  // the inhibit time passed: at once
  h.rx(Harness::frame(0x501, {0x07, 0x00}));
  CHECK(h.take(0x281).empty());
  h.advance_us(10000);
  st = h.take(0x281);
  REQUIRE(st.size() == 1);  // the change, once the inhibit time has passed
  CHECK((co_get_u16(st[0].data) & 0x6F) == 0x23);
  // event timer: 20 ms
  REQUIRE(h.download_u16(0x1801, 5, 20) == 0);
  h.advance_us(20000);
  CHECK(h.take(0x281).size() == 1);
  // NMT reset communication: the defaults again
  h.nmt(0x82, 1);
  CHECK(h.upload_uint(0x1603, 1) == 0x60FF0020u);
  CHECK(h.upload_uint(0x1801, 3) == 0);
}

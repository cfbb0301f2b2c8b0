// CiA 301 parameter storage of the drive node: 0x1010 store parameters ("save"),
// 0x1011 restore default parameters ("load"), through the port's store_params
// callback; NMT reset node boots with what was stored.
#include <catch2/catch.hpp>
#include <vector>

#include "harness.hpp"

using cotest::Harness;

namespace {

// What the port's storage got (a stand-in for the parameter file).
struct FakeStorage {
  std::vector<fr_params_t> stored;
  uint32_t fail_with = 0;  // != 0: the write fails with this abort code
};

uint32_t fake_store(void* ctx, const fr_params_t* p) {
  auto& s = *static_cast<FakeStorage*>(ctx);
  if (s.fail_with != 0) return s.fail_with;
  s.stored.push_back(*p);
  return 0;
}

co_drive_config_t with_storage(FakeStorage& s) {
  co_drive_config_t c;
  co_drive_config_defaults(&c);
  c.store_params = fake_store;
  c.store_ctx = &s;
  return c;
}

const fr_param_desc_t& param(const char* name) { return *fr_param_by_name(name); }

}  // namespace

TEST_CASE("0x1010 / 0x1011 describe the storage", "[canopen][storage]") {
  FakeStorage s;
  const co_drive_config_t c = with_storage(s);
  Harness h(&c);
  CHECK(h.upload_uint(0x1010, 0) == 1);
  CHECK(h.upload_uint(0x1010, 1) == 1);  // bit 0: saves on command
  CHECK(h.upload_uint(0x1011, 0) == 1);
  CHECK(h.upload_uint(0x1011, 1) == 1);
  Harness none;  // no storage: "does not save on command", and every write is refused
  CHECK(none.upload_uint(0x1010, 1) == 0);
  CHECK(none.upload_uint(0x1011, 1) == 0);
  CHECK(none.download_u32(0x1010, 1, CO_SIGNATURE_SAVE) == CO_ABORT_STORE);
  CHECK(none.download_u32(0x1011, 1, CO_SIGNATURE_LOAD) == CO_ABORT_STORE);
  CHECK(none.download_u32(0x1010, 2, CO_SIGNATURE_SAVE) == CO_ABORT_NO_SUB);
}

TEST_CASE("store: the running set, and reset node boots with it", "[canopen][storage]") {
  FakeStorage s;
  const co_drive_config_t c = with_storage(s);
  Harness h(&c);
  REQUIRE(h.download_f64(0x2005, 0, 150.5) == 0);   // kp
  REQUIRE(h.download_f64(0x2001, 0, 21.25) == 0);   // ki
  REQUIRE(h.download_u32(0x2019, 0, 7) == 0);       // watchdog_ticks
  SECTION("a wrong signature stores nothing") {
    CHECK(h.download_u32(0x1010, 1, CO_SIGNATURE_LOAD) == CO_ABORT_STORE);
    CHECK(h.download_u32(0x1010, 1, 1) == CO_ABORT_STORE);
    CHECK(s.stored.empty());
    h.nmt(0x81, 1);
    CHECK(h.upload_f64(0x2005, 0) == param("kp").def);  // reset node: the old boot set
  }
  SECTION("\"save\" stores the set, bit for bit; reset node brings it back") {
    REQUIRE(h.download_u32(0x1010, 1, CO_SIGNATURE_SAVE) == 0);
    REQUIRE(s.stored.size() == 1);
    CHECK(s.stored[0].kp == 150.5);
    CHECK(s.stored[0].ki == 21.25);
    CHECK(s.stored[0].watchdog_ticks == 7u);
    CHECK(s.stored[0].tick_s == c.boot_params.tick_s);
    REQUIRE(h.download_f64(0x2005, 0, 99.0) == 0);  // changed after the store, not stored
    h.take(0x701);                                  // what was sent so far
    h.nmt(0x81, 1);
    const auto boot = h.take(0x701);
    REQUIRE(boot.size() == 1);
    CHECK(boot[0].data[0] == 0x00);  // boot-up
    CHECK(h.upload_f64(0x2005, 0) == 150.5);
    CHECK(h.upload_f64(0x2001, 0) == 21.25);
    CHECK(h.upload_uint(0x2019, 0) == 7u);
  }
  SECTION("a failed write is refused, and the boot set stays") {
    s.fail_with = CO_ABORT_STORE;
    CHECK(h.download_u32(0x1010, 1, CO_SIGNATURE_SAVE) == CO_ABORT_STORE);
    CHECK(h.d().last_abort == CO_ABORT_STORE);
    h.nmt(0x81, 1);
    CHECK(h.upload_f64(0x2005, 0) == param("kp").def);
  }
  SECTION("not during a run") {
    h.d().in_run = 1;
    CHECK(h.download_u32(0x1010, 1, CO_SIGNATURE_SAVE) == CO_ABORT_STATE);
    CHECK(s.stored.empty());
  }
}

TEST_CASE("restore: the firmware defaults at the drive's tick, after reset node", "[canopen][storage]") {
  FakeStorage s;
  co_drive_config_t c = with_storage(s);
  c.boot_params.tick_s = 1.0 / 16000.0;  // the drive's own tick, not the default
  c.boot_params.kp = 120.0;              // a stored set (what the drive booted with)
  Harness h(&c);
  REQUIRE(h.upload_f64(0x2005, 0) == 120.0);
  CHECK(h.download_u32(0x1011, 1, CO_SIGNATURE_SAVE) == CO_ABORT_STORE);  // "save" is not "load"
  REQUIRE(h.download_u32(0x1011, 1, CO_SIGNATURE_LOAD) == 0);
  REQUIRE(s.stored.size() == 1);
  fr_params_t def;
  fr_params_defaults(&def);
  const fr_param_desc_t* t = fr_param_table();
  for (int i = 0; i < FR_PARAM_COUNT; ++i) {  // every parameter of the table
    INFO(t[i].name);
    if (t[i].id == FR_P_TICK_S) {
      CHECK(s.stored[0].tick_s == 1.0 / 16000.0);
    } else {
      CHECK(fr_param_get(&s.stored[0], &t[i]) == fr_param_get(&def, &t[i]));
    }
  }
  CHECK(h.upload_f64(0x2005, 0) == 120.0);  // the running set is untouched until the reset
  h.nmt(0x81, 1);
  CHECK(h.upload_f64(0x2005, 0) == def.kp);
  CHECK(h.upload_f64(0x201A, 0) == 1.0 / 16000.0);
}

// Rig files that catch mistakes (issue 24): a flexible mode count above the modes the
// FE model has is refused naming mechanics.modes, the number available and the range;
// a sensor off the workbench it sits on is refused naming its key, its position and
// the workbench's extent; from_end_m places a sensor relative to the end face.
#include <catch2/catch.hpp>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

#include "feedrig/sim/mechanics.hpp"
#include "feedrig/sim/rig.hpp"
#include "rig_text.hpp"

using namespace feedrig::sim;
using feedrig::sim::test::with;

namespace {

std::string rig_file_text(const std::string& name) {
  std::ifstream f(std::string(FEEDRIG_RIG_DIR) + "/" + name + ".toml");
  REQUIRE(f);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

// The RigError (key and message) of building the plant of `text`.
std::pair<std::string, std::string> build_error(const std::string& text) {
  try {
    const Rig r = parse_rig(text, ".", "t.toml");
    (void)r.plant_config();
  } catch (const RigError& e) {
    return {e.key(), e.what()};
  }
  return {"<no error>", ""};
}

}  // namespace

TEST_CASE("mode count: more flexible modes than the FE model has are refused", "[rig][mechanics]") {
  FlexibleMechanicsConfig c = load_rig_by_name("paper-flexible").flexible;
  const int top = max_flexible_modes(c);
  REQUIRE(top >= 6);
  REQUIRE(top <= kMaxFlexibleModes);
  const int available = top;  // paper-flexible has fewer visible modes than the plant takes
  REQUIRE(top < kMaxFlexibleModes);
  c.modes = top;
  CHECK(static_cast<int>(build_flexible_modal_model(c).omega_rad_s.size()) == top + 1);  // the top of the range builds
  for (int bad : {top + 1, 30}) {
    c.modes = bad;
    try {
      (void)build_flexible_modal_model(c);
      FAIL("modes = " << bad << " was accepted");
    } catch (const RigError& e) {
      const std::string w = e.what();
      CHECK(e.key() == "mechanics.modes");
      CHECK_THAT(w, Catch::Contains(std::to_string(bad) + " not in [0, " + std::to_string(top) + "]"));
      CHECK_THAT(w, Catch::Contains("the FE model has " + std::to_string(available) + " flexible modes"));
    }
  }
  // the stroke schedule takes its mode count from the same selection: refused the same way
  c = load_rig_by_name("paper-flexible").flexible;
  c.stroke_positions = 3;
  c.stroke_from_m = 0.05;
  c.stroke_to_m = 0.15;
  c.modes = 30;
  CHECK_THROWS_WITH(build_flexible_stroke_schedule(c), Catch::Contains("mechanics.modes"));
}

TEST_CASE("mode count: a rig file with modes = 30 is refused when its plant is built", "[rig][mechanics]") {
  const std::string text = with(rig_file_text("paper-flexible"), "modes = 6 ", "modes = 30 ");
  const auto [key, what] = build_error(text);
  CHECK(key == "mechanics.modes");
  CHECK_THAT(what, Catch::Contains("30 not in [0, "));
  // every shipped rig still loads and builds
  for (const auto& name : list_rigs()) {
    INFO(name);
    CHECK_NOTHROW(load_rig_by_name(name).plant_config());
  }
}

TEST_CASE("sensor placement: a sensor off its workbench is refused naming key, position and extent", "[rig][mechanics]") {
  const std::string base = rig_file_text("paper-flexible");
  {
    const auto [key, what] = build_error(with(base, "[mechanics.encoder]\nx_m = 0.20", "[mechanics.encoder]\nx_m = 0.45"));
    CHECK(key == "mechanics.encoder.x_m");
    CHECK_THAT(what, Catch::Contains("x 0.45 m is off the workbench") && Catch::Contains("spans [0, 0.4] m"));
  }
  {
    const auto [key, what] = build_error(with(base, "from_end_m = 0.0", "from_end_m = 0.5"));
    CHECK(key == "mechanics.mirror.from_end_m");
    CHECK_THAT(what, Catch::Contains("0.5 m from the end face is off the workbench") && Catch::Contains("0.4 m long"));
  }
  {
    const auto [key, what] = build_error(with(base, "from_end_m = 0.0", "from_end_m = 0.0\nx_m = 0.4"));
    CHECK(key == "mechanics.mirror.from_end_m");
    CHECK_THAT(what, Catch::Contains("not with mechanics.mirror.x_m"));
  }
  {  // a shortened table cannot leave an absolutely placed mirror hanging past its end
    const std::string abs_mirror = with(base, "from_end_m = 0.0", "x_m = 0.40");
    const auto [key, what] = build_error(with(abs_mirror, "length_m = 0.40", "length_m = 0.35"));
    CHECK(key == "mechanics.mirror.x_m");
    CHECK_THAT(what, Catch::Contains("x 0.4 m is off the workbench") && Catch::Contains("spans [0, 0.35] m"));
  }
}

TEST_CASE("sensor placement: from_end_m follows the workbench's length", "[rig][mechanics]") {
  const std::string base = rig_file_text("paper-flexible");
  const Rig r0 = parse_rig(base, FEEDRIG_RIG_DIR, "paper-flexible.toml");
  CHECK(r0.flexible.mirror_x_m == 0.40);  // the shipped rig's mirror: on the end face
  const Rig longer = parse_rig(with(base, "length_m = 0.40", "length_m = 0.50"), FEEDRIG_RIG_DIR, "t.toml");
  CHECK(longer.flexible.mirror_x_m == 0.50);
  const Rig inset = parse_rig(with(base, "from_end_m = 0.0", "from_end_m = 0.05"), FEEDRIG_RIG_DIR, "t.toml");
  CHECK(inset.flexible.mirror_x_m == Approx(0.35).epsilon(1e-15));
  const Rig enc = parse_rig(with(base, "[mechanics.encoder]\nx_m = 0.20", "[mechanics.encoder]\nfrom_end_m = 0.20"),
                            FEEDRIG_RIG_DIR, "t.toml");
  CHECK(enc.flexible.encoder_x_m == Approx(0.20).epsilon(1e-15));
  // the same plant as the absolute placement, bit for bit
  const Rig abs_mirror = parse_rig(with(base, "from_end_m = 0.0", "x_m = 0.40"), FEEDRIG_RIG_DIR, "t.toml");
  CHECK(abs_mirror.build_modal_model().shapes.at("mirror") == r0.build_modal_model().shapes.at("mirror"));
}

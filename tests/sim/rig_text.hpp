// What the sim tests share to write a rig file in a string: the smallest valid rig,
// an edit of one key, and the key of the RigError a text is refused with.
#pragma once

#include <catch2/catch.hpp>

#include <string>

#include "feedrig/sim/rig.hpp"

namespace feedrig::sim::test {

// The smallest valid rig: a rigid 14.9 kg slide, the paper's motor, no limits.
inline const std::string kMinimalRig = R"(
schema = "feedrig-rig"
version = 1
name = "t"
[timing]
tick_hz = 20000
[motor]
resistance_ohm = 7.5
inductance_h = 0.0385
thrust_constant_n_a = 94.9
back_emf_v_s_m = 0.2
[power_stage]
lag_s = 1e-4
[mechanics]
model = "rigid"
mass_kg = 14.9
)";

// `base` with its first `from` replaced by `to` (`from` must be there).
inline std::string with(const std::string& base, const std::string& from, const std::string& to) {
  const auto p = base.find(from);
  REQUIRE(p != std::string::npos);
  std::string s = base;
  s.replace(p, from.size(), to);
  return s;
}

// The key of the RigError thrown for `text` ("<no error>" if none); what() in `msg`.
inline std::string error_key(const std::string& text, std::string* msg = nullptr) {
  try {
    parse_rig(text, ".", "test.toml");
  } catch (const RigError& e) {
    if (msg) *msg = e.what();
    return e.key();
  }
  return "<no error>";
}

}  // namespace feedrig::sim::test

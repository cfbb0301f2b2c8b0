// feedrig firmware port (Linux, C++): the drive-side command handling that every
// transport shares (in-process, LCM, CANopen). It wraps the C core's public API
// with names instead of ids and turns refusals into values that say which field
// and which range, so each transport only encodes and decodes.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "feedrig/fr_axis.h"

namespace feedrig::port {

// Why a write was refused: the parameter, the code, a one-line reason with the range.
struct Refusal {
  int32_t code = FR_OK;     // FR_OK when accepted
  std::string param;        // the offending parameter's name ("" when none)
  std::string reason;       // e.g. "kp: out of range (0, 100000] (got -1)"
  bool ok() const { return code == FR_OK; }
};

// A command's result code as a Refusal (ok for FR_OK), named after the command:
// e.g. code_refusal(FR_E_STATE, "enable") -> {FR_E_STATE, "enable", "enable: <why>"}.
Refusal code_refusal(int32_t rc, const char* what);

// The allowed range of a parameter as text, e.g. "(0, 100000]" or "[-inf, 1000]".
std::string describe_range(const fr_param_desc_t& d);

// A trace channel by name ("ref_m", "encoder_m", ...); FR_SIG_NONE when unknown.
fr_signal_t signal_by_name(const std::string& name);

struct DriveStatus {
  fr_axis_state_t state;
  uint32_t faults, first_fault, limits_seen, limit_ticks;
  uint32_t tick, ticks_run, moves_done, missing_total;
  uint32_t params_applied, params_refused;
  fr_trace_state_t trace_state;
};

class DriveService {
 public:
  DriveService();
  fr_axis_t& axis() { return *axis_; }
  const fr_axis_t& axis() const { return *axis_; }

  // Re-initialise the axis with a parameter set (validated). Its tick_s is the
  // plant's tick from then on: writes of another tick_s are refused.
  Refusal init(const fr_params_t& p);
  // Stage several parameters by name as one atomic set (applied at the next tick).
  Refusal write_params(const std::vector<std::pair<std::string, double>>& values);
  // Stage one parameter by id (same checks and messages as write_params).
  Refusal write_param_id(int32_t id, double value);
  // Apply a set of named values over `base`, checking each; no staging.
  static Refusal merge(fr_params_t& base, const std::vector<std::pair<std::string, double>>& values);

  Refusal arm_trace(const std::vector<std::string>& signals, uint32_t decimation,
                    uint32_t pre_trigger, uint32_t length);
  Refusal start_move(const fr_move_t& m);
  int32_t enable() { return fr_axis_enable(axis_.get()); }
  int32_t disable() { return fr_axis_disable(axis_.get()); }
  int32_t clear_faults() { return fr_axis_clear_faults(axis_.get()); }

  DriveStatus status() const;

  void step(const fr_sensors_t& in, fr_actuation_t& out) { fr_axis_step(axis_.get(), &in, &out); }

 private:
  std::unique_ptr<fr_axis_t> axis_;  // ~0.5 MiB with its trace storage: kept off the stack
  double fixed_tick_s_ = 0.0;        // the tick set by init(); 0 before
};

// Names of the fault bits set in `faults`.
std::vector<std::string> fault_names(uint32_t faults);
std::vector<std::string> limit_names(uint32_t limits);

}  // namespace feedrig::port

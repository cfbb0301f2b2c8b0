// feedrig: the linked rig (see linked_rig.hpp).
#include "linked_rig.hpp"

namespace feedrig {

fr_params_t drive_params_for_rig(const sim::Rig& rig) {
  fr_params_t p;
  fr_params_defaults(&p);
  p.tick_s = 1.0 / rig.tick_hz;
  const port::Refusal r = port::DriveService::merge(p, rig.drive);
  if (!r.ok()) {
    throw sim::RigError(r.param.empty() ? "drive" : "drive." + r.param, r.reason);
  }
  return p;
}

LinkedRig::LinkedRig(const sim::Rig& rig, std::uint64_t seed)
    : rig_(rig), plant_(rig.make_plant()) {
  const port::Refusal r = drive_.init(drive_params_for_rig(rig_));
  if (!r.ok()) throw sim::RigError("drive", r.reason);
  plant_.reset(seed);
}

void LinkedRig::reset_plant(std::uint64_t seed) { plant_.reset(seed); }

std::uint32_t LinkedRig::run_ticks(std::uint32_t n, bool stop_on_fault) {
  fr_axis_t& ax = drive_.axis();
  for (std::uint32_t k = 0; k < n; ++k) {
    const fr_sensors_t s = plant_.sense();
    fr_axis_step(&ax, &s, &last_);
    plant_.step(last_);
    if (stop_on_fault && ax.state == FR_STATE_FAULT) return k + 1;
  }
  return n;
}

LinkedRig::TestRun LinkedRig::run_test(const std::vector<std::string>& signals, std::uint32_t decimation,
                                       std::uint32_t pre_trigger, std::uint32_t length, std::uint64_t seed,
                                       const fr_move_t& move, std::uint32_t n_ticks, bool stop_on_fault) {
  TestRun run;
  const std::uint64_t hold = std::uint64_t{pre_trigger} * decimation;  // ticks at rest before the move
  if (hold > UINT32_MAX) {  // refused before anything is done
    run.refusal = port::Refusal{FR_E_RANGE, "pre_trigger",
                                "pre_trigger: pre_trigger x decimation must be at most " +
                                    std::to_string(UINT32_MAX) + " ticks"};
    return run;
  }
  drive_.disable();
  drive_.clear_faults();
  reset_plant(seed);
  run.refusal = drive_.arm_trace(signals, decimation, pre_trigger, length);
  if (!run.refusal.ok()) return run;
  if (const std::int32_t rc = drive_.enable(); rc != FR_OK) {
    run.refusal = port::code_refusal(rc, "enable");
    return run;
  }
  if (hold != 0) run.ticks_run += run_ticks(static_cast<std::uint32_t>(hold), stop_on_fault);
  run.refusal = drive_.start_move(move);
  if (!run.refusal.ok()) return run;
  run.ticks_run += run_ticks(n_ticks, stop_on_fault);
  return run;
}

}  // namespace feedrig

// feedrig: the linked rig — firmware core and plant in one process, in lockstep.
// The fastest of the three ways to run a rig and the reference the split links
// (LCM, CAN) must reproduce bit for bit.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "drive_service.hpp"
#include "feedrig/sim/plant.hpp"
#include "feedrig/sim/rig.hpp"

namespace feedrig {

// The firmware parameter set a rig asks for: the firmware defaults, the rig's
// tick period, then the rig's [drive] values. Throws sim::RigError naming
// "drive.NAME" and the allowed range when one is unknown or out of range.
fr_params_t drive_params_for_rig(const sim::Rig& rig);

class LinkedRig {
 public:
  LinkedRig(const sim::Rig& rig, std::uint64_t seed);

  // Simulator control: the plant back at rest at tick 0 (the drive is untouched).
  void reset_plant(std::uint64_t seed);
  // Advance n lockstep ticks; with stop_on_fault, stop after the tick on which
  // the drive faulted. Returns the number of ticks run.
  //
  // In the Python module and linked_bench, which are linked with LTO, the
  // tick (fr_axis_step, Plant::sense and Plant::step) is inlined into this
  // loop (cmake/FeedrigTickLto.cmake). Code layout: the loop, Plant::step
  // and fr_axis_step are "hot" functions, which GCC places together in that
  // (link) order, and this one starts a page, so code added elsewhere does not
  // move the loop (the measurements behind both: README, "Performance").
  [[gnu::hot, gnu::aligned(4096)]] std::uint32_t run_ticks(std::uint32_t n, bool stop_on_fault);

  // One test move from rest, in the order every link's host runs it
  // (feedrig.Rig.run): disable, clear faults, plant reset with `seed`, arm the
  // trace, enable, hold at rest for `pre_trigger` samples, start the move, run
  // `n_ticks` ticks. In one call so that an in-process run pays one crossing
  // from Python, not nine; the split links send the same steps as messages.
  // Stops at the first refused step (its Refusal, ticks run so far).
  struct TestRun {
    port::Refusal refusal;
    std::uint32_t ticks_run = 0;
  };
  TestRun run_test(const std::vector<std::string>& signals, std::uint32_t decimation,
                   std::uint32_t pre_trigger, std::uint32_t length, std::uint64_t seed,
                   const fr_move_t& move, std::uint32_t n_ticks, bool stop_on_fault);

  port::DriveService& drive() { return drive_; }
  sim::Plant& plant() { return plant_; }
  const sim::Rig& rig() const { return rig_; }

 private:
  sim::Rig rig_;
  port::DriveService drive_;
  sim::Plant plant_;
  fr_actuation_t last_{};
};

}  // namespace feedrig

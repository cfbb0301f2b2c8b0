# Link-time inlining of the linked rig's lockstep tick.
#
# One tick of LinkedRig::run_ticks (linked/) crosses three translation units:
# fr_axis_step (the firmware core, C), Plant::step (sim/src/plant.cpp) and the
# loop itself. Compiled apart, every tick pays two calls and passes the sensor
# and actuation structs through memory. The objects holding them are built with
# GCC's LTO bytecode as well as their ordinary code ("fat" LTO objects): a
# program linked with -flto (the Python module, whose pybind11 link already
# uses it, and linked_bench, so that it measures the module's code) inlines the
# tick into the loop; every other program (the tests, the split links'
# processes, firmware_bench, whose instruction budget is stated for the core
# alone) links the ordinary code as before.
#
# Inlining must change no result (the split links run the same firmware without
# it and must give the same trace bit for bit; the cross-link tests compare
# them): GCC does not reassociate without -ffast-math, and -ffp-contract=off
# keeps it from fusing a multiply and an add into an FMA where the target has
# one (C11 code is compiled that way already; GCC's C++ default is "fast", and
# GCC inlines across the difference). On baseline x86-64 there is no FMA either.
# Release only: pybind11 links the module with LTO in Release builds.
# Measured (callgrind, linked_bench paper-rigid): 506 -> 455 instructions per tick.
set(FEEDRIG_TICK_LTO_COMPILE "")
set(FEEDRIG_TICK_LTO_LINK "")
if(CMAKE_C_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU"
   AND CMAKE_BUILD_TYPE STREQUAL "Release")
  set(FEEDRIG_TICK_LTO_COMPILE -flto=auto -ffat-lto-objects -ffp-contract=off)
  set(FEEDRIG_TICK_LTO_LINK -flto=auto -ffp-contract=off)
endif()

# The objects of `target` carry LTO bytecode besides their code.
function(feedrig_tick_lto_objects target)
  target_compile_options(${target} PRIVATE ${FEEDRIG_TICK_LTO_COMPILE})
endfunction()

# `target` is linked with link-time optimisation (inlines the tick); its own
# code may inline the loop in turn, so it is compiled without contraction too.
function(feedrig_tick_lto_link target)
  if(FEEDRIG_TICK_LTO_LINK)
    target_compile_options(${target} PRIVATE -ffp-contract=off)
  endif()
  target_link_options(${target} PRIVATE ${FEEDRIG_TICK_LTO_LINK})
endfunction()

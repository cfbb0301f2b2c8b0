# Link-time inlining of the linked rig's lockstep tick.
#
# One tick of LinkedRig::run_ticks (sim/linked) crosses three translation units:
# fr_axis_step (the firmware core, C), Plant::step (sim/src/plant.cpp) and the
# loop itself. Compiled apart, every tick pays two calls and passes the sensor
# and actuation structs through memory. The objects holding them are built with
# GCC's LTO bytecode as well as their ordinary code ("fat" LTO objects): a
# program linked with -flto (the Python module, whose pybind11 link already
# uses it, and linked_bench, so that it measures the module's code) inlines the
# tick into the loop; every other program (the tests, the split links'
# processes, firmware_bench, whose instruction budget is stated for the core
# alone) links the ordinary code as before. Inlining changes no result: no
# contraction into FMA (baseline x86-64, no -mfma), no reassociation; the
# cross-link tests compare the traces bit for bit.
# Measured (callgrind, linked_bench paper-rigid): 506 -> 456 instructions per tick.
set(FEEDRIG_TICK_LTO_COMPILE "")
set(FEEDRIG_TICK_LTO_LINK "")
if(CMAKE_C_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU"
   AND CMAKE_BUILD_TYPE MATCHES "Release|RelWithDebInfo")
  set(FEEDRIG_TICK_LTO_COMPILE -flto=auto -ffat-lto-objects)
  set(FEEDRIG_TICK_LTO_LINK -flto=auto)
endif()

# The objects of `target` carry LTO bytecode besides their code.
function(feedrig_tick_lto_objects target)
  target_compile_options(${target} PRIVATE ${FEEDRIG_TICK_LTO_COMPILE})
endfunction()

# `target` is linked with link-time optimisation (inlines the tick).
function(feedrig_tick_lto_link target)
  target_link_options(${target} PRIVATE ${FEEDRIG_TICK_LTO_LINK})
endfunction()

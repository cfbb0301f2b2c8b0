# The target build: the firmware core cross-built for a Cortex-M, and the
# bare-metal programs that test and measure it under qemu. Configured and built
# from the main build (cmake/FeedrigTarget.cmake, an ExternalProject in
# build/target) with a toolchain file from cmake/toolchains/; it can also be
# configured by hand:
#   cmake -S firmware/target -B build-m7 -G Ninja \
#     -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/cortex-m7.cmake -DCMAKE_BUILD_TYPE=Release
cmake_minimum_required(VERSION 3.20)
project(feedrig_target LANGUAGES C)

get_filename_component(_top ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
set(FEEDRIG_SOURCE_DIR ${_top} CACHE PATH "The feedrig checkout")
# The core's sources: the main build passes the list its own firmware library
# is built from (so a module added there is cross-built too); by hand, every
# firmware/src/*.c.
if(NOT FEEDRIG_FIRMWARE_SOURCES)
  file(GLOB FEEDRIG_FIRMWARE_SOURCES CONFIGURE_DEPENDS ${FEEDRIG_SOURCE_DIR}/firmware/src/*.c)
endif()
# Its include folders likewise (the core's own, and transport/include: fr_io.h).
if(NOT FEEDRIG_FIRMWARE_INCLUDES)
  set(FEEDRIG_FIRMWARE_INCLUDES ${FEEDRIG_SOURCE_DIR}/firmware/include ${FEEDRIG_SOURCE_DIR}/transport/include)
endif()
set(FEEDRIG_QEMU_MACHINE mps2-an500 CACHE STRING "qemu machine the test programs run on (its core is the toolchain's)")
set(FEEDRIG_BOARD_DIR ${CMAKE_CURRENT_SOURCE_DIR}/mps2-an500 CACHE PATH
    "Start-up and linker script of the test board (MPS2: AN385/AN386/AN500 share the memory map)")

if(NOT CMAKE_CROSSCOMPILING)
  message(FATAL_ERROR "firmware/target is the cross build: configure it with a toolchain file from cmake/toolchains/")
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
include(${FEEDRIG_SOURCE_DIR}/cmake/FeedrigWarnings.cmake)

# The core, with the host's flags: C11, -O2, the firmware warning set as errors.
add_library(feedrig_firmware STATIC ${FEEDRIG_FIRMWARE_SOURCES})
target_include_directories(feedrig_firmware PUBLIC ${FEEDRIG_FIRMWARE_INCLUDES})
feedrig_firmware_warnings(feedrig_firmware)
# -fcallgraph-info=su: each object's call graph with stack frames (the size report
# takes the tick's worst-case stack from it). Not through a compiler launcher:
# ccache restores the object from its cache but not this side output.
target_compile_options(feedrig_firmware PRIVATE -O2 -fcallgraph-info=su)
set_target_properties(feedrig_firmware PROPERTIES C_COMPILER_LAUNCHER "")
# the frequency-response multisine at 8 lines here (48 bytes of axis state each; the host
# build has 1024): PUBLIC, so every program sees the core's fr_axis_t (docs/target.md)
target_compile_definitions(feedrig_firmware PUBLIC FR_EX_MAX_LINES=8u)

# Every program below links the same test-side code with the same warnings.
function(feedrig_target_program name)
  add_executable(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES SUFFIX .elf)
  target_include_directories(${name} PRIVATE ${FEEDRIG_SOURCE_DIR}/tests/target)
  target_link_libraries(${name} PRIVATE feedrig_firmware m)
  feedrig_firmware_warnings(${name})
  target_compile_options(${name} PRIVATE -O2)
  target_link_options(${name} PRIVATE -T ${FEEDRIG_BOARD_DIR}/mps2-an500.ld -nostartfiles
                      -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${FEEDRIG_BOARD_DIR}/mps2-an500.ld)
endfunction()

# The closed loop of tests/target/closed_loop.c, stdout over semihosting.
feedrig_target_program(closed_loop ${FEEDRIG_SOURCE_DIR}/tests/target/closed_loop.c
                       ${FEEDRIG_SOURCE_DIR}/tests/target/rigid_plant.c ${FEEDRIG_BOARD_DIR}/startup.c)
target_compile_definitions(closed_loop PRIVATE FEEDRIG_SEMIHOSTING=1)
target_link_options(closed_loop PRIVATE --specs=rdimon.specs)

# Instructions per tick under qemu -icount (make bench).
feedrig_target_program(tick_insns ${FEEDRIG_SOURCE_DIR}/bench/target/tick_insns.c
                       ${FEEDRIG_SOURCE_DIR}/tests/target/rigid_plant.c ${FEEDRIG_BOARD_DIR}/startup.c)
target_compile_definitions(tick_insns PRIVATE FEEDRIG_SEMIHOSTING=1)
target_link_options(tick_insns PRIVATE --specs=rdimon.specs)

# The core as a drive would link it, for the size report (never run).
feedrig_target_program(footprint ${CMAKE_CURRENT_SOURCE_DIR}/footprint.c ${FEEDRIG_BOARD_DIR}/startup.c)
target_link_options(footprint PRIVATE --specs=nosys.specs)

# sizeof(fr_axis_t) and its trace buffer on this ABI, for the size report.
add_library(ram_probe OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/ram_probe.c)
target_include_directories(ram_probe PRIVATE ${FEEDRIG_FIRMWARE_INCLUDES})
target_compile_definitions(ram_probe PRIVATE FR_EX_MAX_LINES=8u)  # as the core here (above)
feedrig_firmware_warnings(ram_probe)

# Where the size report finds what it reads (no paths to guess).
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/target-build.txt CONTENT
"cpu_flags ${FEEDRIG_TARGET_CPU_FLAGS}
qemu_machine ${FEEDRIG_QEMU_MACHINE}
compiler ${CMAKE_C_COMPILER}
compiler_version ${CMAKE_C_COMPILER_VERSION}
size ${CMAKE_SIZE}
nm ${CMAKE_NM}
objdump ${CMAKE_OBJDUMP}
core_library $<TARGET_FILE:feedrig_firmware>
core_objects $<JOIN:$<TARGET_OBJECTS:feedrig_firmware>,;>
ram_probe $<TARGET_OBJECTS:ram_probe>
footprint $<TARGET_FILE:footprint>
closed_loop $<TARGET_FILE:closed_loop>
tick_insns $<TARGET_FILE:tick_insns>
")

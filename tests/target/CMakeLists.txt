# The firmware core on target (docs/target.md).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# The C port of the rigid test plant against the C++ one (host only).
add_executable(target_plant_tests test_rigid_plant_c.cpp rigid_plant.c ${PROJECT_SOURCE_DIR}/tests/firmware/main.cpp)
target_include_directories(target_plant_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests/firmware)
target_link_libraries(target_plant_tests PRIVATE feedrig_firmware Catch2::Catch2 Eigen3::Eigen)
feedrig_cxx_warnings(target_plant_tests)
add_test(NAME target_plant_tests COMMAND target_plant_tests)
set_tests_properties(target_plant_tests PROPERTIES LABELS "firmware;target" TIMEOUT 60)

# The host side of the bit-for-bit comparison: closed_loop.c on the host's firmware library.
add_executable(target_closed_loop_host closed_loop.c rigid_plant.c)
target_include_directories(target_closed_loop_host PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(target_closed_loop_host PRIVATE feedrig_firmware)
feedrig_firmware_warnings(target_closed_loop_host)
target_compile_options(target_closed_loop_host PRIVATE -O2 -ffp-contract=off)

if(FEEDRIG_TARGET)
  find_package(Python 3 COMPONENTS Interpreter REQUIRED)
  set(_run ${PROJECT_SOURCE_DIR}/firmware/target/qemu-run.sh)
  # The trace on target equals the host's bit for bit (three Table 3 gain sets, rigid plant).
  add_test(NAME target_closed_loop_bit_exact
    COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/compare_traces.py
            --host $<TARGET_FILE:target_closed_loop_host> --qemu-run ${_run}
            --machine ${FEEDRIG_TARGET_QEMU_MACHINE} --image ${FEEDRIG_TARGET_DIR}/closed_loop.elf)
  # No fused multiply-add in the core, and no libm call beyond the ones docs/target.md accounts for.
  add_test(NAME target_core_code
    COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_core_code.py ${FEEDRIG_TARGET_DIR})
  # Flash, RAM and stack within firmware/target/size-budget.txt.
  add_test(NAME target_size_budget
    COMMAND ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/firmware/target/size_report.py ${FEEDRIG_TARGET_DIR} --check)
  set_tests_properties(target_closed_loop_bit_exact target_core_code target_size_budget
    PROPERTIES LABELS target TIMEOUT 180)
endif()

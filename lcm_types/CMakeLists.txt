# LCM message types of the split rig (lcm_types/*.lcm, package feedrig_lcm: a name of its own, so
# that the Python binding never collides with the host package feedrig) and the
# bindings lcm-gen makes of them, all in the build tree (never committed):
#   ${CMAKE_CURRENT_BINARY_DIR}/c/feedrig_lcm_lcmt_*.{c,h}  -> feedrig_lcmtypes_c
#   ${CMAKE_CURRENT_BINARY_DIR}/cpp/feedrig_lcm/lcmt_*.hpp  -> feedrig_lcmtypes_cpp
#   ${CMAKE_CURRENT_BINARY_DIR}/python/feedrig_lcm/lcmt_*.py (host/feedrig/links/lcm_link.py
#                                                            loads this package by path)
# lcm, lcm-gen and lcmConfig.cmake come from the PyPI `lcm` wheel in .venv;
# scripts/setup.sh passes -Dlcm_DIR=<site-packages>/lib/lcm/cmake.
find_package(lcm 1.5 CONFIG QUIET)
if(NOT lcm_FOUND)
  message(FATAL_ERROR
    "lcm not found. Pass -Dlcm_DIR=<venv site-packages>/lib/lcm/cmake (the PyPI lcm "
    "wheel ships lcmConfig.cmake there; scripts/setup.sh does this), or run `make setup`.")
endif()
# visible to the port directories too (imported targets are directory-scoped)
set_target_properties(lcm lcm-gen PROPERTIES IMPORTED_GLOBAL TRUE)

file(GLOB FEEDRIG_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
list(SORT FEEDRIG_LCM_FILES)
set(_gen ${CMAKE_CURRENT_BINARY_DIR})
set(_c_sources)
set(_outputs)
foreach(f ${FEEDRIG_LCM_FILES})
  get_filename_component(t ${f} NAME_WE)
  list(APPEND _c_sources ${_gen}/c/feedrig_lcm_${t}.c)
  list(APPEND _outputs ${_gen}/c/feedrig_lcm_${t}.c ${_gen}/c/feedrig_lcm_${t}.h
                       ${_gen}/cpp/feedrig_lcm/${t}.hpp ${_gen}/python/feedrig_lcm/${t}.py)
endforeach()
list(APPEND _outputs ${_gen}/python/feedrig_lcm/__init__.py)

add_custom_command(
  OUTPUT ${_outputs}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${_gen}/c ${_gen}/cpp ${_gen}/python
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_gen}/c ${_gen}/cpp ${_gen}/python
  COMMAND $<TARGET_FILE:lcm-gen>
          --c --c-cpath ${_gen}/c --c-hpath ${_gen}/c
          --cpp --cpp-std c++11 --cpp-hpath ${_gen}/cpp
          --python --ppath ${_gen}/python
          ${FEEDRIG_LCM_FILES}
  DEPENDS ${FEEDRIG_LCM_FILES}
  COMMENT "lcm-gen: C, C++ and Python bindings of lcm_types/*.lcm"
  VERBATIM)
add_custom_target(feedrig_lcmtypes_gen ALL DEPENDS ${_outputs})

# C++ (header-only) for the firmware and plant ports.
add_library(feedrig_lcmtypes_cpp INTERFACE)
target_include_directories(feedrig_lcmtypes_cpp INTERFACE ${_gen}/cpp)
target_link_libraries(feedrig_lcmtypes_cpp INTERFACE lcm)
# lcm_coretypes.h decodes doubles through int64_t pointers: without this, GCC at
# -O2/-O3 may drop those stores (strict aliasing) and decode zeros.
target_compile_options(feedrig_lcmtypes_cpp INTERFACE -fno-strict-aliasing)
add_dependencies(feedrig_lcmtypes_cpp feedrig_lcmtypes_gen)

# C, compiled so that the C binding is known to build (a C port can link it).
add_library(feedrig_lcmtypes_c STATIC ${_c_sources})
target_include_directories(feedrig_lcmtypes_c PUBLIC $<BUILD_INTERFACE:${_gen}/c>
                                                     $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/feedrig/lcm>)
target_link_libraries(feedrig_lcmtypes_c PUBLIC lcm)
target_compile_options(feedrig_lcmtypes_c PUBLIC -fno-strict-aliasing)
add_dependencies(feedrig_lcmtypes_c feedrig_lcmtypes_gen)

# Java, for lcm-spy (docs/field-tools.md): feedrig_lcmtypes.jar, built where a JDK and the lcm
# wheel's lcm.jar (the imported target lcm-java) are found; skipped quietly elsewhere.
option(FEEDRIG_LCM_JAVA "Build the Java binding of the LCM types (feedrig_lcmtypes.jar, for lcm-spy) where a JDK is found" ON)
if(FEEDRIG_LCM_JAVA AND TARGET lcm-java)
  find_package(Java 1.8 COMPONENTS Development QUIET)
  get_target_property(_lcm_jar lcm-java JAR_FILE)
  if(Java_FOUND AND _lcm_jar AND EXISTS "${_lcm_jar}")
    include(UseJava)
    set(_java_sources)
    foreach(f ${FEEDRIG_LCM_FILES})
      get_filename_component(t ${f} NAME_WE)
      list(APPEND _java_sources ${_gen}/java/feedrig_lcm/${t}.java)
    endforeach()
    add_custom_command(
      OUTPUT ${_java_sources}
      COMMAND ${CMAKE_COMMAND} -E rm -rf ${_gen}/java
      COMMAND ${CMAKE_COMMAND} -E make_directory ${_gen}/java
      COMMAND $<TARGET_FILE:lcm-gen> --java --jpath ${_gen}/java ${FEEDRIG_LCM_FILES}
      DEPENDS ${FEEDRIG_LCM_FILES}
      COMMENT "lcm-gen: Java binding of lcm_types/*.lcm (for lcm-spy)"
      VERBATIM)
    add_jar(feedrig_lcmtypes_java SOURCES ${_java_sources} INCLUDE_JARS "${_lcm_jar}"
            OUTPUT_NAME feedrig_lcmtypes)
    set(FEEDRIG_LCM_JAR "${_lcm_jar}" CACHE INTERNAL "lcm.jar of the lcm wheel (lcm-spy's classpath)")
  else()
    message(STATUS "feedrig: no JDK or no lcm.jar: the Java LCM types (lcm-spy) are not built")
  endif()
endif()

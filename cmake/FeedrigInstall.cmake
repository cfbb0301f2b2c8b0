# The installed package (`cmake --install build --prefix P`):
#   include/feedrig/     fr_plant.h, fr_fixture.h (the plant's C API and the test fixture),
#                        fr_io.h and the firmware core's headers
#   lib/                 libfeedrig_plant.so (the plant, C ABI), libfeedrig_firmware.a (the core)
#   lib/cmake/feedrig/   feedrigConfig.cmake: find_package(feedrig CONFIG [COMPONENTS lcm can])
#                        -> feedrig::plant, feedrig::firmware; feedrig_PROGRAM_DIR, feedrig_RIG_DIR
#   lib/pkgconfig/       feedrig-plant.pc, feedrig-firmware.pc (relocatable: ${pcfiledir})
#   share/feedrig/rigs/  the shipped rig files: what libfeedrig_plant and the programs find
#                        at run time (../share/feedrig/rigs beside their bin/ and lib/)
#   bin/                 feedrig-fw, feedrig-plant (component lcm), feedrig-can-fw,
#                        feedrig-can-plant (component can)
#   share/feedrig/canopen/, can/, modelica/  the drive's EDS, the bus's DBCs, the Modelica models
#   share/feedrig/lcm_types/  the *.lcm types, their Python binding (python/feedrig_lcm/) and,
#                        where a JDK was found, the Java one (feedrig_lcmtypes.jar, for lcm-spy)
# The wheel (pip install ., pyproject.toml: scikit-build-core, SKBUILD set) is this same
# install with the directories under feedrig/ inside site-packages (feedrig/bin, feedrig/lib,
# feedrig/share, feedrig/include: CMAKE_INSTALL_*DIR from pyproject.toml), the programs'
# RUNPATH relative ($ORIGIN: liblcm from the lcm wheel's site-packages/lib), and the Python
# module feedrig/_native (host/native/CMakeLists.txt).
include(CMakePackageConfigHelpers)

set(FEEDRIG_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/feedrig)
set(FEEDRIG_INSTALL_RIGDIR ${CMAKE_INSTALL_DATADIR}/feedrig/rigs)

set_target_properties(feedrig_plant PROPERTIES EXPORT_NAME plant INSTALL_RPATH "$ORIGIN")
set_target_properties(feedrig_firmware PROPERTIES EXPORT_NAME firmware)
set_target_properties(feedrig_io PROPERTIES EXPORT_NAME io)

install(TARGETS feedrig_plant feedrig_firmware feedrig_io EXPORT feedrigTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT plant
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT firmware)
install(FILES
  ${PROJECT_SOURCE_DIR}/sim/capi/include/feedrig/fr_plant.h
  ${PROJECT_SOURCE_DIR}/sim/capi/include/feedrig/fr_fixture.h
  ${PROJECT_SOURCE_DIR}/transport/include/feedrig/fr_io.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/feedrig COMPONENT plant)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/firmware/include/feedrig/
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/feedrig COMPONENT firmware FILES_MATCHING PATTERN "*.h")
install(DIRECTORY ${PROJECT_SOURCE_DIR}/sim/rigs/ DESTINATION ${FEEDRIG_INSTALL_RIGDIR} COMPONENT plant)
# the files the host and the field's tools read (feedrig.resources finds them in a wheel)
install(FILES ${PROJECT_SOURCE_DIR}/firmware/port/canopen/feedrig-drive.eds
  DESTINATION ${CMAKE_INSTALL_DATADIR}/feedrig/canopen COMPONENT plant)
install(FILES ${PROJECT_SOURCE_DIR}/transport/can/feedrig.dbc ${PROJECT_SOURCE_DIR}/transport/can/feedrig-classic.dbc
  DESTINATION ${CMAKE_INSTALL_DATADIR}/feedrig/can COMPONENT plant)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/sim/modelica/ DESTINATION ${CMAKE_INSTALL_DATADIR}/feedrig/modelica
  COMPONENT plant FILES_MATCHING PATTERN "*.mo")

# The programs: RUNPATH to the shared libraries they were linked with that are not
# on the system's path (liblcm from its wheel).
set(_programs "")
if(FEEDRIG_LCM)
  list(APPEND _programs feedrig-fw feedrig-plant)
endif()
if(FEEDRIG_CAN)
  list(APPEND _programs feedrig-can-fw feedrig-can-plant)
endif()
set(_rpath "")
if(FEEDRIG_LCM AND TARGET lcm)  # liblcm from where it was found (the PyPI wheel's lib/)
  foreach(cfg RELEASE RELWITHDEBINFO DEBUG NOCONFIG)
    get_target_property(_loc lcm IMPORTED_LOCATION_${cfg})
    if(_loc)
      get_filename_component(_dir "${_loc}" DIRECTORY)
      list(APPEND _rpath "${_dir}")
      break()
    endif()
  endforeach()
endif()
if(SKBUILD)
  # a wheel: nothing of the build machine's paths; liblcm is site-packages/lib/liblcm.so.1 (the
  # lcm wheel, a dependency of feedrig's), relative to the programs' feedrig/bin/
  file(RELATIVE_PATH _rel "/${CMAKE_INSTALL_BINDIR}" "/lib")
  foreach(p ${_programs})
    set_target_properties(${p} PROPERTIES INSTALL_RPATH "$ORIGIN/${_rel};$ORIGIN/../${CMAKE_INSTALL_LIBDIR}"
                          INSTALL_RPATH_USE_LINK_PATH FALSE)
  endforeach()
else()
  foreach(p ${_programs})
    set_target_properties(${p} PROPERTIES INSTALL_RPATH "${_rpath}" INSTALL_RPATH_USE_LINK_PATH TRUE)
  endforeach()
endif()
if(_programs)
  install(TARGETS ${_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT programs)
endif()

install(EXPORT feedrigTargets NAMESPACE feedrig:: DESTINATION ${FEEDRIG_INSTALL_CMAKEDIR} COMPONENT plant)

# The LCM message types' C binding (feedrig::lcmtypes, component lcm): for a foreign
# firmware that speaks the plant link (docs/firmware-api.md, minimal drive). It needs lcm,
# found again by the package's users where this build found it (lcm_DIR).
if(FEEDRIG_LCM)
  set_target_properties(feedrig_lcmtypes_c PROPERTIES EXPORT_NAME lcmtypes)
  install(TARGETS feedrig_lcmtypes_c EXPORT feedrigLcmTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT lcm)
  install(DIRECTORY ${PROJECT_BINARY_DIR}/lcm_types/c/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/feedrig/lcm
          COMPONENT lcm FILES_MATCHING PATTERN "*.h")
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/lcm_types/ DESTINATION ${CMAKE_INSTALL_DATADIR}/feedrig/lcm_types
          COMPONENT lcm FILES_MATCHING PATTERN "*.lcm")
  install(DIRECTORY ${PROJECT_BINARY_DIR}/lcm_types/python/feedrig_lcm/ DESTINATION ${CMAKE_INSTALL_DATADIR}/feedrig/lcm_types/python/feedrig_lcm
          COMPONENT lcm FILES_MATCHING PATTERN "*.py")
  if(TARGET feedrig_lcmtypes_java)
    include(UseJava)
    install_jar(feedrig_lcmtypes_java DESTINATION ${CMAKE_INSTALL_DATADIR}/feedrig/lcm_types COMPONENT lcm)
  endif()
  install(EXPORT feedrigLcmTargets NAMESPACE feedrig:: DESTINATION ${FEEDRIG_INSTALL_CMAKEDIR} COMPONENT lcm)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/feedrigConfig.cmake.in
  ${PROJECT_BINARY_DIR}/feedrigConfig.cmake
  INSTALL_DESTINATION ${FEEDRIG_INSTALL_CMAKEDIR}
  PATH_VARS FEEDRIG_INSTALL_RIGDIR CMAKE_INSTALL_BINDIR CMAKE_INSTALL_INCLUDEDIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/feedrigConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/feedrigConfig.cmake ${PROJECT_BINARY_DIR}/feedrigConfigVersion.cmake
  DESTINATION ${FEEDRIG_INSTALL_CMAKEDIR} COMPONENT plant)

foreach(pc feedrig-plant feedrig-firmware)
  configure_file(${PROJECT_SOURCE_DIR}/cmake/${pc}.pc.in ${PROJECT_BINARY_DIR}/${pc}.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/${pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT plant)
endforeach()

# The Python binding of the linked rig (firmware core + plant in one process).
find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
file(GLOB FEEDRIG_NATIVE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(FEEDRIG_NATIVE_SOURCES)
  pybind11_add_module(_native ${FEEDRIG_NATIVE_SOURCES})
  target_link_libraries(_native PRIVATE feedrig_linked)
  feedrig_cxx_warnings(_native)
  feedrig_tick_lto_link(_native)  # pybind11 links it with LTO already; see cmake/FeedrigTickLto.cmake
  if(SKBUILD)
    # the wheel (pip install ., scikit-build-core): installed into the package
    install(TARGETS _native LIBRARY DESTINATION feedrig COMPONENT python)
  else()
    # placed inside the package so `import feedrig._native` works from the checkout
    set_target_properties(_native PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_SOURCE_DIR}/host/feedrig)
  endif()
endif()

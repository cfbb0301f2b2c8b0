find_package(Catch2 2.13 REQUIRED)
include(Catch)

add_subdirectory(firmware)
add_subdirectory(sim)
add_subdirectory(canopen)
add_subdirectory(target)

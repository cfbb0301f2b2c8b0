# Linux ports of the firmware: shared drive-side command handling (C++), and
# the transports that later issues add (LCM, SocketCAN/CANopen).
add_library(feedrig_port STATIC common/drive_service.cpp common/param_store.cpp)
target_include_directories(feedrig_port PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(feedrig_port PUBLIC feedrig_firmware)
feedrig_cxx_warnings(feedrig_port)
add_subdirectory(linux)
add_subdirectory(canopen)

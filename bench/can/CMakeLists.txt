# Raw SocketCAN ping-pong between two processes (the baseline of bench/can/bench_can.py).
add_executable(can-pingpong can_pingpong.cpp)
target_link_libraries(can-pingpong PRIVATE feedrig_socketcan)
feedrig_cxx_warnings(can-pingpong)

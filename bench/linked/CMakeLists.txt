add_executable(linked_bench linked_bench.cpp)
target_link_libraries(linked_bench PRIVATE feedrig_linked)
feedrig_cxx_warnings(linked_bench)
feedrig_tick_lto_link(linked_bench)  # the tick inlined, as in the Python module

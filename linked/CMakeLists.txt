# The linked rig: firmware core + plant in one process, the one layer that
# links both (docs/architecture.md, "Native layers").
add_library(feedrig_linked STATIC linked_rig.cpp)
target_include_directories(feedrig_linked PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(feedrig_linked PUBLIC feedrig_sim feedrig_port)
feedrig_cxx_warnings(feedrig_linked)
feedrig_tick_lto_objects(feedrig_linked)  # see cmake/FeedrigTickLto.cmake

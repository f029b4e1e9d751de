# What the drivers share and only they (and the layers above) use: the source URI's
# query string, the owned file descriptor.
add_library(calibd_driver_common STATIC uri_query.cpp)
target_include_directories(calibd_driver_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_driver_common PUBLIC calibd_core spdlog::spdlog)

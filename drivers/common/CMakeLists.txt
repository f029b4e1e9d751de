# What the drivers share and only they (and the layers above) use: the source URI's
# query string, the owned file descriptor, and the components' named loggers
# (component_log.h: used by the drivers, the pipeline and the daemon; core never logs).
add_library(calibd_driver_common STATIC uri_query.cpp component_log.cpp)
target_include_directories(calibd_driver_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_driver_common PUBLIC calibd_core spdlog::spdlog)

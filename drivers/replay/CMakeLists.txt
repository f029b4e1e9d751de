add_library(calibd_replay STATIC replay_source.cpp image_file.cpp)
target_include_directories(calibd_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_replay PUBLIC calibd_core)

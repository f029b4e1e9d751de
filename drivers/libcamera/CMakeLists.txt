# libcamera capture driver (built only when pkg-config finds libcamera).
add_library(calibd_libcamera STATIC libcamera_source.cpp)
target_include_directories(calibd_libcamera PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_libcamera PUBLIC calibd_core calibd_driver_common PkgConfig::LIBCAMERA)

# core: pure calibration logic. Never V4L2, libcamera, sockets or systemd.
file(GLOB CALIBD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(calibd_core STATIC ${CALIBD_CORE_SOURCES})
target_include_directories(calibd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_include_directories(calibd_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(calibd_core PUBLIC ${OpenCV_LIBS} Ceres::ceres Eigen3::Eigen spdlog::spdlog yaml-cpp
                      Threads::Threads)
# No JSON in core: the wire formats live in the daemon's protocol module, the view
# journal (JSON records on disk) in the pipeline library.

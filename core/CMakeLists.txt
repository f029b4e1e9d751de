# core: pure calibration logic. Never V4L2, libcamera, sockets or systemd; never logs
# (what goes wrong is returned to the caller, who logs it where it is handled).
# The atomic file writer is a target of its own (POSIX alone), so that calibctl can
# save its pictures without linking OpenCV or Ceres.
add_library(calibd_atomic_file STATIC atomic_file.cpp)
target_include_directories(calibd_atomic_file PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

file(GLOB CALIBD_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM CALIBD_CORE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/atomic_file.cpp)
add_library(calibd_core STATIC ${CALIBD_CORE_SOURCES})
target_include_directories(calibd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_include_directories(calibd_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(calibd_core PUBLIC calibd_atomic_file ${OpenCV_LIBS} Ceres::ceres Eigen3::Eigen yaml-cpp
                      Threads::Threads)
# No JSON in core: the wire formats live in protocol/, the view journal (JSON records
# on disk) in the pipeline library.

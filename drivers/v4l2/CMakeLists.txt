# V4L2 capture driver: direct ioctls on linux/videodev2.h, mmap streaming, MJPEG via libjpeg-turbo
# on a decode thread of its own.
add_library(calibd_v4l2 STATIC
  v4l2_source.cpp
  buffer_accounting.cpp
  v4l2_device.cpp
  v4l2_controls.cpp
  v4l2_format.cpp
  v4l2_options.cpp
  mjpeg_decoder.cpp
  mjpeg_decode_thread.cpp)
target_include_directories(calibd_v4l2 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_v4l2 PUBLIC calibd_core calibd_driver_common PRIVATE PkgConfig::TURBOJPEG)

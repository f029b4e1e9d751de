# drivers: FrameSource implementations, one folder and one target each, and the
# factory that maps a source URI to a driver (explicit registration, no static
# initialisers).
add_subdirectory(replay)
set(CALIBD_DRIVER_TARGETS calibd_replay)
set(CALIBD_DRIVER_DEFS)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/v4l2/CMakeLists.txt)
  add_subdirectory(v4l2)
  list(APPEND CALIBD_DRIVER_TARGETS calibd_v4l2)
  list(APPEND CALIBD_DRIVER_DEFS CALIBD_HAVE_V4L2=1)
endif()
if(LIBCAMERA_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/libcamera/CMakeLists.txt)
  add_subdirectory(libcamera)
  list(APPEND CALIBD_DRIVER_TARGETS calibd_libcamera)
  list(APPEND CALIBD_DRIVER_DEFS CALIBD_HAVE_LIBCAMERA=1)
endif()

# component_log: the components' named loggers, used by the drivers, the pipeline
# and the daemon (core never logs). Each driver links it back: a cycle between
# static libraries, which CMake resolves by repeating them on the link line.
add_library(calibd_drivers STATIC source_factory.cpp component_log.cpp)
target_include_directories(calibd_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(calibd_drivers PRIVATE ${CALIBD_DRIVER_DEFS})
target_link_libraries(calibd_drivers PUBLIC calibd_core spdlog::spdlog ${CALIBD_DRIVER_TARGETS})
foreach(driver ${CALIBD_DRIVER_TARGETS})
  target_link_libraries(${driver} PUBLIC calibd_drivers)
endforeach()

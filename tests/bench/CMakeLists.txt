# Benchmarks: one executable per bench_*.cpp. Each links the core, the synthetic
# renderer when it is built, and Google Benchmark (harmless for plain binaries).
find_package(benchmark REQUIRED)
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE calibd_core benchmark::benchmark)
  if(TARGET calibd_renderer)
    target_link_libraries(${name} PRIVATE calibd_renderer)
  endif()
  if(name STREQUAL "bench_capture" AND TARGET calibd_v4l2)
    # libjpeg-turbo directly too: the bench encodes its webcam-like test frame with it.
    target_link_libraries(${name} PRIVATE calibd_v4l2 PkgConfig::TURBOJPEG)
  endif()
  target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
endforeach()

# The daemon with several paced replay cameras (bench_daemon_cameras.py): the
# frames are rendered once into the build directory by render_hand_held. About
# a minute and a half, so it is not in the default run: `ctest -C bench -L bench`.
if(TARGET calibd_renderer)
  add_executable(render_hand_held render_hand_held.cpp)
  target_link_libraries(render_hand_held PRIVATE calibd_core calibd_renderer)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_Interpreter_FOUND)
    add_test(NAME bench_daemon_cameras CONFIGURATIONS bench
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/bench_daemon_cameras.py
                     --calibd $<TARGET_FILE:calibd> --render $<TARGET_FILE:render_hand_held>
                     --frames ${CMAKE_CURRENT_BINARY_DIR}/hand-held)
    set_tests_properties(bench_daemon_cameras PROPERTIES LABELS bench TIMEOUT 900 SKIP_RETURN_CODE 77)
  endif()
endif()

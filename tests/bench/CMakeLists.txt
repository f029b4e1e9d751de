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

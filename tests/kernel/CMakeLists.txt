# Kernel tests: the V4L2 and libcamera drivers against vivid and vimc in a qemu guest.
# One fixture (kernel_suite) boots qemu once and writes a result file; each guest test
# is its own ctest reading its line (exit 77 = skipped, with the reason).
set(KTEST_SOURCES ktest_main.cpp ktest_util.cpp ktest_v4l2.cpp ktest_loopback.cpp ktest_bench.cpp
  ktest_rig.cpp ktest_rig_daemon.cpp)
set(KTEST_NAMES
  v4l2_capture_yuyv_640x480
  v4l2_capture_yuyv_1280x720
  v4l2_capture_nv12_640x480
  v4l2_capture_grey_1280x720
  v4l2_loopback_calibration
  v4l2_disconnect_reconnect
  v4l2_bad_input
  v4l2_rig_pairing
  bench_live_capture
  bench_rig_720p30
  bench_rig_daemon
  v4l2_rig_daemon_disconnect)
if(TARGET calibd_libcamera)
  list(APPEND KTEST_SOURCES ktest_libcamera.cpp)
  list(APPEND KTEST_NAMES libcamera_vimc_capture)
endif()

add_executable(calibd_ktest ${KTEST_SOURCES})
target_link_libraries(calibd_ktest PRIVATE calibd_v4l2 calibd_core nlohmann_json::nlohmann_json)
if(TARGET calibd_libcamera)
  target_link_libraries(calibd_ktest PRIVATE calibd_libcamera)
  target_compile_definitions(calibd_ktest PRIVATE CALIBD_KTEST_LIBCAMERA=1)
endif()

set(KTEST_BENCH_ARG)
# tests/bench is configured after this folder: test for the source, not the target.
if(CALIBD_BUILD_BENCH AND EXISTS ${PROJECT_SOURCE_DIR}/tests/bench/bench_capture.cpp)
  set(KTEST_BENCH_ARG --bench $<TARGET_FILE:bench_capture>)
  list(APPEND KTEST_NAMES bench_capture_replay)
endif()

# The daemon itself, for bench_rig_daemon (it runs calibd in the guest).
set(KTEST_CALIBD_ARG)
if(TARGET calibd)
  set(KTEST_CALIBD_ARG --calibd $<TARGET_FILE:calibd>)
endif()

string(JOIN " " KTEST_LIST ${KTEST_NAMES})
set(KTEST_RESULTS ${CMAKE_CURRENT_BINARY_DIR}/kernel-results.txt)
add_test(NAME kernel_suite
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_kernel_tests.sh
          --build-dir ${CMAKE_CURRENT_BINARY_DIR}
          --results ${KTEST_RESULTS}
          --ktest $<TARGET_FILE:calibd_ktest> ${KTEST_BENCH_ARG} ${KTEST_CALIBD_ARG}
          --data ${CALIBD_TEST_DATA}/opencv-left
          --source-dir ${PROJECT_SOURCE_DIR}
          --tests "${KTEST_LIST}")
# The script stops a stuck guest itself (its limits grow with how slow the guest
# runs); this is only the last guard.
# COST: the longest test, started first so that the rest of a parallel run overlaps it.
set_tests_properties(kernel_suite PROPERTIES LABELS kernel FIXTURES_SETUP kernel_results TIMEOUT 3600 COST 1000)
foreach(name ${KTEST_NAMES})
  add_test(NAME kernel_${name}
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_result.sh ${KTEST_RESULTS} ${name})
  set_tests_properties(kernel_${name} PROPERTIES LABELS kernel FIXTURES_REQUIRED kernel_results
                       SKIP_RETURN_CODE 77 TIMEOUT 30)
endforeach()

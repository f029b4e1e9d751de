# Synthetic images and corners with known truth: the renderer library (also
# used by other test folders and the benchmarks) and the acceptance tests on it.
add_library(calibd_renderer STATIC renderer.cpp)
target_include_directories(calibd_renderer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_renderer PUBLIC calibd_core)

# The unit tests of the calibration math draw their poses and corners from
# the same generator (tests/unit is added before this folder).
foreach(t test_calibrator test_calibrator_weights test_zhang test_charuco test_aprilgrid test_board_print test_bad_numerical_input
        test_calibration_check test_rig_check test_rig_covariance test_rig_outliers test_rig_warm_start
        test_rig_start)
  if(TARGET ${t})
    target_link_libraries(${t} PRIVATE calibd_renderer)
  endif()
endforeach()

# A build that runs other folders' tests only (TSan's) needs the renderer, not
# the acceptance tests on it.
option(CALIBD_SYNTHETIC_TESTS "Build the synthetic acceptance tests (the renderer is always built)" ON)
if(NOT CALIBD_SYNTHETIC_TESTS)
  return()
endif()

file(GLOB SYNTHETIC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${SYNTHETIC_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE calibd_renderer GTest::gtest_main)
  gtest_discover_tests(${name} PROPERTIES LABELS synthetic DISCOVERY_TIMEOUT 60)
endforeach()


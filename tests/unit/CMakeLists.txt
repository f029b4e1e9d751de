# Unit tests of core/ and of the drivers' parts: one binary per file test_*.cpp, each
# test a ctest entry.
# A build that runs a few of them (TSan's: the unit tests whose code runs threads of its
# own) lists them in CALIBD_UNIT_TESTS and compiles only those.
set(CALIBD_UNIT_TESTS "" CACHE STRING "Unit test binaries to build (e.g. test_detector;test_calibrator); empty: every one")
file(GLOB UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${UNIT_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  if(CALIBD_UNIT_TESTS AND NOT name IN_LIST CALIBD_UNIT_TESTS)
    continue()
  endif()
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE calibd_core GTest::gtest_main GTest::gmock)
  if(name STREQUAL "test_uri_query")
    target_link_libraries(${name} PRIVATE calibd_driver_common)
  endif()
  if(name MATCHES "^test_v4l2_" AND TARGET calibd_v4l2)
    target_link_libraries(${name} PRIVATE calibd_v4l2 PkgConfig::TURBOJPEG)
  endif()
  target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
  gtest_discover_tests(${name} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
  set_property(GLOBAL APPEND PROPERTY CALIBD_UNIT_TEST_TARGETS ${name}) # checked by tests/style
endforeach()

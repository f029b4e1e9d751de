# Tests of the replay driver (drivers/replay) on the bundled images.
file(GLOB REPLAY_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${REPLAY_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE calibd_drivers GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}"
                                             CALIBD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS replay DISCOVERY_TIMEOUT 60)
endforeach()

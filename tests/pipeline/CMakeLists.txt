# Tests of the pipeline library (label `pipeline`): its parts, each
# alone (test_frame_slot, test_view_journal, ...; parts_fixture.h builds the parts
# the detection worker and the solver share), and the whole pipeline's threads on
# recorded images (test_pipeline). One binary per file test_*.cpp.
file(GLOB PIPELINE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${PIPELINE_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE calibd_pipeline GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
  # One label: gtest_discover_tests (CMake 3.25) splits a list of labels into
  # property names, so "unit;pipeline" would give `unit` alone.
  gtest_discover_tests(${name} PROPERTIES LABELS pipeline DISCOVERY_TIMEOUT 60)
  set_property(GLOBAL APPEND PROPERTY CALIBD_UNIT_TEST_TARGETS ${name}) # checked by tests/style
endforeach()

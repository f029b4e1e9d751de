# Real photographs (tests/data): calibd's detector beside plain OpenCV on the same images.
file(GLOB REAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${REAL_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE calibd_core GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
  gtest_discover_tests(${name} PROPERTIES LABELS real DISCOVERY_TIMEOUT 60)
endforeach()

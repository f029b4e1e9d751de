find_package(GTest REQUIRED)
include(GoogleTest)

# Where the tests find bundled data and the built binaries.
set(CALIBD_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
# time_scale.h: time limits scaled to how busy the machine is.
include_directories(${CMAKE_CURRENT_SOURCE_DIR})

# A sanitizer build lists only the folders whose tests it runs (CMakePresets.json),
# so it does not compile what it never tests.
set(CALIBD_TEST_FOLDERS "unit;pipeline;synthetic;gate;replay;cli;system;faults;kernel;fuzz;style;real" CACHE STRING
    "Test folders to build (in this order: later folders use targets of earlier ones)")
foreach(dir ${CALIBD_TEST_FOLDERS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
if(CALIBD_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

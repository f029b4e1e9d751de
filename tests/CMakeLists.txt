find_package(GTest REQUIRED)
include(GoogleTest)

# Where the tests find bundled data and the built binaries.
set(CALIBD_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)

foreach(dir unit synthetic gate replay cli system faults kernel fuzz style)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
if(CALIBD_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

# The web page's tests: the page in headless Chromium (label `browser`), the
# server under 20 streams and a stalled one, and a client from another address
# (label `system`), and a rig's tab over a rendered stereo pair (label `browser`). They
# exit 77 (skipped, with the reason) where they cannot run.
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_FOUND)
  return()
endif()

add_test(NAME web_browser
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_browser.py
                 --calibd $<TARGET_FILE:calibd> --data ${CALIBD_TEST_DATA}
                 --artefacts ${CMAKE_CURRENT_BINARY_DIR}/browser-artefacts)
set_tests_properties(web_browser PROPERTIES LABELS browser TIMEOUT 300 SKIP_RETURN_CODE 77)

foreach(case streams remote)
  add_test(NAME web_${case}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_streams.py
                   --calibd $<TARGET_FILE:calibd> --calibctl $<TARGET_FILE:calibctl>
                   --data ${CALIBD_TEST_DATA} ${case})
  set_tests_properties(web_${case} PROPERTIES LABELS system TIMEOUT 300 SKIP_RETURN_CODE 77)
endforeach()

# The rig's tab: two paced replays of the rendered stereo pair, written by a helper.
add_executable(write_stereo_pair write_stereo_pair.cpp ${PROJECT_SOURCE_DIR}/tests/synthetic/renderer.cpp)
target_include_directories(write_stereo_pair PRIVATE ${PROJECT_SOURCE_DIR}/tests/synthetic ${PROJECT_SOURCE_DIR}/tests/cli)
target_link_libraries(write_stereo_pair PRIVATE calibd_core)
add_test(NAME web_browser_rig
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_browser_rig.py
                 --calibd $<TARGET_FILE:calibd> --writer $<TARGET_FILE:write_stereo_pair>
                 --artefacts ${CMAKE_CURRENT_BINARY_DIR}/browser-rig-artefacts)
set_tests_properties(web_browser_rig PROPERTIES LABELS browser TIMEOUT 300 SKIP_RETURN_CODE 77)

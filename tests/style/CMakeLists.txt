# Style checks on the source tree (label `style`): no function over 80 lines in
# core/, drivers/, pipeline/, protocol/ and daemon/ beyond those in function_length.allow;
# no log message with a hand-typed component or camera prefix, no log call on
# spdlog's default logger, no logging in core/; no fixed sleep over 100 ms in the
# sources of the tests labelled `unit` (which include those labelled `pipeline`), as
# their folders list them in CALIBD_UNIT_TEST_TARGETS; each layer includes only the
# layers below it (core < drivers < pipeline < protocol < daemon).
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_FOUND)
  return()
endif()
add_test(NAME style_function_length
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_function_length.py
                 --root ${PROJECT_SOURCE_DIR} --allow ${CMAKE_CURRENT_SOURCE_DIR}/function_length.allow)
add_test(NAME style_function_length_scanner
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_function_length.py)
add_test(NAME style_log_calls
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_log_calls.py --root ${PROJECT_SOURCE_DIR})
add_test(NAME style_log_calls_scanner
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_log_calls.py)
get_property(unit_targets GLOBAL PROPERTY CALIBD_UNIT_TEST_TARGETS)
set(unit_sources)
foreach(target ${unit_targets})
  get_target_property(sources ${target} SOURCES)
  get_target_property(source_dir ${target} SOURCE_DIR)
  foreach(src ${sources})
    cmake_path(ABSOLUTE_PATH src BASE_DIRECTORY ${source_dir} NORMALIZE)
    list(APPEND unit_sources ${src})
  endforeach()
endforeach()
list(REMOVE_DUPLICATES unit_sources)
add_test(NAME style_test_sleeps
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_test_sleeps.py
                 --root ${PROJECT_SOURCE_DIR} ${unit_sources})
add_test(NAME style_test_sleeps_scanner
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_test_sleeps.py)
add_test(NAME style_layers COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_layers.py)
set_tests_properties(style_function_length style_function_length_scanner style_log_calls style_log_calls_scanner
                     style_test_sleeps style_test_sleeps_scanner style_layers PROPERTIES LABELS style TIMEOUT 60)

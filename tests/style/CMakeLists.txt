# Style checks on the source tree (label `style`): no function over 80 lines in
# core/, drivers/, daemon/ and pipeline/ beyond those in function_length.allow;
# no log message with a hand-typed component or camera prefix, no log call on
# spdlog's default logger, no logging in core/.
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
set_tests_properties(style_function_length style_function_length_scanner style_log_calls style_log_calls_scanner
                     PROPERTIES LABELS style TIMEOUT 60)
# Each layer includes only the layers below it (core < drivers < pipeline < protocol < daemon).
add_test(NAME style_layers COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_layers.py)
set_tests_properties(style_layers PROPERTIES LABELS style TIMEOUT 60)

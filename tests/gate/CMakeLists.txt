# The pose gate's sequence acceptance tests (label gate) and its benchmark.
# The sequence is rendered once per run, so the whole binary is one ctest entry.
if(NOT TARGET calibd_renderer)
  return()
endif()

add_library(calibd_gate_sequence STATIC sequence.cpp)
target_include_directories(calibd_gate_sequence PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_gate_sequence PUBLIC calibd_renderer nlohmann_json::nlohmann_json)

add_executable(test_gate_sequence test_gate_sequence.cpp)
target_link_libraries(test_gate_sequence PRIVATE calibd_gate_sequence calibd_daemon GTest::gtest_main)
if(TARGET calibd)
  # Also drive the real binary when it is built.
  target_compile_definitions(test_gate_sequence PRIVATE CALIBD_BINARY="$<TARGET_FILE:calibd>")
  add_dependencies(test_gate_sequence calibd)
endif()
add_test(NAME gate_sequence COMMAND test_gate_sequence --gtest_filter=-*Fisheye*:*Charuco*:*Aprilgrid*)
set_tests_properties(gate_sequence PROPERTIES LABELS gate TIMEOUT 1200 COST 800) # long: started early
# The fisheye session renders its own frames: a test of its own, run beside the other.
add_test(NAME gate_fisheye_session COMMAND test_gate_sequence --gtest_filter=*Fisheye*)
set_tests_properties(gate_fisheye_session PROPERTIES LABELS gate TIMEOUT 900 COST 700)
# A ChArUco session beside the same session with the chessboard: both rendered here.
add_test(NAME gate_charuco_session COMMAND test_gate_sequence --gtest_filter=*Charuco*)
set_tests_properties(gate_charuco_session PROPERTIES LABELS gate TIMEOUT 1500 COST 750)
# An AprilGrid session, one calibd run at 30 fps.
add_test(NAME gate_aprilgrid_session COMMAND test_gate_sequence --gtest_filter=*Aprilgrid*)
set_tests_properties(gate_aprilgrid_session PROPERTIES LABELS gate TIMEOUT 600 COST 300)

# The ChArUco session over several draws, followed and searched: a program
# run by hand (minutes per draw), not a ctest entry.
add_executable(charuco_seeds charuco_seeds.cpp)
target_link_libraries(charuco_seeds PRIVATE calibd_gate_sequence calibd_daemon)

# The simulated operator closing the loop through calibd's guidance: one
# ctest entry per lens (each renders its own session).
add_executable(test_operator_loop test_operator_loop.cpp virtual_camera.cpp simulated_operator.cpp)
target_link_libraries(test_operator_loop PRIVATE calibd_renderer calibd_payloads GTest::gtest_main)
add_test(NAME gate_operator_loop COMMAND test_operator_loop --gtest_filter=*FiveCoefficient*)
set_tests_properties(gate_operator_loop PROPERTIES LABELS gate TIMEOUT 900 COST 600)
add_test(NAME gate_operator_loop_fisheye COMMAND test_operator_loop --gtest_filter=*Fisheye*)
set_tests_properties(gate_operator_loop_fisheye PROPERTIES LABELS gate TIMEOUT 900 COST 600)

add_executable(test_gate_cross_validation test_gate_cross_validation.cpp)
target_link_libraries(test_gate_cross_validation PRIVATE calibd_daemon GTest::gtest_main)
gtest_discover_tests(test_gate_cross_validation PROPERTIES LABELS gate DISCOVERY_TIMEOUT 60)

if(CALIBD_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(bench_gate bench_gate.cpp)
  target_link_libraries(bench_gate PRIVATE calibd_core benchmark::benchmark)
endif()

# End-to-end tests of the calibd command line (--once), running the real binary.
add_executable(test_once_cli test_once_cli.cpp)
target_link_libraries(test_once_cli PRIVATE calibd_core nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(test_once_cli PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}"
                           CALIBD_BINARY="$<TARGET_FILE:calibd>")
add_dependencies(test_once_cli calibd)
gtest_discover_tests(test_once_cli PROPERTIES LABELS cli DISCOVERY_TIMEOUT 60)

# calibd --print-board end to end.
add_executable(test_print_board test_print_board.cpp)
target_link_libraries(test_print_board PRIVATE ${OpenCV_LIBS} GTest::gtest_main)
target_compile_definitions(test_print_board PRIVATE CALIBD_BINARY="$<TARGET_FILE:calibd>")
add_dependencies(test_print_board calibd)
gtest_discover_tests(test_print_board PROPERTIES LABELS cli DISCOVERY_TIMEOUT 60)

# calibd --once --rig end to end on a rendered stereo pair written as stills
# (tests/synthetic is added after this folder: the renderer's sources are compiled in).
add_executable(test_once_rig test_once_rig.cpp ${PROJECT_SOURCE_DIR}/tests/synthetic/renderer.cpp)
target_include_directories(test_once_rig PRIVATE ${PROJECT_SOURCE_DIR}/tests/synthetic)
target_link_libraries(test_once_rig PRIVATE calibd_core nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(test_once_rig PRIVATE CALIBD_BINARY="$<TARGET_FILE:calibd>"
                           CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
add_dependencies(test_once_rig calibd)
gtest_discover_tests(test_once_rig PROPERTIES LABELS cli DISCOVERY_TIMEOUT 60)

# A rig in the daemon: paced replays of a rendered stereo pair, `rigs:` in the config,
# calibctl --rig, kill -9.
add_executable(test_daemon_rig test_daemon_rig.cpp ${PROJECT_SOURCE_DIR}/tests/synthetic/renderer.cpp)
target_include_directories(test_daemon_rig PRIVATE ${PROJECT_SOURCE_DIR}/tests/synthetic)
target_link_libraries(test_daemon_rig PRIVATE calibd_core nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(test_daemon_rig PRIVATE CALIBD_BINARY="$<TARGET_FILE:calibd>"
                           CALIBCTL_BINARY="$<TARGET_FILE:calibctl>")
add_dependencies(test_daemon_rig calibd calibctl)
gtest_discover_tests(test_daemon_rig PROPERTIES LABELS cli DISCOVERY_TIMEOUT 60)

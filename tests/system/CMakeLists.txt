# Daemon tests. gtest binaries for the daemon's and the protocol's parts (config,
# logging, protocol, control server, web) and the system tests that run calibd for
# real (label `system`).
# A build that runs this folder's system tests alone (TSan's: calibd's threads run under
# the system tests; these binaries are labelled `unit`, which it does not run) builds
# none of them (CALIBD_DAEMON_UNIT_TESTS).
option(CALIBD_DAEMON_UNIT_TESTS "Build the daemon's and the protocol's gtest binaries" ON)
set(CALIBD_DAEMON_GTESTS test_config test_logging test_protocol test_control_server test_web)
if(NOT CALIBD_DAEMON_UNIT_TESTS)
  set(CALIBD_DAEMON_GTESTS)
endif()
foreach(name ${CALIBD_DAEMON_GTESTS})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE calibd_daemon GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}"
                             CALIBD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
  set_property(GLOBAL APPEND PROPERTY CALIBD_UNIT_TEST_TARGETS ${name}) # checked by tests/style
endforeach()
# calibctl's renderings of the payloads, tested beside them.
if(TARGET test_protocol)
  target_sources(test_protocol PRIVATE ${PROJECT_SOURCE_DIR}/daemon/calibctl/render.cpp
                 ${PROJECT_SOURCE_DIR}/daemon/calibctl/render_rig.cpp test_status_rendering.cpp)
  target_include_directories(test_protocol PRIVATE ${PROJECT_SOURCE_DIR}/daemon/calibctl)
endif()

# A slow disk for the system tests: fdatasync sleeps first (LD_PRELOAD).
add_library(calibd_slow_fdatasync MODULE slow_fdatasync.c)
target_link_libraries(calibd_slow_fdatasync PRIVATE ${CMAKE_DL_LIBS})

find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND)
  set(SYSTEM_TESTS
    AllCommands KillAndRestart BadClients Unauthorized TwoCameras Notify Sigterm Reload CheckConfig
    SlowJournal FromDisk Pictures)
  foreach(t ${SYSTEM_TESTS})
    add_test(NAME system_${t}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_daemon.py
                     --calibd $<TARGET_FILE:calibd> --calibctl $<TARGET_FILE:calibctl>
                     --slow-sync-shim $<TARGET_FILE:calibd_slow_fdatasync>
                     --data ${CALIBD_TEST_DATA} Test${t})
    set_tests_properties(system_${t} PROPERTIES LABELS system TIMEOUT 300)
  endforeach()
endif()

find_program(SYSTEMD_ANALYZE systemd-analyze)
if(SYSTEMD_ANALYZE)
  # verify only warns about unknown keys; any message at all fails the test.
  add_test(NAME system_units_verify
           COMMAND sh -c "out=$(\"$0\" verify \"$1\" \"$2\" 2>&1); rc=$?; echo \"$out\"; [ $rc = 0 ] && [ -z \"$out\" ]"
                   ${SYSTEMD_ANALYZE} ${PROJECT_BINARY_DIR}/systemd-verify/calibd.service
                   ${PROJECT_BINARY_DIR}/systemd-verify/calibd.socket)
  set_tests_properties(system_units_verify PROPERTIES LABELS system)
endif()

find_program(DPKG_DEB dpkg-deb)
if(DPKG_DEB)
  add_test(NAME system_package
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_package.sh ${PROJECT_BINARY_DIR} ${CMAKE_INSTALL_PREFIX})
  set_tests_properties(system_package PROPERTIES LABELS system TIMEOUT 600)
endif()

# The web page's tests live beside these (tests/web), built wherever the system tests are.
add_subdirectory(${PROJECT_SOURCE_DIR}/tests/web ${CMAKE_CURRENT_BINARY_DIR}/../web)

# daemon: everything calibd runs besides the pipeline library: config, the event
# loop, control server and protocol, systemd integration, `--once`. calibctl is
# its own small target.
add_subdirectory(${PROJECT_SOURCE_DIR}/pipeline ${CMAKE_BINARY_DIR}/pipeline)

file(GLOB CALIBD_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The protocol and its payload builders are built into the pipeline library, which reports with them.
list(FILTER CALIBD_DAEMON_SOURCES EXCLUDE REGEX "/protocol(_payloads)?\\.cpp$")
add_library(calibd_daemon STATIC ${CALIBD_DAEMON_SOURCES})
target_include_directories(calibd_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_daemon PUBLIC calibd_pipeline CLI11::CLI11 PkgConfig::SYSTEMD)

add_executable(calibd bin/calibd_main.cpp)
target_link_libraries(calibd PRIVATE calibd_daemon)
install(TARGETS calibd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/calibctl/CMakeLists.txt)
  add_subdirectory(calibctl)
endif()

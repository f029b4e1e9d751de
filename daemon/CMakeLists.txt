# daemon: everything calibd runs besides the core: pipelines, config, control
# server and protocol, systemd integration. calibctl is its own small target.
file(GLOB CALIBD_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(calibd_daemon STATIC ${CALIBD_DAEMON_SOURCES})
target_include_directories(calibd_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_daemon PUBLIC calibd_core calibd_drivers nlohmann_json::nlohmann_json CLI11::CLI11
                      PkgConfig::SYSTEMD)

add_executable(calibd bin/calibd_main.cpp)
target_link_libraries(calibd PRIVATE calibd_daemon)
install(TARGETS calibd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/calibctl/CMakeLists.txt)
  add_subdirectory(calibctl)
endif()

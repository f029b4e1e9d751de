# daemon: everything calibd runs besides the pipeline and protocol libraries: config,
# the event loop, the control server, the web page's server, systemd integration,
# `--once`. calibctl is its own small target.

file(GLOB CALIBD_DAEMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The web page (web/) is compiled in: one byte array per file.
file(GLOB CALIBD_WEB_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*)
set(CALIBD_WEB_ASSETS ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_custom_command(OUTPUT ${CALIBD_WEB_ASSETS}
                   COMMAND ${CMAKE_COMMAND} -DOUT=${CALIBD_WEB_ASSETS} -DDIR=${PROJECT_SOURCE_DIR}/web
                           "-DFILES=${CALIBD_WEB_FILES}" -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
                   DEPENDS ${CALIBD_WEB_FILES} ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
                   COMMENT "Embedding the web page" VERBATIM)
# civetweb (libcivetweb-dev): Debian's CMake package file also names the civetweb
# executable, which only the `civetweb` package installs, so the library is found directly.
find_library(CIVETWEB_LIBRARY civetweb REQUIRED)
find_path(CIVETWEB_INCLUDE_DIR civetweb.h REQUIRED)
add_library(calibd_civetweb INTERFACE)
target_link_libraries(calibd_civetweb INTERFACE ${CIVETWEB_LIBRARY})
target_include_directories(calibd_civetweb SYSTEM INTERFACE ${CIVETWEB_INCLUDE_DIR})

add_library(calibd_daemon STATIC ${CALIBD_DAEMON_SOURCES} ${CALIBD_WEB_ASSETS})
target_include_directories(calibd_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_daemon PUBLIC calibd_pipeline calibd_payloads CLI11::CLI11 PkgConfig::SYSTEMD
                      PRIVATE calibd_civetweb PkgConfig::TURBOJPEG)

add_executable(calibd bin/calibd_main.cpp)
target_link_libraries(calibd PRIVATE calibd_daemon)
install(TARGETS calibd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/calibctl/CMakeLists.txt)
  add_subdirectory(calibctl)
endif()

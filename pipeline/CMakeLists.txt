# pipeline: one camera's calibration pipeline as a library — core and drivers
# wired into threads (latest-frame slot, detection worker, solver, source
# supervisor, journal writer). No sockets, no systemd: `calibd --once` and the
# daemon both run it. Its events and status come from the protocol's payload
# builders (daemon/protocol_payloads.cpp,
# compiled in here).
file(GLOB CALIBD_PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(calibd_pipeline STATIC ${CALIBD_PIPELINE_SOURCES} ${PROJECT_SOURCE_DIR}/daemon/protocol_payloads.cpp
            ${PROJECT_SOURCE_DIR}/daemon/protocol.cpp)
target_include_directories(calibd_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${PROJECT_SOURCE_DIR}/daemon)
target_link_libraries(calibd_pipeline PUBLIC calibd_core calibd_drivers nlohmann_json::nlohmann_json)

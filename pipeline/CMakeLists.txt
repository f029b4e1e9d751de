# pipeline: one camera's calibration pipeline as a library — core and drivers
# wired into threads (latest-frame slot, detection worker, solver, source
# supervisor, journal writer). No sockets, no systemd, no wire format: its events,
# status and assessment are typed values (pipeline_events.h, pipeline_status.h);
# the protocol turns them into JSON. JSON is used privately, for the view journal.
file(GLOB CALIBD_PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(calibd_pipeline STATIC ${CALIBD_PIPELINE_SOURCES})
target_include_directories(calibd_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_pipeline PUBLIC calibd_core calibd_drivers nlohmann_json::nlohmann_json)

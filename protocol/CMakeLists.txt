# protocol: what goes over the control socket and the web page's API.
#   calibd_protocol — framing, version, commands, error codes, line reader, base64:
#                     nlohmann-json alone, so calibctl links it without OpenCV or Ceres.
#   calibd_payloads — the payload builders: the pipeline's typed status, assessment and
#                     events (and core's calibration values) turned into JSON.
add_library(calibd_protocol STATIC protocol.cpp)
target_include_directories(calibd_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calibd_protocol PUBLIC nlohmann_json::nlohmann_json)

add_library(calibd_payloads STATIC protocol_payloads.cpp check_payloads.cpp)
target_link_libraries(calibd_payloads PUBLIC calibd_protocol calibd_pipeline)

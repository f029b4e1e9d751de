# calibctl: the operator's client. Links only the protocol, nlohmann-json and CLI11
# (no OpenCV, no Ceres), so it stays small and installs anywhere.
add_executable(calibctl calibctl_main.cpp client.cpp render.cpp ${CMAKE_CURRENT_SOURCE_DIR}/../protocol.cpp)
target_include_directories(calibctl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..
                           ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(calibctl PRIVATE nlohmann_json::nlohmann_json CLI11::CLI11)
install(TARGETS calibctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

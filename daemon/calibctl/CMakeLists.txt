# calibctl: the operator's client. Links only the protocol, nlohmann-json and CLI11
# (no OpenCV, no Ceres), so it stays small and installs anywhere; of core only the
# atomic file writer (POSIX alone), for the pictures it saves.
add_executable(calibctl calibctl_main.cpp client.cpp render.cpp ${CMAKE_CURRENT_SOURCE_DIR}/../protocol.cpp
               ${PROJECT_SOURCE_DIR}/core/atomic_file.cpp)
target_include_directories(calibctl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..
                           ${PROJECT_SOURCE_DIR}/core ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(calibctl PRIVATE nlohmann_json::nlohmann_json CLI11::CLI11)
install(TARGETS calibctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

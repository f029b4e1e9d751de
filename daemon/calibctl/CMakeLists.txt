# calibctl: the operator's client. Compiles only its own sources and links the protocol
# library, nlohmann-json and CLI11 (no OpenCV, no Ceres), so it stays small and installs
# anywhere; of core only the atomic file writer (POSIX alone), for the pictures it saves.
add_executable(calibctl calibctl_main.cpp client.cpp render.cpp render_rig.cpp)
target_include_directories(calibctl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(calibctl PRIVATE calibd_protocol calibd_atomic_file CLI11::CLI11)
install(TARGETS calibctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Fuzz targets. Each fuzz_<name>.cpp defines LLVMFuzzerTestOneInput.
#  - With CALIBD_FUZZ=ON (clang): libFuzzer binaries, run by scripts/fuzz.sh.
#  - Always: a regression binary per target that replays the seed corpus and every
#    input that once crashed (regressions/<name>/) — a ctest each, label `fuzz`.
file(GLOB FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "fuzz_" "" short ${name})
  if(CALIBD_FUZZ)
    add_executable(${name} ${src})
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${name} PRIVATE calibd_daemon)
  endif()
  add_executable(${name}_regression ${src} replay_main.cpp)
  target_link_libraries(${name}_regression PRIVATE calibd_daemon)
  # fuzz_dispatch runs a daemon on a replay of the bundled images.
  target_compile_definitions(${name}_regression PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
  if(CALIBD_FUZZ)
    target_compile_definitions(${name} PRIVATE CALIBD_TEST_DATA="${CALIBD_TEST_DATA}")
  endif()
  if(TARGET calibd_v4l2)
    target_compile_definitions(${name}_regression PRIVATE CALIBD_FUZZ_MJPEG=1)
    if(CALIBD_FUZZ)
      target_compile_definitions(${name} PRIVATE CALIBD_FUZZ_MJPEG=1)
    endif()
  endif()
  add_test(NAME fuzz_regression_${short}
           COMMAND ${name}_regression ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${short}
                   ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${short})
  set_tests_properties(fuzz_regression_${short} PROPERTIES LABELS fuzz)
endforeach()

cmake_minimum_required(VERSION 3.25)
project(calibd VERSION 0.1.0 DESCRIPTION "Camera-calibration daemon for camera rigs" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(CALIBD_BUILD_TESTS "Build the test suite" ON)
option(CALIBD_BUILD_BENCH "Build the benchmarks" ON)
option(CALIBD_WITH_LIBCAMERA "Build the libcamera driver when libcamera is found" ON)
# Off for anyone else's build (a packager's compiler may warn where ours does not); the
# project's presets and CI turn it on.
option(CALIBD_WERROR "Treat warnings as errors" OFF)
option(CALIBD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
set(CALIBD_SANITIZE "" CACHE STRING "Sanitizers to build with: address,undefined | thread | empty")

include(GNUInstallDirs)
include(cmake/Sanitizers.cmake)

find_package(OpenCV REQUIRED core imgproc imgcodecs calib3d videoio aruco)
find_package(Ceres REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
if(CALIBD_WITH_LIBCAMERA)
  pkg_check_modules(LIBCAMERA IMPORTED_TARGET libcamera)
endif()

# Our own code is warning-free; third-party headers come in as SYSTEM through their targets.
add_compile_options(-Wall -Wextra)
# GCC 12 at -O3 (Release) reports -Wrestrict inside libstdc++'s std::string
# operator+ for "literal" + std::string (GCC bug 105329, a false positive gone
# in GCC 13): without this a packager's build prints it for every such line.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
   AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()
if(CALIBD_WERROR)
  add_compile_options(-Werror)
endif()
if(CALIBD_FUZZ)
  # Instrument everything for coverage; the fuzz targets add the libFuzzer main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

configure_file(cmake/version.h.in ${CMAKE_BINARY_DIR}/generated/calibd_version.h @ONLY)

add_subdirectory(core)
# A TSan build prepares OpenCV in every binary that uses it before any thread starts
# (cmake/tsan_setup.cpp says why). calibctl does not use OpenCV and stays without.
if(CALIBD_SANITIZE MATCHES "thread")
  file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/calibd_tsan.h
       CONTENT "#pragma once\n#define CALIBD_TSAN_SUPPRESSIONS \"@PROJECT_SOURCE_DIR@/tests/tsan.supp\"\n")
  target_sources(calibd_core INTERFACE ${PROJECT_SOURCE_DIR}/cmake/tsan_setup.cpp)
endif()
add_subdirectory(drivers)
add_subdirectory(pipeline)
add_subdirectory(protocol)
add_subdirectory(daemon)
include(cmake/Install.cmake)

if(CALIBD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

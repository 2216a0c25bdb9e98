cmake_minimum_required(VERSION 3.25)
project(pairdepth VERSION 0.1.0 LANGUAGES CXX)

# pairdepth: self-supervised depth denoising from paired LQ/HQ RGB-D recordings.
# One static library per folder under src/pairdepth/ (see docs/design.md); dependencies
# point downward: util -> geometry -> io -> ... -> exe.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PAIRDEPTH_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(PAIRDEPTH_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(PAIRDEPTH_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
option(PAIRDEPTH_BUILD_TESTS "Build the GoogleTest tests" ON)
option(PAIRDEPTH_BUILD_BENCH "Build the Google Benchmark programs in bench/" ON)
option(PAIRDEPTH_BUILD_EXE "Build the pairdepth executable" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Warnings apply to our own targets only; dependencies come in as SYSTEM imported targets.
add_library(pairdepth_warnings INTERFACE)
target_compile_options(pairdepth_warnings INTERFACE -Wall -Wextra)
if(PAIRDEPTH_WERROR)
  target_compile_options(pairdepth_warnings INTERFACE -Werror)
endif()

if(PAIRDEPTH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d video ximgproc dnn)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
# LibTorch (Debian's libtorch-dev, CPU). Only nn/, train/ and infer/ link it (target `torch`,
# an imported target, so its headers are SYSTEM includes and our -Werror does not apply).
find_package(Torch REQUIRED)
# FFmpeg's libraries (Debian libavformat-dev, libavcodec-dev, libswscale-dev) for Matroska
# (Azure Kinect / Orbbec) and MP4 (Stray Scanner) recordings; only io/ links them.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)
# ROS 1's rosbag_storage and sensor_msgs (Debian librosbag-storage-dev, libsensor-msgs-dev)
# for .bag recordings; only io/ links them (cmake/Rosbag.cmake says why not pkg-config).
include(cmake/Rosbag.cmake)
# Open3D (Debian libopen3d-dev) for TSDF fusion, odometry and mesh distances; only recon/
# links it.
find_package(Open3D REQUIRED)
# ONNX (Debian libonnx-dev 1.12: the protobuf classes and onnx::checker) for `pairdepth
# export`; only deploy/ links it.
find_package(Protobuf REQUIRED)  # ONNX's targets link protobuf::libprotobuf
find_package(ONNX REQUIRED)

if(PAIRDEPTH_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(PAIRDEPTH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

include(cmake/PairdepthHelpers.cmake)

add_subdirectory(src/pairdepth)
if(PAIRDEPTH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PAIRDEPTH_FUZZ)
  add_subdirectory(fuzz)
endif()

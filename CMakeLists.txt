cmake_minimum_required(VERSION 3.25)
project(mctrack VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(MCT_WERROR "Treat warnings as errors" OFF)
set(MCT_SANITIZE "" CACHE STRING "Sanitizers, e.g. address,undefined")
option(MCT_BUILD_TESTS "Build tests" ON)
option(MCT_BUILD_BENCH "Build benchmarks" ON)
# libFuzzer harnesses (tests/fuzz, clang only): the whole tree is instrumented for coverage
# (-fsanitize=fuzzer-no-link) and the harnesses link libFuzzer. Combine with MCT_SANITIZE.
option(MCT_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang)" OFF)

add_compile_options(-Wall -Wextra -Wshadow)
# -pthread everywhere, not only in the targets that link Threads::Threads: a precompiled header
# (cmake/pch.cmake) is valid only in targets compiled with the same thread flag.
add_compile_options(-pthread)
if(MCT_WERROR)
  add_compile_options(-Werror)
endif()
# Programs record only the shared libraries they use. Debian's gcc links with --as-needed by
# default, but clang does not, and gcc's -fsanitize=thread puts --no-as-needed before the
# libraries: there every test process loaded ~265-275 shared libraries (SuiteSparse, BLAS and TBB
# for Ceres, videoio's codecs and GStreamer, ...) instead of ~73, 0.3-0.4 s of CPU per start, and
# the CI's sanitizer stages start ~500 test processes (docs/ci.md).
add_link_options(LINKER:--as-needed)
# lld when installed (tools/setup installs it): a test executable links in 0.2-0.3 s of CPU
# instead of 1.1-1.6 s with GNU ld (0.8 s for gcc's unsanitized ones), and each CI tree links
# 20-80 of them (docs/ci.md). gcc and clang both take -fuse-ld=lld. Off: the compiler's default.
option(MCT_LLD "Link with lld (ld.lld) when it is installed" ON)
if(MCT_LLD)
  find_program(MCT_LD_LLD ld.lld)
  if(MCT_LD_LLD)
    add_link_options(-fuse-ld=lld)
  endif()
endif()
if(MCT_SANITIZE)
  # -fno-sanitize-recover: a UBSan report aborts the program, so it fails the test that hit it.
  add_compile_options(-fsanitize=${MCT_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  # Reports need file:line, not full debug info: line tables only build faster and link smaller
  # (CI budget, docs/ci.md).
  add_compile_options($<$<CXX_COMPILER_ID:Clang>:-gline-tables-only> $<$<CXX_COMPILER_ID:GNU>:-g1>)
  add_link_options(-fsanitize=${MCT_SANITIZE} -fno-sanitize-recover=all)
endif()
if(MCT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "MCT_FUZZ needs clang (CXX=clang++): libFuzzer is part of clang")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco videoio)
find_package(Ceres 2 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
include(cmake/pch.cmake)

# Layer rule (see README): geometry <- markers <- mapping; config and capture/sim use core;
# tools and daemon use everything; nothing uses them. core/ never links capture, config-file libraries, LCM or systemd.
# Checked by tools/layer_check.py (ctest cli.layer_check).
# The libraries and programs compile as unity builds (batches of 8 sources): Eigen, Ceres, OpenCV
# and the other headers are parsed and their templates instantiated once per batch instead of
# once per file (docs/ci.md: the CI budget). Tests (one file each), fuzzers and benches do not.
# Names in the anonymous namespaces of one library's files must therefore differ.
option(MCT_UNITY_BUILD "Compile libraries and programs in batches (unity build)" ON)
set(CMAKE_UNITY_BUILD ${MCT_UNITY_BUILD})
set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)
add_subdirectory(core/base)
add_subdirectory(binder)
add_subdirectory(core/geometry)
add_subdirectory(core/markers)
add_subdirectory(core/mapping)
add_subdirectory(core/evaluation)
add_subdirectory(core/tracking)
add_subdirectory(config)
add_subdirectory(capture/sim)
add_subdirectory(capture/imageio)
add_subdirectory(capture/source)
add_subdirectory(capture/record)
add_subdirectory(capture/aravis)
add_subdirectory(capture/v4l2)
add_subdirectory(capture/libcamera)
add_subdirectory(lcmtypes)
add_subdirectory(tools)
add_subdirectory(daemon)
mct_pch_targets_below(${PROJECT_SOURCE_DIR} MCT_LIBRARY_TARGETS)
list(REMOVE_ITEM MCT_LIBRARY_TARGETS mct_pch_lib)
mct_use_pch(lib ${MCT_LIBRARY_TARGETS})

set(CMAKE_UNITY_BUILD OFF)
if(MCT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(MCT_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(MCT_BUILD_BENCH)
  add_subdirectory(bench)
  mct_pch_targets_below(${PROJECT_SOURCE_DIR}/bench MCT_BENCH_TARGETS)
  mct_use_pch(lib ${MCT_BENCH_TARGETS})
endif()
include(cmake/packaging.cmake)

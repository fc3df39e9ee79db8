# Precompiled headers (docs/ci.md: the CI budget). Parsing the common system headers (the
# standard library, Eigen, OpenCV core/imgproc; GoogleTest in the tests) costs 2-4 s per
# translation unit at -O2; each tree now parses them twice (mct_pch_lib, mct_pch_test) and every
# library, program and test loads the result (REUSE_FROM). Only system headers: a change to our
# headers does not rebuild the precompiled ones. Off (-DMCT_PCH=OFF): every file includes what it
# uses, so the tree builds without them too.
#
# A precompiled header is valid only for the compiler flags it was built with: clang refuses a
# mismatch (error), gcc ignores it (-Winvalid-pch, which CMake adds, warns; -Werror fails). Hence
# -pthread for every target (CMakeLists.txt), and no target that builds position-independent
# code (the imageio plugin) reuses them. Compile definitions may differ: the extra ones of a target
# (MCT_*, spdlog's, Ceres's glog ones) are not used by the precompiled headers.
#
# ccache caches objects built with a precompiled header only with its sloppiness
# pch_defines,time_macros ("could not use precompiled header" in `ccache -s` otherwise, and every
# object, library or test, is compiled again): a ccache launcher (-DCMAKE_CXX_COMPILER_LAUNCHER=
# ccache) is run as `env CCACHE_SLOPPINESS=<configured>,pch_defines,time_macros ccache`, the
# configured sloppiness read at configure time (docs/ci.md).
option(MCT_PCH "Precompile the common system headers (cmake/pch.cmake)" ON)

if(MCT_PCH)
  foreach(lang CXX C)
    set(launcher "${CMAKE_${lang}_COMPILER_LAUNCHER}")
    if(launcher MATCHES "(^|/)ccache$")
      execute_process(COMMAND ${launcher} --get-config sloppiness OUTPUT_VARIABLE sloppiness
                      OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      if(sloppiness)
        string(APPEND sloppiness ",")
      endif()
      set(CMAKE_${lang}_COMPILER_LAUNCHER env
          "CCACHE_SLOPPINESS=${sloppiness}pch_defines,time_macros" ${launcher})
    endif()
  endforeach()
endif()

set(MCT_PCH_LIB_HEADERS
    <algorithm> <array> <atomic> <chrono> <cmath> <cstdint> <cstdio> <cstring> <filesystem>
    <functional> <map> <memory> <mutex> <optional> <set> <string> <thread> <vector>
    <Eigen/Dense> <Eigen/Geometry> <opencv2/core.hpp> <opencv2/imgproc.hpp>)
set(MCT_PCH_TEST_HEADERS ${MCT_PCH_LIB_HEADERS} <fstream> <random> <gtest/gtest.h>)

# clang writes the headers' modification times into its precompiled header, so a fresh build
# tree (which writes cmake_pch.hxx anew) gives another file, and ccache misses every object
# that uses it; without them the file is the same and the objects are cache hits.
function(mct_pch_deterministic target)
  target_compile_options(${target} PRIVATE
                         "$<$<CXX_COMPILER_ID:Clang>:SHELL:-Xclang -fno-pch-timestamp>")
endfunction()

if(MCT_PCH)
  add_library(mct_pch_lib OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch/anchor.cc)
  target_link_libraries(mct_pch_lib PRIVATE Eigen3::Eigen opencv_core opencv_imgproc)
  target_precompile_headers(mct_pch_lib PRIVATE ${MCT_PCH_LIB_HEADERS})
  mct_pch_deterministic(mct_pch_lib)
endif()

# The tests' precompiled header (GoogleTest's definitions: GTest::gtest); after
# find_package(GTest).
function(mct_pch_test_target)
  if(MCT_PCH)
    add_library(mct_pch_test OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch/anchor.cc)
    target_link_libraries(mct_pch_test PRIVATE Eigen3::Eigen opencv_core opencv_imgproc
                          GTest::gtest)
    target_precompile_headers(mct_pch_test PRIVATE ${MCT_PCH_TEST_HEADERS})
    mct_pch_deterministic(mct_pch_test)
  endif()
endfunction()

# mct_use_pch(lib|test TARGET...): TARGET's sources include the precompiled headers first.
function(mct_use_pch kind)
  if(NOT MCT_PCH)
    return()
  endif()
  foreach(t ${ARGN})
    target_precompile_headers(${t} REUSE_FROM mct_pch_${kind})
  endforeach()
endfunction()

# Every C++ library and program defined in DIR and below that compiles its own sources, except
# position-independent ones (shared libraries, modules): OUT.
function(mct_pch_targets_below dir out)
  set(result)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t ${targets})
    get_target_property(type ${t} TYPE)
    get_target_property(pic ${t} POSITION_INDEPENDENT_CODE)
    if(type MATCHES "^(STATIC_LIBRARY|OBJECT_LIBRARY|EXECUTABLE)$" AND NOT pic)
      list(APPEND result ${t})
    endif()
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(d ${subdirs})
    mct_pch_targets_below(${d} sub)
    list(APPEND result ${sub})
  endforeach()
  set(${out} ${result} PARENT_SCOPE)
endfunction()

# LCM message definitions (package mctrack), generated for C++ and Python at build time.
# Owner: lcm engineer. Target: mct_lcmtypes (generated headers on its include path, links LCM).
# Generated code lives only in the build dir: <build>/lcmtypes/cpp/mctrack/*.hpp and
# <build>/lcmtypes/python/mctrack/*.py; nothing generated is checked in.

find_program(LCM_GEN lcm-gen REQUIRED)

# liblcm-dev's lcm.pc "Requires: glib-2.0 gthread-2.0", so pkg-config fails unless libglib2.0-dev
# is installed although no LCM header includes glib. Use pkg-config when it works, else the
# header and library directly.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(LCM QUIET IMPORTED_TARGET lcm)
endif()
add_library(mct_lcm INTERFACE)
if(LCM_FOUND)
  target_link_libraries(mct_lcm INTERFACE PkgConfig::LCM)
else()
  find_path(LCM_INCLUDE_DIR lcm/lcm-cpp.hpp REQUIRED)
  find_library(LCM_LIBRARY lcm REQUIRED)
  target_include_directories(mct_lcm SYSTEM INTERFACE ${LCM_INCLUDE_DIR})
  target_link_libraries(mct_lcm INTERFACE ${LCM_LIBRARY})
endif()

file(GLOB MCT_LCM_DEFS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
set(MCT_LCM_CPP_DIR ${CMAKE_CURRENT_BINARY_DIR}/cpp)
set(MCT_LCM_PY_DIR ${CMAKE_CURRENT_BINARY_DIR}/python)
# Each file is named after its struct (object_pose_t.lcm holds struct object_pose_t).
set(MCT_LCM_OUTPUTS ${MCT_LCM_PY_DIR}/mctrack/__init__.py)
foreach(def ${MCT_LCM_DEFS})
  get_filename_component(type ${def} NAME_WE)
  list(APPEND MCT_LCM_OUTPUTS ${MCT_LCM_CPP_DIR}/mctrack/${type}.hpp ${MCT_LCM_PY_DIR}/mctrack/${type}.py)
endforeach()

# --cpp-std c++11 makes the constants constexpr (implicitly inline in C++17: no undefined
# reference when a constant binds to a const&). lcm-gen appends to an existing python
# __init__.py, so the python package is regenerated from scratch (a removed type must not stay
# importable).
add_custom_command(
  OUTPUT ${MCT_LCM_OUTPUTS}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${MCT_LCM_PY_DIR}/mctrack
  COMMAND ${CMAKE_COMMAND} -E make_directory ${MCT_LCM_CPP_DIR} ${MCT_LCM_PY_DIR}
  COMMAND ${LCM_GEN} --cpp --cpp-std c++11 --cpp-hpath ${MCT_LCM_CPP_DIR} --python --ppath ${MCT_LCM_PY_DIR} ${MCT_LCM_DEFS}
  DEPENDS ${MCT_LCM_DEFS}
  COMMENT "lcm-gen: C++ and Python for mctrack LCM types"
  VERBATIM)
add_custom_target(mct_lcmtypes_gen DEPENDS ${MCT_LCM_OUTPUTS})

add_library(mct_lcmtypes INTERFACE)
# SYSTEM: the generated code is not ours to fix for warnings.
target_include_directories(mct_lcmtypes SYSTEM INTERFACE $<BUILD_INTERFACE:${MCT_LCM_CPP_DIR}>
                                                         $<INSTALL_INTERFACE:include/mctrack/lcmtypes>)
target_link_libraries(mct_lcmtypes INTERFACE mct_lcm)
add_dependencies(mct_lcmtypes mct_lcmtypes_gen)

install(FILES ${MCT_LCM_DEFS} DESTINATION share/mctrack/lcmtypes)
install(DIRECTORY ${MCT_LCM_CPP_DIR}/ DESTINATION include/mctrack/lcmtypes)
install(DIRECTORY ${MCT_LCM_PY_DIR}/ DESTINATION share/mctrack/python PATTERN "__pycache__" EXCLUDE)

if(MCT_BUILD_TESTS)
  # Test helper of tests/cli/lcm_python.sh: publishes the known sample messages over LCM.
  add_executable(lcm_publish_sample ${PROJECT_SOURCE_DIR}/tests/lcm/lcm_publish_sample.cc)
  target_include_directories(lcm_publish_sample PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(lcm_publish_sample PRIVATE mct_lcmtypes)

  # tests/CMakeLists.txt makes one executable per tests/test_*.cc; those of this area
  # (test_lcm*) also need the generated headers and liblcm. The tests directory is processed
  # after this one, so link them at the end of the top-level directory (policy CMP0079).
  function(mct_lcm_link_tests)
    get_property(test_targets DIRECTORY ${PROJECT_SOURCE_DIR}/tests PROPERTY BUILDSYSTEM_TARGETS)
    foreach(t ${test_targets})
      if(t MATCHES "^test_lcm")
        target_link_libraries(${t} PRIVATE mct_lcmtypes)
        target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR})
      endif()
    endforeach()
  endfunction()
  cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL mct_lcm_link_tests)
endif()

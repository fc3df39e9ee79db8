include(GoogleTest)
# The daemon's threaded tests (capture pools, sources, assembler, daemon stages, atomic files and
# the CLI daemon scripts) run again in the CI's TSan stage, which builds only them
# (mct_threaded_tests) and selects them by label: "unit-threaded" / "cli-threaded" (the other
# tests: "unit" / "cli"). They need no mapping or evaluation helpers (test_daemon_stats: the
# synthetic tracking rig, for the auto-heal worker).
set(MCT_THREADED_UNIT "^test_(capture_|daemon_|config_atomic$)")
# daemon_e2e is not among them (CI budget, docs/ci.md): it drives the same threads as daemon_signals
# (sim cameras, detection, tracker, publisher, reload) and runs under ASan+UBSan+LSan instead.
set(MCT_THREADED_CLI "^daemon_signals$")
# The mapping's worker threads (core/mapping/parallel.h) too: that one test links the mapping
# helpers, so the TSan stage builds the mapping for it.
set(MCT_THREADED_MAPPING "^test_mapping_parallel$")
# The CLI scripts' mctrack (they use it to simulate test data). The TSan stage points it at the
# main build's so that it need not build the tools.
set(MCT_TEST_MCTRACK "" CACHE FILEPATH "mctrack used by tests/cli (default: this build's)")

# Shared test helpers (synthetic rigs, matchers) in tests/support/: the threaded tests' part
# (capture, markers, sim) and the rest.
set(SUPPORT_THREADED_SRC support/capture_util.cc support/markers_synth.cc support/sim_util.cc
    support/charuco_synth.cc)
add_library(mct_test_support_threaded STATIC ${SUPPORT_THREADED_SRC})
target_link_libraries(mct_test_support_threaded PUBLIC mct_geometry mct_markers mct_capture mct_config
                      mct_sim GTest::gtest opencv_core opencv_imgproc opencv_imgcodecs opencv_aruco)
target_compile_definitions(mct_test_support_threaded PUBLIC
  MCT_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  MCT_BINARY_DIR="${PROJECT_BINARY_DIR}"
  MCT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_library(mct_test_support STATIC support/tracking_synth.cc)
target_link_libraries(mct_test_support PUBLIC mct_test_support_threaded mct_tracking)
# The mapping helpers, for the tests outside the ASan set: that stage then builds no mapping or
# evaluation code at all (CI budget, docs/ci.md).
add_library(mct_test_support_mapping STATIC support/mapping_synth.cc support/rig_ring.cc)
target_link_libraries(mct_test_support_mapping PUBLIC mct_test_support mct_mapping mct_evaluation)
# The tests' precompiled headers (GoogleTest and the libraries' ones, cmake/pch.cmake).
mct_pch_test_target()
mct_use_pch(test mct_test_support_threaded mct_test_support mct_test_support_mapping)
add_custom_target(mct_threaded_tests)
add_dependencies(mct_threaded_tests mctrackd mct_lcmtypes_gen)
# Every unit test and what cli.daemon_e2e runs: what the ASan stage builds (not the tools).
add_custom_target(mct_unit_tests)
add_dependencies(mct_unit_tests mctrackd mct_lcmtypes_gen)
# What the ASan stage builds and runs (CI budget, docs/ci.md): the unit tests of the code that
# handles outside input, memory and threads (base, binder, config, capture, daemon, tools'
# parsers, markers, tracking, sim, LCM) and mctrackd; not the mapping / evaluation / real-data
# accuracy sweeps, which exercise Ceres and OpenCV numerics (uninstrumented) for minutes.
# Their tests link no mapping helpers (mct_test_support); tools_report, which does, is not in it.
set(MCT_ASAN_UNIT
    "^test_(base|binder|config_.*|capture_.*|daemon_.*|tools_(listen|record|sheet|intrinsics)|lcm|sim|sim_render|markers_.*|tracking.*)$")
# daemon_alloc skips itself under a sanitizer.
# tracking_alloc and sim_render assert allocation counts and speed, which a sanitizer's allocator
# and instrumentation change (TrackingAlloc.WarmTrackDoesNotAllocate, SimRender.Speed failed).
# tools_intrinsics renders 2 x 20 supersampled ChArUco views (8 s uninstrumented) to test
# OpenCV's calibration numerics, not input handling: kept out of the ASan budget.
# markers_tone renders 480 supersampled views to measure corner bias (numerics, 3 s uninstrumented);
# markers_response 720 (the per-camera response estimate); markers_blur 120 (recall under blur);
# markers_model_fit 330 (the whole-marker fit's bias); markers_model_fit_shift 2 x 150 (its
# moves on small modules).
set(MCT_ASAN_SKIP
    "^test_(markers_accuracy|markers_blur|markers_model_fit|markers_model_fit_shift|markers_tone|markers_response|daemon_alloc|tracking_alloc|sim_render|tools_intrinsics)$")
add_custom_target(mct_asan_tests)
add_dependencies(mct_asan_tests mctrackd mct_lcmtypes_gen)

# One executable per tests/test_<area>.cc; each test case is its own ctest entry.
file(GLOB TEST_SRC CONFIGURE_DEPENDS test_*.cc)
foreach(src ${TEST_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  set(support mct_test_support_mapping)
  if(name MATCHES "${MCT_ASAN_UNIT}")
    set(support mct_test_support)
  endif()
  set(label unit)
  if(name MATCHES "${MCT_THREADED_UNIT}")
    set(support mct_test_support_threaded)
    set(label unit-threaded)
    add_dependencies(mct_threaded_tests ${name})
  endif()
  if(name MATCHES "${MCT_THREADED_MAPPING}")
    set(label unit-threaded)
    add_dependencies(mct_threaded_tests ${name})
  endif()
  add_dependencies(mct_unit_tests ${name})
  if(name MATCHES "${MCT_ASAN_UNIT}" AND NOT name MATCHES "${MCT_ASAN_SKIP}")
    add_dependencies(mct_asan_tests ${name})
  endif()
  target_link_libraries(${name} PRIVATE ${support} GTest::gtest_main Ceres::ceres
                        opencv_calib3d opencv_videoio)
  mct_use_pch(test ${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${label})
endforeach()
# Tests of mctrack's parsers of outside data (tools/caliscope_io.h, tools/listen_print.h).
foreach(t test_tools_listen)
  target_link_libraries(${t} PRIVATE mct_tools_io)
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR})
endforeach()
# `mctrack report --html`'s residuals, comparison and page (tools/report_*.h).
target_link_libraries(test_tools_report PRIVATE mct_tools_report)
target_include_directories(test_tools_report PRIVATE ${PROJECT_SOURCE_DIR})
# mctrack markers' layout and rendering (tools/marker_sheet.h).
target_link_libraries(test_tools_sheet PRIVATE mct_tools_sheet)
target_include_directories(test_tools_sheet PRIVATE ${PROJECT_SOURCE_DIR})
# mctrack intrinsics' ChArUco calibration (tools/intrinsics_calib.h), and the simulated session
# that tests/cli/intrinsics.sh calibrates (written by mct_charuco_session).
target_link_libraries(test_tools_intrinsics PRIVATE mct_tools_intrinsics)
target_include_directories(test_tools_intrinsics PRIVATE ${PROJECT_SOURCE_DIR})
add_executable(mct_charuco_session intrinsics/charuco_session.cc)
target_link_libraries(mct_charuco_session PRIVATE mct_test_support_threaded)
target_include_directories(mct_charuco_session PRIVATE ${PROJECT_SOURCE_DIR})
# mctrack record's coverage guidance and session writer (capture/record/).
target_link_libraries(test_tools_record PRIVATE mct_capture_record)
target_include_directories(test_tools_record PRIVATE ${PROJECT_SOURCE_DIR})
# recalibrate's carried-over responses and its priority beside the service.
target_link_libraries(test_tools_recalibrate PRIVATE mct_tools_recalibrate)
# The service's stages (daemon/CMakeLists.txt: mct_daemon, the objects mctrackd links).
foreach(t test_daemon_discovery test_daemon_control_socket test_daemon_stats test_daemon_recorder
          test_daemon_alloc test_tracking_fuse)
  target_link_libraries(${t} PRIVATE mct_daemon)
endforeach()
# The auto-heal worker's test feeds it a synthetic rig (tests/support/tracking_synth.h).
target_link_libraries(test_daemon_stats PRIVATE mct_test_support)
target_link_libraries(test_daemon_config PRIVATE mct_daemon_config)
target_link_libraries(test_daemon_config_backends PRIVATE mct_daemon_config)

# Command-line end-to-end tests (shell scripts run against the built mctrack).
file(GLOB CLI_TESTS CONFIGURE_DEPENDS cli/*.sh)
# ctest starts the tests in descending COST (a clean clone has no CTestCostData.txt): the scripts
# (11 s on average, the unit test cases well under 1 s) first, the longest of them (25-40 s in
# session 12's CI run) before the rest, so that no long one starts last and runs alone.
set(MCT_LONG_CLI_TESTS e2e_rigs daemon_signals realdata_caliscope e2e_paper notify objects record
    daemon_bump small_markers)
set(mctrack $<TARGET_FILE:mctrack>)
if(MCT_TEST_MCTRACK)
  set(mctrack ${MCT_TEST_MCTRACK})
endif()
foreach(script ${CLI_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script} ${mctrack} ${PROJECT_SOURCE_DIR})
  set(label cli)
  if(name MATCHES "${MCT_THREADED_CLI}")
    set(label cli-threaded)
  endif()
  # Scripts find the other built programs (mctrackd, lcm_publish_sample) under MCT_BUILD_DIR.
  set(cost 10)
  if(name IN_LIST MCT_LONG_CLI_TESTS)
    set(cost 30)
  endif()
  set_tests_properties(cli.${name} PROPERTIES TIMEOUT 600 LABELS ${label} COST ${cost}
                       ENVIRONMENT "MCT_BUILD_DIR=${PROJECT_BINARY_DIR}")
  # cli.daemon_scaleout_ptp needs linuxptp (tools/setup): exit 77 = skipped without it.
  if(name STREQUAL "daemon_scaleout_ptp")
    set_tests_properties(cli.${name} PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  # Real-time pipeline checks (full frame rate) must not share the 2 CI cores with other tests.
  if(name MATCHES "^daemon_e2e")
    set_tests_properties(cli.${name} PROPERTIES RUN_SERIAL TRUE)
  endif()
endforeach()
# Issue 11's chain end to end (the bumped reference camera recorded through the running service,
# `recalibrate --install`, the reload, cam0 at its new true pose, poses in the original world
# frame): daemon_bump.sh with MCT_BUMP_E2E=1, which cannot replace the auto-heal run above.
add_test(NAME cli.daemon_bump_chain COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/daemon_bump.sh
                                            ${mctrack} ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.daemon_bump_chain PROPERTIES TIMEOUT 600 LABELS cli COST 30
                     ENVIRONMENT "MCT_BUILD_DIR=${PROJECT_BINARY_DIR};MCT_BUMP_E2E=1")
# cli.v4l2_vivid boots a kernel under qemu and runs mct_v4l2_check in it: exit 77 = skipped (no
# qemu or kernel, CI unset). Deferred to the end of this file, where mct_v4l2_check is defined;
# without that target the test is reported as not run (disabled), not as passed.
add_executable(mct_v4l2_set_ctrl v4l2/v4l2_set_ctrl.cc)
function(mct_v4l2_vivid_test)
  if(TARGET mct_v4l2_check)
    set_tests_properties(cli.v4l2_vivid PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT
      "MCT_BUILD_DIR=${PROJECT_BINARY_DIR};MCT_V4L2_CHECK=$<TARGET_FILE:mct_v4l2_check>;MCT_V4L2_SET_CTRL=$<TARGET_FILE:mct_v4l2_set_ctrl>")
  else()
    set_tests_properties(cli.v4l2_vivid PROPERTIES DISABLED TRUE)
  endif()
endfunction()
cmake_language(DEFER CALL mct_v4l2_vivid_test)
# The allocation test runs the whole service in-process (mct_daemon, linked above), its symbols
# exported so that the test can name the function an allocation came from.
set_target_properties(test_daemon_alloc PROPERTIES ENABLE_EXPORTS ON)
# The V4L2 backend's tests run it on an in-process fake node (tests/v4l2/fake_v4l2_device.cc);
# mct_v4l2_check runs it on a real /dev/videoN (the qemu + vivid test boots a kernel for it).
target_sources(test_capture_v4l2 PRIVATE v4l2/fake_v4l2_device.cc)
target_include_directories(test_capture_v4l2 PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_capture_v4l2 PRIVATE mct_capture_v4l2 opencv_imgcodecs)
# The daemon's re-arm of a V4L2 camera (daemon/camera_group.h) on the fake node.
target_sources(test_daemon_camera_group PRIVATE v4l2/fake_v4l2_device.cc)
target_link_libraries(test_daemon_camera_group PRIVATE mct_daemon_cameras mct_capture_v4l2
                      opencv_imgcodecs)
add_executable(mct_v4l2_check v4l2/mct_v4l2_check.cc)
target_include_directories(mct_v4l2_check PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_v4l2_check PRIVATE mct_capture_v4l2)
# The libcamera backend's smoke test, when the backend is built (libcamera-dev present).
if(TARGET mct_capture_libcamera)
  add_executable(test_capture_libcamera libcamera/test_capture_libcamera.cc)
  target_include_directories(test_capture_libcamera PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(test_capture_libcamera PRIVATE mct_capture_libcamera GTest::gtest_main)
  # Label unit: it runs none of our threads, only libcamera's (uninstrumented for TSan).
  gtest_discover_tests(test_capture_libcamera DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60
                       LABELS unit)
  add_dependencies(mct_unit_tests test_capture_libcamera)
endif()
add_subdirectory(aravis)
# The pixel check of the report page's screenshot (tests/cli/report_html.sh).
add_executable(mct_png_regions report/png_regions.cc)
target_link_libraries(mct_png_regions PRIVATE opencv_core opencv_imgcodecs
                      nlohmann_json::nlohmann_json)
# test_tracking_fuse: the fusion node's view of a detection node's detections
# (daemon/node_messages.h), linked with the service's stages above.

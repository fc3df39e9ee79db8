include(GoogleTest)
# Shared test helpers (synthetic rigs, matchers) in tests/support/.
file(GLOB SUPPORT_SRC CONFIGURE_DEPENDS support/*.cc)
add_library(mct_test_support STATIC ${SUPPORT_SRC})
target_link_libraries(mct_test_support PUBLIC mct_geometry mct_markers mct_mapping mct_evaluation mct_tracking mct_capture mct_config
                      mct_sim GTest::gtest opencv_core opencv_imgproc opencv_imgcodecs opencv_aruco)
target_compile_definitions(mct_test_support PUBLIC
  MCT_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  MCT_BINARY_DIR="${PROJECT_BINARY_DIR}"
  MCT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# One executable per tests/test_<area>.cc; each test case is its own ctest entry.
file(GLOB TEST_SRC CONFIGURE_DEPENDS test_*.cc)
foreach(src ${TEST_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE mct_test_support GTest::gtest_main Ceres::ceres
                        opencv_calib3d opencv_videoio)
  # Labelled with the executable's name: the CI stages select tests by it (tools/run-tests).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${name})
endforeach()
# mctrackd is an executable; its self-contained stages are compiled into their tests.
target_sources(test_daemon_discovery PRIVATE ${PROJECT_SOURCE_DIR}/daemon/discovery.cc)
target_link_libraries(test_daemon_discovery PRIVATE spdlog::spdlog)

# Command-line end-to-end tests (shell scripts run against the built mctrack).
file(GLOB CLI_TESTS CONFIGURE_DEPENDS cli/*.sh)
foreach(script ${CLI_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME cli.${name} COMMAND bash ${script} $<TARGET_FILE:mctrack> ${PROJECT_SOURCE_DIR})
  # Scripts find the other built programs (mctrackd, lcm_publish_sample) under MCT_BUILD_DIR.
  set_tests_properties(cli.${name} PROPERTIES TIMEOUT 600 LABELS cli
                       ENVIRONMENT "MCT_BUILD_DIR=${PROJECT_BINARY_DIR}")
  # Real-time pipeline checks (full frame rate) must not share the 2 CI cores with other tests.
  if(name MATCHES "^daemon_e2e")
    set_tests_properties(cli.${name} PROPERTIES RUN_SERIAL TRUE)
  endif()
endforeach()

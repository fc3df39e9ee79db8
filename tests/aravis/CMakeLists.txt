# Aravis backend tests: libaravis's fake GigE Vision cameras, each in its own network namespace.
# Every aravis test is labelled cli: the sanitizer stages (tools/run-tests) select unit tests by
# label and do not build these (GLib's threads and allocations are not instrumented); the main
# stage runs them all.
add_executable(test_aravis test_aravis.cc)
target_link_libraries(test_aravis PRIVATE mct_capture_aravis PkgConfig::ARAVIS GTest::gtest_main)
add_dependencies(mct_unit_tests test_aravis)
add_test(NAME aravis.unit COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_netns.sh $<TARGET_FILE:test_aravis>)
# COST: tests/CMakeLists.txt (ctest starts the scripts before the unit test cases).
set_tests_properties(aravis.unit PROPERTIES TIMEOUT 120 LABELS cli COST 20)
# Our fake GigE Vision camera (serves a simulated session's images), for the end-to-end tests.
add_executable(mct_fake_gige mct_fake_gige.cc)
target_link_libraries(mct_fake_gige PRIVATE PkgConfig::ARAVIS opencv_core opencv_imgcodecs)
add_dependencies(mct_unit_tests mct_fake_gige)
# End to end: fake cameras in their own namespaces -> mctrackd (aravis backend) -> LCM poses.
set(mctrack_for_aravis $<TARGET_FILE:mctrack>)
if(MCT_TEST_MCTRACK)
  set(mctrack_for_aravis ${MCT_TEST_MCTRACK})
endif()
add_test(NAME aravis.e2e COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/e2e.sh ${mctrack_for_aravis}
         ${PROJECT_SOURCE_DIR})
set_tests_properties(aravis.e2e PROPERTIES TIMEOUT 300 LABELS cli RUN_SERIAL TRUE COST 20
                     ENVIRONMENT "MCT_BUILD_DIR=${PROJECT_BINARY_DIR}")
# The aravis backend against Debian's arv-fake-gv-camera-0.8 (another fake than ours).
add_test(NAME aravis.stock_fake COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/stock_fake.sh
         ${mctrack_for_aravis} ${PROJECT_SOURCE_DIR})
set_tests_properties(aravis.stock_fake PROPERTIES TIMEOUT 120 LABELS cli COST 10
                     ENVIRONMENT "MCT_BUILD_DIR=${PROJECT_BINARY_DIR}")
# Hardware-trigger mode: the trigger registers written, read back from our fake.
add_test(NAME aravis.hardware_trigger COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hardware_trigger.sh
         ${mctrack_for_aravis} ${PROJECT_SOURCE_DIR})
set_tests_properties(aravis.hardware_trigger PROPERTIES TIMEOUT 120 LABELS cli COST 20
                     ENVIRONMENT "MCT_BUILD_DIR=${PROJECT_BINARY_DIR}")

# Aravis backend tests: libaravis's fake GigE Vision cameras, each in its own network namespace.
# Label unit only: GLib's threads are not instrumented, so they stay out of the TSan stage.
add_executable(test_aravis test_aravis.cc)
target_link_libraries(test_aravis PRIVATE mct_capture_aravis PkgConfig::ARAVIS GTest::gtest_main)
add_dependencies(mct_unit_tests test_aravis)
add_test(NAME aravis.unit COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_netns.sh $<TARGET_FILE:test_aravis>)
set_tests_properties(aravis.unit PROPERTIES TIMEOUT 120 LABELS unit)

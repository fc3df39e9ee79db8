# libFuzzer harnesses (MCT_FUZZ=ON, clang): tests/fuzz/<name>_fuzz.cc -> fuzz_<name>, seed
# corpus tests/fuzz/corpus/<name>/. `cmake --build B --target mct_fuzzers` builds only them and
# the libraries they link; tests/fuzz/run.sh B SECONDS runs each for a bounded time.
add_custom_target(mct_fuzzers)
file(GLOB FUZZ_SRC CONFIGURE_DEPENDS *_fuzz.cc)
foreach(src ${FUZZ_SRC})
  get_filename_component(stem ${src} NAME_WE)
  string(REGEX REPLACE "_fuzz$" "" name ${stem})
  add_executable(fuzz_${name} ${src})
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(mct_fuzzers fuzz_${name})
endforeach()
target_link_libraries(fuzz_detections PRIVATE mct_config)
target_link_libraries(fuzz_calibration PRIVATE mct_config)
target_link_libraries(fuzz_daemon_config PRIVATE mct_daemon_config)
target_compile_definitions(fuzz_daemon_config PRIVATE
  MCT_FUZZ_CALIBRATION="${PROJECT_SOURCE_DIR}/tests/fuzz/corpus/calibration/calibration_good.yaml")
target_link_libraries(fuzz_scene PRIVATE mct_sim)
target_link_libraries(fuzz_calib_xml PRIVATE mct_config)
target_link_libraries(fuzz_timestamps PRIVATE mct_config)
target_link_libraries(fuzz_caliscope PRIVATE mct_tools_io)
target_link_libraries(fuzz_listen PRIVATE mct_tools_io)
# Seed-corpus writer of the listen harness (run by hand when the LCM types change).
add_executable(fuzz_listen_corpus listen_corpus.cc)
target_include_directories(fuzz_listen_corpus PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(fuzz_listen_corpus PRIVATE mct_lcmtypes)

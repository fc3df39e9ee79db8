find_package(benchmark REQUIRED)
file(GLOB BENCH_SRC CONFIGURE_DEPENDS bench_*.cc)
foreach(src ${BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE mct_geometry mct_markers mct_mapping mct_evaluation mct_tracking mct_capture mct_config mct_sim
                        benchmark::benchmark opencv_core opencv_imgproc)
endforeach()
# The imaging sweep measures corners with the tests' matchers (tests/support).
if(TARGET bench_imaging AND TARGET mct_test_support_threaded)
  target_sources(bench_imaging PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/imaging_diagnostics.cc)
  target_link_libraries(bench_imaging PRIVATE mct_test_support_threaded)
elseif(TARGET bench_imaging)
  set_target_properties(bench_imaging PROPERTIES EXCLUDE_FROM_ALL ON)  # MCT_BUILD_TESTS=OFF
endif()
# The recall diagnostic reads PNGs and calls aruco directly.
if(TARGET bench_recall_stages)
  target_link_libraries(bench_recall_stages PRIVATE opencv_imgcodecs opencv_aruco)
endif()

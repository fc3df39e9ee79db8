find_package(benchmark REQUIRED)
file(GLOB BENCH_SRC CONFIGURE_DEPENDS bench_*.cc)
foreach(src ${BENCH_SRC})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE mct_geometry mct_markers mct_mapping mct_evaluation mct_tracking mct_capture mct_config mct_sim
                        benchmark::benchmark opencv_core opencv_imgproc)
endforeach()

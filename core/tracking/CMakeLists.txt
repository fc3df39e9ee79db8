file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_tracking ${SRC})
target_link_libraries(mct_tracking PUBLIC mct_geometry mct_markers)
# The per-corner loops of the tracker solve (bench/bench_tracker.cc): -O3 vectorises them.
set_source_files_properties(pose_problem.cc PROPERTIES COMPILE_OPTIONS "-O3")
# The leave-one-out pass of the bumped-camera detector (a Jacobian pass per frame set): the same.
set_source_files_properties(leave_one_out.cc PROPERTIES COMPILE_OPTIONS "-O3")

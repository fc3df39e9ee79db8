file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_mapping ${SRC})
target_link_libraries(mct_mapping PUBLIC mct_geometry mct_markers PRIVATE Ceres::ceres)

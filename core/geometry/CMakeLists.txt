file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_geometry ${SRC})
target_include_directories(mct_geometry PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_geometry PUBLIC mct_base Eigen3::Eigen)

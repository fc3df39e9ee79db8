file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_tracking ${SRC})
target_link_libraries(mct_tracking PUBLIC mct_geometry mct_markers)

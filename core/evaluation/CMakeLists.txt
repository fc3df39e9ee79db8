file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_evaluation ${SRC})
target_link_libraries(mct_evaluation PUBLIC mct_geometry mct_markers)

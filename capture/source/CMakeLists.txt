file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_capture ${SRC})
target_link_libraries(mct_capture PUBLIC mct_geometry mct_markers mct_sim opencv_core
                      PRIVATE mct_config mct_imageio Threads::Threads)

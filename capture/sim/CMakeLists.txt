file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_sim ${SRC})
target_link_libraries(mct_sim PUBLIC mct_geometry mct_markers opencv_core
                      PRIVATE mct_binder
                      PRIVATE opencv_imgproc opencv_aruco yaml-cpp)

file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_markers ${SRC})
target_link_libraries(mct_markers PUBLIC mct_geometry opencv_core opencv_imgproc opencv_aruco
                      PRIVATE opencv_calib3d)

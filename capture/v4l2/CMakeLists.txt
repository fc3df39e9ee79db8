# V4L2 camera backend (capture/v4l2): V4l2Source on the device seam; MJPEG decoded by the image
# I/O plugin (capture/imageio), so mctrackd does not link imgcodecs.
file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_capture_v4l2 ${SRC})
target_link_libraries(mct_capture_v4l2 PUBLIC mct_capture opencv_core
                      PRIVATE mct_imageio Threads::Threads)

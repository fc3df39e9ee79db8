# The OpenCV image/video codec plugin (see ../image_io.h). Built into <build>/lib/mctrack/ so
# every build-tree executable (<build>/<folder>/<exe>) finds it at <exe dir>/../lib/mctrack/,
# installed to <prefix>/lib/mctrack/ (not CMAKE_INSTALL_LIBDIR, which on Debian is
# lib/x86_64-linux-gnu) so that /usr/bin/mctrack finds it the same relative way.
file(GLOB PLUGIN_SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_imageio_opencv MODULE ${PLUGIN_SRC})
target_include_directories(mct_imageio_opencv PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_imageio_opencv PRIVATE opencv_core opencv_imgproc opencv_imgcodecs
                      opencv_videoio)
set_target_properties(mct_imageio_opencv PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib/mctrack
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
install(TARGETS mct_imageio_opencv LIBRARY DESTINATION lib/mctrack)

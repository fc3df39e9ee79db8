# Image and video file I/O behind a runtime-loaded plugin. mct_imageio (static, links no
# imgcodecs/videoio) dlopens mct_imageio_opencv (a MODULE linking opencv_imgcodecs +
# opencv_videoio, whose dependency tree - GDAL, libav* - costs ~60 MB RSS) on first use, from
# <dir of /proc/self/exe>/../lib/mctrack/ or $MCT_IMAGEIO_PLUGIN. See image_io.h.
file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_imageio STATIC ${SRC})
target_include_directories(mct_imageio PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_imageio PUBLIC mct_geometry opencv_core PRIVATE ${CMAKE_DL_LIBS})

add_subdirectory(plugin)
target_compile_definitions(mct_imageio PRIVATE
  MCT_IMAGEIO_PLUGIN_FILE="$<TARGET_FILE_NAME:mct_imageio_opencv>")
# Whatever links mct_imageio (tools, daemon, tests, bench) also builds the plugin, so that
# `ninja mctrack` gives a mctrack that can read images.
add_dependencies(mct_imageio mct_imageio_opencv)

# Aravis (GigE Vision / USB3 Vision) camera backend: libaravis 0.8 from Debian (libaravis-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET GLOBAL aravis-0.8)
file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_capture_aravis ${SRC})
target_link_libraries(mct_capture_aravis PUBLIC mct_capture
                      PRIVATE PkgConfig::ARAVIS opencv_imgproc Threads::Threads)

# libcamera camera backend (capture/libcamera), built when libcamera-dev (0.0.3 in Debian 12) is
# installed; targets that link it see MCT_HAVE_LIBCAMERA. It reuses the V4L2 backend's pixel
# conversions (libcamera's formats are V4L2's).
# -DMCT_LIBCAMERA=OFF leaves it out even so: the CI's TSan tree, where none of its tests runs the
# backend and libcamera's tracing library (LTTng-UST) starts two threads in every process that
# links it, on whose account TSan sleeps 1 s at every exit (atexit_sleep_ms; docs/ci.md).
option(MCT_LIBCAMERA "Build the libcamera backend when libcamera-dev is installed" ON)
if(NOT MCT_LIBCAMERA)
  message(STATUS "MCT_LIBCAMERA=OFF: the libcamera backend is not built")
  return()
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBCAMERA IMPORTED_TARGET libcamera)
if(NOT LIBCAMERA_FOUND)
  message(STATUS "libcamera-dev not found: the libcamera backend is not built")
  return()
endif()
add_library(mct_capture_libcamera libcamera_source.cc)
target_link_libraries(mct_capture_libcamera PUBLIC mct_capture
                      PRIVATE mct_capture_v4l2 PkgConfig::LIBCAMERA Threads::Threads)
target_compile_definitions(mct_capture_libcamera PUBLIC MCT_HAVE_LIBCAMERA)

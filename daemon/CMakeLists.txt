# mctrackd: the live tracking service. Uses core, capture, config, lcmtypes; nothing depends on
# it. Its configuration reader is a library of its own (mct_daemon_config) for the tests: it
# embeds capture's FrameSetAssemblerOptions, so it sits above config and capture.
add_library(mct_daemon_config daemon_config.cc daemon_config_backends.cc)
target_include_directories(mct_daemon_config PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_daemon_config PUBLIC mct_config mct_binder mct_tracking mct_markers
                      mct_geometry mct_capture_aravis)
# mct_daemon_cameras: the camera group (daemon/camera_group.h) on top of the config reader, also
# linked by `mctrack record`, which opens the same cameras when no service runs. The only daemon
# targets a tool may link (tools/layer_check.py, TOOLS_MAY_USE).
add_library(mct_daemon_cameras camera_group.cc)
target_include_directories(mct_daemon_cameras PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_daemon_cameras PUBLIC mct_daemon_config mct_capture mct_capture_aravis
                      PRIVATE mct_capture_v4l2 mct_sim)
if(TARGET mct_capture_libcamera)
  target_link_libraries(mct_daemon_cameras PRIVATE mct_capture_libcamera)
endif()
# mct_daemon: the service's stages (every source but main.cc and the two libraries above), a
# library so that the daemon's unit tests link the same objects as mctrackd instead of compiling
# them again (each was compiled up to three times per CI tree: docs/ci.md).
file(GLOB SRC CONFIGURE_DEPENDS *.cc)
list(REMOVE_ITEM SRC ${CMAKE_CURRENT_SOURCE_DIR}/daemon_config.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/daemon_config_backends.cc ${CMAKE_CURRENT_SOURCE_DIR}/camera_group.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(mct_daemon STATIC ${SRC})
target_include_directories(mct_daemon PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mct_daemon PUBLIC mct_daemon_config mct_daemon_cameras mct_geometry mct_markers
                      mct_tracking mct_capture mct_capture_aravis mct_capture_v4l2 mct_sim mct_config
                      mct_capture_record mct_imageio mct_lcmtypes spdlog::spdlog PkgConfig::SYSTEMD
                      Threads::Threads)
if(TARGET mct_capture_libcamera)  # optional at build time (capture/libcamera/CMakeLists.txt)
  target_link_libraries(mct_daemon PUBLIC mct_capture_libcamera)
endif()
add_executable(mctrackd main.cc)
target_link_libraries(mctrackd PRIVATE mct_daemon CLI11::CLI11)
install(TARGETS mctrackd RUNTIME DESTINATION bin)

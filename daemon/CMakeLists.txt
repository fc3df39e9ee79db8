# mctrackd: the live tracking service (one target). Uses core, capture, config, lcmtypes;
# nothing depends on it.
file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_executable(mctrackd ${SRC})
target_include_directories(mctrackd PRIVATE ${PROJECT_SOURCE_DIR})
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
target_link_libraries(mctrackd PRIVATE mct_geometry mct_markers mct_tracking mct_capture mct_sim
                      mct_config mct_lcmtypes CLI11::CLI11 spdlog::spdlog PkgConfig::SYSTEMD
                      Threads::Threads)
install(TARGETS mctrackd RUNTIME DESTINATION bin)

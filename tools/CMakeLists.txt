file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_executable(mctrack ${SRC})
# mct_lcmtypes: the generated <mctrack/*.hpp> and liblcm (mctrack listen); the lcm section of a
# mctrackd config is read by mct_config (config/lcm_config.h).
target_link_libraries(mctrack PRIVATE mct_geometry mct_markers mct_mapping mct_evaluation mct_config mct_sim
                      mct_imageio mct_lcmtypes yaml-cpp
                      CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json
                      opencv_core opencv_imgproc)
install(TARGETS mctrack RUNTIME DESTINATION bin)

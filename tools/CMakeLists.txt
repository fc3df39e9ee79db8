# mct_tools_io: the parsers of `mctrack` that read outside data (caliscope files, LCM messages in
# `listen`), a library so that the unit tests and the fuzzers (tests/fuzz) can call them.
set(IO_SRC ${CMAKE_CURRENT_SOURCE_DIR}/caliscope_io.cc ${CMAKE_CURRENT_SOURCE_DIR}/listen_print.cc)
add_library(mct_tools_io STATIC ${IO_SRC})
target_link_libraries(mct_tools_io PUBLIC mct_geometry mct_lcmtypes
                      PRIVATE mct_markers nlohmann_json::nlohmann_json opencv_core opencv_aruco)

file(GLOB SRC CONFIGURE_DEPENDS *.cc)
list(REMOVE_ITEM SRC ${IO_SRC})
add_executable(mctrack ${SRC})
# mct_lcmtypes: the generated <mctrack/*.hpp> and liblcm (mctrack listen); the lcm section of a
# mctrackd config is read by mct_config (config/lcm_config.h).
target_link_libraries(mctrack PRIVATE mct_tools_io mct_geometry mct_markers mct_mapping mct_evaluation mct_config mct_sim
                      mct_imageio mct_lcmtypes yaml-cpp
                      CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json
                      opencv_core opencv_imgproc)
install(TARGETS mctrack RUNTIME DESTINATION bin)

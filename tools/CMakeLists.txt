# mct_tools_io: the parsers of `mctrack` that read outside data (caliscope files, LCM messages in
# `listen`), a library so that the unit tests and the fuzzers (tests/fuzz) can call them.
set(IO_SRC ${CMAKE_CURRENT_SOURCE_DIR}/caliscope_io.cc ${CMAKE_CURRENT_SOURCE_DIR}/listen_print.cc)
add_library(mct_tools_io STATIC ${IO_SRC})
target_link_libraries(mct_tools_io PUBLIC mct_geometry mct_lcmtypes
                      PRIVATE mct_markers nlohmann_json::nlohmann_json opencv_core opencv_aruco)

# mct_tools_sheet: `mctrack markers`' layout and its cairo PDF/SVG rendering (tested directly by
# tests/test_tools_sheet.cc, which rasterises the output with other programs).
set(SHEET_SRC ${CMAKE_CURRENT_SOURCE_DIR}/marker_sheet.cc ${CMAKE_CURRENT_SOURCE_DIR}/marker_sheet_render.cc)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo cairo-pdf cairo-svg)
add_library(mct_tools_sheet STATIC ${SHEET_SRC})
target_link_libraries(mct_tools_sheet PUBLIC mct_base PRIVATE mct_markers mct_config PkgConfig::CAIRO)

file(GLOB SRC CONFIGURE_DEPENDS *.cc)
list(REMOVE_ITEM SRC ${IO_SRC} ${SHEET_SRC})
add_executable(mctrack ${SRC})
# mct_lcmtypes: the generated <mctrack/*.hpp> and liblcm (mctrack listen); the lcm section of a
# mctrackd config is read by mct_config (config/lcm_config.h).
target_link_libraries(mctrack PRIVATE mct_tools_io mct_tools_sheet mct_geometry mct_markers mct_mapping mct_evaluation mct_config mct_sim
                      mct_imageio mct_lcmtypes yaml-cpp
                      CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json
                      opencv_core opencv_imgproc)
install(TARGETS mctrack RUNTIME DESTINATION bin)

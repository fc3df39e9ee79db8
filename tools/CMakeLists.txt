# mct_tools_io: the parsers of `mctrack` that read outside data (caliscope files, LCM messages in
# `listen`), a library so that the unit tests and the fuzzers (tests/fuzz) can call them.
set(IO_SRC ${CMAKE_CURRENT_SOURCE_DIR}/caliscope_io.cc ${CMAKE_CURRENT_SOURCE_DIR}/listen_print.cc)
add_library(mct_tools_io STATIC ${IO_SRC})
target_link_libraries(mct_tools_io PUBLIC mct_geometry mct_lcmtypes
                      PRIVATE mct_markers nlohmann_json::nlohmann_json opencv_core opencv_aruco)

# mct_tools_report: `mctrack report --html` (residuals, comparison, the page), a library for its
# unit test. The page's HTML, CSS and JS (tools/report/) are compiled in as raw strings.
set(REPORT_ASSETS kReportPageHtml=page.html kReportPageCss=page.css kReportCoreJs=core.js
    kReportView3dJs=view3d.js kReportPlotsJs=plots.js kReportTablesJs=tables.js)
set(asset_inputs "")
set(asset_files "")
foreach(a ${REPORT_ASSETS})
  string(REPLACE "=" ";" parts "${a}")
  list(GET parts 0 name)
  list(GET parts 1 f)
  list(APPEND asset_inputs "${name}=${CMAKE_CURRENT_SOURCE_DIR}/report/${f}")
  list(APPEND asset_files ${CMAKE_CURRENT_SOURCE_DIR}/report/${f})
endforeach()
set(ASSETS_CC ${CMAKE_CURRENT_BINARY_DIR}/report_assets.cc)
add_custom_command(OUTPUT ${ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} -DOUT=${ASSETS_CC} "-DINPUTS=${asset_inputs}"
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${asset_files} ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
  COMMENT "Embedding the report page (tools/report/)" VERBATIM)
set(REPORT_SRC ${CMAKE_CURRENT_SOURCE_DIR}/report_residuals.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/report_compare.cc ${CMAKE_CURRENT_SOURCE_DIR}/report_data.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/report_page.cc)
add_library(mct_tools_report STATIC ${REPORT_SRC} ${ASSETS_CC})
target_link_libraries(mct_tools_report PUBLIC mct_geometry mct_markers mct_evaluation
                      nlohmann_json::nlohmann_json)

# mct_tools_sheet: `mctrack markers`' layout and its cairo PDF/SVG rendering (tested directly by
# tests/test_tools_sheet.cc, which rasterises the output with other programs).
set(SHEET_SRC ${CMAKE_CURRENT_SOURCE_DIR}/marker_sheet.cc ${CMAKE_CURRENT_SOURCE_DIR}/marker_sheet_render.cc)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo cairo-pdf cairo-svg)
add_library(mct_tools_sheet STATIC ${SHEET_SRC})
target_link_libraries(mct_tools_sheet PUBLIC mct_base PRIVATE mct_markers mct_config PkgConfig::CAIRO)

# mct_tools_intrinsics: `mctrack intrinsics`' ChArUco calibration (tests/test_tools_intrinsics.cc).
set(INTRINSICS_SRC ${CMAKE_CURRENT_SOURCE_DIR}/intrinsics_calib.cc)
add_library(mct_tools_intrinsics STATIC ${INTRINSICS_SRC})
target_link_libraries(mct_tools_intrinsics PUBLIC mct_geometry opencv_core
                      PRIVATE mct_markers opencv_aruco opencv_calib3d)

# mct_tools_recalibrate: what `mctrack recalibrate` decides beside an installed calibration and a
# running service (tools/install_response.h, tools/service_yield.h; tests/test_tools_recalibrate.cc).
set(RECALIBRATE_SRC ${CMAKE_CURRENT_SOURCE_DIR}/install_response.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/service_yield.cc)
add_library(mct_tools_recalibrate STATIC ${RECALIBRATE_SRC})
target_link_libraries(mct_tools_recalibrate PUBLIC mct_base mct_geometry mct_markers)
target_include_directories(mct_tools_recalibrate PUBLIC ${PROJECT_SOURCE_DIR})

file(GLOB SRC CONFIGURE_DEPENDS *.cc)
list(REMOVE_ITEM SRC ${IO_SRC} ${REPORT_SRC} ${SHEET_SRC} ${INTRINSICS_SRC} ${RECALIBRATE_SRC})
add_executable(mctrack ${SRC})
# The subcommands compile in batches of 7 (unity build): each cmd_*.cc includes CLI11, whose
# header-only implementation cost ~10 s of compile per file; 253 s for the 18 files alone,
# 80 s batched (docs/ci.md). Names in their anonymous namespaces must therefore differ.
set_target_properties(mctrack PROPERTIES UNITY_BUILD_BATCH_SIZE 7)
# mct_lcmtypes: the generated <mctrack/*.hpp> and liblcm (mctrack listen); the lcm section of a
# mctrackd config is read by mct_config (config/lcm_config.h).
target_link_libraries(mctrack PRIVATE mct_capture_record mct_daemon_cameras mct_daemon_config
                      mct_capture mct_tools_io mct_tools_intrinsics mct_tools_recalibrate mct_tools_report mct_tools_sheet mct_geometry mct_markers mct_mapping mct_tracking mct_evaluation mct_config mct_sim
                      mct_imageio mct_lcmtypes yaml-cpp
                      CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json
                      opencv_core opencv_imgproc)
install(TARGETS mctrack RUNTIME DESTINATION bin)

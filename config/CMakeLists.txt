file(GLOB SRC CONFIGURE_DEPENDS *.cc)
add_library(mct_config ${SRC})
target_link_libraries(mct_config PUBLIC mct_binder mct_geometry mct_markers
                      PRIVATE yaml-cpp nlohmann_json::nlohmann_json opencv_core)

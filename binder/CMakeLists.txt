# mct_binder: the strict YAML binder (binder.h) shared by config/ and capture/sim; depends on
# core/base and yaml-cpp only (a layer of its own below config and capture).
add_library(mct_binder binder.cc)
target_link_libraries(mct_binder PUBLIC mct_base yaml-cpp)

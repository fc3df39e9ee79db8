# mct_base: Result/Status and the monotonic clock; depends on nothing but the C++ library.
add_library(mct_base clock.cc content_id.cc input_file.cc printable_text.cc)
target_include_directories(mct_base PUBLIC ${PROJECT_SOURCE_DIR})

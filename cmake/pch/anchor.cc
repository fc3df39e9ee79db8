// The (empty) source of the precompiled-header targets mct_pch_lib and mct_pch_test
// (cmake/pch.cmake): a target needs one source; the header it precompiles is CMake's.

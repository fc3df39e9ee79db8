// Readers of a caliscope recording's text files (camera_array.toml, charuco.toml,
// timestamps.csv), split from `mctrack import caliscope` so that tests and the fuzzer
// (tests/fuzz/caliscope_fuzz.cc) can call them on bytes. Errors are one line "FILE:LINE: what".
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"

namespace mct::tools {

struct CaliscopeCamera {
  Camera camera;
  Rigid3d camera_from_world;
};

struct SyncRow {
  int64_t sync_index = 0;
  int cam = 0;
  int64_t frame_index = 0;
  double frame_time = 0.0;
};

// Limits that keep a hostile file from exhausting memory: a board has at most this many squares
// (OpenCV builds one marker per white square), a recording at most this many cameras.
inline constexpr int kMaxCharucoSquares = 100000;
inline constexpr int kMaxCaliscopeCameras = 1000;

// `name` is the file name used in errors; `text` its content.
Result<std::map<int, CaliscopeCamera>> ParseCameraArray(const std::string& name,
                                                        std::string_view text);
Result<RigidObject> ParseCharucoBoard(const std::string& name, std::string_view text);
Result<std::vector<SyncRow>> ParseSyncCsv(const std::string& name, std::string_view text);

// The same from files (regular files only, size-limited: core/base/input_file.h).
Result<std::map<int, CaliscopeCamera>> ReadCameraArray(const std::string& path);
Result<RigidObject> ReadCharucoBoard(const std::string& path);
Result<std::vector<SyncRow>> ReadSyncCsv(const std::string& path);

}  // namespace mct::tools

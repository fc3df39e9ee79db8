// Internal to mct_daemon_config: the camera backends' `params:` tables (daemon_config_backends.cc)
// and what daemon_config.cc shares with them.
#pragma once

#include <functional>
#include <string>

#include <yaml-cpp/yaml.h>

#include "binder/binder.h"
#include "core/base/result.h"
#include "daemon/daemon_config.h"

namespace mct {

// A frame period below 100 us is no camera; 1e308 Hz made a 0 ns period (the assembler's options
// are invalid then).
inline constexpr double kMaxFps = 10000.0;
// The `backend:` names, in BackendOptions' variant order.
inline constexpr const char* kBackends[] = {"sim", "replay", "aravis", "v4l2", "libcamera"};

// Binds camera `key`'s `params:` map (n may be undefined: all defaults) for backend index
// `backend` into *out; relative paths (sim scene, replay folder) go through `resolve`.
Status BindBackendParams(const bind::Binder& b, const YAML::Node& n, const std::string& key,
                         int backend, const std::function<std::string(const std::string&)>& resolve,
                         BackendOptions* out);

}  // namespace mct

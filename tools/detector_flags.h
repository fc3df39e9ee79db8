// The offline detector's flags of `mctrack detect` and `recalibrate DIR`: one name and one
// meaning for each, set against OfflineDetectorOptions() (tools/detect_folder.h).
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "core/base/result.h"
#include "core/markers/detector.h"

namespace mct::tools {

struct OfflineDetectorFlags {
  bool rescue_rejected = false, rescue_clear = false, no_rescue = false;
  bool model_fit = false, no_model_fit = false, model_psf_shape = false, no_model_psf_shape = false;
  bool model_psf_oriented = false, no_model_psf_oriented = false;
  bool model_response = false;
  bool Any() const;  // any given (a detections file refuses them: its corners are made)
};

// Registers the ten flags; scope prefixes each help text (e.g. "Image folders only: ").
void AddOfflineDetectorFlags(CLI::App* sub, OfflineDetectorFlags* f, const std::string& scope);

// The flags applied to *o (the offline defaults); an error for flags that contradict.
Status ApplyOfflineDetectorFlags(const OfflineDetectorFlags& f, MarkerDetectorOptions* o);

}  // namespace mct::tools

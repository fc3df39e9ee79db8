// mctrack detect: layout-A image folder -> detections JSON Lines (format B).
#include <cstdio>

#include "config/detections_io.h"
#include "config/output_set.h"
#include "tools/common.h"
#include "tools/detect_folder.h"
#include "tools/detector_flags.h"

namespace mct::tools {
namespace {

// Flags bound straight to DetectFolderOptions: its defaults (and MarkerDetectorOptions') are the
// command's.
struct DetectArgs {
  std::string input;
  std::string out;
  DetectFolderOptions options;
  std::string marker_sizes;
  std::string refinement;         // empty: the detector's default
  std::string response_gamma;     // "auto", one value or one per camera; empty: linear
  OfflineDetectorFlags detector;  // --[no-]rescue..., --[no-]model-fit, --[no-]model-psf-...
  bool overwrite = false;
};

int Detect(const DetectArgs& a) {
  const std::string cmd = "detect";
  if (auto s = CheckOutputFile(a.out, a.overwrite); !s.ok()) return Fail(cmd, s.error().message);
  DetectFolderOptions o = a.options;
  if (auto s = ApplyOfflineDetectorFlags(a.detector, &o.detector); !s.ok())
    return Fail(cmd, s.error().message);
  if (!a.refinement.empty()) {
    auto ref = CornerRefinementFromName(a.refinement);
    if (!ref)
      return Fail(
          cmd, "unknown --refinement '" + a.refinement + "' (edge-lines, subpix, contour, none)");
    o.detector.refinement = *ref;
    // Another estimator's corners are asked for as they are: the model fit would replace them.
    if (*ref != CornerRefinement::kEdgeLines) {
      o.detector.model_fit = false;
      o.detector.model.psf_shape = o.detector.model.psf_oriented = false;
      o.detector.model.fit_response = false;
    }
  }
  auto sizes = ParseMarkerSizes(a.marker_sizes);
  if (!sizes.ok()) return Fail(cmd, sizes.error().message);
  o.marker_sizes = *sizes;
  if (auto s = ParseResponseGamma(a.response_gamma, &o); !s.ok())
    return Fail(cmd, s.error().message);
  std::vector<ResponseEstimateSummary> estimates;
  auto session = DetectImageFolder(a.input, o, &estimates);
  if (!session.ok()) return Fail(cmd, session.error().message);
  PrintResponseEstimates(*session, estimates);
  std::string backup;
  if (auto s = KeepBackup(a.out, &backup); !s.ok()) return Fail(cmd, s.error().message);
  if (auto s = WriteDetections(a.out, *session); !s.ok()) return Fail(cmd, s.error().message);
  long detections = 0;
  for (const auto& f : session->frames)
    for (const auto& c : f.cameras) detections += static_cast<long>(c.size());
  std::printf("%zu frame sets, %zu cameras, %ld detections -> %s%s\n", session->frames.size(),
              session->cameras.size(), detections, a.out.c_str(),
              backup.empty() ? "" : (" (previous: " + backup + ")").c_str());
  return 0;
}

}  // namespace

void RegisterDetect(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<DetectArgs>();
  CLI::App* sub = app.add_subcommand(
      "detect",
      "Detect square markers in a layout-A folder (DIR/<k>/calib.xml, DIR/<k>/<n>.png) and write "
      "a detections file (JSON Lines, docs/formats.md). An existing OUT is kept unless "
      "--overwrite.");
  sub->add_option("input", a->input, "Layout-A folder")->required()->check(CLI::ExistingDirectory);
  sub->add_option("--out", a->out, "Output detections file (.jsonl)")->required();
  sub->add_flag(kOverwriteFlag, a->overwrite, kOverwriteHelp);
  DetectFolderOptions& o = a->options;
  sub->add_option("--dictionary", o.detector.dictionary,
                  "OpenCV predefined dictionary, with or without DICT_ (e.g. DICT_4X4_50, "
                  "DICT_APRILTAG_36h11)")
      ->required();
  sub->add_option("--marker-size", o.marker_size, "Default marker side length, metres")->required();
  sub->add_option("--marker-sizes", a->marker_sizes, "Per-id sizes, e.g. 17:0.025,18:0.03");
  sub->add_option("--refinement", a->refinement,
                  "Corner estimator: edge-lines (unbiased, default; then refined by the model fit "
                  "unless --no-model-fit), subpix, contour, none (OpenCV's, as they are: no "
                  "model fit)");
  sub->add_flag("--inverted", o.detector.inverted, "Also detect inverted (white-on-black) markers");
  AddOfflineDetectorFlags(sub, &a->detector, "");
  sub->add_option("--response-gamma", a->response_gamma,
                  "The cameras' response, linear = (recorded / 255)^G, before the corners are "
                  "fitted: auto (estimated per camera from its markers' border widths, then the "
                  "frames detected again), G for every camera or G0,G1,... per camera (default: "
                  "1, linear). Written to the detections header (docs/formats.md)");
  sub->add_option("--threads", o.threads, "Worker threads (default: all cores)");
  sub->callback([a, exit_code] { *exit_code = Detect(*a); });
}

}  // namespace mct::tools

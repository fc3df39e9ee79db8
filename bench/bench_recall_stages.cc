// Where our detector loses a marker that another detector finds (docs/benchmarks.md, "Where the
// remaining markers are lost"): for each listed truth marker, the stage of our pipeline that
// drops it. Input lines "camera_index frame id x0 y0 x1 y1 x2 y2 x3 y3 angle side" (truth
// corners, OpenCV order; bench/recall_lost.py writes them); images
// IMAGES/<camera_index>/<frame>.png. A diagnostic, not a benchmark. Usage: bench_recall_stages
// IMAGES LIST DICTIONARY [--rescue | --rescue-tracked | --no-rescue]: without a flag the detector
// with rescue_clear (rescued only where the levels are measured clear), then every rescue
// (rescue_rejected), or none (OpenCV 4.6's decoding alone, today's default). Prints one line per
// marker and the counts per stage.
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/edge_refine.h"
#include "core/markers/module_check.h"

namespace {
using Quad = std::array<Eigen::Vector2d, 4>;

// Largest corner distance of q to t over q's quarter turns; *turn gets the best turn.
double QuadDistance(const Quad& q, const Quad& t, int* turn) {
  double best = 1e9;
  for (int k = 0; k < 4; ++k) {
    double m = 0.0;
    for (int i = 0; i < 4; ++i) m = std::max(m, (q[(i + k) % 4] - t[i]).norm());
    if (m < best) best = m, *turn = k;
  }
  return best;
}

Quad FromCv(const std::vector<cv::Point2f>& c) {
  Quad q;
  for (int i = 0; i < 4; ++i) q[i] = Eigen::Vector2d(c[i].x, c[i].y);
  return q;
}

int Errors(const cv::Mat& g, const Quad& q, const mct::MarkerBits& bits) {
  const mct::ModuleCheckSummary s = mct::CheckModules(g, q, bits);
  return s.valid ? s.errors : -1;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr,
                 "usage: %s IMAGES LIST DICTIONARY [--rescue | --rescue-tracked | --no-rescue]\n",
                 argv[0]);
    return 2;
  }
  const std::string images = argv[1], dict = argv[3];
  // --rescue-tracked: the rescue's verification before it took OpenCV's allowance (<= 1 module).
  const std::string mode = argc > 4 ? argv[4] : "";
  const bool rescue = mode == "--rescue" || mode == "--rescue-tracked";
  const bool tracked_only = mode == "--rescue-tracked";
  const bool clear_only = mode.empty();  // MarkerDetectorOptions::rescue_clear
  mct::MarkerDetectorOptions o;
  o.dictionary = dict;
  o.rescue_rejected = rescue;
  o.rescue_clear = clear_only;
  auto det = mct::MarkerDetector::Create(o);
  if (!det.ok()) return 2;
  const int dict_id = *mct::DictionaryIdFromName(dict);
  const auto dictionary = mct::GetDictionary(dict_id);
  const auto bits = mct::DictionaryBits(dict_id);
  const auto modules = mct::DictionaryModules::FromBits(bits);
  // The detector's own 4.6 parameters and allowance.
  auto p = cv::makePtr<cv::aruco::DetectorParameters>((*det)->aruco_parameters());
  const int border_allowance = (*det)->border_allowance();
  const int inner_allowance = (*det)->inner_allowance();
  const int allowance = border_allowance + inner_allowance;
  mct::EdgeLineScratch scratch;
  scratch.Reserve(o.edge_lines);
  std::map<std::string, int> counts;
  std::ifstream in(argv[2]);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    int cam = 0, frame = 0, id = 0;
    Quad t;
    double angle = 0.0, side = 0.0;
    ls >> cam >> frame >> id;
    for (auto& c : t) ls >> c.x() >> c.y();
    ls >> angle >> side;
    const cv::Mat g =
        cv::imread(images + "/" + std::to_string(cam) + "/" + std::to_string(frame) + ".png",
                   cv::IMREAD_GRAYSCALE);
    if (g.empty()) return 2;
    std::vector<std::vector<cv::Point2f>> acc, rej;
    std::vector<int> ids;
    cv::aruco::detectMarkers(g, dictionary, acc, ids, p, rej);
    const auto ours = (*det)->Detect(g, nullptr);
    // Nearest 4.6 candidate (decoded or rejected) by its worst corner.
    double best = 1e9;
    int turn = 0, decoded_id = -2;
    Quad q{};
    for (size_t k = 0; k < acc.size() + rej.size(); ++k) {
      const auto& c = k < acc.size() ? acc[k] : rej[k - acc.size()];
      if (c.size() != 4) continue;
      int tk = 0;
      const double d = QuadDistance(FromCv(c), t, &tk);
      if (d < best) best = d, turn = tk, q = FromCv(c), decoded_id = k < acc.size() ? ids[k] : -1;
    }
    std::string stage;
    int rough = -1, fitted = -1, fitted_border = -1, at_truth = Errors(g, t, bits[id]);
    mct::ModuleDecode dm;
    bool holds = false, clear = false;
    double contrast = 0.0;
    // What our output holds at that place (another id, or this id too far off).
    std::string there = "-";
    for (const auto& obs : ours) {
      int tk = 0;
      const double d = QuadDistance(obs.corners, t, &tk);
      if (d < 0.5 * side) there = std::to_string(obs.id) + "@" + std::to_string(d).substr(0, 4);
    }
    if (best > 3.0) {
      stage = best < 0.5 * side ? "a: candidate > 3 px off" : "a: no candidate";
    } else {
      Quad r;
      for (int i = 0; i < 4; ++i) r[i] = q[(i + turn) % 4];
      rough = Errors(g, r, bits[id]);
      Quad f = r;
      const bool refined =
          mct::RefineCornersEdgeLines(g, nullptr, &bits[id], o.edge_lines, &scratch, &f);
      if (refined) {
        clear = scratch.last_levels_clear;
        const auto s = mct::CheckModules(g, f, bits[id]);
        fitted = s.valid ? s.errors : -1;
        fitted_border = s.border_errors;
        contrast = s.contrast;
        holds = mct::IdentityHolds(g, f, modules, id, false);
      }
      dm = mct::DecodeModules(g, r, modules, false);
      if (decoded_id == id) {
        stage = !refined ? "c: decoded, fit failed"
                : !holds ? "c: decoded, identity fails"
                         : "c: decoded, dropped (overlap?)";
      } else if (decoded_id >= 0) {
        stage = "b: 4.6 decoded another id";
      } else if (!rescue && !clear_only) {
        stage = "b: rejected by 4.6";
      } else if (!dm.valid) {
        stage = "b: rescue, no strict best reading";
      } else if (dm.id != id) {
        stage = "b: rescue, another id best";
      } else if (dm.errors > allowance) {
        stage = "b: rescue, errors > allowance";
      } else if (!refined) {
        stage = "d: rescue, fit failed";
      } else if (clear_only && !clear) {
        stage = "c: rescue, levels not measured clear (rescue_clear)";
      } else if (fitted > 1 && (tracked_only || fitted_border > border_allowance ||
                                fitted - fitted_border > inner_allowance)) {
        stage = "c: rescue, > 1 module off and beyond the allowance at fitted corners";
      } else if (contrast < o.edge_lines.min_contrast) {
        stage = "c: rescue, contrast";
      } else if (!holds) {
        stage = "c: rescue, identity fails";
      } else {
        stage = "c/d: rescue passes here (taken place or corners > 3 px)";
      }
    }
    ++counts[stage];
    std::printf(
        "%d %d id %d side %.1f angle %.0f | cand %.2f px dec %d | truth %d rough %d fitted %d"
        " (border %d) | decode %s id %d err %d (allow %d) | ours there %s | %s\n",
        cam, frame, id, side, angle, best, decoded_id, at_truth, rough, fitted, fitted_border,
        dm.valid ? "ok" : "no", dm.id, dm.errors, allowance, there.c_str(), stage.c_str());
  }
  for (const auto& [s, c] : counts) std::printf("%4d  %s\n", c, s.c_str());
  return 0;
}

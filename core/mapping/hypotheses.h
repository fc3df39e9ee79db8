// Per-detection IPPE hypotheses (paper eq. 8-9): camera_from_marker for every usable detection,
// both solutions when the ambiguity ratio e2/e1 < tau_e, else only the better one.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/base/result.h"
#include "core/geometry/rigid.h"
#include "core/markers/detection.h"

namespace mct::mapping {

struct Detection {
  int frame = 0;   // index into DetectionSession::frames
  int camera = 0;  // index into DetectionSession::cameras
  int marker = -1;
  double side = 0.0;
  std::array<Eigen::Vector2d, 4> corners;
  std::array<Rigid3d, 2> camera_from_marker;  // [0] best; [1] valid when num_hypotheses == 2
  int num_hypotheses = 1;
  // IPPE's solution count (camera_from_marker[1] valid when 2), also when eq. 9 kept only [0]:
  // a small near-frontal marker can fit its noisy corners better with the mirrored pose (46 deg
  // off measured, ratio > tau_e), so the per-frame check still considers the other one.
  int num_solutions = 1;
  double ambiguity_ratio = 1.0;
};

struct HypothesisSet {
  std::vector<Detection> detections;  // sorted by (frame, camera, marker)
  std::vector<int> frame_begin;       // detections of frame f: [frame_begin[f], frame_begin[f+1])
  std::map<int, int> marker_detections;  // marker id -> usable detections
};

// Fails on malformed sessions (more detection lists than cameras, non-positive marker size).
// Unusable detections are counted in *skipped by reason. The IPPE poses are solved on `threads`
// (parallel.h; 0: one per core), the same set for every count.
Result<HypothesisSet> BuildHypotheses(const DetectionSession& session, double tau_e,
                                      std::map<std::string, int>* skipped, int threads = 1);

// BuildHypotheses' output as one value (before DropRareMarkers), for a caller that needs the
// hypotheses before the mapper does (the several-objects check, tools/cmd_objects.h): RunMapper
// then maps from them instead of solving every detection's IPPE poses again.
struct BuiltHypotheses {
  HypothesisSet set;
  std::map<std::string, int> skipped;
  double tau_e = 0.0;  // the tau_e they were built with
};
Result<BuiltHypotheses> BuildHypotheses(const DetectionSession& session, double tau_e,
                                        int threads = 1);

// Removes the detections of markers with fewer than min_detections usable detections (and
// their marker_detections entries); returns the removed marker id -> detection count.
std::map<int, int> DropRareMarkers(int min_detections, HypothesisSet* hyps);

}  // namespace mct::mapping

#include "tools/report_compare.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "core/geometry/horn.h"

namespace mct::tools {
namespace {

struct Pair {
  std::string id;
  Rigid3d previous, current;
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double Lever(const std::vector<Pair>& pairs) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pairs) mean += p.current.translation;
  mean /= static_cast<double>(pairs.size());
  double sum2 = 0.0;
  for (const auto& p : pairs) sum2 += (p.current.translation - mean).squaredNorm();
  const double l = std::sqrt(sum2 / pairs.size());
  return l > 1e-6 ? l : 1.0;
}

// |dt| + L * angle of each item, the previous poses mapped by current_from_previous.
std::vector<double> Changes(const std::vector<Pair>& pairs, const Rigid3d& current_from_previous,
                            double lever) {
  std::vector<double> c;
  for (const auto& p : pairs) {
    const Rigid3d moved = current_from_previous * p.previous;
    c.push_back((moved.translation - p.current.translation).norm() +
                lever * RotationAngleBetween(moved, p.current));
  }
  return c;
}

// Horn on each frame's origin and the tips of its axes (scaled by L): the orientations count too,
// and one frame alone already fixes the alignment.
Rigid3d FitOnFrames(const std::vector<Pair>& pairs, const std::vector<size_t>& use, double lever) {
  std::vector<Eigen::Vector3d> a, b;
  for (size_t i : use) {
    const Pair& p = pairs[i];
    a.push_back(p.previous.translation);
    b.push_back(p.current.translation);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d axis = lever * Eigen::Vector3d::Unit(k);
      a.push_back(p.previous * axis);
      b.push_back(p.current * axis);
    }
  }
  auto fit = AlignPoints(a, b);
  return fit ? fit->b_from_a : pairs[use.front()].current * pairs[use.front()].previous.Inverse();
}

}  // namespace

FramesComparison CompareFrames(const NamedPoses& previous, const NamedPoses& current) {
  FramesComparison out;
  std::map<std::string, Rigid3d> prev(previous.begin(), previous.end());
  std::map<std::string, bool> in_current;
  std::vector<Pair> pairs;
  for (const auto& [id, pose] : current) {
    in_current[id] = true;
    auto it = prev.find(id);
    if (it == prev.end())
      out.only_current.push_back(id);
    else
      pairs.push_back({id, it->second, pose});
  }
  for (const auto& [id, pose] : previous)
    if (!in_current.count(id)) out.only_previous.push_back(id);
  if (pairs.empty()) return out;
  out.lever_m = Lever(pairs);

  size_t best = 0;
  double best_median = 0.0;
  for (size_t a = 0; a < pairs.size(); ++a) {
    const Rigid3d t = pairs[a].current * pairs[a].previous.Inverse();
    const double m = Median(Changes(pairs, t, out.lever_m));
    if (a == 0 || m < best_median) {
      best = a;
      best_median = m;
    }
  }
  const Rigid3d anchor = pairs[best].current * pairs[best].previous.Inverse();
  const std::vector<double> changes = Changes(pairs, anchor, out.lever_m);
  std::vector<size_t> order(pairs.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t i, size_t j) { return changes[i] < changes[j]; });
  order.resize((pairs.size() + 1) / 2);
  out.current_from_previous = FitOnFrames(pairs, order, out.lever_m);

  for (size_t i = 0; i < pairs.size(); ++i) {
    const Pair& p = pairs[i];
    FrameChange c;
    c.id = p.id;
    c.written_translation_m = (p.previous.translation - p.current.translation).norm();
    c.written_rotation_rad = RotationAngleBetween(p.previous, p.current);
    const Rigid3d moved = out.current_from_previous * p.previous;
    c.aligned_translation_m = (moved.translation - p.current.translation).norm();
    c.aligned_rotation_rad = RotationAngleBetween(moved, p.current);
    c.in_alignment = std::find(order.begin(), order.end(), i) != order.end();
    out.items.push_back(c);
  }
  return out;
}

CalibrationComparison CompareCalibrations(const Calibration& previous, const Calibration& current) {
  CalibrationComparison out;
  NamedPoses pc, cc;
  for (const auto& c : previous.cameras) pc.emplace_back(c.camera.id, c.rig_from_camera);
  for (const auto& c : current.cameras) cc.emplace_back(c.camera.id, c.rig_from_camera);
  out.cameras = CompareFrames(pc, cc);
  for (const auto& c : current.cameras) {
    const int i = previous.CameraIndex(c.camera.id);
    if (i < 0) continue;
    const Camera& p = previous.cameras[i].camera;
    out.intrinsics.push_back({c.camera.id, p.model == c.camera.model, c.camera.fx() - p.fx(),
                              c.camera.fy() - p.fy(), c.camera.cx() - p.cx(),
                              c.camera.cy() - p.cy()});
  }
  for (const auto& o : current.objects) {
    for (const auto& po : previous.objects) {
      if (po.id != o.id) continue;
      NamedPoses pm, cm;
      for (const auto& m : po.markers) pm.emplace_back(std::to_string(m.id), m.object_from_marker);
      for (const auto& m : o.markers) cm.emplace_back(std::to_string(m.id), m.object_from_marker);
      out.objects.emplace_back(o.id, CompareFrames(pm, cm));
    }
  }
  return out;
}

}  // namespace mct::tools

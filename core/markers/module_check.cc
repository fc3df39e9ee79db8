// CheckModules: H maps the unit square (u along c0->c1, v along c0->c3) onto the quad; module
// (row, col) of N = n + 2 covers [col, col + 1] / N x [row, row + 1] / N.
#include "core/markers/module_check.h"

#include <algorithm>
#include <cmath>

#include "core/markers/edge_model.h"

namespace mct {
namespace {

// Mean of 5 bilinear samples of module (row, col); false if any falls outside the image.
bool ModuleMean(const cv::Mat& g, const Eigen::Matrix3d& h, int total, int row, int col,
                double* mean) {
  static constexpr double kOffsets[5][2] = {
      {0, 0}, {-0.2, -0.2}, {0.2, -0.2}, {-0.2, 0.2}, {0.2, 0.2}};
  double sum = 0.0;
  for (const auto& o : kOffsets) {
    const Eigen::Vector3d p =
        h * Eigen::Vector3d((col + 0.5 + o[0]) / total, (row + 0.5 + o[1]) / total, 1.0);
    if (!(p.z() > 0.0)) return false;
    float v = 0.0f;
    if (!edge_internal::Bilinear(g, p.x() / p.z(), p.y() / p.z(), &v)) return false;
    sum += v;
  }
  *mean = sum / 5.0;
  return true;
}

// Module means of the (n+2)^2 grid into means[] (row-major); false if any cannot be sampled.
bool SampleModules(const cv::Mat& g, const std::array<Eigen::Vector2d, 4>& corners, int total,
                   double* means) {
  const Eigen::Matrix3d h = edge_internal::SquareToQuad(corners);
  if (!h.allFinite()) return false;
  for (int r = 0; r < total; ++r)
    for (int c = 0; c < total; ++c)
      if (!ModuleMean(g, h, total, r, c, &means[r * total + c])) return false;
  return true;
}

// Expected bright: a 1 bit inside (white module of a black-on-white print), nothing on the
// border ring; the bits read in `rotation` quarter turns.
bool Bright(const MarkerBits& bits, int rotation, int r, int c) {
  const int total = bits.n + 2, n = bits.n;
  if (r == 0 || c == 0 || r == total - 1 || c == total - 1) return false;
  int i = r - 1, j = c - 1;
  for (int k = 0; k < rotation; ++k) {
    const int t = i;
    i = j;
    j = n - 1 - t;
  }
  return !bits.BorderColoured(i, j);
}

// CheckModules on sampled means, for the bits read in `rotation`; counting stops once `stop`
// errors are reached (the caller only needs to know it is not fewer).
ModuleCheckSummary Compare(const double* means, const MarkerBits& bits, int rotation, int stop) {
  ModuleCheckSummary s;
  const int total = bits.n + 2;
  double sum[2] = {0.0, 0.0};
  int count[2] = {0, 0};
  for (int r = 0; r < total; ++r)
    for (int c = 0; c < total; ++c) {
      const int k = Bright(bits, rotation, r, c) ? 1 : 0;
      sum[k] += means[r * total + c];
      ++count[k];
    }
  if (count[0] == 0 || count[1] == 0) return s;
  const double dark = sum[0] / count[0], light = sum[1] / count[1];
  s.valid = true;
  s.modules = total * total;
  s.contrast = light - dark;
  const double thr = 0.5 * (dark + light);
  for (int r = 0; r < total && s.errors < stop; ++r)
    for (int c = 0; c < total; ++c)
      if ((means[r * total + c] > thr) != Bright(bits, rotation, r, c)) ++s.errors;
  return s;
}

// The largest dictionary, 7x7 + border, is 9 x 9; the means stay on the stack.
constexpr int kMaxTotal = 12;

}  // namespace

ModuleCheckSummary CheckModules(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                                const MarkerBits& bits) {
  CV_Assert(gray.type() == CV_8UC1);
  const int total = bits.n + 2;
  if (bits.n <= 0 || total > kMaxTotal) return {};
  double means[kMaxTotal * kMaxTotal];
  if (!SampleModules(gray, corners, total, means)) return {};
  return Compare(means, bits, 0, total * total);
}

bool IdentityHolds(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                   const std::vector<MarkerBits>& dictionary, int id, bool inverted) {
  CV_Assert(gray.type() == CV_8UC1);
  if (id < 0 || id >= static_cast<int>(dictionary.size())) return false;
  const MarkerBits& own = dictionary[id];
  const int total = own.n + 2, modules = total * total;
  if (own.n <= 0 || total > kMaxTotal) return false;
  double means[kMaxTotal * kMaxTotal];
  if (!SampleModules(gray, corners, total, means)) return false;
  const ModuleCheckSummary m = Compare(means, own, 0, modules);
  if (!m.valid) return false;
  const int errors = inverted ? std::min(m.errors, modules - m.errors) : m.errors;
  if (errors == 0) return true;  // nothing fits better
  for (int other = 0; other < static_cast<int>(dictionary.size()); ++other)
    for (int rot = 0; rot < 4; ++rot) {
      if (other == id && rot == 0) continue;
      // Polarity flipped, a count of e becomes modules - e: count fully only then.
      const ModuleCheckSummary o =
          Compare(means, dictionary[other], rot, inverted ? modules : errors);
      if (!o.valid) continue;
      const int e = inverted ? std::min(o.errors, modules - o.errors) : o.errors;
      if (e < errors) return false;
    }
  return true;
}

}  // namespace mct

// CheckModules: H maps the unit square (u along c0->c1, v along c0->c3) onto the quad; module
// (row, col) of N = n + 2 covers [col, col + 1] / N x [row, row + 1] / N.
#include "core/markers/module_check.h"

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

}  // namespace

ModuleCheckSummary CheckModules(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                                const MarkerBits& bits) {
  CV_Assert(gray.type() == CV_8UC1);
  ModuleCheckSummary s;
  const int n = bits.n, total = n + 2;
  if (n <= 0) return s;
  const Eigen::Matrix3d h = edge_internal::SquareToQuad(corners);
  if (!h.allFinite()) return s;
  // Expected bright: a 1 bit inside (white module of a black-on-white print), nothing on the
  // border ring.
  const auto bright = [&](int r, int c) {
    const bool border = r == 0 || c == 0 || r == total - 1 || c == total - 1;
    return !border && !bits.BorderColoured(r - 1, c - 1);
  };
  // Two passes; the means stay on the stack (the largest dictionary, 7x7 + border, is 9 x 9).
  double means[12 * 12];
  if (total > 12) return s;
  double sum[2] = {0.0, 0.0};
  int count[2] = {0, 0};
  for (int r = 0; r < total; ++r)
    for (int c = 0; c < total; ++c) {
      double& m = means[r * total + c];
      if (!ModuleMean(gray, h, total, r, c, &m)) return s;
      const int k = bright(r, c) ? 1 : 0;
      sum[k] += m;
      ++count[k];
    }
  if (count[0] == 0 || count[1] == 0) return s;
  const double dark = sum[0] / count[0], light = sum[1] / count[1];
  s.valid = true;
  s.modules = total * total;
  s.contrast = light - dark;
  const double thr = 0.5 * (dark + light);
  for (int r = 0; r < total; ++r)
    for (int c = 0; c < total; ++c)
      if ((means[r * total + c] > thr) != bright(r, c)) ++s.errors;
  return s;
}

}  // namespace mct

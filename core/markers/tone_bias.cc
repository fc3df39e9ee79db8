// Tone-curve bias of the edge-line corner estimator from the marker's own geometry (issue 9:
// scale-true corners under any imaging chain). Blur acts on light and a camera's tone curve
// (gamma, shoulder, an inverse curve) after it, so a threshold crossing between the recorded dark
// and bright levels is not on the edge: display gamma 2.2 moves it ~0.3-0.5 px into the dark
// side at blur sigma 0.8-1.5 px. The profile of one blurred edge cannot tell: a power of an erf
// is, within 0.1 % of the contrast, a shifted erf (measured while trying to estimate the curve
// from the profiles' point symmetry). But the black border is a bar of one module between the
// white margin and a white bit: both of its edges move into the dark by the same amount for any
// monotone curve (a mirror-symmetric bar stays mirror-symmetric), so the measured border is
// 2 b narrower than the module the marker's own quad predicts. b is the correction.
#include "core/markers/edge_model.h"

#include <algorithm>
#include <cmath>

namespace mct::edge_internal {
namespace {

// Crossing of thr, rising with s, in v[lo, hi) nearest to index `near`; falling if !rising.
bool CrossingNear(const float* v, int lo, int hi, float thr, bool rising, double near,
                  double* pos) {
  double best = 1e9;
  bool found = false;
  for (int k = lo; k + 1 < hi; ++k) {
    const bool cross = rising ? (v[k] < thr && v[k + 1] >= thr) : (v[k] >= thr && v[k + 1] < thr);
    if (!cross) continue;
    const double p = k + (thr - v[k]) / (v[k + 1] - v[k]);
    if (std::abs(p - near) < std::abs(best - near)) best = p, found = true;
  }
  if (found) *pos = best;
  return found;
}

}  // namespace

// A camera's response (EdgeLineOptions::response_gamma / response_lut): the pixels linearised
// before they are interpolated.
const float* ResponseTable(const EdgeLineOptions& o, EdgeLineScratch* sc) {
  if (!o.response_lut.empty()) return o.response_lut.data();
  if (o.response_gamma == 1.0) return nullptr;  // the recorded values, bit for bit
  if (sc->response_table.size() != 256 || sc->response_table_gamma != o.response_gamma) {
    sc->response_table.resize(256);
    for (int i = 0; i < 256; ++i)
      sc->response_table[i] = static_cast<float>(LinearFromRecorded(i, o.response_gamma));
    sc->response_table_gamma = o.response_gamma;
  }
  return sc->response_table.data();
}

int SampleBorderWidths(const cv::Mat& gray, const MarkerBits& bits,
                       const std::array<Eigen::Vector2d, 4>& quad, int polarity, double sigma,
                       double tau, const EdgeLineOptions& o, EdgeLineScratch* sc, const float* lut,
                       double max_excess_px) {
  sc->width_profiles.clear();
  sc->width_samples.clear();
  const int n = bits.n, total = n + 2;
  const Eigen::Matrix3d H = SquareToQuad(quad);
  const Eigen::Vector2d centre = 0.25 * (quad[0] + quad[1] + quad[2] + quad[3]);
  const double reach = 2.0, step = o.profile_step_px;  // px beyond each edge of the bar
  for (int side = 0; side < 4; ++side) {
    const Eigen::Vector2d d = (quad[(side + 1) % 4] - quad[side]).normalized();
    Eigen::Vector2d nrm(d.y(), -d.x());
    if (nrm.dot(0.5 * (quad[side] + quad[(side + 1) % 4]) - centre) < 0.0) nrm = -nrm;
    for (int j = 1; j <= n; ++j) {
      if (!WhiteModule(bits, side, 1, j)) continue;
      // A white bit of one module next to a black one blurs darker at its far edge: use it only
      // where that edge is > 3 sigma away, or the bit behind it is white too.
      const bool deep = n >= 2 && WhiteModule(bits, side, 2, j);
      for (double f : {0.25, 0.5, 0.75, 1.0}) {
        if (f == 1.0 && !(j < n && WhiteModule(bits, side, 1, j + 1))) continue;  // a white pair
        const double u = (j + f) / total;
        const Eigen::Vector2d p0 = SidePoint(H, side, u, 0.0);
        const double w = (p0 - SidePoint(H, side, u, 1.0 / total)).dot(nrm);
        if (!(w > 1.0) || (!deep && w < 2.5 * sigma)) continue;
        const int m = static_cast<int>(std::ceil((w + 2.0 * reach) / step)) + 1;
        const double s0 = -w - reach;
        const Eigen::Vector2d a = p0 + s0 * nrm, b = p0 + (s0 + (m - 1) * step) * nrm;
        float tmp;
        if (!Bilinear(gray, a.x(), a.y(), &tmp) || !Bilinear(gray, b.x(), b.y(), &tmp)) continue;
        const size_t base = sc->width_profiles.size();
        sc->width_profiles.resize(base + m);
        float* v = sc->width_profiles.data() + base;
        for (int k = 0; k < m; ++k) {
          const Eigen::Vector2d q = p0 + (s0 + k * step) * nrm;
          v[k] = BilinearAt(gray, q.x(), q.y(), lut);
          if (polarity < 0) v[k] = 255.0f - v[k];
        }
        // The blur model of the marker's modules in linear light (edge_model.cc), at the level tau
        // of the threshold: a white bit beside black ones is dimmer near its ends, and its
        // crossing lies deeper.
        EdgeSample e;
        e.side = side, e.base = p0, e.normal = nrm;
        EdgeModelCell cells[kMaxEdgeModelCells];
        const int nc = NearbyWhiteCells(bits, H, e, u, sigma, cells);
        double lo = -w - 2.0 * sigma, hi = -0.5 * w, slope = 0.0;
        if (!(ModelProfile(cells, nc, sigma, lo, &slope) > tau)) continue;
        for (int it = 0; it < 30; ++it) {  // falling through 0.5 from the bit to the border
          const double mid = 0.5 * (lo + hi);
          (ModelProfile(cells, nc, sigma, mid, &slope) > tau ? lo : hi) = mid;
        }
        const double excess = ModelCrossing(cells, nc, sigma, tau) - 0.5 * (lo + hi) - w;
        // Only where the model's correction is small: it is computed in linear light, and a
        // tone curve changes how much a dim white bit moves its crossing (inverse gamma 0.45:
        // with all samples the corners ended 0.1-0.35 px inside).
        if (std::abs(excess) > max_excess_px) continue;
        sc->width_samples.push_back({base, m, s0, w, excess});
      }
    }
  }
  return static_cast<int>(sc->width_samples.size());
}

bool BorderWidthBias(const MarkerBits& bits, float thr, double step, EdgeLineScratch* sc,
                     double* bias) {
  const int total = bits.n + 2;
  sc->levels.clear();
  for (const EdgeLineScratch::WidthSampleRef& ws : sc->width_samples) {
    const float* v = sc->width_profiles.data() + ws.offset;
    const double edge = -ws.s0 / step, inner = (-ws.w - ws.s0) / step;  // indices
    const int mid = static_cast<int>(std::lround(0.5 * (edge + inner)));
    double out = 0.0, in = 0.0;
    if (!CrossingNear(v, mid, ws.m, thr, true, edge, &out) ||
        !CrossingNear(v, 0, mid + 1, thr, false, inner, &in))
      continue;
    const double measured = (out - in) * step;
    // The quad is b too small too: its module is (side - 2 b) / total.
    sc->levels.push_back(static_cast<float>((ws.w + ws.excess - measured) / (2.0 - 2.0 / total)));
  }
  if (sc->levels.size() < 3) return false;
  *bias = Median(sc->levels);
  return true;
}

}  // namespace mct::edge_internal

// Blur model of small-module markers for the edge-line corner estimator (edge_refine.cc):
// per edge sample, the offset of the threshold crossing caused by white bit modules within the
// blur, from the marker's own module geometry; and which samples are clear of them.
#include "core/markers/edge_model.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace mct::edge_internal {

// Blur model of the printed pattern next to each edge point (markers with small modules). The
// image is the printed pattern blurred by a Gaussian of width sigma (per marker, measured): the
// white margin (s > 0 along the outward normal) and the white bit modules within the blur reach
// inside the border. A white module lifts the border's profile near the edge and moves the
// crossing of a threshold inwards, by up to 0.1-0.4 px where perspective narrows the modules
// across a side (1.2-1.8 px, 50-65 deg views), so the offset is predicted per edge point from its
// own module geometry (homography of the current quad) and subtracted. One common offset per
// marker (the former correction) left -0.07 px on foreshortened sides: 1.4 mm camera error at 1.3
// m.
using Cell = EdgeModelCell;

double Phi(double x) { return 0.5 * std::erfc(-x * M_SQRT1_2); }

// Normalised model profile (0 = border, 1 = white) and its derivative at s. adj (optional):
// the quiet zones beyond the two adjacent sides, {d0, k} each with the signed distance d0 + k s
// (px, > 0 outside) of the profile point from that side's line. The white outside a corner is the
// union of the half-planes: 1 - prod (1 - Phi(d_i / sigma)) (exact for a right-angled corner).
double ModelProfile(const Cell* cells, int n, double sigma, double s, double* slope,
                    const double* adj) {
  const double k = 1.0 / (sigma * std::sqrt(2.0 * M_PI));
  auto pdf = [&](double x) { return k * std::exp(-0.5 * x * x / (sigma * sigma)); };
  double f = Phi(s / sigma);
  *slope = pdf(s);
  if (adj && (adj[0] > kNoAdjacent || adj[2] > kNoAdjacent)) {
    const double g0 = 1.0 - f, dg0 = -*slope;
    const double d1 = adj[0] + adj[1] * s, d2 = adj[2] + adj[3] * s;
    const double g1 = 1.0 - Phi(d1 / sigma), dg1 = -pdf(d1) * adj[1];
    const double g2 = 1.0 - Phi(d2 / sigma), dg2 = -pdf(d2) * adj[3];
    f = 1.0 - g0 * g1 * g2;
    *slope = -(dg0 * g1 * g2 + g0 * dg1 * g2 + g0 * g1 * dg2);
  }
  for (int i = 0; i < n; ++i) {
    f += cells[i].along * (Phi((s - cells[i].a) / sigma) - Phi((s - cells[i].b) / sigma));
    *slope += cells[i].along * (pdf(s - cells[i].a) - pdf(s - cells[i].b));
  }
  return f;
}

// The model profile as the estimator samples it (sampled): bilinear between the four pixel
// centres around the profile point, each at its own depth along e's normal (the along-side
// variation of the model is ignored). A thin border's valley is lifted by the interpolation
// (f'' / 8 at most: ~10 grey at 3 px modules under 0.85 px blur), a plain step's +-W are not.
double SampledModel(const EdgeSample& e, const Cell* cells, int n, double sigma, double s,
                    const double* adj, bool sampled) {
  double d;
  if (!sampled) return ModelProfile(cells, n, sigma, s, &d, adj);
  const Eigen::Vector2d q = e.base + s * e.normal;
  const double x0 = std::floor(q.x()), y0 = std::floor(q.y());
  const double fx = q.x() - x0, fy = q.y() - y0;
  double v = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double dx = (i & 1) - fx, dy = (i >> 1) - fy;
    const double w = ((i & 1) ? fx : 1.0 - fx) * ((i >> 1) ? fy : 1.0 - fy);
    v += w * ModelProfile(cells, n, sigma, s + dx * e.normal.x() + dy * e.normal.y(), &d, adj);
  }
  return v;
}

// The adjacent sides' terms of ModelProfile for sample e of the quad (zero slopes: none).
void AdjacentMargins(const std::array<Eigen::Vector2d, 4>& quad, const EdgeSample& e, double* adj) {
  const Eigen::Vector2d centre = 0.25 * (quad[0] + quad[1] + quad[2] + quad[3]);
  int slot = 0;
  for (int a : {(e.side + 3) % 4, (e.side + 1) % 4}) {
    const Eigen::Vector2d q0 = quad[a], d = (quad[(a + 1) % 4] - q0).normalized();
    Eigen::Vector2d na(d.y(), -d.x());
    if (na.dot(centre - q0) > 0.0) na = -na;  // outward
    adj[2 * slot] = na.dot(e.base - q0);
    adj[2 * slot + 1] = na.dot(e.normal);
    ++slot;
  }
}

// Homography of the unit square (x right, y down; (0,0) = corner 0) onto the quad, pixels.
Eigen::Matrix3d SquareToQuad(const std::array<Eigen::Vector2d, 4>& c) {
  const double u[4] = {0, 1, 1, 0}, v[4] = {0, 0, 1, 1};
  Eigen::Matrix<double, 8, 8> A;
  Eigen::Matrix<double, 8, 1> b;
  for (int i = 0; i < 4; ++i) {
    const double x = c[i].x(), y = c[i].y();
    A.row(2 * i) << u[i], v[i], 1, 0, 0, 0, -u[i] * x, -v[i] * x;
    A.row(2 * i + 1) << 0, 0, 0, u[i], v[i], 1, -u[i] * y, -v[i] * y;
    b(2 * i) = x;
    b(2 * i + 1) = y;
  }
  const Eigen::Matrix<double, 8, 1> h = A.partialPivLu().solve(b);
  Eigen::Matrix3d H;
  H << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), 1.0;
  return H;
}

// Point of side `side` at fraction u along it and depth d (fraction of the marker) inwards.
Eigen::Vector2d SidePoint(const Eigen::Matrix3d& H, int side, double u, double d) {
  Eigen::Vector3d q;
  switch (side) {
    case 0:
      q = {u, d, 1.0};
      break;
    case 1:
      q = {1.0 - d, u, 1.0};
      break;
    case 2:
      q = {1.0 - u, 1.0 - d, 1.0};
      break;
    default:
      q = {d, 1.0 - u, 1.0};
      break;
  }
  const Eigen::Vector3d p = H * q;
  return p.head<2>() / p.z();
}

// Whether module (depth r, column j) counted from side `side` (r, j in 1..n) is white.
bool WhiteModule(const MarkerBits& bits, int side, int r, int j) {
  const int n = bits.n;
  switch (side) {
    case 0:
      return !bits.BorderColoured(r - 1, j - 1);
    case 1:
      return !bits.BorderColoured(j - 1, n - r);
    case 2:
      return !bits.BorderColoured(n - r, n - j);
    default:
      return !bits.BorderColoured(n - j, r - 1);
  }
}

// White modules within the blur reach of sample e at fraction u of its side (depth rows 1-rows,
// the sample's column +-columns), with depth intervals along e's normal; at most max_cells.
int NearbyWhiteCells(const MarkerBits& bits, const Eigen::Matrix3d& H, const EdgeSample& e,
                     double u, double sigma, Cell* cells, int rows, int columns, int max_cells) {
  const int total = bits.n + 2;
  const Eigen::Vector2d dir(-e.normal.y(), e.normal.x());
  const int col = std::clamp(static_cast<int>(u * total), 0, total - 1);
  int n = 0;
  for (int r = 1; r <= std::min(rows, bits.n); ++r) {
    const double a = (SidePoint(H, e.side, u, (r + 1.0) / total) - e.base).dot(e.normal);
    const double b =
        (SidePoint(H, e.side, u, static_cast<double>(r) / total) - e.base).dot(e.normal);
    if (b < -4.0 * sigma - 2.5) break;
    for (int j = std::max(1, col - columns); j <= std::min(bits.n, col + columns); ++j) {
      if (!WhiteModule(bits, e.side, r, j)) continue;
      const double dm = (r + 0.5) / total;
      const double t1 =
          (SidePoint(H, e.side, static_cast<double>(j) / total, dm) - e.base).dot(dir);
      const double t2 = (SidePoint(H, e.side, (j + 1.0) / total, dm) - e.base).dot(dir);
      const double along = std::abs(Phi(t2 / sigma) - Phi(t1 / sigma));
      if (along > 1e-4 && n < max_cells) cells[n++] = {a, b, along};
    }
  }
  return n;
}

// Blur width of the marker from its clean profiles: 25 %-75 % rise = 1.349 sigma for a Gaussian.
double EstimateSigma(EdgeLineScratch& sc, unsigned side_mask, int m, double step,
                     size_t min_samples) {
  sc.levels.clear();
  for (size_t k = 0; k < sc.samples.size(); ++k) {
    const EdgeSample& e = sc.samples[k];
    if (!(side_mask >> e.side & 1u) || !e.clean || e.bright - e.dark < 1.0f) continue;
    const float* v = sc.profiles.data() + k * m;
    double p25 = 0.0, p75 = 0.0;
    const float c = e.bright - e.dark;
    if (!LocateHalfLevel(v, 0, m - 1, e.dark + 0.25f * c, &p25) ||
        !LocateHalfLevel(v, 0, m - 1, e.dark + 0.75f * c, &p75) || p75 <= p25)
      continue;
    sc.levels.push_back(static_cast<float>((p75 - p25) * step / 1.349));
  }
  if (sc.levels.size() < min_samples) return 0.0;
  return Median(sc.levels);
}

// Predicted crossing (along the normal, px) of level tau for a sample with these white cells.
double ModelCrossing(const Cell* cells, int n, double sigma, double tau, const double* adj) {
  double s = 0.0, slope = 0.0;
  for (int it = 0; it < 3; ++it) {
    const double f = ModelProfile(cells, n, sigma, s, &slope, adj);
    if (!(slope > 1e-6)) break;
    const double next = std::clamp(s - (f - tau) / slope, -2.0 * sigma, 2.0 * sigma);
    const bool converged = std::abs(next - s) < 1e-4;  // px; Newton: the next step is ~1e-8
    s = next;
    if (converged) break;
  }
  return s;
}

// Per-sample model offsets (scratch.offsets[k] for sample k, px along the normal) for the
// marker's threshold (one median over the sides in side_mask): the symmetric threshold measures 0.5
// * (f(-W) + f(W)) on clean samples.
bool ModelOffsets(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad,
                  unsigned side_mask, const EdgeLineOptions& o, double sigma, EdgeLineScratch* sc) {
  if (!(sigma > 0.2 && sigma < 3.0)) return false;
  const Eigen::Matrix3d H = SquareToQuad(quad);
  std::array<double, 4> len;
  for (int i = 0; i < 4; ++i) len[i] = (quad[(i + 1) % 4] - quad[i]).norm();
  const double W = o.symmetric_level_px;
  // The white cells of every sample, once (they are needed twice below).
  const size_t ns = sc->samples.size();
  sc->model_cells.resize(ns * kMaxEdgeModelCells);
  sc->model_cell_counts.resize(ns);
  sc->model_adjacent.resize(4 * ns);
  for (size_t k = 0; k < ns; ++k) {
    const EdgeSample& e = sc->samples[k];
    const Eigen::Vector2d& a = quad[e.side];
    const double u = (e.base - a).dot(quad[(e.side + 1) % 4] - a) / (len[e.side] * len[e.side]);
    sc->model_cell_counts[k] =
        NearbyWhiteCells(bits, H, e, u, sigma, &sc->model_cells[k * kMaxEdgeModelCells]);
    double* adj = &sc->model_adjacent[4 * k];
    AdjacentMargins(quad, e, adj);
    for (int i = 0; i < 2; ++i)  // beyond 5 sigma: no term (and the plain crossing below)
      if (!o.model_adjacent_margins || adj[2 * i] + 2.5 * std::abs(adj[2 * i + 1]) < -5.0 * sigma)
        adj[2 * i] = 2.0 * kNoAdjacent, adj[2 * i + 1] = 0.0;
  }
  const auto cells = [&](size_t k) { return &sc->model_cells[k * kMaxEdgeModelCells]; };
  // Model value of the symmetric threshold per clean sample of side_mask, then their median.
  // Over every clean sample, not only those MarkClearSamples keeps for the measured threshold:
  // restricting it to those was tried and measured worse (bench_accuracy: camera 0.466 -> 0.484
  // mm at 1.3 m, 0.693 -> 0.735 mm at 1.1 m).
  sc->levels.clear();
  for (size_t k = 0; k < ns && W > 0.0; ++k) {
    const EdgeSample& e = sc->samples[k];
    if (!e.clean || !(side_mask >> e.side & 1u)) continue;
    const int n = sc->model_cell_counts[k];
    const double* adj = &sc->model_adjacent[4 * k];
    const bool smp = o.model_sampling;
    sc->levels.push_back(
        static_cast<float>(0.5 * (SampledModel(e, cells(k), n, sigma, -W, adj, smp) +
                                  SampledModel(e, cells(k), n, sigma, W, adj, smp))));
  }
  ModelOffsetsAt(sc->levels.size() >= 3 ? Median(sc->levels) : 0.5, o, sigma, sc);
  return true;
}

double ModelSymmetricLevel(unsigned side_mask, const std::vector<double>* use, double W,
                           double sigma, bool sampled, EdgeLineScratch* sc) {
  sc->levels.clear();
  for (size_t k = 0; k < sc->samples.size(); ++k) {
    const EdgeSample& e = sc->samples[k];
    if (!e.clean || !(side_mask >> e.side & 1u) || (use && !((*use)[k] > 0.0))) continue;
    const Cell* cells = &sc->model_cells[k * kMaxEdgeModelCells];
    const int n = sc->model_cell_counts[k];
    const double* adj = &sc->model_adjacent[4 * k];
    sc->levels.push_back(
        static_cast<float>(0.5 * (SampledModel(e, cells, n, sigma, -W, adj, sampled) +
                                  SampledModel(e, cells, n, sigma, W, adj, sampled))));
  }
  return sc->levels.size() >= 3 ? Median(sc->levels) : 0.5;
}

void ModelOffsetsAt(double tau, const EdgeLineOptions& o, double sigma, EdgeLineScratch* sc) {
  const size_t ns = sc->samples.size();
  sc->offsets.resize(ns);
  sc->model_tau = tau;
  // Samples next to no white module all have the plain blurred step's crossing: solved once.
  const double plain = ModelCrossing(nullptr, 0, sigma, tau);
  for (size_t k = 0; k < ns; ++k) {
    const int n = sc->model_cell_counts[k];
    const double* adj = &sc->model_adjacent[4 * k];
    const bool bare = n == 0 && adj[0] <= kNoAdjacent && adj[2] <= kNoAdjacent;
    const double off =
        bare ? plain : ModelCrossing(&sc->model_cells[k * kMaxEdgeModelCells], n, sigma, tau, adj);
    sc->offsets[k] = std::clamp(off, -o.max_bit_lift_px, o.max_bit_lift_px);
  }
}

// What ProfileLevels reads from each sample's model profile (normalised: 0 = the printed border,
// 1 = the printed white): the minimum over the inner half [s0, 0] and the maximum over the outer
// half. On 2.5-3.5 px modules under 0.8 px blur a border between the white margin and white bits
// never reaches the print's black (measured minima 45-56 grey where the black is 25), so the
// measured minimum is not the dark level; the model says how far above it that minimum sits.
void ModelProfileLevels(double sigma, int m, double s0, double step, EdgeLineScratch* sc) {
  const size_t ns = sc->samples.size();
  sc->model_dark.resize(ns);
  sc->model_bright.resize(ns);
  const int mid = m / 2;
  for (size_t k = 0; k < ns; ++k) {
    const int n = sc->model_cell_counts[k];
    const Cell* cells = &sc->model_cells[k * kMaxEdgeModelCells];
    double lo = 1.0, hi = 0.0, d;
    for (int j = 0; j < m; ++j) {
      const double f = ModelProfile(cells, n, sigma, s0 + j * step, &d, &sc->model_adjacent[4 * k]);
      if (j <= mid) lo = std::min(lo, f);
      if (j >= mid) hi = std::max(hi, f);
    }
    sc->model_dark[k] = static_cast<float>(lo);
    sc->model_bright[k] = static_cast<float>(hi);
  }
}

// Clean samples whose dark reference point (W inside the edge) is at least kClearSigmas blur
// widths from every white region: the white modules of the first two bit rows (the sample's
// column and its neighbours) and the quiet zones beyond the two adjacent sides. On sides that
// are short in the image (modules narrow along the side), the 0.35-module guard of CleanSample
// is a fraction of a pixel: diagonal white modules lift v(-W) and the threshold (measured: those
// sides +0.01 to +0.05 px outwards, markers ~0.1 % large at 1.1 m). Marks threshold_use[k] = 1.
constexpr double kClearSigmas = 2.5;
int MarkClearSamples(const MarkerBits& bits, const std::array<Eigen::Vector2d, 4>& quad,
                     unsigned side_mask, double sigma, double W, EdgeLineScratch* sc) {
  const Eigen::Matrix3d H = SquareToQuad(quad);
  const int total = bits.n + 2;
  sc->threshold_use.assign(sc->samples.size(), 0.0);
  int count = 0;
  for (size_t k = 0; k < sc->samples.size(); ++k) {
    const EdgeSample& e = sc->samples[k];
    if (!e.clean || !(side_mask >> e.side & 1u)) continue;
    const Eigen::Vector2d& c0 = quad[e.side];
    const Eigen::Vector2d& c1 = quad[(e.side + 1) % 4];
    const double u = (e.base - c0).dot(c1 - c0) / (c1 - c0).squaredNorm();
    const Eigen::Vector2d p = e.base - W * e.normal;
    const Eigen::Vector2d dir(-e.normal.y(), e.normal.x());
    double clear = std::numeric_limits<double>::infinity();
    for (int a : {(e.side + 3) % 4, (e.side + 1) % 4}) {  // adjacent sides' lines
      const Eigen::Vector2d q0 = quad[a], d = (quad[(a + 1) % 4] - q0).normalized();
      clear = std::min(clear, std::abs(d.x() * (p - q0).y() - d.y() * (p - q0).x()));
    }
    const int col = std::clamp(static_cast<int>(u * total), 0, total - 1);
    for (int r = 1; r <= std::min(2, bits.n); ++r)
      for (int j = std::max(1, col - 1); j <= std::min(bits.n, col + 1); ++j) {
        if (!WhiteModule(bits, e.side, r, j)) continue;
        const double dm = (r + 0.5) / total;
        const double s_far = (SidePoint(H, e.side, u, (r + 1.0) / total) - p).dot(e.normal);
        const double s_near =
            (SidePoint(H, e.side, u, static_cast<double>(r) / total) - p).dot(e.normal);
        double t1 = (SidePoint(H, e.side, static_cast<double>(j) / total, dm) - p).dot(dir);
        double t2 = (SidePoint(H, e.side, (j + 1.0) / total, dm) - p).dot(dir);
        if (t1 > t2) std::swap(t1, t2);
        const double ds = s_near < 0.0 ? -s_near : (s_far > 0.0 ? s_far : 0.0);
        const double dt = t1 > 0.0 ? t1 : (t2 < 0.0 ? -t2 : 0.0);
        clear = std::min(clear, std::hypot(ds, dt));
      }
    if (clear >= kClearSigmas * sigma) {
      sc->threshold_use[k] = 1.0;
      ++count;
    }
  }
  return count;
}

// Width of the marker across each side (distance of the opposite side's midpoint to the side's
// line, px): perspective narrows the modules, the border and the quiet zone across the sides
// facing the tilt. There the symmetric threshold's samples at +-W reach the background beyond
// the quiet zone and the white modules behind the border (measured: 1.5 px modules, sides
// -0.07 to -0.15 px inwards). The printed levels are the same on all four sides of a marker.
std::array<double, 4> AcrossWidths(const std::array<Eigen::Vector2d, 4>& c) {
  std::array<double, 4> w;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d d = (c[(i + 1) % 4] - c[i]).normalized();
    const Eigen::Vector2d mid = 0.5 * (c[(i + 2) % 4] + c[(i + 3) % 4]);
    w[i] = std::abs(d.x() * (mid - c[i]).y() - d.y() * (mid - c[i]).x());
  }
  return w;
}

int WidestSide(const std::array<Eigen::Vector2d, 4>& c) {
  const auto w = AcrossWidths(c);
  return static_cast<int>(std::max_element(w.begin(), w.end()) - w.begin());
}

// Bit mask of the sides at least kWideFraction as wide across as the widest one.
constexpr double kWideFraction = 0.85;
unsigned WideSides(const std::array<Eigen::Vector2d, 4>& c) {
  const auto w = AcrossWidths(c);
  const double widest = *std::max_element(w.begin(), w.end());
  unsigned mask = 0;
  for (int i = 0; i < 4; ++i)
    if (w[i] >= kWideFraction * widest) mask |= 1u << i;
  return mask;
}

// The print's black from the marker's own pixels: the median value at the centres of the bit
// modules whose four edge neighbours are border-coloured too (a white bit is then at least a
// module away across every edge of it); false if the marker has none. On 12-13 px steep views
// every border profile's minimum stays 15-50 grey above the print's black (white bits in the
// neighbouring columns and the second row within the blur), and so does v(-W) of the symmetric
// threshold's samples when none is clear of them (docs/benchmarks.md, "The rescued markers'
// bias").
bool InteriorDark(const cv::Mat& gray, const MarkerBits& bits,
                  const std::array<Eigen::Vector2d, 4>& quad, int polarity, std::vector<float>* tmp,
                  float* dark) {
  const int n = bits.n, total = n + 2;
  const auto black = [&](int r, int j) {
    return r == 0 || j == 0 || r == total - 1 || j == total - 1 ||
           bits.BorderColoured(r - 1, j - 1);
  };
  const Eigen::Matrix3d H = SquareToQuad(quad);
  tmp->clear();
  for (int r = 1; r <= n; ++r)
    for (int j = 1; j <= n; ++j) {
      if (!black(r, j) || !black(r - 1, j) || !black(r + 1, j) || !black(r, j - 1) ||
          !black(r, j + 1))
        continue;
      const Eigen::Vector3d q = H * Eigen::Vector3d((j + 0.5) / total, (r + 0.5) / total, 1.0);
      float v = 0.0f;
      if (!Bilinear(gray, q.x() / q.z(), q.y() / q.z(), &v)) continue;
      tmp->push_back(polarity < 0 ? 255.0f - v : v);
    }
  if (tmp->empty()) return false;
  *dark = Median(*tmp);
  return true;
}

}  // namespace mct::edge_internal

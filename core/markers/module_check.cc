// CheckModules: H maps the unit square (u along c0->c1, v along c0->c3) onto the quad; module
// (row, col) of N = n + 2 covers [col, col + 1] / N x [row, row + 1] / N.
#include "core/markers/module_check.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numeric>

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

// CheckModules on sampled means, for the bits read in `rotation`.
ModuleCheckSummary Compare(const double* means, const MarkerBits& bits, int rotation) {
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
  s.border_modules = total * total - bits.n * bits.n;
  for (int r = 0; r < total; ++r)
    for (int c = 0; c < total; ++c)
      if ((means[r * total + c] > thr) != Bright(bits, rotation, r, c)) {
        ++s.errors;
        if (r == 0 || c == 0 || r == total - 1 || c == total - 1) ++s.border_errors;
      }
  return s;
}

// The means stay on the stack.
constexpr int kMaxTotal = DictionaryModules::kMaxTotal;
using Mask = DictionaryModules::Mask;

void SetBit(Mask* m, int i) { (*m)[i / 64] |= std::uint64_t{1} << (i % 64); }

// The quad's sampled modules, prepared for comparing with thousands of masks:
// - ranked: above[k] = the k brightest, so the modules brighter than a threshold t are
//   above[number of means > t] whatever the candidate that chose t;
// - summed by byte: partial[g][b] = the sum of the means of the modules of byte g of a mask
//   whose bits are b, so a mask's class sums are one lookup per byte (11 for 9 x 9 modules).
struct PreparedModules {
  static constexpr int kBytes = (kMaxTotal * kMaxTotal + 7) / 8;
  int modules = 0;
  double all = 0.0;  // sum of every mean
  double descending[kMaxTotal * kMaxTotal];
  Mask above[kMaxTotal * kMaxTotal + 1];
  double partial[kBytes][256];

  PreparedModules(const double* means, int n) : modules(n) {
    int order[kMaxTotal * kMaxTotal];
    std::iota(order, order + n, 0);
    std::sort(order, order + n, [means](int a, int b) { return means[a] > means[b]; });
    above[0] = Mask{};
    for (int k = 0; k < n; ++k) {
      descending[k] = means[order[k]];
      above[k + 1] = above[k];
      SetBit(&above[k + 1], order[k]);
    }
    for (int g = 0; g * 8 < n; ++g) {
      partial[g][0] = 0.0;
      for (int b = 1; b < 256; ++b) {  // b's lowest bit added to b without it
        const int bit = std::countr_zero(static_cast<unsigned>(b)), i = 8 * g + bit;
        partial[g][b] = partial[g][b & (b - 1)] + (i < n ? means[i] : 0.0);
      }
      all += partial[g][255];
    }
  }
  // Modules disagreeing with `bright` (n_bright bits set) under the midpoint of its two classes'
  // means (as CheckModules classifies); -1 when one class is empty.
  int Errors(const Mask& bright, int n_bright) const {
    double sum_bright = 0.0;
    for (int g = 0; g * 8 < modules; ++g)
      sum_bright += partial[g][(bright[g / 8] >> (8 * (g % 8))) & 0xFFu];
    const int n_dark = modules - n_bright;
    if (n_bright == 0 || n_dark == 0) return -1;
    const double thr = 0.5 * ((all - sum_bright) / n_dark + sum_bright / n_bright);
    const int k = static_cast<int>(std::partition_point(descending, descending + modules,
                                                        [thr](double v) { return v > thr; }) -
                                   descending);
    int errors = 0;
    for (std::size_t w = 0; w < bright.size(); ++w)
      errors += std::popcount(above[k][w] ^ bright[w]);
    return errors;
  }
};
}  // namespace

ModuleCheckSummary CheckModules(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                                const MarkerBits& bits) {
  CV_Assert(gray.type() == CV_8UC1);
  const int total = bits.n + 2;
  if (bits.n <= 0 || total > kMaxTotal) return {};
  double means[kMaxTotal * kMaxTotal];
  if (!SampleModules(gray, corners, total, means)) return {};
  return Compare(means, bits, 0);
}

DictionaryModules DictionaryModules::FromBits(const std::vector<MarkerBits>& dictionary) {
  DictionaryModules d;
  if (dictionary.empty()) return d;
  const int total = dictionary.front().n + 2;
  if (dictionary.front().n <= 0 || total > kMaxTotal) return d;
  d.total = total;
  d.bits = dictionary;
  d.bright.assign(dictionary.size() * 4, Mask{});
  d.bright_count.assign(dictionary.size() * 4, 0);
  for (std::size_t id = 0; id < dictionary.size(); ++id) {
    CV_Assert(dictionary[id].n + 2 == total);
    for (int rot = 0; rot < 4; ++rot)
      for (int r = 0; r < total; ++r)
        for (int c = 0; c < total; ++c)
          if (Bright(dictionary[id], rot, r, c)) {
            SetBit(&d.bright[id * 4 + rot], r * total + c);
            ++d.bright_count[id * 4 + rot];
          }
  }
  return d;
}

bool IdentityHolds(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                   const DictionaryModules& dictionary, int id, bool inverted) {
  CV_Assert(gray.type() == CV_8UC1);
  if (id < 0 || id >= dictionary.size() || dictionary.total == 0) return false;
  const MarkerBits& own = dictionary.bits[id];
  const int total = dictionary.total, modules = total * total;
  double means[kMaxTotal * kMaxTotal];
  if (!SampleModules(gray, corners, total, means)) return false;
  // Polarity flipped, a count of e becomes modules - e.
  const auto fit = [&](int e) { return inverted ? std::min(e, modules - e) : e; };
  const ModuleCheckSummary m = Compare(means, own, 0);
  if (!m.valid) return false;
  const int errors = fit(m.errors);
  if (errors == 0) return true;  // nothing fits better
  // ~25 kB on the stack, built once: each candidate then costs a few lookups.
  const PreparedModules prepared(means, modules);
  for (int other = 0; other < dictionary.size(); ++other)
    for (int rot = 0; rot < 4; ++rot) {
      if (other == id && rot == 0) continue;
      const int e = prepared.Errors(dictionary.bright[other * 4 + rot],
                                    dictionary.bright_count[other * 4 + rot]);
      if (e >= 0 && fit(e) < errors) return false;
    }
  return true;
}

ModuleDecode DecodeModules(const cv::Mat& gray, const std::array<Eigen::Vector2d, 4>& corners,
                           const DictionaryModules& dictionary, bool inverted) {
  CV_Assert(gray.type() == CV_8UC1);
  ModuleDecode out;
  if (dictionary.total == 0) return out;
  const int total = dictionary.total, modules = total * total;
  double means[kMaxTotal * kMaxTotal];
  if (!SampleModules(gray, corners, total, means)) return out;
  const auto fit = [&](int e) { return inverted ? std::min(e, modules - e) : e; };
  const PreparedModules prepared(means, modules);
  int best = modules + 1, second = modules + 1, best_mask = -1;
  for (int m = 0; m < dictionary.size() * 4; ++m) {
    const int raw = prepared.Errors(dictionary.bright[m], dictionary.bright_count[m]);
    if (raw < 0) continue;
    const int e = fit(raw);
    if (e < best) {
      second = best;
      best = e;
      best_mask = m;
    } else if (e < second) {
      second = e;
    }
  }
  if (best_mask < 0 || second <= best) return out;  // none, or a tie: no identity
  // Reading `r` of the mask grid is the quad's corners turned by one of 4 steps; the samples are
  // symmetric about each module's centre, so the turned quad's reading 0 has the same errors.
  const int id = best_mask / 4;
  for (int k = 0; k < 4; ++k) {
    std::array<Eigen::Vector2d, 4> turned;
    for (int i = 0; i < 4; ++i) turned[i] = corners[(i + k) % 4];
    const ModuleCheckSummary s = CheckModules(gray, turned, dictionary.bits[id]);
    if (s.valid && fit(s.errors) == best) {
      out.valid = true;
      out.id = id;
      out.rotation = k;
      out.errors = best;
      return out;
    }
  }
  return out;
}

}  // namespace mct

// Supersampled marker renderer. For a marker with camera_from_marker = [R | t], the plane point
// (a, b) maps to the normalised image ray (x, y, 1) ~ H (a, b, 1), H = [r1 r2 t]; so each
// sub-sample ray gives q = H^-1 (x, y, 1), (a, b) = q.xy / q.z and depth z = 1 / q.z, exactly.
// Rays come from mct::Unproject at pixel corners; q is linear in the ray, so bilinear
// interpolation of corner q's equals applying H^-1 to the bilinearly interpolated ray.
#include "capture/sim/renderer.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <random>

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/sim/imaging.h"
#include "capture/sim/render_geometry.h"
#include "core/markers/dictionary.h"

namespace mct::sim {
namespace {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b) {
  return SplitMix64(SplitMix64(SplitMix64(seed) ^ a) ^ (b * 0x632BE59BD9B4E019ULL));
}

// Smooth seeded texture: two octaves of bicubically upsampled uniform noise, grey 70..180.
cv::Mat MakeBackground(const Camera& cam, const RenderOptions& opt, uint64_t seed) {
  cv::Mat out(cam.height, cam.width, CV_32F, cv::Scalar(0.5 * (opt.black + opt.white)));
  if (opt.background_texture == 0) return out;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  out.setTo(0.0);
  for (auto [cell, weight] : {std::pair{48, 0.7f}, std::pair{12, 0.3f}}) {
    cv::Mat grid(cam.height / cell + 2, cam.width / cell + 2, CV_32F);
    for (int r = 0; r < grid.rows; ++r)
      for (int c = 0; c < grid.cols; ++c) grid.at<float>(r, c) = u(rng);
    cv::Mat up;
    cv::resize(grid, up, cv::Size(grid.cols * cell, grid.rows * cell), 0, 0, cv::INTER_CUBIC);
    out += weight * up(cv::Rect(0, 0, cam.width, cam.height));
  }
  out = 70.0 + 110.0 * out;
  return out;
}

// round(sigma * Phi^-1((i + 0.5) / 4096)): indexing with uniform 12-bit numbers draws Gaussian
// noise already rounded to grey levels (the image is integer, so round(p + n) = p + round(n)),
// exact in distribution up to the 1/4096 quantile grid (tails cut at 3.5 sigma); the table
// stays in L1, which makes this several times faster than cv::RNG's NORMAL fill.
constexpr int kNoiseBits = 12;
std::vector<int16_t> RoundedNormalTable(double sigma) {
  std::vector<int16_t> t(1 << kNoiseBits);
  for (size_t i = 0; i < t.size(); ++i) {
    const double p = (i + 0.5) / static_cast<double>(t.size());
    double x = 0.0;
    for (int it = 0; it < 60; ++it) {  // Newton on Phi(x) = p; Phi is monotone and smooth
      const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
      const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI);
      const double step = std::clamp((cdf - p) / pdf, -1.0, 1.0);
      x -= step;
      if (std::abs(step) < 1e-12) break;
    }
    t[i] = static_cast<int16_t>(std::clamp(std::lround(sigma * x), -255L, 255L));
  }
  return t;
}

// img (CV_8UC1) += noise with saturation; five 12-bit draws per splitmix64 output.
void AddNoise(cv::Mat* img, const std::vector<int16_t>& table, uint64_t seed) {
  uint64_t state = seed;
  constexpr uint64_t kMask = (1u << kNoiseBits) - 1;
  for (int r = 0; r < img->rows; ++r) {
    uint8_t* row = img->ptr<uint8_t>(r);
    for (int c = 0; c < img->cols; c += 5) {
      uint64_t bits = SplitMix64(state++);
      for (int k = 0; k < 5 && c + k < img->cols; ++k, bits >>= kNoiseBits)
        row[c + k] = static_cast<uint8_t>(std::clamp(row[c + k] + table[bits & kMask], 0, 255));
    }
  }
}

}  // namespace

struct Renderer::Impl {
  Scene scene;
  std::vector<RayGrid> rays;                    // per camera
  std::vector<cv::Mat> background;              // per camera, CV_32F
  std::vector<std::vector<MarkerBitmap>> bits;  // per object, per marker (scene order)
  std::vector<int16_t> noise;                   // rounded Gaussian quantiles
};

Renderer::Renderer(const Scene& scene) : impl_(std::make_unique<Impl>()) {
  impl_->scene = scene;
  if (scene.render.noise_sigma > 0.0) impl_->noise = RoundedNormalTable(scene.render.noise_sigma);
  for (size_t c = 0; c < scene.cameras.size(); ++c) {
    impl_->rays.push_back(MakeRayGrid(scene.cameras[c].camera));
    impl_->background.push_back(
        MakeBackground(scene.cameras[c].camera, scene.render, MixSeed(scene.seed, c, 0xBA5E)));
  }
  const auto dict_id = DictionaryIdFromName(scene.dictionary);
  assert(dict_id.has_value());
  const auto dict = GetDictionary(*dict_id);
  for (const auto& obj : scene.objects) {
    auto& per_object = impl_->bits.emplace_back();
    for (const auto& m : obj.object.markers) {
      assert(m.id >= 0 && m.id < dict->bytesList.rows);
      MarkerBitmap bm;
      bm.cells = dict->markerSize + 2;  // one black border bit on each side
      cv::Mat img;
      cv::aruco::drawMarker(dict, m.id, bm.cells, img, 1);
      for (int r = 0; r < bm.cells; ++r)
        for (int c = 0; c < bm.cells; ++c) bm.white.push_back(img.at<uint8_t>(r, c) > 127);
      per_object.push_back(std::move(bm));
    }
  }
}

Renderer::~Renderer() = default;

std::vector<MarkerObservation> Renderer::VisibleCorners(int camera_index, int frame,
                                                        std::vector<double>* view_angle_deg,
                                                        int64_t time_offset_ns) const {
  assert(camera_index >= 0 && camera_index < static_cast<int>(impl_->scene.cameras.size()));
  const auto cands = ViewCandidates(impl_->scene, camera_index, frame, time_offset_ns);
  return SelectVisible(impl_->scene.cameras[camera_index].camera, cands, view_angle_deg);
}

RenderedView Renderer::Render(int camera_index, int frame, int64_t time_offset_ns) const {
  assert(camera_index >= 0 && camera_index < static_cast<int>(impl_->scene.cameras.size()));
  const Scene& scene = impl_->scene;
  const Camera& cam = scene.cameras[camera_index].camera;
  const RenderOptions& opt = scene.render;
  const auto cands = ViewCandidates(scene, camera_index, frame, time_offset_ns);

  RenderedView view;
  view.visible = SelectVisible(cam, cands, &view.view_angle_deg);
  cv::Mat img = impl_->background[camera_index].clone();
  DrawMarkers(impl_->rays[camera_index], cands, impl_->bits, opt, &img);

  const uint64_t noise_seed = MixSeed(scene.seed, static_cast<uint64_t>(frame), camera_index);
  if (!DefaultImagingChain(opt)) {  // other PSFs, tone curves, CFA, JPEG: the float chain
    view.image = ApplyImagingChain(img, opt, noise_seed);
    return view;
  }
  // Blur and noise in 8 bits: the extra rounding (< 0.5 grey) is far below the sensor noise,
  // and 8-bit blur is several times faster than float.
  img.convertTo(view.image, CV_8U);  // rounds and saturates
  if (opt.blur_sigma_px > 0.0)
    cv::GaussianBlur(view.image, view.image, cv::Size(0, 0), opt.blur_sigma_px, opt.blur_sigma_px,
                     cv::BORDER_REFLECT);
  if (opt.noise_sigma > 0.0) AddNoise(&view.image, impl_->noise, noise_seed);
  return view;
}

}  // namespace mct::sim

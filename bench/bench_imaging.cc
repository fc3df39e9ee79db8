// Imaging-chain sweep (issue 9 item 2): the same paper-replica scene rendered through different
// optics / sensor / ISP chains (capture/sim/imaging.h), detected with the default detector, then
// recalibrated. Per variant: corner inward bias (docs/corner-accuracy.md) overall and by marker
// size, RMS, the scale error it implies (2 b / side), and the recalibration's scale and rigid
// camera errors against the truth. Usage:
//   bench_imaging [preset=paper-r1.3] [frames=120] [seed=1] [sweep=chains|tone|markers|synth]
//                 [tone-fix=0|1|oracle|oracle-image|estimate|estimate-sampler] [sigma] [margin]
//                 [background]
// tone-fix 1: EdgeLineOptions::correct_tone_bias (the border-width correction, off by default);
// "oracle": the render's true tone curve inverted into EdgeLineOptions::response_lut, applied
// by the edge-line sampler (a perfect per-camera linearisation of the corners); "oracle-image":
// that curve applied to every image (8 bit) before detection, so that OpenCV's candidate search
// sees linear light too; "estimate": per camera, the response gamma estimated from a first
// detection pass of all its frames (ResponseEstimator, core/markers/response.h; printed on
// stderr), then every image linearised by it (ResponseLut8) and detected again, as `mctrack
// detect --response-gamma auto` does; "estimate-sampler": that gamma applied by the edge-line
// sampler only (EdgeLineOptions::response_gamma). MCT_RESPONSE_MAX_EXCESS: the estimator's
// max_model_excess_px. MCT_RESCUE_REJECTED=1: MarkerDetectorOptions::rescue_rejected on in
// every detection pass (`mctrack detect --rescue-rejected`); with "estimate", the first pass too.
// "markers": per-marker, per-side CSV of one chain (sigma, margin, background texture 0/1);
// "synth": single synthetic markers by tilt and size (see there). "tone": every blur width 0.5-2 px
// under every tone curve (gamma 1.0 / 1.8 / 2.2 / 2.6, the inverse 0.45, gamma 2.2 with a
// shoulder), and gamma 2.2 at two view-angle limits.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "bench/edge_split.h"
#include "capture/sim/imaging.h"
#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "core/evaluation/evaluation.h"
#include "core/mapping/certificate.h"
#include "core/mapping/mapper.h"
#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/edge_model.h"
#include "core/markers/response.h"
#include "tests/support/markers_synth.h"
#include "tests/support/sim_util.h"

namespace {

using namespace mct;

struct Variant {
  const char* name;
  std::function<void(sim::RenderOptions*)> apply;
};

// The sweep, one step at a time from the preset's chain (4x supersampling, Gaussian
// sigma 0.8 px, noise 2 grey levels), plus two combined "consumer camera" chains. Blur 1.1 / 1.3,
// motion 1.5 and gamma 1.8 (session 16) sit between the end points, where recall falls.
std::vector<Variant> Variants() {
  using R = sim::RenderOptions;
  return {
      {"preset (sigma 0.8, ss 4, noise 2)", [](R*) {}},
      {"blur sigma 0.3", [](R* r) { r->blur_sigma_px = 0.3; }},
      {"blur sigma 1.1", [](R* r) { r->blur_sigma_px = 1.1; }},
      {"blur sigma 1.3", [](R* r) { r->blur_sigma_px = 1.3; }},
      {"blur sigma 1.5", [](R* r) { r->blur_sigma_px = 1.5; }},
      {"defocus disc r 1.5 (sigma 0.3)",
       [](R* r) { r->blur_sigma_px = 0.3, r->defocus_radius_px = 1.5; }},
      {"motion 1.5 px at 30 deg", [](R* r) { r->motion_blur_px = 1.5, r->motion_blur_deg = 30; }},
      {"motion 3 px at 30 deg", [](R* r) { r->motion_blur_px = 3.0, r->motion_blur_deg = 30; }},
      {"supersample 1", [](R* r) { r->supersample = 1; }},
      {"supersample 8", [](R* r) { r->supersample = 8; }},
      {"gamma 1.8", [](R* r) { r->gamma = 1.8; }},
      {"gamma 2.2", [](R* r) { r->gamma = 2.2; }},
      {"gamma 2.2 + shoulder 0.3", [](R* r) { r->gamma = 2.2, r->shoulder = 0.3; }},
      {"vignetting 0.5", [](R* r) { r->vignetting = 0.5; }},
      {"noise 0", [](R* r) { r->noise_sigma = 0.0; }},
      {"noise 6", [](R* r) { r->noise_sigma = 6.0; }},
      {"JPEG 80", [](R* r) { r->jpeg_quality = 80; }},
      {"Bayer demosaic", [](R* r) { r->bayer = true; }},
      {"webcam: Bayer, gamma 2.2, JPEG 80, sigma 1.2",
       [](R* r) { r->bayer = true, r->gamma = 2.2, r->jpeg_quality = 80, r->blur_sigma_px = 1.2; }},
      {"defocus r 2 + motion 2 px + gamma 1.8",
       [](R* r) {
         r->blur_sigma_px = 0.3, r->defocus_radius_px = 2.0, r->motion_blur_px = 2.0,
         r->gamma = 1.8;
       }},
  };
}

// The tone-curve sweep (issue 9: scale-true corners under a non-linear response): blur x curve.
std::vector<Variant> ToneVariants() {
  using R = sim::RenderOptions;
  struct Curve {
    const char* name;
    double gamma, shoulder;
  };
  static const Curve kCurves[] = {
      {"gamma 1.0", 1.0, 0.0}, {"gamma 1.8", 1.8, 0.0},   {"gamma 2.2", 2.2, 0.0},
      {"gamma 2.6", 2.6, 0.0}, {"gamma 0.45", 0.45, 0.0}, {"gamma 2.2 + shoulder 0.3", 2.2, 0.3}};
  static std::vector<std::string> names;  // Variant keeps const char*
  names.clear();
  names.reserve(64);
  std::vector<Variant> out;
  for (double sigma : {0.5, 1.0, 1.5, 2.0})
    for (const Curve& c : kCurves) {
      char buf[96];
      std::snprintf(buf, sizeof(buf), "sigma %.1f, %s", sigma, c.name);
      names.push_back(buf);
      out.push_back({names.back().c_str(), [sigma, c](R* r) {
                       r->blur_sigma_px = sigma, r->gamma = c.gamma, r->shoulder = c.shoulder;
                     }});
    }
  return out;
}

constexpr std::array<double, 5> kSizeBins = {0, 15, 20, 30, 1e9};  // mean side px

// MCT_RESCUE_REJECTED=1: the detector's rescue of rejected candidates (off by default).
bool RescueRejected() {
  const char* e = std::getenv("MCT_RESCUE_REJECTED");
  return e && std::atoi(e) != 0;
}

struct CornerStats {
  std::vector<double> inward, errors;
  std::array<std::vector<double>, 4> inward_by_size;
  double sum_scale = 0.0;  // sum over markers of 2 b / side
  int markers = 0, missed = 0;
};

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}

// How corners are made: tone-fix 0 / 1, or a response per camera (oracle / estimate).
struct ToneMode {
  bool tone_fix = false;
  std::vector<EdgeLineOptions> per_camera;  // empty: the default edge-line options
  // Per camera ("oracle-image", "estimate"): every image linearised (8 bit) before detection.
  std::vector<cv::Mat> image_lut;
};

// The render's tone curve inverted (recorded grey -> linear 0..255), increasing beyond the
// curve's top (a shoulder never reaches 255).
std::vector<float> InverseToneCurve(double gamma, double shoulder) {
  std::vector<float> lut(256);
  const double top = sim::ToneCurve(255.0, gamma, shoulder);
  for (int r = 0; r < 256; ++r) {
    if (r >= top) {
      lut[r] = static_cast<float>(255.0 + (r - top));
      continue;
    }
    double lo = 0.0, hi = 255.0;
    for (int it = 0; it < 50; ++it) {
      const double mid = 0.5 * (lo + hi);
      (sim::ToneCurve(mid, gamma, shoulder) < r ? lo : hi) = mid;
    }
    lut[r] = static_cast<float>(0.5 * (lo + hi));
  }
  for (int r = 1; r < 256; ++r) lut[r] = std::max(lut[r], lut[r - 1] + 1e-3f);
  return lut;
}

// First pass of "estimate": every frame detected as by default, the markers pooled per camera.
std::vector<ResponseEstimateSummary> EstimateResponses(const sim::Scene& scene) {
  const sim::Renderer renderer(scene);
  const std::vector<MarkerBits> bits = DictionaryBits(*DictionaryIdFromName(scene.dictionary));
  ResponseEstimateOptions ro;
  if (const char* e = std::getenv("MCT_RESPONSE_MAX_EXCESS")) ro.max_model_excess_px = std::atof(e);
  std::vector<ResponseEstimator> est(scene.cameras.size(), ResponseEstimator(ro, bits));
  std::mutex mu;
  auto work = [&](int first) {
    MarkerDetectorOptions o;
    o.dictionary = scene.dictionary;
    o.rescue_rejected = RescueRejected();
    auto det = MarkerDetector::Create(o);
    for (int f = first; f < scene.num_frames; f += 2)
      for (size_t c = 0; c < scene.cameras.size(); ++c) {
        const auto view = renderer.Render(static_cast<int>(c), f);
        auto obs = (*det)->Detect(view.image, &scene.cameras[c].camera);
        std::lock_guard<std::mutex> lock(mu);
        est[c].Add(view.image, obs);
      }
  };
  std::thread t0(work, 0), t1(work, 1);
  t0.join();
  t1.join();
  std::vector<ResponseEstimateSummary> out(est.size());
  auto estimate = [&](size_t first) {
    for (size_t c = first; c < est.size(); c += 2) out[c] = est[c].Estimate();
  };
  std::thread e0(estimate, 0), e1(estimate, 1);
  e0.join();
  e1.join();
  return out;
}

// Renders and detects every frame (2 threads); fills the session and the corner statistics.
DetectionSession RenderAndMeasure(const sim::Scene& scene, const ToneMode& mode,
                                  CornerStats* stats) {
  const sim::Renderer renderer(scene);
  DetectionSession s;
  s.dictionary = scene.dictionary;
  s.marker_size = scene.objects[0].object.markers[0].size;
  for (const auto& c : scene.cameras) s.cameras.push_back(c.camera);
  s.frames.resize(scene.num_frames);
  std::mutex mu;
  auto work = [&](int first) {
    std::vector<std::unique_ptr<MarkerDetector>> dets;
    for (size_t c = 0; c < scene.cameras.size(); ++c) {
      MarkerDetectorOptions o;
      o.dictionary = scene.dictionary;
      o.rescue_rejected = RescueRejected();
      if (!mode.per_camera.empty()) o.edge_lines = mode.per_camera[c];
      o.edge_lines.correct_tone_bias = mode.tone_fix;
      auto det = MarkerDetector::Create(o);
      if (!det.ok()) std::abort();
      dets.push_back(std::move(*det));
    }
    for (int f = first; f < scene.num_frames; f += 2) {
      s.frames[f].frame = f;
      s.frames[f].t_ns = scene.FrameTimeNs(f);
      for (size_t c = 0; c < scene.cameras.size(); ++c) {
        auto view = renderer.Render(static_cast<int>(c), f);
        if (c < mode.image_lut.size() && !mode.image_lut[c].empty())
          cv::LUT(view.image, mode.image_lut[c], view.image);
        auto obs = dets[c]->Detect(view.image, &scene.cameras[c].camera);
        std::lock_guard<std::mutex> lock(mu);
        for (size_t v = 0; v < view.visible.size(); ++v) {
          if (view.view_angle_deg[v] > 70.0) continue;
          const MarkerObservation* hit = nullptr;
          for (const auto& ob : obs)
            if (ob.id == view.visible[v].id) hit = &ob;
          if (!hit) {
            ++stats->missed;
            continue;
          }
          const size_t before = stats->inward.size();
          test::AccumulateCornerErrors(view.visible[v].corners, hit->corners, &stats->inward,
                                       &stats->errors);
          const double side = sim::testing::MeanSidePx(view.visible[v]);
          const std::vector<double> mine(stats->inward.begin() + before, stats->inward.end());
          int bin = 0;
          while (side >= kSizeBins[bin + 1]) ++bin;
          for (double b : mine) stats->inward_by_size[bin].push_back(b);
          stats->sum_scale += 2.0 * Mean(mine) / side;
          ++stats->markers;
        }
        s.frames[f].cameras.push_back(std::move(obs));
      }
    }
  };
  std::thread t0(work, 0), t1(work, 1);
  t0.join();
  t1.join();
  return s;
}

// Stages of the edge-line estimator switched off for a diagnosis (sweeps markers and synth):
// MCT_DIAG_SYM_PX (EdgeLineOptions::symmetric_level_px, 0 = per-side min/max levels),
// MCT_DIAG_BIT_LIFT (correct_bit_lift 0/1), MCT_DIAG_SMALL_MODULE_PX (0 = no small-module path),
// MCT_DIAG_MODEL_LEVELS (model_levels 0/1), MCT_DIAG_INTERIOR_DARK (dark_from_interior 0/1),
// MCT_DIAG_FIT_LEVELS (fit_model_levels 0/1), MCT_DIAG_ITERATIONS (iterations),
// MCT_DIAG_FIT_MID (fit_mid_level 0/1), MCT_DIAG_FIT_MID_SIGMA (fit_mid_level_sigma 0/1).
void DiagnosticOptions(EdgeLineOptions* e) {
  if (const char* v = std::getenv("MCT_DIAG_SYM_PX")) e->symmetric_level_px = std::atof(v);
  if (const char* v = std::getenv("MCT_DIAG_BIT_LIFT")) e->correct_bit_lift = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_SMALL_MODULE_PX")) e->small_module_px = std::atof(v);
  if (const char* v = std::getenv("MCT_DIAG_MODEL_LEVELS")) e->model_levels = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_MODEL_MIN")) e->model_levels_min_samples = std::atoi(v);
  if (const char* v = std::getenv("MCT_DIAG_MODEL_ADJ"))
    e->model_adjacent_margins = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_MODEL_SAMPLING")) e->model_sampling = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_INTERIOR_DARK"))
    e->dark_from_interior = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_FIT_LEVELS")) e->fit_model_levels = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_ITERATIONS")) e->iterations = std::atoi(v);
  if (const char* v = std::getenv("MCT_DIAG_FIT_MID")) e->fit_mid_level = std::atoi(v) != 0;
  if (const char* v = std::getenv("MCT_DIAG_FIT_MID_SIGMA"))
    e->fit_mid_level_sigma = std::atoi(v) != 0;
}

// Outward shift (px) of the crossing of level tau across a step (dark 0 inside, white 1 out)
// blurred by sigma whose white margin ends w px out with level g beyond:
// I(x) = Phi(x / sigma) - (1 - g) Phi((x - w) / sigma); bisection on [-3 sigma, 3 sigma + 1].
double MarginShift(double w, double g, double sigma, double tau) {
  if (!std::isfinite(g)) return NAN;
  const auto phi = [](double x) { return 0.5 * std::erfc(-x * M_SQRT1_2); };
  const auto crossing = [&](double gg) {
    double lo = -3.0 * sigma, hi = 3.0 * sigma + 1.0;
    for (int it = 0; it < 60; ++it) {
      const double x = 0.5 * (lo + hi);
      (phi(x / sigma) - (1.0 - gg) * phi((x - w) / sigma) < tau ? lo : hi) = x;
    }
    return 0.5 * (lo + hi);
  };
  return crossing(g) - crossing(1.0);
}

// sweep "markers": one CSV line per detected marker (views <= 70 deg) and side, to find what
// carries the size bias: camera, frame, id, mean side px, view angle, size error (detected mean
// side / true - 1), side index, that side's inward offset px (mean signed distance of its two
// detected corners from the true side line, + = inwards), the quiet zone's width across that
// side px (the scene's margin through the true quad's homography) and the module px across it.
void DumpMarkers(const sim::Scene& scene, bool tone_fix) {
  const sim::Renderer renderer(scene);
  MarkerDetectorOptions o;
  o.dictionary = scene.dictionary;
  o.edge_lines.correct_tone_bias = tone_fix;
  DiagnosticOptions(&o.edge_lines);
  // MCT_RESCUE_REJECTED=1: MarkerDetectorOptions::rescue_rejected on; "rescued" marks the
  // markers the default detector does not find.
  const bool rescue = RescueRejected();
  MarkerDetectorOptions plain_o = o;
  o.rescue_rejected = rescue;
  auto det = MarkerDetector::Create(o);
  auto plain_det = MarkerDetector::Create(plain_o);
  const double margin = scene.render.margin;
  const double black = scene.render.black, white = scene.render.white;
  // The blur a crossing sees: the render's Gaussian and the pixel's box (variance 1/12).
  const double sig = std::sqrt(std::pow(scene.render.blur_sigma_px, 2) + 1.0 / 12.0);
  // MCT_DIAG_STEEP=1: each side's error split into the estimator's stages (bench/edge_split.h).
  const char* steep_env = std::getenv("MCT_DIAG_STEEP");
  const bool steep = steep_env && std::atoi(steep_env) != 0;
  // MCT_DIAG_STEEP_SIGMA: the blur the split takes as true (default: the render's and the pixel's).
  const char* steep_sigma_env = std::getenv("MCT_DIAG_STEEP_SIGMA");
  const double steep_sigma = steep_sigma_env ? std::atof(steep_sigma_env) : sig;
  const std::vector<MarkerBits> all_bits = DictionaryBits(*DictionaryIdFromName(scene.dictionary));
  std::printf(
      "cam,frame,id,side_px,angle,size_err,side,offset,quiet_px,module_px,rescued,bg,mid,"
      "pred,cx,cy%s\n",
      steep ? ",model,rerun,sigma,tau_hat,tau_meas,tau_true,error,e_model,e_thr,e_blur,e_fit,v0,v_"
              "adj,v_wide,v_both,v_both_tm,v0_tm,v0_clear,v_sall,v_sclear,sigma_all,sigma_clear"
            : "");
  for (int f = 0; f < scene.num_frames; ++f)
    for (size_t c = 0; c < scene.cameras.size(); ++c) {
      const auto view = renderer.Render(static_cast<int>(c), f);
      auto obs = (*det)->Detect(view.image, &scene.cameras[c].camera);
      const auto plain_obs =
          rescue ? (*plain_det)->Detect(view.image, &scene.cameras[c].camera) : obs;
      for (size_t v = 0; v < view.visible.size(); ++v) {
        if (view.view_angle_deg[v] > 70.0) continue;
        const MarkerObservation* hit = nullptr;
        for (const auto& ob : obs)
          if (ob.id == view.visible[v].id) hit = &ob;
        if (!hit) continue;
        bool rescued = true;
        for (const auto& ob : plain_obs)
          if (ob.id == view.visible[v].id) rescued = false;
        const auto& t = view.visible[v].corners;
        const auto& d = hit->corners;
        double st = 0, sd = 0;
        for (int i = 0; i < 4; ++i)
          st += (t[(i + 1) % 4] - t[i]).norm(), sd += (d[(i + 1) % 4] - d[i]).norm();
        std::array<bench::SideSplit, 4> split{};
        if (steep && hit->id < static_cast<int>(all_bits.size()))
          split = bench::SplitSides(view.image, &scene.cameras[c].camera, all_bits[hit->id],
                                    o.edge_lines, d, t, black, white, steep_sigma);
        const Eigen::Matrix3d H = edge_internal::SquareToQuad(t);
        const Eigen::Vector2d centre = 0.25 * (t[0] + t[1] + t[2] + t[3]);
        for (int i = 0; i < 4; ++i) {
          const Eigen::Vector2d a = t[i], b = t[(i + 1) % 4];
          Eigen::Vector2d n((b - a).y(), -(b - a).x());
          n.normalize();
          if (n.dot(centre - a) < 0) n = -n;  // inward
          const double off = 0.5 * (n.dot(d[i] - a) + n.dot(d[(i + 1) % 4] - a));
          const Eigen::Vector2d mid = 0.5 * (a + b);
          const double quiet = -n.dot(edge_internal::SidePoint(H, i, 0.5, -margin) - mid);
          const double module = n.dot(edge_internal::SidePoint(H, i, 0.5, 1.0 / 6.0) - mid);
          // The rendered level beyond the quiet zone (1.5-3 px past its end) and in its middle,
          // normalised (0 = black, 1 = white), and the outward shift (px) of the 50 % crossing
          // that a margin of width quiet with that level beyond predicts.
          const auto level = [&](double s) -> double {
            float val = 0.0f;
            const Eigen::Vector2d q = mid - s * n;
            if (!edge_internal::Bilinear(view.image, q.x(), q.y(), &val)) return NAN;
            return (val - black) / (white - black);
          };
          double bg = 0.0;
          for (int k = 0; k < 4; ++k) bg += 0.25 * level(quiet + 1.5 + 0.5 * k);
          const double pred = MarginShift(quiet, bg, sig, 0.5);
          std::printf("%zu,%d,%d,%.3f,%.1f,%.6f,%d,%.4f,%.3f,%.3f,%d,%.3f,%.3f,%.4f,%.2f,%.2f", c,
                      f, hit->id, st / 4, view.view_angle_deg[v], sd / st - 1.0, i, off, quiet,
                      module, rescued ? 1 : 0, bg, level(0.5 * quiet), pred, centre.x(),
                      centre.y());
          if (steep) {
            const bench::SideSplit& r = split[i];
            std::printf(",%d,%.4f,%.3f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f", r.valid ? 1 : 0,
                        r.rerun, r.sigma, r.tau_hat, r.tau_meas, r.tau_true, r.error, r.model,
                        r.threshold, r.blur, r.fit);
            for (double x : r.variant) std::printf(",%.4f", x);
            std::printf(",%.3f,%.3f", r.sigma_all, r.sigma_clear);
          }
          std::printf("\n");
        }
      }
    }
}

// sweep "synth": one tilted marker per 72x72 image (tests/support/markers_synth.h, 8x
// supersampling, noise 2), 40 seeded views per cell; mean relative side-length error and the
// mean inward offset of the sides that are wide across (>= 0.85 of the widest: the short sides
// of a foreshortened marker) and of the narrow ones. argv: sigma, margin, background grey.
void SynthSweep(double sigma, double margin, int background) {
  MarkerDetectorOptions o;
  o.dictionary = "4X4_50";
  DiagnosticOptions(&o.edge_lines);
  auto det = MarkerDetector::Create(o);
  if (!det.ok()) return;
  const int dict_id = *DictionaryIdFromName("4X4_50");
  std::printf(
      "sigma %.2f, margin %.2f, background %d\n\n| tilt deg | side px | found | size %% "
      "| wide sides px | narrow sides px |\n|---|---|---|---|---|---|\n",
      sigma, margin, background);
  test::SynthOptions so;
  so.width = so.height = 72;
  so.blur_sigma_px = sigma;
  so.margin = margin;
  so.background = background;
  for (double tilt : {0.0, 30.0, 45.0, 55.0, 60.0, 65.0})
    for (double side_px : {16.0, 20.0, 26.0}) {
      std::mt19937_64 rng(static_cast<uint64_t>(100 * sigma + side_px + tilt * 1000));
      std::uniform_real_distribution<double> u(0.0, 1.0);
      double size = 0.0;
      std::vector<double> wide, narrow;
      int found = 0;
      const int views = 40;
      for (int v = 0; v < views; ++v) {
        test::SynthMarker m;
        m.id = static_cast<int>(u(rng) * 50);
        std::mt19937_64 quad_rng(rng());
        double t = 0.0;
        do {
          m.corners = test::RandomMarkerQuad(
              quad_rng, Eigen::Vector2d(35.5 + u(rng), 35.5 + u(rng)), side_px, tilt + 1.0, &t);
        } while (std::abs(t - tilt) > 3.0 && tilt > 0.0);
        const cv::Mat img = test::RenderSynthMarkers(dict_id, {m}, so, 9000 + v);
        const auto obs = (*det)->Detect(img);
        if (obs.size() != 1 || obs[0].id != m.id) continue;
        ++found;
        const auto& c = m.corners;
        const Eigen::Vector2d centre = 0.25 * (c[0] + c[1] + c[2] + c[3]);
        double st = 0.0, sd = 0.0, across[4], off[4];
        for (int i = 0; i < 4; ++i) {
          const Eigen::Vector2d a = c[i], b = c[(i + 1) % 4];
          st += (b - a).norm();
          sd += (obs[0].corners[(i + 1) % 4] - obs[0].corners[i]).norm();
          Eigen::Vector2d n((b - a).y(), -(b - a).x());
          n.normalize();
          if (n.dot(centre - a) < 0) n = -n;
          off[i] = 0.5 * (n.dot(obs[0].corners[i] - a) + n.dot(obs[0].corners[(i + 1) % 4] - a));
          across[i] = n.dot(0.5 * (c[(i + 2) % 4] + c[(i + 3) % 4]) - a);
        }
        size += sd / st - 1.0;
        const double widest = *std::max_element(across, across + 4);
        for (int i = 0; i < 4; ++i) (across[i] >= 0.85 * widest ? wide : narrow).push_back(off[i]);
      }
      std::printf("| %.0f | %.0f | %d/%d | %+.3f | %+.4f | %+.4f |\n", tilt, side_px, found, views,
                  found ? 100.0 * size / found : NAN, Mean(wide), Mean(narrow));
    }
}

}  // namespace

int main(int argc, char** argv) {
  const std::string preset = argc > 1 ? argv[1] : "paper-r1.3";
  const int frames = argc > 2 ? std::atoi(argv[2]) : 120;
  const int seed = argc > 3 ? std::atoi(argv[3]) : 1;
  const std::string sweep = argc > 4 ? argv[4] : "chains";
  const std::string tone_arg = argc > 5 ? argv[5] : "0";
  const bool sampler = tone_arg == "estimate-sampler";
  const bool oracle = tone_arg == "oracle", estimate = tone_arg == "estimate" || sampler;
  const bool oracle_image = tone_arg == "oracle-image";
  const bool tone_fix = !oracle && !estimate && !oracle_image && std::atoi(tone_arg.c_str()) != 0;
  if (sweep == "markers") {  // argv[6]: blur sigma px (default: the preset's)
    auto scene = sim::MakePreset(preset, seed);
    if (!scene.ok()) return 1;
    scene->num_frames = frames;
    if (argc > 6) scene->render.blur_sigma_px = std::atof(argv[6]);
    if (argc > 7) scene->render.margin = std::atof(argv[7]);
    if (argc > 8) scene->render.background_texture = std::atoi(argv[8]);
    DumpMarkers(*scene, tone_fix);
    return 0;
  }
  if (sweep == "synth") {  // argv[2..3] unused; argv[6..8]: sigma, margin, background
    SynthSweep(argc > 6 ? std::atof(argv[6]) : 0.8, argc > 7 ? std::atof(argv[7]) : 0.25,
               argc > 8 ? std::atoi(argv[8]) : 120);
    return 0;
  }
  if (sweep != "chains" && sweep != "tone") {
    std::fprintf(stderr, "sweep must be chains or tone\n");
    return 2;
  }
  std::printf(
      "%s, %d frames, seed %d, tone fix %s, rescue_rejected %d; corners of views <= 70 deg; "
      "bias + = inward\n\n",
      preset.c_str(), frames, seed, tone_arg.c_str(), RescueRejected() ? 1 : 0);
  std::printf(
      "| variant | markers | missed | bias px | <15 px | 15-20 | 20-30 | >=30 | RMS px | "
      "2b/s %% | recal scale %% | camera mm | posed | certificate "
      "|\n|---|---|---|---|---|---|---|---|---|---|---|"
      "---|---|---|\n");
  const char* only = std::getenv("MCT_VARIANTS");  // substring filter of the variant names
  for (const Variant& v : sweep == "tone" ? ToneVariants() : Variants()) {
    if (only && !std::strstr(v.name, only)) continue;
    auto scene = sim::MakePreset(preset, seed);
    if (!scene.ok()) {
      std::fprintf(stderr, "%s\n", scene.error().message.c_str());
      return 1;
    }
    scene->num_frames = frames;
    v.apply(&scene->render);
    if (std::string why; !scene->render.Check(&why)) {
      std::fprintf(stderr, "%s: %s\n", v.name, why.c_str());
      return 1;
    }
    CornerStats st;
    ToneMode mode;
    mode.tone_fix = tone_fix;
    if (oracle || estimate) mode.per_camera.assign(scene->cameras.size(), EdgeLineOptions{});
    if (oracle)
      for (EdgeLineOptions& e : mode.per_camera)
        if (scene->render.gamma != 1.0 || scene->render.shoulder != 0.0)
          e.response_lut = InverseToneCurve(scene->render.gamma, scene->render.shoulder);
    if (oracle_image && (scene->render.gamma != 1.0 || scene->render.shoulder != 0.0)) {
      const std::vector<float> lut = InverseToneCurve(scene->render.gamma, scene->render.shoulder);
      cv::Mat lut8(1, 256, CV_8U);
      for (int i = 0; i < 256; ++i)
        lut8.at<uchar>(i) = cv::saturate_cast<uchar>(std::lround(lut[i]));
      mode.image_lut.assign(scene->cameras.size(), lut8);
    }
    if (estimate) {
      const auto est = EstimateResponses(*scene);
      std::fprintf(stderr, "%s (true gamma %.2f): gamma per camera", v.name, scene->render.gamma);
      for (size_t c = 0; c < est.size(); ++c) {
        std::fprintf(stderr, " %.3f+-%.3f%s (%d mk, %d smp, b1 %+.3f)%s", est[c].estimate,
                     est[c].gamma_se, est[c].linear ? " linear" : "", est[c].markers_used,
                     est[c].samples, est[c].bias_linear_px,
                     est[c].ok ? "" : (" FAILED: " + est[c].why).c_str());
        mode.image_lut.push_back(est[c].ok && est[c].gamma != 1.0 ? ResponseLut8(est[c].gamma)
                                                                  : cv::Mat());
        if (est[c].ok && sampler) mode.per_camera[c].response_gamma = est[c].gamma;
        if (sampler) mode.image_lut.back() = cv::Mat();
      }
      std::fprintf(stderr, "\n");
    }
    const DetectionSession session = RenderAndMeasure(*scene, mode, &st);
    // MCT_WRITE_DIR=D: each variant's detections and truth to D/<variant>/ (mctrack recalibrate
    // and report read them), for a case that needs looking into.
    if (const char* dir = std::getenv("MCT_WRITE_DIR")) {
      std::string sub = std::string(dir) + "/" + v.name;
      for (char& ch : sub)
        if (ch == ' ' || ch == ',' || ch == ':') ch = '_';
      std::filesystem::create_directories(sub + "/gt");
      const Status w = WriteDetections(sub + "/detections.jsonl", session);
      const Status g =
          WriteCalibration(sub + "/gt/calibration.yaml", scene->GroundTruthCalibration());
      const Status t = WriteTrajectory(sub + "/gt/trajectory.csv", scene->GroundTruthTrajectory());
      if (!t.ok()) std::fprintf(stderr, "MCT_WRITE_DIR: %s\n", t.error().message.c_str());
      if (!w.ok() || !g.ok())
        std::fprintf(stderr, "MCT_WRITE_DIR: %s\n", (w.ok() ? g : w).error().message.c_str());
    }
    const auto cs = test::SummariseCornerErrors(st.inward, st.errors);
    MapperOptions mo;
    mo.seed = seed;
    if (const char* e = std::getenv("MCT_MAX_VIEW_DEG")) mo.max_view_angle_deg = std::atof(e);
    auto res = RunMapper(session, mo);
    auto acc =
        res.ok() ? EvaluateAccuracy(res->calibration, res->trajectory,
                                    scene->GroundTruthCalibration(), scene->GroundTruthTrajectory())
                 : Result<AccuracySummary>(res.error());
    std::printf("| %s | %d | %d | %+.4f |", v.name, st.markers, st.missed, cs.mean_inward_px);
    for (const auto& b : st.inward_by_size) std::printf(" %+.3f |", Mean(b));
    std::printf(" %.3f | %+.3f |", cs.rms_px, 100.0 * st.sum_scale / std::max(1, st.markers));
    if (acc.ok()) {
      std::printf(" %.3f | %.2f | %d/%d |", 100.0 * acc->scale_error, acc->camera_translation_mm,
                  res->summary.frames_posed, frames);
      // What the user would be told: does the certificate catch a wrong result?
      const auto cert = ComputeCertificate(session, *res, mo, CertificateOptions{});
      if (cert.ok()) {
        std::printf(" %s, final %.3f / images alone %.3f / noise %.3f px |\n",
                    VerdictName(cert->verdict), cert->final_rms_px, cert->image_rms_px,
                    cert->noise_px);
        for (const std::string& why : cert->reasons) std::fprintf(stderr, "  %s\n", why.c_str());
      } else
        std::printf(" error: %.40s |\n", cert.error().message.c_str());
    } else
      std::printf(" failed: %.40s | | |\n", acc.error().message.c_str());
    if (!acc.ok()) std::fprintf(stderr, "%s: %s\n", v.name, acc.error().message.c_str());
    std::fflush(stdout);
  }
  return 0;
}

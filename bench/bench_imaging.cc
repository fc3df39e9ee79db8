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
// MCT_RESCUE_CLEAR=1: MarkerDetectorOptions::rescue_clear the same way (`--rescue-clear`).
// MCT_MODEL_FIT=1: MarkerDetectorOptions::model_fit in the detection passes (MCT_MODEL_PSF=1: with
// MarkerModelFitOptions::psf_shape). MCT_MODEL_SMALL_MODULE_SHIFT=PX: its
// small_module_max_shift_px (1.5: the move allowed before session 22); MCT_MODEL_MAX_ITERATIONS=N:
// its max_iterations. MCT_OUTLIER_PX=X: each marker with a corner more than X px off is looked
// into on stderr (bench/imaging_diagnostics.h).
// "markers": per-marker, per-side CSV of one chain (sigma, margin, background texture 0/1);
// "synth": single synthetic markers by tilt and size (both in bench/imaging_diagnostics.cc, with
// the MCT_DIAG_* switches). "tone": every blur width 0.5-2 px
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

#include "bench/imaging_diagnostics.h"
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
using bench::DiagnosticOptions;
using bench::DumpMarkers;
using bench::Mean;
using bench::ModelFit;
using bench::OutlierPx;
using bench::ReportOutlier;
using bench::RescueClear;
using bench::RescueRejected;
using bench::SynthSweep;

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
      {"sharpen 1 (unsharp mask, 1 px)", [](R* r) { r->sharpen = 1.0; }},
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

struct CornerStats {
  std::vector<double> inward, errors;
  std::array<std::vector<double>, 4> inward_by_size;
  double sum_scale = 0.0;  // sum over markers of 2 b / side
  int markers = 0, missed = 0;
};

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
    o.rescue_clear = RescueClear();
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
                                  const char* variant, CornerStats* stats) {
  const sim::Renderer renderer(scene);
  DetectionSession s;
  s.dictionary = scene.dictionary;
  s.marker_size = scene.objects[0].object.markers[0].size;
  for (const auto& c : scene.cameras) s.cameras.push_back(c.camera);
  s.frames.resize(scene.num_frames);
  std::mutex mu;
  auto work = [&](int first) {
    std::vector<std::unique_ptr<MarkerDetector>> dets;
    std::vector<MarkerDetectorOptions> options;
    for (size_t c = 0; c < scene.cameras.size(); ++c) {
      MarkerDetectorOptions o;
      o.dictionary = scene.dictionary;
      o.rescue_rejected = RescueRejected();
      o.rescue_clear = RescueClear();
      o.model_fit = ModelFit();
      o.model.psf_shape = std::getenv("MCT_MODEL_PSF") != nullptr;
      o.model.psf_oriented = std::getenv("MCT_MODEL_ORIENTED") != nullptr;
      o.model.fit_response = std::getenv("MCT_MODEL_RESPONSE") != nullptr;
      if (const char* e = std::getenv("MCT_MODEL_SMALL_MODULE_SHIFT"))
        o.model.small_module_max_shift_px = std::atof(e);
      if (const char* e = std::getenv("MCT_MODEL_MAX_ITERATIONS"))
        o.model.max_iterations = std::atoi(e);
      if (!mode.per_camera.empty()) o.edge_lines = mode.per_camera[c];
      o.edge_lines.correct_tone_bias = mode.tone_fix;
      options.push_back(o);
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
          if (const double worst = OutlierPx(); worst > 0.0) {
            double e = 0.0;
            for (int i = 0; i < 4; ++i)
              e = std::max(e, (hit->corners[i] - view.visible[v].corners[i]).norm());
            if (e > worst)
              ReportOutlier(variant, static_cast<int>(c), f, view.image, scene.cameras[c].camera,
                            options[c], *hit, view.visible[v].corners,
                            sim::testing::MeanSidePx(view.visible[v]), view.view_angle_deg[v]);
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
      "%s, %d frames, seed %d, tone fix %s, rescue_rejected %d, rescue_clear %d; corners of views "
      "<= 70 deg; "
      "bias + = inward\n\n",
      preset.c_str(), frames, seed, tone_arg.c_str(), RescueRejected() ? 1 : 0,
      RescueClear() ? 1 : 0);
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
    const DetectionSession session = RenderAndMeasure(*scene, mode, v.name, &st);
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
    if (std::getenv("MCT_ERROR_QUANTILES") && !st.errors.empty()) {  // outliers or a spread?
      std::vector<double> e = st.errors;
      std::sort(e.begin(), e.end());
      auto q = [&e](double f) { return e[static_cast<size_t>(f * (e.size() - 1))]; };
      std::fprintf(stderr, "%s: corner error p50 %.3f p90 %.3f p99 %.3f max %.3f px (%zu)\n",
                   v.name, q(0.5), q(0.9), q(0.99), e.back(), e.size());
    }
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

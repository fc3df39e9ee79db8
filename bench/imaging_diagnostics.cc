// bench_imaging's diagnostic sweeps (bench/imaging_diagnostics.h).
#include "bench/imaging_diagnostics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "bench/edge_split.h"
#include "capture/sim/renderer.h"
#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/edge_model.h"
#include "core/markers/model_fit.h"
#include "tests/support/markers_synth.h"
#include "tests/support/sim_util.h"

namespace mct::bench {

bool RescueRejected() {
  const char* e = std::getenv("MCT_RESCUE_REJECTED");
  return e && std::atoi(e) != 0;
}

bool ModelFit() {
  const char* e = std::getenv("MCT_MODEL_FIT");
  return e && std::atoi(e) != 0;
}

bool RescueClear() {
  const char* e = std::getenv("MCT_RESCUE_CLEAR");
  return e && std::atoi(e) != 0;
}

double OutlierPx() {
  const char* e = std::getenv("MCT_OUTLIER_PX");
  return e ? std::atof(e) : 0.0;
}

namespace {

double WorstCornerPx(const std::array<Eigen::Vector2d, 4>& a,
                     const std::array<Eigen::Vector2d, 4>& b) {
  double worst = 0.0;
  for (int i = 0; i < 4; ++i) worst = std::max(worst, (a[i] - b[i]).norm());
  return worst;
}

// The model fit from `start`: its worst corner error against the truth and its summary.
std::string FitFrom(const cv::Mat& image, const Camera& camera, const MarkerBits& bits,
                    const MarkerModelFitOptions& o, std::array<Eigen::Vector2d, 4> start,
                    const std::array<Eigen::Vector2d, 4>& truth) {
  MarkerModelFitScratch scratch;
  MarkerModelFitSummary s;
  const bool ok = FitMarkerModel(image, &camera, bits, nullptr, o, &scratch, &start, &s);
  char line[256];
  std::snprintf(line, sizeof line,
                "%s err %.2f rms %.1f sigma %.2f contrast %.0f black %.0f elong %.2f ratio %.2f "
                "gamma %.2f it %d",
                ok ? "ok" : "FAILED", WorstCornerPx(start, truth), s.rms, s.sigma_px, s.contrast,
                s.black, s.psf_elongation, s.psf_width_ratio, s.response_gamma, s.iterations);
  return line;
}

}  // namespace

void ReportOutlier(const char* variant, int camera_index, int frame, const cv::Mat& image,
                   const Camera& camera, const MarkerDetectorOptions& detector_options,
                   const MarkerObservation& hit, const std::array<Eigen::Vector2d, 4>& truth,
                   double side_px, double view_deg) {
  MarkerDetectorOptions edge = detector_options;
  edge.model_fit = false;
  auto det = MarkerDetector::Create(edge);
  if (!det.ok()) std::abort();
  const auto obs = (*det)->Detect(image, &camera);
  std::string edge_text = "edge: not found";
  std::array<Eigen::Vector2d, 4> edge_corners = truth;
  for (const auto& ob : obs)
    if (ob.id == hit.id) {
      edge_corners = ob.corners;
      edge_text = "edge corner errors";
      for (int i = 0; i < 4; ++i) {
        char c[48];
        std::snprintf(c, sizeof c, " (%+.2f %+.2f)", ob.corners[i].x() - truth[i].x(),
                      ob.corners[i].y() - truth[i].y());
        edge_text += c;
      }
    }
  MarkerDetectorOptions raw = edge;
  raw.refinement = CornerRefinement::kNone;
  auto raw_det = MarkerDetector::Create(raw);
  if (!raw_det.ok()) std::abort();
  std::array<Eigen::Vector2d, 4> raw_corners = truth;
  bool raw_found = false;
  for (const auto& ob : (*raw_det)->Detect(image, &camera))
    if (ob.id == hit.id) raw_corners = ob.corners, raw_found = true;
  const auto bits = DictionaryBits(*DictionaryIdFromName(detector_options.dictionary));
  MarkerModelFitOptions wide = detector_options.model;
  wide.max_shift_px = 6.0;
  wide.max_iterations = 100;
  std::fprintf(
      stderr,
      "outlier %s cam %d frame %d id %d: side %.1f px view %.0f deg err %.2f px; %s\n"
      "  from edge: %s\n  from edge, shift 6: %s\n  from truth: %s\n"
      "  from OpenCV's corners (%s, err %.2f): %s\n",
      variant, camera_index, frame, hit.id, side_px, view_deg, WorstCornerPx(hit.corners, truth),
      edge_text.c_str(),
      FitFrom(image, camera, bits[hit.id], detector_options.model, edge_corners, truth).c_str(),
      FitFrom(image, camera, bits[hit.id], wide, edge_corners, truth).c_str(),
      FitFrom(image, camera, bits[hit.id], detector_options.model, truth, truth).c_str(),
      raw_found ? "found" : "not found", WorstCornerPx(raw_corners, truth),
      FitFrom(image, camera, bits[hit.id], detector_options.model, raw_corners, truth).c_str());
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}

namespace {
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

}  // namespace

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
}  // namespace mct::bench

// The whole-marker model fit (core/markers/model_fit.h): corners and size unbiased whatever the
// blur, where the edge lines' per-edge model of small modules is not (issue 9 item 2). Views of
// one marker rendered by tests/support/markers_synth (8x supersampled, Gaussian blur, noise 2).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "core/markers/model_fit.h"
#include "tests/support/markers_synth.h"
#include "tests/support/sim_util.h"

namespace mct {
namespace {

struct Cell {
  double sigma, side_px, tilt_deg;
};

struct Both {
  test::CornerErrorStats edge, model;
  int fitted = 0;
  double sigma = 0.0;  // mean fitted blur
  double ms = 0.0;     // fit time, all calls
  int calls = 0;
};

Both Measure(const MarkerDetector& det, const Cell& c, int views,
             const MarkerModelFitOptions& mo = {}, const std::string& dictionary = "4X4_50",
             bool inverted = false) {
  const int dict_id = *DictionaryIdFromName(dictionary);
  const std::vector<MarkerBits> bits = DictionaryBits(dict_id);
  std::mt19937_64 rng(static_cast<uint64_t>(100 * c.sigma + c.side_px + 7 * c.tilt_deg));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  test::SynthOptions so;
  so.width = so.height = 100;
  so.blur_sigma_px = c.sigma;
  so.inverted = inverted;
  std::vector<double> in_e, er_e, in_m, er_m;
  Both b;
  MarkerModelFitScratch sc;
  for (int v = 0; v < views; ++v) {
    test::SynthMarker m;
    m.id = static_cast<int>(u(rng) * 50);  // every family here has at least 50 ids
    const Eigen::Vector2d centre(49.5 + u(rng), 49.5 + u(rng));
    m.corners = test::MarkerQuadAtTilt(rng, centre, c.side_px, c.tilt_deg);
    const cv::Mat img = RenderSynthMarkers(dict_id, {m}, so, 9000 + v);
    const auto obs = det.Detect(img);
    if (obs.size() != 1 || obs[0].id != m.id) continue;
    test::AccumulateCornerErrors(m.corners, obs[0].corners, &in_e, &er_e);
    auto corners = obs[0].corners;
    MarkerModelFitSummary s;
    const auto t0 = std::chrono::steady_clock::now();
    const bool ok = FitMarkerModel(img, nullptr, bits[m.id], nullptr, mo, &sc, &corners, &s);
    b.ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++b.calls;
    if (ok) {
      ++b.fitted;
      b.sigma += s.sigma_px;
      test::AccumulateCornerErrors(m.corners, corners, &in_m, &er_m);
    } else if (std::getenv("MCT_DEBUG")) {
      double worst = 0;
      for (int k = 0; k < 4; ++k) worst = std::max(worst, (corners[k] - m.corners[k]).norm());
      std::printf("  declined: converged %d after %d, sigma %.2f, contrast %.0f, start off %.2f\n",
                  s.converged, s.iterations, s.sigma_px, s.contrast, worst);
    }
  }
  b.edge = test::SummariseCornerErrors(in_e, er_e);
  b.model = test::SummariseCornerErrors(in_m, er_m);
  if (b.fitted) b.sigma /= b.fitted;
  return b;
}

TEST(MarkerModelFit, CornersAreUnbiasedWhateverTheBlur) {
  MarkerDetectorOptions o;
  o.dictionary = "4X4_50";
  auto det = MarkerDetector::Create(o);
  ASSERT_TRUE(det.ok());
  std::printf(
      "sigma side tilt | found fitted | edge bias rms | model bias rms | model sigma | ms\n");
  for (const double sigma : {0.5, 1.1, 1.5})
    for (const double side : {14.0, 20.0, 30.0})
      for (const double tilt : {0.0, 50.0}) {
        const Cell c{sigma, side, tilt};
        const Both b = Measure(**det, c, 16);
        std::printf("%.1f %4.0f %4.0f | %2d %2d | %+.4f %.4f | %+.4f %.4f | %.3f | %.2f\n", sigma,
                    side, tilt, b.edge.markers, b.fitted, b.edge.mean_inward_px, b.edge.rms_px,
                    b.model.mean_inward_px, b.model.rms_px, b.sigma,
                    b.calls ? b.ms / b.calls : 0.0);
        if (b.fitted < 8) continue;  // too few found by the detector to judge a mean
        // Measured 2026-12-25 (sigma 1.1 / 1.5, 20-30 px, 0 and 50 deg): |bias| <= 0.002 px, RMS
        // 0.011-0.019 px, sigma within 0.2 %; the edge lines +0.010..+0.110 px, RMS 0.02-0.15.
        // At sigma 0.5 px this renderer's blur is OpenCV's kernel sampled per pixel (peaked,
        // not a Gaussian): +0.003..+0.012 px inwards, the model's Gaussian fitted at ~0.38 px.
        EXPECT_LE(std::abs(b.model.mean_inward_px), sigma < 1.0 ? 0.016 : 0.008)
            << sigma << " " << side << " " << tilt;
        EXPECT_LE(b.model.rms_px, 0.035) << sigma << " " << side << " " << tilt;
        EXPECT_GE(b.fitted, b.edge.markers - 1) << "fits that failed";
        if (sigma > 1.0) {
          EXPECT_NEAR(b.sigma, sigma, 0.02 * sigma);
        }
      }
}

// The peaked blur above (OpenCV's sigma 0.5 px kernel sampled per pixel: 0.79 in the centre,
// 0.11 either side) with the PSF's shape fitted too (psf_shape: a second, narrower Gaussian with
// its own weight): the inward bias the single Gaussian leaves there goes. Measured 2026-12-25:
// -0.0010..+0.0030 px (one Gaussian: +0.0025..+0.0123), RMS 0.007-0.021 px, the wide
// Gaussian at ~0.56 px.
TEST(MarkerModelFit, ThePsfShapeRemovesThePeakedBlursBias) {
  MarkerDetectorOptions o;
  o.dictionary = "4X4_50";
  auto det = MarkerDetector::Create(o);
  ASSERT_TRUE(det.ok());
  MarkerModelFitOptions mo;
  mo.psf_shape = true;
  for (const double side : {14.0, 20.0, 30.0})
    for (const double tilt : {0.0, 50.0}) {
      const Both b = Measure(**det, Cell{0.5, side, tilt}, 16, mo);
      std::printf("0.5 %4.0f %4.0f | %2d %2d | %+.4f %.4f | sigma %.3f\n", side, tilt,
                  b.edge.markers, b.fitted, b.model.mean_inward_px, b.model.rms_px, b.sigma);
      EXPECT_GE(b.fitted, b.edge.markers - 1) << side << " " << tilt;
      EXPECT_LE(std::abs(b.model.mean_inward_px), 0.005) << side << " " << tilt;
      EXPECT_LE(b.model.rms_px, 0.025) << side << " " << tilt;
    }
}

// Other families and an inverted print, not what the model was developed on: 6X6_250 (8
// modules across: 2.5 px at 20 px), AprilTag 36h11 (its 1-module border and 6x6 bits) and
// inverted 4X4_50 (white border on a dark margin: the contrast's sign), blur 1.1 px. Measured
// 2026-12-25 (cells with >= 8 found): model -0.0011..+0.0026 px, RMS 0.009-0.014; edge lines
// -0.030..+0.006 px, RMS 0.020-0.058. The 20 px, 50 deg views are rarely found (1-2 of 16).
TEST(MarkerModelFit, OtherFamiliesAndInvertedPrintsAreUnbiasedToo) {
  struct Family {
    const char* dictionary;
    bool inverted;
  };
  for (const Family f :
       {Family{"6X6_250", false}, Family{"APRILTAG_36h11", false}, Family{"4X4_50", true}}) {
    MarkerDetectorOptions o;
    o.dictionary = f.dictionary;
    o.inverted = f.inverted;
    auto det = MarkerDetector::Create(o);
    ASSERT_TRUE(det.ok());
    for (const double side : {20.0, 30.0})
      for (const double tilt : {0.0, 50.0}) {
        const Both b = Measure(**det, Cell{1.1, side, tilt}, 16, {}, f.dictionary, f.inverted);
        std::printf("%s%s %4.0f %4.0f | %2d %2d | %+.4f %.4f | %+.4f %.4f | %.3f\n", f.dictionary,
                    f.inverted ? " inverted" : "", side, tilt, b.edge.markers, b.fitted,
                    b.edge.mean_inward_px, b.edge.rms_px, b.model.mean_inward_px, b.model.rms_px,
                    b.sigma);
        if (b.fitted < 8) continue;
        EXPECT_GE(b.fitted, b.edge.markers - 1) << f.dictionary << " " << side << " " << tilt;
        EXPECT_LE(std::abs(b.model.mean_inward_px), 0.008) << f.dictionary << " " << side;
        EXPECT_LE(b.model.rms_px, 0.035) << f.dictionary << " " << side << " " << tilt;
      }
  }
}

TEST(MarkerModelFit, OptionsAreChecked) {
  MarkerModelFitOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why)) << why;
  for (auto bad : std::vector<std::function<void(MarkerModelFitOptions*)>>{
           [](MarkerModelFitOptions* x) { x->quiet_zone_modules = 0; },
           [](MarkerModelFitOptions* x) { x->supersample = 0; },
           [](MarkerModelFitOptions* x) { x->max_iterations = 0; },
           [](MarkerModelFitOptions* x) { x->min_sigma_px = 3.0; },
           [](MarkerModelFitOptions* x) { x->start_sigma_px = 5.0; },
           [](MarkerModelFitOptions* x) { x->start_psf_width_ratio = 5.0; },
           [](MarkerModelFitOptions* x) { x->min_psf_width_ratio = 1.0; }}) {
    MarkerModelFitOptions b;
    bad(&b);
    EXPECT_FALSE(b.Check(&why));
    MarkerDetectorOptions d;
    d.model_fit = true;
    d.model = b;
    EXPECT_FALSE(MarkerDetector::Create(d).ok());
  }
}

// A marker too close to the image's edge for the model's region, and a blank patch: the fit
// declines and leaves the corners as they were.
TEST(MarkerModelFit, DeclinesWithoutTouchingTheCorners) {
  const std::vector<MarkerBits> bits = DictionaryBits(*DictionaryIdFromName("4X4_50"));
  MarkerModelFitScratch sc;
  cv::Mat blank(80, 80, CV_8UC1, cv::Scalar(128));
  std::array<Eigen::Vector2d, 4> c = {Eigen::Vector2d(30, 30), Eigen::Vector2d(50, 30),
                                      Eigen::Vector2d(50, 50), Eigen::Vector2d(30, 50)};
  const auto before = c;
  EXPECT_FALSE(FitMarkerModel(blank, nullptr, bits[3], nullptr, {}, &sc, &c));
  EXPECT_EQ(c, before);
  std::array<Eigen::Vector2d, 4> edge = {Eigen::Vector2d(1, 1), Eigen::Vector2d(21, 1),
                                         Eigen::Vector2d(21, 21), Eigen::Vector2d(1, 21)};
  const auto edge_before = edge;
  EXPECT_FALSE(FitMarkerModel(blank, nullptr, bits[3], nullptr, {}, &sc, &edge));
  EXPECT_EQ(edge, edge_before);
  // Degenerate quads (a hostile or broken caller): collinear, NaN, a bow tie, a point.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& q : std::vector<std::array<Eigen::Vector2d, 4>>{
           {Eigen::Vector2d(30, 30), Eigen::Vector2d(40, 40), Eigen::Vector2d(50, 50),
            Eigen::Vector2d(35, 35)},
           {Eigen::Vector2d(nan, 30), Eigen::Vector2d(50, 30), Eigen::Vector2d(50, 50),
            Eigen::Vector2d(30, 50)},
           {Eigen::Vector2d(30, 30), Eigen::Vector2d(50, 50), Eigen::Vector2d(50, 30),
            Eigen::Vector2d(30, 50)},
           {Eigen::Vector2d(40, 40), Eigen::Vector2d(40, 40), Eigen::Vector2d(40, 40),
            Eigen::Vector2d(40, 40)}}) {
    auto d = q;
    if (FitMarkerModel(blank, nullptr, bits[3], nullptr, {}, &sc, &d))
      for (const auto& p : d) EXPECT_TRUE(p.allFinite());
    else
      for (int i = 0; i < 4; ++i)
        EXPECT_TRUE(d[i] == q[i] || (std::isnan(q[i].x()) && std::isnan(d[i].x())));
  }
}

// Mean relative side-length error (the scale a recalibration inherits) of the detections matched
// to the renderer's truth (id, all corners within 1.5 px), and their corner RMS.
struct SizeError {
  int found = 0;
  double size = 0.0, sq = 0.0;
};
void ScoreSizes(const sim::RenderedView& view, const std::vector<MarkerObservation>& dets,
                SizeError* e) {
  for (const auto& o : dets) {
    double relative = 0.0, sq = 0.0;
    if (!sim::testing::MatchTruth(view.visible, o, 1.5, &relative, &sq)) continue;
    ++e->found;
    e->size += relative;
    e->sq += sq;
  }
}

// The paper replica at 1.3 m (4 cm markers, 12-20 px) through the simulator's own chain (a
// different renderer from the one above: supersampled, the blur applied before integration):
// Gaussian blur 0.8 (the preset) and 1.3 px (with rescue_clear, which keeps markers there), and
// 1.5 px motion blur, which the model does not contain. The markers' mean size is what the
// recalibration's scale inherits (issue 9: <= 0.05 %).
TEST(MarkerModelFit, SimulatedRigMarkersKeepTheirSizeUnderBlur) {
  struct Chain {
    const char* name;
    double sigma, motion;
    bool rescue;
  };
  for (const Chain ch : {Chain{"sigma 0.8", 0.8, 0.0, false}, Chain{"sigma 1.3", 1.3, 0.0, true},
                         Chain{"motion 1.5 px", 0.8, 1.5, false}}) {
    auto scene = sim::MakePreset("paper-r1.3", 5);
    ASSERT_TRUE(scene.ok());
    scene->render.blur_sigma_px = ch.sigma;
    scene->render.motion_blur_px = ch.motion;
    scene->render.motion_blur_deg = 30.0;
    const sim::Renderer renderer(*scene);
    MarkerDetectorOptions o;
    o.dictionary = scene->dictionary;
    o.rescue_clear = ch.rescue;
    auto edge = MarkerDetector::Create(o);
    o.model_fit = true;
    o.model.psf_shape = std::getenv("MCT_PSF") != nullptr;
    auto model = MarkerDetector::Create(o);
    ASSERT_TRUE(edge.ok() && model.ok());
    SizeError e, m;
    for (int f = 0; f < 10; ++f)
      for (size_t ci = 0; ci < scene->cameras.size(); ++ci) {
        const sim::RenderedView view = renderer.Render(static_cast<int>(ci), f * 11);
        const Camera* camera = &scene->cameras[ci].camera;
        ScoreSizes(view, (*edge)->Detect(view.image, camera), &e);
        ScoreSizes(view, (*model)->Detect(view.image, camera), &m);
      }
    ASSERT_GT(m.found, 20) << ch.name;
    // Every marker is fitted: a decline keeps edge-line corners, which would pass unseen here.
    EXPECT_LE((*model)->model_fits_declined(), (*model)->model_fits() / 50) << ch.name;
    EXPECT_GE((*model)->model_fits(), m.found) << ch.name;
    const double es = 100 * e.size / std::max(1, e.found), ms = 100 * m.size / m.found;
    std::printf(
        "%s: edge lines %d markers, size %+.3f %%, RMS %.3f px; model fit %d, %+.3f %%, "
        "RMS %.3f px\n",
        ch.name, e.found, es, std::sqrt(e.sq / std::max(1, e.found)), m.found, ms,
        std::sqrt(m.sq / m.found));
    // Measured 2026-12-25: -0.015 / +0.078 / +0.045 %, RMS 0.034 / 0.046 / 0.063 px (the edge
    // lines: +0.006 / -1.143 / -0.116 %, 0.075 / 0.179 / 0.098 px). One marker's size is
    // ~0.3 % uncertain here, so the mean of 40-86 ~0.04-0.05 %: the bound is 3 x that.
    EXPECT_LE(std::abs(ms), 0.15) << ch.name;
    EXPECT_LE(std::sqrt(m.sq / m.found), 0.07) << ch.name;
  }
}

// Two model-fit detectors on the paper replica at 1.3 m through one imaging chain of the
// simulator: `base`, and `base` changed by `variant`; their markers' size errors over `frames`
// frame sets, each view and the variant's detections also handed to `each` (may be empty).
struct ChainComparison {
  SizeError base, variant;
  int variant_fits = 0, variant_declined = 0;
  double BasePercent() const { return 100 * base.size / std::max(1, base.found); }
  double VariantPercent() const { return 100 * variant.size / std::max(1, variant.found); }
  double BaseRms() const { return std::sqrt(base.sq / std::max(1, base.found)); }
  double VariantRms() const { return std::sqrt(variant.sq / std::max(1, variant.found)); }
};
using ViewCheck = std::function<void(const sim::RenderedView&, const Camera*,
                                     const std::vector<MarkerObservation>&)>;
ChainComparison CompareOnChain(const std::function<void(sim::RenderOptions*)>& chain,
                               MarkerDetectorOptions base,
                               const std::function<void(MarkerDetectorOptions*)>& variant,
                               int frames, const ViewCheck& each = {}) {
  auto scene = sim::MakePreset("paper-r1.3", 5);
  EXPECT_TRUE(scene.ok());
  if (!scene.ok()) return {};
  chain(&scene->render);
  const sim::Renderer renderer(*scene);
  base.dictionary = scene->dictionary;
  base.model_fit = true;
  MarkerDetectorOptions changed = base;
  variant(&changed);
  auto a = MarkerDetector::Create(base), b = MarkerDetector::Create(changed);
  EXPECT_TRUE(a.ok() && b.ok());
  if (!a.ok() || !b.ok()) return {};
  ChainComparison out;
  for (int f = 0; f < frames; ++f)
    for (size_t ci = 0; ci < scene->cameras.size(); ++ci) {
      const sim::RenderedView view = renderer.Render(static_cast<int>(ci), f * 11);
      const Camera* camera = &scene->cameras[ci].camera;
      ScoreSizes(view, (*a)->Detect(view.image, camera), &out.base);
      const auto dets = (*b)->Detect(view.image, camera);
      ScoreSizes(view, dets, &out.variant);
      if (each) each(view, camera, dets);
    }
  out.variant_fits = (*b)->model_fits();
  out.variant_declined = (*b)->model_fits_declined();
  return out;
}

// Sharpening (the ISP's unsharp mask, RenderOptions::sharpen, of 1 px on the recorded values)
// gives the PSF a negative lobe that no single Gaussian has: the model fit's markers come out
// ~0.3 % large. psf_shape fits a second Gaussian of free width and weight, which holds the
// unsharp mask's wider negative one; the same fit must keep unsharpened markers' size too.
TEST(MarkerModelFit, ThePsfShapeKeepsSharpenedMarkersTheirSize) {
  struct Chain {
    const char* name;
    double sigma, sharpen;
  };
  for (const Chain ch :
       {Chain{"sharpen 1, sigma 0.8", 0.8, 1.0}, Chain{"sharpen 0.5, sigma 1.1", 1.1, 0.5},
        Chain{"no sharpening, sigma 0.8", 0.8, 0.0}}) {
    MarkerDetectorOptions o;
    o.rescue_clear = ch.sigma > 1.0;  // keeps markers at that blur
    const ChainComparison c = CompareOnChain(
        [&](sim::RenderOptions* r) { r->blur_sigma_px = ch.sigma, r->sharpen = ch.sharpen; }, o,
        [](MarkerDetectorOptions* x) { x->model.psf_shape = true; }, 10);
    ASSERT_GT(c.variant.found, 40) << ch.name;
    EXPECT_LE(c.variant_declined, c.variant_fits / 50) << ch.name;
    std::printf(
        "%s: one Gaussian %d markers, size %+.3f %%, RMS %.3f px; psf_shape %d, %+.3f %%, "
        "RMS %.3f px\n",
        ch.name, c.base.found, c.BasePercent(), c.BaseRms(), c.variant.found, c.VariantPercent(),
        c.VariantRms());
    // Measured 2026-12-25 (one Gaussian / psf_shape): see docs/benchmarks.md. The bound is the
    // one above (3 x a mean's sampling spread).
    EXPECT_LE(std::abs(c.VariantPercent()), 0.15) << ch.name;
    EXPECT_LE(c.VariantRms(), 0.07) << ch.name;
  }
}

// Motion blur (a 3 px streak, RenderOptions::motion_blur_px) elongates the PSF along one
// direction, which no round Gaussian holds: the corners scatter twice as far (and a sweep's
// markers come out ~0.1 % small). psf_oriented fits the covariance's traceless part too; in two
// directions, and without motion it must keep the size and find the PSF round. Per chain: the
// size with and without it, and on a few markers the fitted major axis (motion's direction,
// modulo 180 deg) and elongation.
TEST(MarkerModelFit, TheOrientedPsfKeepsMotionBlurredMarkersTheirSize) {
  struct Chain {
    const char* name;
    double motion, deg;
  };
  for (const Chain ch :
       {Chain{"motion 3 px at 30 deg", 3.0, 30.0}, Chain{"motion 3 px at 115 deg", 3.0, 115.0},
        Chain{"no motion", 0.0, 0.0}}) {
    MarkerDetectorOptions o;
    o.rescue_rejected = true;  // the offline default: markers at this blur
    o.model.psf_shape = true;
    MarkerModelFitOptions oriented = o.model;
    oriented.psf_oriented = true;
    const std::vector<MarkerBits> bits = DictionaryBits(*DictionaryIdFromName("DICT_4X4_50"));
    MarkerModelFitScratch sc;
    double axis_off = 0.0, elongation = 0.0;
    int axes = 0;
    const ChainComparison c = CompareOnChain(
        [&](sim::RenderOptions* r) { r->motion_blur_px = ch.motion, r->motion_blur_deg = ch.deg; },
        o, [](MarkerDetectorOptions* x) { x->model.psf_oriented = true; }, 8,
        [&](const sim::RenderedView& view, const Camera* camera,
            const std::vector<MarkerObservation>& dets) {
          for (const auto& d : dets) {
            if (d.id < 0 || d.id >= static_cast<int>(bits.size()) || axes >= 40) continue;
            auto corners = d.corners;
            MarkerModelFitSummary s;
            if (!FitMarkerModel(view.image, camera, bits[d.id], nullptr, oriented, &sc, &corners,
                                &s))
              continue;
            const double off = std::remainder(s.psf_major_axis_deg - ch.deg, 180.0);
            axis_off = std::max(axis_off, std::abs(off));
            elongation += s.psf_elongation;
            ++axes;
          }
        });
    ASSERT_GT(c.variant.found, 40) << ch.name;
    ASSERT_GT(axes, 20) << ch.name;
    EXPECT_LE(c.variant_declined, c.variant_fits / 50) << ch.name;
    elongation /= axes;
    std::printf(
        "%s: round %d markers, size %+.3f %%, RMS %.3f px; oriented %d, %+.3f %%, RMS %.3f px, "
        "elongation %.2f, axis off by <= %.1f deg\n",
        ch.name, c.base.found, c.BasePercent(), c.BaseRms(), c.variant.found, c.VariantPercent(),
        c.VariantRms(), elongation, axis_off);
    // Measured 2026-12-25: see docs/benchmarks.md. Bounds as above (3 x a mean's spread).
    EXPECT_LE(std::abs(c.VariantPercent()), 0.15) << ch.name;
    EXPECT_LE(c.VariantRms(), 0.07) << ch.name;
    if (ch.motion > 0.0) {
      // A 3 px box on sigma 0.8: variances 0.64 + 0.75 and 0.64, sqrt(ratio) 1.47.
      EXPECT_GT(elongation, 1.3) << ch.name;
      EXPECT_LE(axis_off, 15.0) << ch.name;
    } else {
      EXPECT_LT(elongation, 1.15) << ch.name;
    }
  }
}

// Images recorded through a tone curve (RenderOptions::gamma, shoulder; not linearised, no
// --response-gamma) bend each edge's profile, which no PSF holds: fit_response fits the
// response's exponent per marker. Per chain: the size without and with it.
TEST(MarkerModelFit, TheFittedResponseKeepsUnlinearisedMarkersTheirSize) {
  struct Chain {
    const char* name;
    double gamma, shoulder, sigma;
  };
  for (const Chain ch :
       {Chain{"gamma 1.8", 1.8, 0.0, 0.8}, Chain{"gamma 2.2, sigma 1.1", 2.2, 0.0, 1.1},
        Chain{"gamma 2.2 + shoulder 0.3", 2.2, 0.3, 0.8}, Chain{"linear", 1.0, 0.0, 0.8}}) {
    MarkerDetectorOptions o;
    o.rescue_rejected = true;
    o.model.psf_shape = true;
    const ChainComparison c = CompareOnChain(
        [&](sim::RenderOptions* r) {
          r->gamma = ch.gamma, r->shoulder = ch.shoulder, r->blur_sigma_px = ch.sigma;
        },
        o, [](MarkerDetectorOptions* x) { x->model.fit_response = true; }, 8);
    ASSERT_GT(c.variant.found, 40) << ch.name;
    EXPECT_LE(c.variant_declined, c.variant_fits / 50) << ch.name;
    std::printf(
        "%s: without %d markers, size %+.3f %%, RMS %.3f px; fit_response %d, %+.3f %%, RMS "
        "%.3f px\n",
        ch.name, c.base.found, c.BasePercent(), c.BaseRms(), c.variant.found, c.VariantPercent(),
        c.VariantRms());
    EXPECT_LE(std::abs(c.VariantPercent()), 0.15) << ch.name;
    EXPECT_LE(c.VariantRms(), 0.07) << ch.name;
  }
}

}  // namespace
}  // namespace mct

namespace mct {
namespace {

// A real photo (OpenCV's tutorial, ../shared/data/opencv-aruco-photos: six 6X6_250 markers of
// 25-45 px, JPEG): the model fits every marker (none declined) and its corners stay within a
// fraction of a pixel of the edge lines'. The camera sharpened it: one Gaussian fits at its
// lower bound (0.2 px) and 7-10 grey RMS; with psf_shape the wider of the two Gaussians comes out
// with a negative weight (an unsharp mask; fitted 1.0-1.2x the narrower's width) and the
// residual drops to 5-7 grey.
TEST(MarkerModelFit, RealPhotoMarkersAreFittedAndItsSharpeningSeen) {
  const cv::Mat img = cv::imread(MCT_SHARED_DATA "/opencv-aruco-photos/singlemarkersoriginal.jpg",
                                 cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(img.empty());
  MarkerDetectorOptions o;
  o.dictionary = "DICT_6X6_250";
  auto edge = MarkerDetector::Create(o);
  o.model_fit = true;
  auto model = MarkerDetector::Create(o);
  ASSERT_TRUE(edge.ok() && model.ok());
  const auto e = (*edge)->Detect(img), m = (*model)->Detect(img);
  ASSERT_EQ(e.size(), 6u);
  ASSERT_EQ(m.size(), e.size());
  const std::vector<MarkerBits> bits = DictionaryBits(*DictionaryIdFromName("DICT_6X6_250"));
  MarkerModelFitScratch sc;
  MarkerModelFitOptions shaped;
  shaped.psf_shape = true;
  double worst = 0.0;
  for (size_t k = 0; k < e.size(); ++k) {
    ASSERT_EQ(m[k].id, e[k].id);
    for (int i = 0; i < 4; ++i) worst = std::max(worst, (m[k].corners[i] - e[k].corners[i]).norm());
    auto c1 = e[k].corners, c2 = e[k].corners;
    MarkerModelFitSummary one, two;
    EXPECT_TRUE(FitMarkerModel(img, nullptr, bits[e[k].id], nullptr, {}, &sc, &c1, &one));
    EXPECT_TRUE(FitMarkerModel(img, nullptr, bits[e[k].id], nullptr, shaped, &sc, &c2, &two));
    std::printf(
        "id %d: one Gaussian sigma %.2f px, rms %.1f; shaped sigma %.2f, width ratio %.2f, wide "
        "weight %.2f, rms %.1f; corner 0 moved %.3f px from the edge lines\n",
        e[k].id, one.sigma_px, one.rms, two.sigma_px, two.psf_width_ratio, two.psf_wide_weight,
        two.rms, (m[k].corners[0] - e[k].corners[0]).norm());
    EXPECT_LT(two.rms, one.rms) << e[k].id;
    EXPECT_LT(two.psf_wide_weight, 0.0) << e[k].id;  // a negative lobe
  }
  EXPECT_LT(worst, 0.5);
}

}  // namespace
}  // namespace mct

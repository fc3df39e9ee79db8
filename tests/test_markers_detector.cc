// MarkerDetector: ids, options, inverted prints, a real photo, and corner accuracy of the
// edge-line estimator vs OpenCV's refinements on seeded synthetic views of 12-30 px markers.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "tests/support/markers_synth.h"
#include "tests/support/sanitizer.h"

namespace mct {
namespace {

std::unique_ptr<MarkerDetector> MakeDetector(const std::string& dict, CornerRefinement r,
                                             bool inverted = false) {
  MarkerDetectorOptions o;
  o.dictionary = dict;
  o.refinement = r;
  o.inverted = inverted;
  auto det = MarkerDetector::Create(o);
  EXPECT_TRUE(det.ok()) << (det.ok() ? "" : det.error().message);
  return det.ok() ? std::move(det.value()) : nullptr;
}

// Three markers of 4X4_50 at known places in one image.
std::vector<test::SynthMarker> ThreeMarkers() {
  std::vector<test::SynthMarker> m(3);
  const int ids[3] = {7, 3, 21};
  const double x0[3] = {20, 80, 140};
  for (int j = 0; j < 3; ++j) {
    m[j].id = ids[j];
    const double s = 30.0 + 4 * j;
    m[j].corners = {Eigen::Vector2d(x0[j], 30), Eigen::Vector2d(x0[j] + s, 32),
                    Eigen::Vector2d(x0[j] + s + 1, 30 + s), Eigen::Vector2d(x0[j] - 2, 28 + s)};
  }
  return m;
}

TEST(MarkerDetector, DetectsIdsSortedWithAccurateCorners) {
  test::SynthOptions so;
  so.width = 200;
  so.height = 100;
  const auto truth = ThreeMarkers();
  const cv::Mat img = RenderSynthMarkers(*DictionaryIdFromName("4X4_50"), truth, so, 1);
  for (CornerRefinement r : {CornerRefinement::kEdgeLines, CornerRefinement::kSubpix,
                             CornerRefinement::kContour, CornerRefinement::kNone}) {
    auto det = MakeDetector("DICT_4X4_50", r);
    const auto obs = det->Detect(img);
    ASSERT_EQ(obs.size(), 3u);
    EXPECT_EQ(obs[0].id, 3);
    EXPECT_EQ(obs[1].id, 7);
    EXPECT_EQ(obs[2].id, 21);
    for (const auto& o : obs) {
      const auto& t = std::find_if(truth.begin(), truth.end(), [&](const test::SynthMarker& m) {
                        return m.id == o.id;
                      })->corners;
      // OpenCV's unrefined corners are contour pixels, up to ~1 px inside.
      const double tol = r == CornerRefinement::kNone        ? 1.5
                         : r == CornerRefinement::kEdgeLines ? 0.3
                                                             : 1.0;
      for (int i = 0; i < 4; ++i) EXPECT_LT((o.corners[i] - t[i]).norm(), tol) << o.id << " " << i;
    }
  }
}

TEST(MarkerDetector, OptionsAreValidated) {
  MarkerDetectorOptions o;
  o.dictionary = "DICT_9X9_7";
  auto det = MarkerDetector::Create(o);
  ASSERT_FALSE(det.ok());
  EXPECT_NE(det.error().message.find("DICT_9X9_7"), std::string::npos) << det.error().message;
  o.dictionary = "6X6_250";
  o.min_perimeter_rate = 0.0;
  EXPECT_FALSE(MarkerDetector::Create(o).ok());
  o.min_perimeter_rate = 0.03;
  o.edge_lines.sample_spacing_px = 0.0;
  EXPECT_FALSE(MarkerDetector::Create(o).ok());
  o.edge_lines = EdgeLineOptions();
  EXPECT_TRUE(MarkerDetector::Create(o).ok());
  o.threshold_window_min = 15;
  o.threshold_window_max = 13;
  det = MarkerDetector::Create(o);
  ASSERT_FALSE(det.ok());
  EXPECT_NE(det.error().message.find("threshold windows"), std::string::npos);
  o.threshold_window_min = 13;  // one window (the daemon's background search)
  EXPECT_TRUE(MarkerDetector::Create(o).ok());
  EXPECT_EQ(CornerRefinementFromName("edge-lines"), CornerRefinement::kEdgeLines);
  EXPECT_EQ(CornerRefinementFromName("subpix"), CornerRefinement::kSubpix);
  EXPECT_EQ(CornerRefinementFromName("contour"), CornerRefinement::kContour);
  EXPECT_EQ(CornerRefinementFromName("none"), CornerRefinement::kNone);
  EXPECT_FALSE(CornerRefinementFromName("apriltag").has_value());
}

TEST(MarkerDetector, InvertedMarkersNeedTheOption) {
  test::SynthOptions so;
  so.width = 200;
  so.height = 100;
  so.inverted = true;
  so.background = 200;
  const auto truth = ThreeMarkers();
  const cv::Mat img = RenderSynthMarkers(*DictionaryIdFromName("4X4_50"), truth, so, 2);
  EXPECT_TRUE(MakeDetector("4X4_50", CornerRefinement::kEdgeLines)->Detect(img).empty());
  auto det = MakeDetector("4X4_50", CornerRefinement::kEdgeLines, true);
  const auto obs = det->Detect(img);
  ASSERT_EQ(obs.size(), 3u);
  EXPECT_EQ(det->edge_line_fallbacks(), 0);
  for (const auto& o : obs) {
    const auto& t = std::find_if(truth.begin(), truth.end(), [&](const test::SynthMarker& m) {
                      return m.id == o.id;
                    })->corners;
    for (int i = 0; i < 4; ++i) EXPECT_LT((o.corners[i] - t[i]).norm(), 0.3) << o.id << " " << i;
  }
}

TEST(MarkerDetector, RealPhotoMatchesOpenCvTutorial) {
  // One literal, not std::string + "...": gcc 12 at -O2 reports a false -Warray-bounds in the
  // inlined operator+ here when the standard headers come from the precompiled header.
  const cv::Mat img = cv::imread(MCT_SHARED_DATA "/opencv-aruco-photos/singlemarkersoriginal.jpg",
                                 cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(img.empty());
  struct Expected {
    int id;
    double c[8];
  };
  // From the folder's README (OpenCV's own tutorial test), order c0..c3.
  const std::vector<Expected> expected = {{23, {298, 185, 334, 186, 335, 212, 297, 211}},
                                          {40, {359, 310, 404, 310, 410, 350, 362, 350}},
                                          {62, {233, 273, 190, 273, 196, 241, 237, 241}},
                                          {98, {427, 255, 469, 256, 477, 289, 434, 288}},
                                          {124, {425, 163, 430, 186, 394, 186, 390, 162}},
                                          {203, {195, 155, 230, 155, 227, 178, 190, 178}}};
  // The README corners are OpenCV's integer contour corners, up to ~1 px inside the true edges;
  // ours are at the edges and still within 1 px of them.
  for (CornerRefinement r : {CornerRefinement::kEdgeLines}) {
    auto det = MakeDetector("DICT_6X6_250", r);
    const auto obs = det->Detect(img);
    ASSERT_EQ(obs.size(), expected.size());
    for (size_t k = 0; k < obs.size(); ++k) {
      EXPECT_EQ(obs[k].id, expected[k].id);
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector2d e(expected[k].c[2 * i], expected[k].c[2 * i + 1]);
        EXPECT_LT((obs[k].corners[i] - e).norm(), 1.0) << obs[k].id << " c" << i;
      }
    }
    EXPECT_EQ(det->edge_line_fallbacks(), 0);
  }
}

struct Accuracy {
  test::CornerErrorStats stats;
  int missed = 0;
  int fallbacks = 0;
  double us_per_marker = 0.0;
};

// Seeded random views of one 4X4_50 marker of 12-30 px, tilt up to 65 deg.
Accuracy MeasureSynthetic(const MarkerDetectorOptions& o, int views, double max_tilt_deg = 65.0) {
  auto det = MarkerDetector::Create(o);
  const int dict_id = *DictionaryIdFromName(o.dictionary);
  const int dict_size = GetDictionary(dict_id)->bytesList.rows;
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> inward, errors;
  Accuracy acc;
  double seconds = 0.0;
  test::SynthOptions so;
  so.width = so.height = 64;
  for (int v = 0; v < views; ++v) {
    test::SynthMarker m;
    m.id = static_cast<int>(u(rng) * dict_size);
    const double side = 12.0 + 18.0 * u(rng);
    m.corners = test::RandomMarkerQuad(rng, Eigen::Vector2d(31.5 + 2 * u(rng), 31.5 + 2 * u(rng)),
                                       side, max_tilt_deg);
    const cv::Mat img = RenderSynthMarkers(dict_id, {m}, so, 100 + v);
    if (const char* dump = std::getenv("MCT_DUMP_VIEW"); dump && std::atoi(dump) == v) {
      cv::Mat big;
      cv::resize(img, big, cv::Size(), 8, 8, cv::INTER_NEAREST);
      cv::imwrite("/tmp/markers_view.png", big);
      for (int i = 0; i < 4; ++i)
        std::printf("true c%d %.2f %.2f\n", i, m.corners[i].x(), m.corners[i].y());
    }
    const auto t0 = std::chrono::steady_clock::now();
    const auto obs = (*det)->Detect(img);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (obs.size() != 1 || obs[0].id != m.id) {
      ++acc.missed;
      continue;
    }
    test::AccumulateCornerErrors(m.corners, obs[0].corners, &inward, &errors);
    if (const char* dump = std::getenv("MCT_DUMP_VIEW"); dump && std::atoi(dump) == v)
      for (int i = 0; i < 4; ++i)
        std::printf("det c%d %.2f %.2f\n", i, obs[0].corners[i].x(), obs[0].corners[i].y());
    if (std::getenv("MCT_DUMP_ERRORS"))
      std::printf("view %d side %.1f err %.3f %.3f %.3f %.3f\n", v, side, errors.end()[-4],
                  errors.end()[-3], errors.end()[-2], errors.end()[-1]);
  }
  acc.stats = test::SummariseCornerErrors(inward, errors);
  acc.fallbacks = (*det)->edge_line_fallbacks();
  acc.us_per_marker = 1e6 * seconds / std::max(1, acc.stats.markers);
  return acc;
}

void Print(const char* name, const Accuracy& a) {
  std::printf(
      "%-22s markers %4d missed %3d fallbacks %3d  inward %+.3f px  rms %.3f px  p95 %.3f"
      " px  %.0f us/detect\n",
      name, a.stats.markers, a.missed, a.fallbacks, a.stats.mean_inward_px, a.stats.rms_px,
      a.stats.p95_px, a.us_per_marker);
}

MarkerDetectorOptions Options(CornerRefinement r, const std::string& dict = "4X4_50") {
  MarkerDetectorOptions o;
  o.dictionary = dict;
  o.refinement = r;
  return o;
}

TEST(MarkerDetector, EdgeLinesAreUnbiasedAndBeatOpenCvSubpix) {
  const int views = 150;
  const Accuracy ours = MeasureSynthetic(Options(CornerRefinement::kEdgeLines), views);
  const Accuracy subpix = MeasureSynthetic(Options(CornerRefinement::kSubpix), views);
  const Accuracy contour = MeasureSynthetic(Options(CornerRefinement::kContour), views);
  const Accuracy none = MeasureSynthetic(Options(CornerRefinement::kNone), views);
  Print("edge-lines", ours);
  Print("opencv subpix", subpix);
  Print("opencv contour", contour);
  Print("opencv none", none);
  EXPECT_EQ(ours.stats.markers, none.stats.markers);  // refinement never loses a detection
  EXPECT_GE(ours.stats.markers, views * 2 / 3);
  EXPECT_LE(ours.fallbacks, views / 50);
  EXPECT_LE(std::abs(ours.stats.mean_inward_px), 0.05);
  EXPECT_LE(ours.stats.rms_px, 0.25);
  // Why ours is the default: OpenCV's refinements are biased and less accurate.
  EXPECT_GT(subpix.stats.rms_px, ours.stats.rms_px);
  EXPECT_GT(std::abs(contour.stats.mean_inward_px), 0.1);
}

// Close-packed small markers: grids of 10-15 px 4X4_50 markers 0.6 side apart (their quiet zones
// nearly touch), slightly turned and sheared. OpenCV 4.6's close-candidate filter
// (minMarkerDistanceRate 0.05) and 4 samples per module lost many of these; every placed marker
// must be found once with its own id and corners, and nothing else reported.
struct GridRecall {
  int placed = 0, found = 0, wrong = 0, opencv_found = 0, opencv_wrong = 0;
};

int CountMatches(const std::vector<test::SynthMarker>& truth,
                 const std::vector<MarkerObservation>& det, int* wrong) {
  int found = 0;
  std::vector<char> used(truth.size(), 0);
  for (const auto& o : det) {
    bool hit = false;
    for (size_t t = 0; t < truth.size() && !hit; ++t) {
      if (used[t] || truth[t].id != o.id) continue;
      double worst = 0.0;
      for (int i = 0; i < 4; ++i)
        worst = std::max(worst, (o.corners[i] - truth[t].corners[i]).norm());
      if (worst <= 1.5) {
        hit = true;
        used[t] = 1;
      }
    }
    if (hit) {
      ++found;
      continue;
    }
    ++*wrong;
    if (std::getenv("MCT_DUMP_GRID"))
      std::printf("wrong: id %d c0 %.2f %.2f (truth %.2f %.2f)\n", o.id, o.corners[0].x(),
                  o.corners[0].y(),
                  o.id < static_cast<int>(truth.size()) ? truth[o.id].corners[0].x() : -1.0,
                  o.id < static_cast<int>(truth.size()) ? truth[o.id].corners[0].y() : -1.0);
  }
  return found;
}

// One image: a 10 x 5 grid of tiles, each rendered alone (RenderSynthMarkers warps its whole
// canvas per marker: a 320 x 240 image of 50 markers took ~1 s at 8x) and pasted in.
cv::Mat RenderGrid(int dict_id, double side, std::mt19937_64& rng, uint64_t seed,
                   std::vector<test::SynthMarker>* grid) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int tile = static_cast<int>(std::ceil(1.6 * side)), cols = 10, rows = 5, border = 12;
  test::SynthOptions so;
  so.width = so.height = tile;
  cv::Mat img(rows * tile + 2 * border, cols * tile + 2 * border, CV_8U, cv::Scalar(so.background));
  for (int k = 0; k < rows * cols; ++k) {
    test::SynthMarker m;
    m.id = k;
    // Turned by up to +-8 deg and sheared a little (corners +-0.15 side), centred +-0.5 px.
    const double a = (u(rng) - 0.5) * 16.0 * M_PI / 180.0;
    const Eigen::Rotation2Dd rot(a);
    const Eigen::Vector2d centre(0.5 * (tile - 1) + u(rng) - 0.5, 0.5 * (tile - 1) + u(rng) - 0.5);
    const Eigen::Vector2d half[4] = {{-0.5, -0.5}, {0.5, -0.5}, {0.5, 0.5}, {-0.5, 0.5}};
    for (int i = 0; i < 4; ++i)
      m.corners[i] =
          centre + side * (rot * half[i] + 0.15 * Eigen::Vector2d(u(rng) - 0.5, u(rng) - 0.5));
    const cv::Point origin(border + (k % cols) * tile, border + (k / cols) * tile);
    RenderSynthMarkers(dict_id, {m}, so, seed + k)
        .copyTo(img(cv::Rect(origin, cv::Size(tile, tile))));
    for (auto& c : m.corners) c += Eigen::Vector2d(origin.x, origin.y);
    grid->push_back(m);
  }
  return img;
}

GridRecall MeasureGrid(const MarkerDetector& det, int images,
                       const std::string& dict_name = "4X4_50", double min_side = 10.0) {
  GridRecall r;
  const int dict_id = *DictionaryIdFromName(dict_name);
  const cv::Ptr<cv::aruco::Dictionary> dict = GetDictionary(dict_id);
  const cv::Ptr<cv::aruco::DetectorParameters> defaults = cv::aruco::DetectorParameters::create();
  std::mt19937_64 rng(77);
  for (int k = 0; k < images; ++k) {
    std::vector<test::SynthMarker> grid;
    const cv::Mat img = RenderGrid(dict_id, min_side + 5.0 * k / std::max(1, images - 1), rng,
                                   500 + 100 * k, &grid);
    if (std::getenv("MCT_DUMP_GRID"))
      cv::imwrite("/tmp/markers_grid" + std::to_string(k) + ".png", img);
    r.placed += static_cast<int>(grid.size());
    r.found += CountMatches(grid, det.Detect(img), &r.wrong);
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, dict, corners, ids, defaults);
    std::vector<MarkerObservation> cv_obs(ids.size());
    for (size_t j = 0; j < ids.size(); ++j) {
      cv_obs[j].id = ids[j];
      for (int i = 0; i < 4; ++i) cv_obs[j].corners[i] = {corners[j][i].x, corners[j][i].y};
    }
    r.opencv_found += CountMatches(grid, cv_obs, &r.opencv_wrong);
  }
  return r;
}

TEST(MarkerDetector, FindsClosePackedSmallMarkers) {
  const auto det = MakeDetector("4X4_50", CornerRefinement::kEdgeLines);
  const GridRecall r = MeasureGrid(*det, 4);
  std::printf(
      "close-packed 10-15 px: placed %d, ours found %d wrong %d, opencv 4.6 defaults found "
      "%d wrong %d; overlaps merged %d, unverified dropped %d\n",
      r.placed, r.found, r.wrong, r.opencv_found, r.opencv_wrong, det->overlaps_merged(),
      det->unverified_dropped());
  // Measured (2026-12-23): ours 101 of 200 (119 with pixels_per_module 8), OpenCV 4.6 defaults
  // (the close-candidate filter this detector used before) 80, PyPI OpenCV 5.0 set up for small
  // markers 121 distinct ids (an upper bound of its true positives), 5.0 defaults 81.
  EXPECT_GE(r.found, r.placed * 45 / 100);
  EXPECT_GE(r.found, r.opencv_found + r.placed / 20);
  EXPECT_LE(r.wrong, r.opencv_wrong);  // duplicates, wrong ids and misplaced quads
}

// The candidates OpenCV 4.6 fails to decode on the same grids (4 px per module, nearest
// neighbour, no cell margin), read again from their module centres (rescue_rejected): measured
// (2026-12-24) 169 of 200 with no wrong detection, against 101 without (175 since the rescue
// also verifies within OpenCV's decoding allowance). Corners within 1.5 px
// (CountMatches); the edge-line fit and the tracked-marker verification run on every one.
TEST(MarkerDetector, RescuedCandidatesFindMoreClosePackedSmallMarkers) {
  MarkerDetectorOptions o = Options(CornerRefinement::kEdgeLines);
  o.rescue_rejected = true;
  auto rescue = MarkerDetector::Create(o);
  ASSERT_TRUE(rescue.ok());
  const auto plain = MakeDetector("4X4_50", CornerRefinement::kEdgeLines);
  const GridRecall on = MeasureGrid(**rescue, 4);
  const GridRecall off = MeasureGrid(*plain, 4);
  std::printf("close-packed 10-15 px: rescue on %d (wrong %d, rescued %d), off %d (wrong %d)\n",
              on.found, on.wrong, (*rescue)->rejected_rescued(), off.found, off.wrong);
  EXPECT_EQ(plain->rejected_rescued(), 0);
  EXPECT_GE(on.found, off.found + on.placed / 5);
  EXPECT_GE((*rescue)->rejected_rescued(), on.found - off.found);
  EXPECT_LE(on.wrong, off.wrong);
}

// 8 x 8-module markers (6X6_250) of 13-18 px on the same grids: at 1.6-2.3 px per module under
// the blur an isolated module reads wrong at 5 bilinear samples even at the exact corners, so a
// rescued quad with 2-5 modules off at its fitted corners is kept when that is within OpenCV's
// own decoding allowance (border / inner modules off, RescueVerifies) and no other id fits
// better. Measured (2026-12-24): rescue on 172 of 200 (22 within the allowance), without the
// allowance 150, rescue off 131 (OpenCV 4.6 defaults 98); no wrong detection in any.
TEST(MarkerDetector, RescuedSixBySixMarkersVerifyWithinOpenCvsAllowance) {
  MarkerDetectorOptions o = Options(CornerRefinement::kEdgeLines, "6X6_250");
  o.rescue_rejected = true;
  auto rescue = MarkerDetector::Create(o);
  ASSERT_TRUE(rescue.ok());
  const auto plain = MakeDetector("6X6_250", CornerRefinement::kEdgeLines);
  const GridRecall on = MeasureGrid(**rescue, 4, "6X6_250", 13.0);
  const GridRecall off = MeasureGrid(*plain, 4, "6X6_250", 13.0);
  std::printf(
      "close-packed 13-18 px 6X6_250: rescue on %d (wrong %d, rescued %d, %d within the "
      "allowance), off %d (wrong %d), opencv 4.6 defaults %d\n",
      on.found, on.wrong, (*rescue)->rejected_rescued(), (*rescue)->rescued_within_allowance(),
      off.found, off.wrong, off.opencv_found);
  EXPECT_EQ(plain->rescued_within_allowance(), 0);
  EXPECT_GE((*rescue)->rescued_within_allowance(), on.placed / 20);
  EXPECT_GE(on.found, off.found + on.placed * 3 / 20);  // without the allowance: 150 < 161
  EXPECT_LE(on.wrong, off.wrong);
}

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// OpenCV 4.6 ships its AprilTag dictionaries with maxCorrectionBits 0: one wrong bit (blur on
// ~2 px modules) rejects the marker. GetDictionary restores what each dictionary's minimum
// distance allows (OpenCV 4.7+'s values); the ArUco families keep theirs.
TEST(MarkerDetector, AprilTagMarkersWithOneWrongBitAreCorrected) {
  const std::vector<std::pair<std::string, int>> expected = {
      {"APRILTAG_16h5", 2},  {"APRILTAG_25h9", 4}, {"APRILTAG_36h10", 4},
      {"APRILTAG_36h11", 5}, {"4X4_50", 1},        {"6X6_250", 5}};
  for (const auto& [name, bits] : expected)
    EXPECT_EQ(GetDictionary(*DictionaryIdFromName(name))->maxCorrectionBits, bits) << name;
  // One 36h11 marker, 8 x 7.5 px modules, axis-aligned; one inner module painted over.
  test::SynthOptions so;
  so.width = so.height = 100;
  const int dict = *DictionaryIdFromName("APRILTAG_36h11");
  test::SynthMarker m;
  m.id = 5;
  m.corners = {Eigen::Vector2d(20, 20), Eigen::Vector2d(80, 20), Eigen::Vector2d(80, 80),
               Eigen::Vector2d(20, 80)};
  cv::Mat img = RenderSynthMarkers(dict, {m}, so, 3);
  const cv::Rect cell(20 + 3 * 7.5 + 1, 20 + 2 * 7.5 + 1, 6, 6);  // row 2, column 3
  const bool was_dark = img.at<unsigned char>(cell.y + 3, cell.x + 3) < 125;
  img(cell).setTo(was_dark ? so.white : so.black);
  auto ids_found = [&](const cv::Ptr<cv::aruco::Dictionary>& d) {
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(img, d, corners, ids);
    return ids;
  };
  cv::Ptr<cv::aruco::Dictionary> as_shipped = GetDictionary(dict);
  as_shipped->maxCorrectionBits = 0;
  EXPECT_TRUE(ids_found(as_shipped).empty());  // the flipped module is what rejects it
  EXPECT_EQ(ids_found(GetDictionary(dict)), std::vector<int>{5});
  const auto obs = MakeDetector("DICT_APRILTAG_36h11", CornerRefinement::kEdgeLines)->Detect(img);
  ASSERT_EQ(obs.size(), 1u);
  EXPECT_EQ(obs[0].id, 5);
  for (int i = 0; i < 4; ++i) EXPECT_LT((obs[0].corners[i] - m.corners[i]).norm(), 0.3) << i;
}

TEST(MarkerDetector, EdgeLineRefinementIsFastAndAllocationFree) {
  test::SynthOptions so;
  so.width = so.height = 64;
  std::mt19937_64 rng(5);
  test::SynthMarker m;
  m.id = 9;
  m.corners = test::RandomMarkerQuad(rng, Eigen::Vector2d(32, 32), 28.0, 40.0);
  const cv::Mat img = RenderSynthMarkers(*DictionaryIdFromName("4X4_50"), {m}, so, 3);
  EdgeLineOptions o;
  EdgeLineScratch scratch;
  std::array<Eigen::Vector2d, 4> start = m.corners;
  for (auto& c : start) c += Eigen::Vector2d(0.6, -0.5);  // like OpenCV's unrefined corners
  std::array<Eigen::Vector2d, 4> c = start;
  ASSERT_TRUE(RefineCornersEdgeLines(img, nullptr, nullptr, o, &scratch, &c));
  const size_t capacity = scratch.profiles.capacity();
  const int reps = 2000;
  // Thread CPU time: the shared test machine is often oversubscribed.
  const double t0 = ThreadCpuSeconds();
  for (int r = 0; r < reps; ++r) {
    c = start;
    ASSERT_TRUE(RefineCornersEdgeLines(img, nullptr, nullptr, o, &scratch, &c));
  }
  const double us = 1e6 * (ThreadCpuSeconds() - t0) / reps;
  std::printf("edge-line refinement of a 28 px marker: %.1f us CPU\n", us);
  EXPECT_EQ(scratch.profiles.capacity(), capacity);  // buffers reused, not regrown
  // Target < 50 us (optimised build); margin for a debug build; scaled in a sanitizer stage.
  EXPECT_LT(us, 100.0 * testing::SanitizerTimeScale());
  for (int i = 0; i < 4; ++i) EXPECT_LT((c[i] - m.corners[i]).norm(), 0.25);
}

// Design measurements (not asserted beyond sanity): locators and the marker-bits preference.
TEST(MarkerDetector, EdgeLineVariants) {
  const int views = 150;
  for (const char* dict : {"4X4_50", "6X6_250"}) {
    for (int variant = 0; variant < 3; ++variant) {
      MarkerDetectorOptions o = Options(CornerRefinement::kEdgeLines, dict);
      o.edge_lines.use_marker_bits = variant != 1;
      if (variant == 2) o.edge_lines.locator = EdgeLocator::kGradientPeak;
      const Accuracy a = MeasureSynthetic(o, views);
      const std::string name = std::string(dict) + (variant == 0   ? " half+bits"
                                                    : variant == 1 ? " half"
                                                                   : " grad+bits");
      Print(name.c_str(), a);
      EXPECT_LT(a.stats.rms_px, 0.6);
    }
  }
}

}  // namespace
}  // namespace mct

// Recall under optical blur (issue 9 item 1): the paper replica at 1.3 m (4 cm markers, 12-20 px,
// 2-3 px modules) rendered with a wider Gaussian blur than the preset's 0.8 px. OpenCV 4.6 finds
// the candidates but its decoding (nearest-neighbour 4 px cells, no cell margin) rejects most of
// them; MarkerDetectorOptions::rescue_clear reads them again from their module centres and keeps
// those whose edge-line levels are measured clear. Truth: the
// renderer's projected corners; a detection is true when its id matches a visible marker and
// all four corners lie within 1.5 px of it.
#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/aruco.hpp>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "core/markers/detector.h"
#include "core/markers/dictionary.h"
#include "tests/support/sim_util.h"

namespace mct {
namespace {

struct BlurRecall {
  int visible = 0, found = 0, wrong = 0;
  double size_error = 0.0;  // mean relative side-length error of the true detections
};

void Score(const sim::RenderedView& view, const std::vector<MarkerObservation>& dets,
           BlurRecall* r) {
  r->visible += static_cast<int>(view.visible.size());
  for (const auto& o : dets) {
    double relative = 0.0;
    if (sim::testing::MatchTruth(view.visible, o, 1.5, &relative)) {
      ++r->found;
      r->size_error += relative;
    } else {
      ++r->wrong;
    }
  }
}

// OpenCV 4.6 set up as PyPI OpenCV 5.0 is for small markers (8 px per module, threshold windows
// 3..23 step 4, perimeter rate 0.02), unrefined corners.
std::vector<MarkerObservation> OpenCvSmallSetUp(const cv::Mat& image,
                                                const cv::Ptr<cv::aruco::Dictionary>& dict) {
  auto p = cv::aruco::DetectorParameters::create();
  p->perspectiveRemovePixelPerCell = 8;
  p->adaptiveThreshWinSizeStep = 4;
  p->minMarkerPerimeterRate = 0.02;
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(image, dict, corners, ids, p);
  std::vector<MarkerObservation> out(ids.size());
  for (size_t j = 0; j < ids.size(); ++j) {
    out[j].id = ids[j];
    for (int i = 0; i < 4; ++i) out[j].corners[i] = {corners[j][i].x, corners[j][i].y};
  }
  return out;
}

TEST(MarkerBlur, BlurredSmallMarkersAreRescuedWhereTheLevelsAreClear) {
  for (const double sigma : {1.1, 1.3}) {
    auto scene = sim::MakePreset("paper-r1.3", 5);
    ASSERT_TRUE(scene.ok());
    scene->render.blur_sigma_px = sigma;
    const sim::Renderer renderer(*scene);
    MarkerDetectorOptions o;
    o.dictionary = scene->dictionary;
    o.rescue_clear = true;
    auto ours = MarkerDetector::Create(o);
    o.rescue_clear = false;  // the default: OpenCV 4.6's decoding alone
    auto before = MarkerDetector::Create(o);
    ASSERT_TRUE(ours.ok() && before.ok());
    const auto dict = GetDictionary(*DictionaryIdFromName(scene->dictionary));
    BlurRecall now, old, opencv;
    for (int f = 0; f < 12; ++f)
      for (size_t ci = 0; ci < scene->cameras.size(); ++ci) {
        const sim::RenderedView view = renderer.Render(static_cast<int>(ci), f * 11);
        const Camera* camera = &scene->cameras[ci].camera;
        Score(view, (*ours)->Detect(view.image, camera), &now);
        Score(view, (*before)->Detect(view.image, camera), &old);
        Score(view, OpenCvSmallSetUp(view.image, dict), &opencv);
      }
    for (BlurRecall* r : {&now, &old, &opencv}) r->size_error /= std::max(1, r->found);
    std::printf(
        "blur %.1f px: visible %d, rescue_clear %d (wrong %d, size %+.3f %%), default %d "
        "(wrong %d, size %+.3f %%), OpenCV 4.6 small set-up %d\n",
        sigma, now.visible, now.found, now.wrong, 100 * now.size_error, old.found, old.wrong,
        100 * old.size_error, opencv.found);
    EXPECT_GE(now.found, 2 * old.found + 5) << sigma;
    EXPECT_GE(now.found, opencv.found) << sigma;
    EXPECT_LE(now.wrong, old.wrong) << sigma;
  }
}

}  // namespace
}  // namespace mct

// Renderer of the simulated rig: exact corners, visibility rules, image/geometry agreement via
// plain OpenCV ArUco detection, determinism and speed.
#include <cstdio>
#include <ctime>

#include <gtest/gtest.h>
#include <opencv2/aruco.hpp>

#include "capture/sim/renderer.h"
#include "core/markers/dictionary.h"
#include "tests/support/sim_util.h"

namespace mct::sim {
namespace {

using testing::MarkerFacing;
using testing::SingleCameraScene;

Scene Preset(const std::string& name, uint64_t seed = 5) {
  auto s = MakePreset(name, seed);
  EXPECT_TRUE(s.ok());
  return std::move(s).value();
}

TEST(SimRender, VisibleCornersAreExactProjections) {
  for (const std::string name : {"paper-r0.9", "fisheye", "box"}) {
    SCOPED_TRACE(name);
    const Scene s = Preset(name);
    const Calibration cal = s.GroundTruthCalibration();
    Renderer r(s);
    int checked = 0;
    for (int f = 0; f < s.num_frames; f += 23) {
      for (size_t c = 0; c < s.cameras.size(); ++c) {
        std::vector<double> angles;
        const auto vis = r.VisibleCorners(static_cast<int>(c), f, &angles);
        ASSERT_EQ(angles.size(), vis.size());
        const Rigid3d camera_from_object =
            cal.cameras[c].rig_from_camera.Inverse() * s.GroundTruthRigFromObject(0, f);
        for (size_t i = 0; i < vis.size(); ++i) {
          const MarkerPlacement* m = cal.objects[0].Find(vis[i].id);
          ASSERT_NE(m, nullptr);
          const Rigid3d camera_from_marker = camera_from_object * m->object_from_marker;
          const auto corners = MarkerCorners(m->size);
          for (int k = 0; k < 4; ++k) {
            const Eigen::Vector3d p = camera_from_marker * corners[k];
            Eigen::Vector2d uv;
            ASSERT_TRUE(ProjectPoint(cal.cameras[c].camera.model,
                                     cal.cameras[c].camera.params.data(), p.data(), uv.data()));
            EXPECT_LT((uv - vis[i].corners[k]).norm(), 1e-9);
            EXPECT_GE(uv.x(), 2.0);
            EXPECT_LE(uv.y(), cal.cameras[c].camera.height - 3.0);
          }
          const Eigen::Vector3d n = camera_from_marker.rotation * Eigen::Vector3d::UnitZ();
          const double cosang = -n.dot(camera_from_marker.translation.normalized());
          EXPECT_NEAR(angles[i], std::acos(cosang) * 180 / M_PI, 1e-9);
          EXPECT_LT(angles[i], 90.0);
          ++checked;
        }
        // Render reports the same visibility as VisibleCorners.
        if (f % 69 == 0) {
          const RenderedView v = r.Render(static_cast<int>(c), f);
          ASSERT_EQ(v.visible.size(), vis.size());
          for (size_t i = 0; i < vis.size(); ++i) EXPECT_EQ(v.visible[i].id, vis[i].id);
          EXPECT_EQ(v.image.type(), CV_8UC1);
          EXPECT_EQ(v.image.cols, s.cameras[c].camera.width);
        }
      }
    }
    EXPECT_GT(checked, 50);
  }
}

// Camera at the origin looking down +z; A faces it at 1 m, B (smaller) sits right behind A,
// C is turned away, D is half behind A (its corners hidden, part of it drawn), E is free.
Scene OcclusionScene() {
  const Eigen::Vector3d toward(0, 0, -1);
  Scene s = SingleCameraScene({
      MarkerFacing(0, 0.10, {0, 0, 1.0}, toward),                          // A
      MarkerFacing(1, 0.05, {0, 0, 1.3}, toward),                          // B hidden
      MarkerFacing(2, 0.08, {0.3, 0.0, 1.0}, Eigen::Vector3d(0.3, 0, 1)),  // C back face
      MarkerFacing(3, 0.10, {0.07, 0.0, 1.2}, toward),                     // D partly hidden
      MarkerFacing(4, 0.08, {-0.3, 0.1, 1.0}, toward),                     // E
  });
  s.render.noise_sigma = 0.0;
  return s;
}

Scene Without(Scene s, int id) {
  auto& ms = s.objects[0].object.markers;
  ms.erase(std::remove_if(ms.begin(), ms.end(), [&](const auto& m) { return m.id == id; }),
           ms.end());
  return s;
}

TEST(SimRender, OccludedAndBackFacingMarkersAreNotVisibleNorDrawn) {
  const Scene s = OcclusionScene();
  const RenderedView v = Renderer(s).Render(0, 0);
  std::vector<int> ids;
  for (const auto& o : v.visible) ids.push_back(o.id);
  EXPECT_EQ(ids, (std::vector<int>{0, 4}));
  // Removing a hidden or back-facing marker leaves the image bit-identical...
  for (int id : {1, 2}) {
    const RenderedView w = Renderer(Without(s, id)).Render(0, 0);
    EXPECT_EQ(cv::norm(v.image, w.image, cv::NORM_INF), 0.0) << "marker " << id << " was drawn";
  }
  // ...while removing a visible or partly visible one changes it.
  for (int id : {0, 3, 4}) {
    const RenderedView w = Renderer(Without(s, id)).Render(0, 0);
    EXPECT_GT(cv::norm(v.image, w.image, cv::NORM_INF), 50.0) << "marker " << id;
  }
  // The nearer marker wins where they overlap: pixels of A's black border stay black.
  const auto& a = v.visible[0];
  const Eigen::Vector2d near_corner = 0.9 * a.corners[1] + 0.1 * a.corners[3];
  EXPECT_LT(v.image.at<uint8_t>(cvRound(near_corner.y()), cvRound(near_corner.x())), 60);
}

TEST(SimRender, MarkersBehindTheCameraAreSkipped) {
  Scene s = SingleCameraScene({MarkerFacing(0, 0.1, {0, 0, 1.0}, {0, 0, -1}),
                               MarkerFacing(1, 0.1, {0, 0, -1.0}, {0, 0, 1}),
                               MarkerFacing(2, 0.1, {0, 0, 0.0}, {0, 0, -1})});  // straddles
  s.render.noise_sigma = 0.0;
  const Renderer r(s);
  const auto vis = r.VisibleCorners(0, 0);
  ASSERT_EQ(vis.size(), 1u);
  EXPECT_EQ(vis[0].id, 0);
  const RenderedView w = Renderer(Without(Without(s, 1), 2)).Render(0, 0);
  EXPECT_EQ(cv::norm(r.Render(0, 0).image, w.image, cv::NORM_INF), 0.0);
}

TEST(SimRender, DeterministicGivenSeedFrameCamera) {
  const Scene s = Preset("paper-r0.7");
  const Renderer a(s), b(s);
  const cv::Mat x = a.Render(2, 40).image, y = b.Render(2, 40).image;
  ASSERT_EQ(x.size(), y.size());
  EXPECT_EQ(cv::norm(x, y, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(x, a.Render(2, 41).image, cv::NORM_INF), 0.0);  // noise differs per frame
  EXPECT_GT(cv::norm(x, a.Render(3, 40).image, cv::NORM_INF), 0.0);
  const Renderer c(Preset("paper-r0.7", 6));
  EXPECT_GT(cv::norm(x, c.Render(2, 40).image, cv::NORM_INF), 0.0);
}

constexpr double kMaxAngle = 45.0;  // deg

// Plain OpenCV detection finds the rendered markers at their exact corners.
void CheckDetection(const std::string& name, double max_err_px, double max_rms_px) {
  const Scene s = Preset(name);
  const Renderer r(s);
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  // The default 11 x 11 window reaches into the inner bits of 15-30 px markers (3-5 px cells).
  params->cornerRefinementWinSize = 2;
  const auto dict = GetDictionary(cv::aruco::DICT_4X4_50);
  int expected = 0, found = 0, false_ids = 0;
  double sq = 0.0, worst = 0.0;
  for (int f = 0; f < s.num_frames; f += 37) {
    for (size_t c = 0; c < s.cameras.size(); ++c) {
      const RenderedView v = r.Render(static_cast<int>(c), f);
      std::vector<int> ids;
      std::vector<std::vector<cv::Point2f>> corners;
      cv::aruco::detectMarkers(v.image, dict, corners, ids, params);
      for (size_t i = 0; i < ids.size(); ++i) {
        const MarkerObservation* gt = nullptr;
        double angle = 0.0;
        for (size_t j = 0; j < v.visible.size(); ++j)
          if (v.visible[j].id == ids[i]) gt = &v.visible[j], angle = v.view_angle_deg[j];
        if (!gt) {
          ++false_ids;
          continue;
        }
        // Beyond ~45-50 deg the foreshortened quiet zone is 1-2 px wide and OpenCV's refinement
        // window sees the background: detector error, not image error. Count, do not judge.
        if (angle >= kMaxAngle) continue;
        ++found;
        for (int k = 0; k < 4; ++k) {
          const double e =
              (Eigen::Vector2d(corners[i][k].x, corners[i][k].y) - gt->corners[k]).norm();
          worst = std::max(worst, e);
          sq += e * e;
        }
      }
      for (double a : v.view_angle_deg) expected += a < kMaxAngle;
    }
  }
  const double rms = std::sqrt(sq / (4.0 * std::max(found, 1)));
  std::printf("%s: detected %d of %d visible at < 45 deg, corner rms %.3f px, max %.3f px\n",
              name.c_str(), found, expected, rms, worst);
  EXPECT_EQ(false_ids, 0);
  EXPECT_GE(found, 0.9 * expected);
  EXPECT_LT(worst, max_err_px);
  EXPECT_LT(rms, max_rms_px);
}

TEST(SimRender, DetectedCornersMatchGeometryPaper) { CheckDetection("paper-r0.9", 0.7, 0.4); }
TEST(SimRender, DetectedCornersMatchGeometryFisheye) { CheckDetection("fisheye", 0.7, 0.4); }
TEST(SimRender, DetectedCornersMatchGeometryBox) { CheckDetection("box", 0.7, 0.4); }

// Without blur and noise, the grey level of a pixel cut by the black border's edge is the area
// fraction on each side: the edge found from it must be the exact projected edge (to the
// 1/S^2 sample grid), on all four sides, with and without lens distortion.
TEST(SimRender, EdgePixelsIntegrateTheExactArea) {
  for (double k1 : {0.0, -0.1}) {
    SCOPED_TRACE(k1);
    Scene s = SingleCameraScene({MarkerFacing(0, 0.2, {0.0123, -0.0071, 1.0}, {0, 0, -1})});
    Camera& cam = s.cameras[0].camera;
    cam.params[4] = k1;
    s.render.noise_sigma = 0.0;
    s.render.blur_sigma_px = 0.0;
    s.render.background_texture = 0;
    const RenderedView v = Renderer(s).Render(0, 0);
    ASSERT_EQ(v.visible.size(), 1u);
    const Rigid3d& camera_from_marker = s.objects[0].object.markers[0].object_from_marker;
    const auto corners = MarkerCorners(0.2);
    Eigen::Vector2d centre;
    ASSERT_TRUE(Project(cam, camera_from_marker.translation, &centre));
    const double black = s.render.black, white = s.render.white;
    for (int side = 0; side < 4; ++side) {
      const Eigen::Vector3d A = camera_from_marker * corners[side];
      const Eigen::Vector3d B = camera_from_marker * corners[(side + 1) % 4];
      auto proj = [&](double t) {
        Eigen::Vector2d uv;
        EXPECT_TRUE(Project(cam, A + t * (B - A), &uv));
        return uv;
      };
      const Eigen::Vector2d a = proj(0.0), b = proj(1.0);
      const int axis = std::abs(b.x() - a.x()) < std::abs(b.y() - a.y()) ? 1 : 0;  // along
      const int across = 1 - axis;
      const int line = cvRound(0.5 * (a[axis] + b[axis]));
      double lo = 0.0, hi = 1.0;  // bisection: the exact edge point on pixel line `line`
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((proj(mid)[axis] - line) * (b[axis] - a[axis]) < 0 ? lo : hi) = mid;
      }
      const double exact = proj(lo)[across];
      const int px = static_cast<int>(std::floor(exact + 0.5));
      const double value =
          axis == 1 ? v.image.at<uint8_t>(line, px) : v.image.at<uint8_t>(px, line);
      const double frac_white = (value - black) / (white - black);
      const double edge = centre[across] > exact ? px - 0.5 + frac_white : px + 0.5 - frac_white;
      EXPECT_NEAR(edge, exact, 0.04) << "side " << side;
    }
  }
}

TEST(SimRender, Speed) {
  const Scene s = Preset("paper-r0.9");
  const Renderer r(s);
  const int frames = 40;
  // CPU time, so that a loaded build machine does not fail the test.
  const std::clock_t t0 = std::clock();
  int64_t checksum = 0;
  for (int f = 0; f < frames; ++f)
    for (int c = 0; c < 5; ++c) checksum += r.Render(c, f).image.at<uint8_t>(240, 320);
  const double ms = 1000.0 * static_cast<double>(std::clock() - t0) / CLOCKS_PER_SEC / (5 * frames);
  std::printf("render 640x480: %.2f ms CPU per view (checksum %lld)\n", ms,
              static_cast<long long>(checksum));
  EXPECT_LT(ms, 15.0);  // 5 cameras x 300 frames well under 30 s, even unoptimised
}

}  // namespace
}  // namespace mct::sim

// Scene maths, presets and scene files of the simulated rig.
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "capture/sim/renderer.h"
#include "capture/sim/scene.h"
#include "tests/support/sim_util.h"

namespace mct::sim {
namespace {

Scene Preset(const std::string& name, uint64_t seed = 3) {
  auto s = MakePreset(name, seed);
  EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().message);
  return std::move(s).value();
}

TEST(SimTrajectory, SmoothAndDeterministic) {
  const Scene a = Preset("paper-r0.9"), b = Preset("paper-r0.9");
  const Trajectory& t = a.objects[0].trajectory;
  const double dt = 1.0 / a.fps;
  double max_step_m = 0.0, max_step_rad = 0.0, max_accel = 0.0;
  for (int f = 0; f + 2 < a.num_frames; ++f) {
    const Rigid3d p0 = t.RigFromObject(f * dt), p1 = t.RigFromObject((f + 1) * dt),
                  p2 = t.RigFromObject((f + 2) * dt);
    const Rigid3d q = b.objects[0].trajectory.RigFromObject(f * dt);
    ASSERT_EQ(p0.translation, q.translation);  // bit-identical for the same seed
    ASSERT_EQ(p0.rotation.coeffs(), q.rotation.coeffs());
    max_step_m = std::max(max_step_m, (p1.translation - p0.translation).norm());
    max_step_rad = std::max(max_step_rad, RotationAngleBetween(p0, p1));
    max_accel = std::max(max_accel,
                         (p2.translation - 2 * p1.translation + p0.translation).norm() / (dt * dt));
  }
  EXPECT_LT(max_step_m, 0.005);   // < 5 mm per frame at 60 fps
  EXPECT_LT(max_step_rad, 0.05);  // < 3 deg per frame
  EXPECT_LT(max_accel, 2.0);      // m/s^2: no jumps
  EXPECT_GT(max_step_rad, 0.01);  // it does move
  // A different seed gives a different motion.
  const Scene c = Preset("paper-r0.9", 4);
  EXPECT_GT(
      (c.objects[0].trajectory.RigFromObject(1.0).translation - t.RigFromObject(1.0).translation)
          .norm(),
      1e-4);
}

TEST(SimTrajectory, SpinsAFullTurnAndTiltsModerately) {
  const Scene s = Preset("paper-r1.1");
  const Trajectory& t = s.objects[0].trajectory;
  const Rigid3d world_from_rig = t.rig_from_world.Inverse();
  double heading_total = 0.0, prev = 0.0, max_tilt = 0.0, max_offset = 0.0;
  for (int f = 0; f < s.num_frames; ++f) {
    const Rigid3d w = world_from_rig * t.RigFromObject(s.FrameTimeS(f));
    const Eigen::Vector3d x = w.rotation * Eigen::Vector3d::UnitX();
    const double heading = std::atan2(x.y(), x.x());
    if (f > 0) heading_total += std::remainder(heading - prev, 2 * M_PI);
    prev = heading;
    const Eigen::Vector3d z = w.rotation * Eigen::Vector3d::UnitZ();
    max_tilt = std::max(max_tilt, std::acos(std::min(1.0, z.z())) * 180 / M_PI);
    max_offset = std::max(max_offset, w.translation.norm());
  }
  EXPECT_GT(std::abs(heading_total), 2 * M_PI);
  EXPECT_GT(max_tilt, 15.0);
  EXPECT_LT(max_tilt, 25.0);
  EXPECT_GT(max_offset, 0.05);
  EXPECT_LT(max_offset, 0.10);
}

TEST(SimScene, GroundTruthConventions) {
  for (const auto& name : PresetNames()) {
    SCOPED_TRACE(name);
    Scene s = Preset(name);
    // Move the rig frame away from camera 0 and relabel markers so the conventions are exercised.
    const Rigid3d offset = Rigid3d::FromAngleAxis({0.1, -0.2, 0.3}, {0.5, 0.1, -0.2});
    for (auto& c : s.cameras) c.rig_from_camera = offset * c.rig_from_camera;
    s.objects[0].trajectory.rig_from_world = offset * s.objects[0].trajectory.rig_from_world;
    for (auto& m : s.objects[0].object.markers) m.id += 3;
    const Calibration cal = s.GroundTruthCalibration();
    EXPECT_EQ(cal.reference_camera, s.cameras[0].camera.id);
    ASSERT_EQ(cal.cameras.size(), s.cameras.size());
    EXPECT_TRUE(cal.cameras[0].rig_from_camera.translation.isZero(0.0));
    EXPECT_DOUBLE_EQ(cal.cameras[0].rig_from_camera.rotation.w(), 1.0);
    ASSERT_EQ(cal.objects.size(), s.objects.size());  // tools2 / tools3: several
    EXPECT_EQ(cal.objects[0].reference_marker, 3);
    const MarkerPlacement* ref = cal.objects[0].Find(3);
    ASSERT_NE(ref, nullptr);
    EXPECT_TRUE(ref->object_from_marker.translation.isZero(0.0));
    EXPECT_DOUBLE_EQ(ref->object_from_marker.rotation.w(), 1.0);
    // Every marker corner lands at the same camera point through GT frames as through the scene.
    for (int ci = 0; ci < static_cast<int>(s.cameras.size()); ++ci) {
      const double t = s.FrameTimeS(17);
      for (const auto& m : s.objects[0].object.markers) {
        const Eigen::Vector3d p_scene = s.cameras[ci].rig_from_camera.Inverse() *
                                        s.objects[0].trajectory.RigFromObject(t) *
                                        m.object_from_marker * Eigen::Vector3d(0.01, 0.02, 0);
        const Eigen::Vector3d p_gt =
            cal.cameras[ci].rig_from_camera.Inverse() * s.GroundTruthRigFromObject(0, 17) *
            cal.objects[0].Find(m.id)->object_from_marker * Eigen::Vector3d(0.01, 0.02, 0);
        EXPECT_LT((p_scene - p_gt).norm(), 1e-12);
      }
    }
  }
}

TEST(SimScene, FrameTime) {
  Scene s;
  s.fps = 60.0;
  EXPECT_EQ(s.FrameTimeNs(0), 0);
  EXPECT_EQ(s.FrameTimeNs(3), 50'000'000);
  EXPECT_EQ(s.FrameTimeNs(60), 1'000'000'000);
  s.fps = 30.0;
  EXPECT_EQ(s.FrameTimeNs(1), 33'333'333);
}

TEST(SimPresets, UnknownNameListsValidOnes) {
  const auto r = MakePreset("paper-r2.0", 1);
  ASSERT_FALSE(r.ok());
  for (const auto& n : PresetNames()) EXPECT_NE(r.error().message.find(n), std::string::npos);
}

TEST(SimPresets, Geometry) {
  for (const auto& name : PresetNames()) {
    SCOPED_TRACE(name);
    const Scene s = Preset(name);
    const size_t want_cams = name == "rig3" ? 3 : name == "fisheye" ? 4 : 5;
    EXPECT_EQ(s.cameras.size(), want_cams);
    EXPECT_EQ(s.dictionary, "DICT_4X4_50");
    for (const auto& c : s.cameras) {
      std::string why;
      EXPECT_TRUE(c.camera.Check(&why)) << why;
      EXPECT_EQ(c.camera.model,
                name == "fisheye" ? CameraModel::kFisheyeEquidistant : CameraModel::kPinholeRadTan);
    }
    const auto& markers = s.objects[0].object.markers;
    EXPECT_EQ(markers.size(), name == "box" ? 12u : 8u);
    for (size_t i = 0; i < markers.size(); ++i) {
      EXPECT_EQ(markers[i].id, static_cast<int>(i));
      // Markers never overlap: centres further apart than their half sides.
      for (size_t j = 0; j < i; ++j)
        EXPECT_GT(
            (markers[i].object_from_marker.translation - markers[j].object_from_marker.translation)
                .norm(),
            0.5 * (markers[i].size + markers[j].size));
    }
  }
  // Box layouts differ by seed.
  EXPECT_NE(Preset("box", 1).objects[0].object.markers[0].object_from_marker.translation,
            Preset("box", 2).objects[0].object.markers[0].object_from_marker.translation);
}

TEST(SimPresets, EveryCameraSeesMarkersOfTheRightSize) {
  for (const auto& name : PresetNames()) {
    SCOPED_TRACE(name);
    const Scene s = Preset(name);
    Renderer r(s);
    std::vector<double> sides;
    for (size_t c = 0; c < s.cameras.size(); ++c) {
      int frames_with = 0, total = 0, frontal = 0;
      std::set<int> ids_seen;
      for (int f = 0; f < s.num_frames; ++f) {
        std::vector<double> angles;
        const auto vis = r.VisibleCorners(static_cast<int>(c), f, &angles);
        for (double a : angles) frontal += a < 60.0;
        frames_with += !vis.empty();
        total += static_cast<int>(vis.size());
        for (const auto& o : vis) {
          sides.push_back(testing::MaxSidePx(o));
          ids_seen.insert(o.id);
        }
      }
      EXPECT_GE(frames_with, 0.9 * s.num_frames) << "camera " << c;
      size_t markers = 0;  // of every object (tools2 / tools3: several)
      for (const auto& o : s.objects) markers += o.object.markers.size();
      EXPECT_EQ(ids_seen.size(), markers) << "camera " << c << " does not see every marker";
      std::printf("%-10s cam%zu: %.2f visible markers/frame (%.2f at < 60 deg), %d%% frames\n",
                  name.c_str(), c, static_cast<double>(total) / s.num_frames,
                  static_cast<double>(frontal) / s.num_frames, 100 * frames_with / s.num_frames);
      EXPECT_GE(frontal, 1.5 * s.num_frames) << "camera " << c;
    }
    std::sort(sides.begin(), sides.end());
    const double lo = sides[sides.size() / 100], hi = sides[sides.size() * 99 / 100];
    std::printf("%-10s side px: min %.1f p1 %.1f median %.1f p99 %.1f max %.1f\n", name.c_str(),
                sides.front(), lo, sides[sides.size() / 2], hi, sides.back());
    // Longest side (not foreshortened): 10-30 px typical; at R = 0.7 a face turned to a camera
    // while the object is 5-7 cm nearer reaches ~34 px (520 px * 4 cm / 0.62 m).
    const double median = sides[sides.size() / 2];
    EXPECT_GE(sides.front(), name.rfind("paper", 0) == 0 ? 10.0 : 8.0);
    EXPECT_LE(sides.back(), 35.0);
    EXPECT_GE(median, 12.0);
    EXPECT_LE(median, 30.0);
  }
}

class SimSceneFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("mct_test_sim_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& n) const { return (dir_ / n).string(); }
  std::string WriteText(const std::string& n, const std::string& text) const {
    std::ofstream(Path(n)) << text;
    return Path(n);
  }
  std::filesystem::path dir_;
};

void ExpectSameScene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.dictionary, b.dictionary);
  EXPECT_EQ(a.num_frames, b.num_frames);
  EXPECT_EQ(a.fps, b.fps);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.render.supersample, b.render.supersample);
  EXPECT_EQ(a.render.blur_sigma_px, b.render.blur_sigma_px);
  EXPECT_EQ(a.render.margin, b.render.margin);
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t i = 0; i < a.cameras.size(); ++i) {
    EXPECT_EQ(a.cameras[i].camera.id, b.cameras[i].camera.id);
    EXPECT_EQ(a.cameras[i].camera.model, b.cameras[i].camera.model);
    EXPECT_EQ(a.cameras[i].camera.width, b.cameras[i].camera.width);
    EXPECT_EQ(a.cameras[i].camera.params, b.cameras[i].camera.params);
    EXPECT_EQ(a.cameras[i].rig_from_camera.Matrix(), b.cameras[i].rig_from_camera.Matrix());
  }
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t o = 0; o < a.objects.size(); ++o) {
    const auto& ma = a.objects[o].object.markers;
    const auto& mb = b.objects[o].object.markers;
    ASSERT_EQ(ma.size(), mb.size());
    for (size_t i = 0; i < ma.size(); ++i) {
      EXPECT_EQ(ma[i].id, mb[i].id);
      EXPECT_EQ(ma[i].size, mb[i].size);
      EXPECT_EQ(ma[i].object_from_marker.Matrix(), mb[i].object_from_marker.Matrix());
    }
    for (double t : {0.0, 0.7, 3.1}) {
      EXPECT_EQ(a.objects[o].trajectory.RigFromObject(t).Matrix(),
                b.objects[o].trajectory.RigFromObject(t).Matrix());
    }
  }
}

TEST_F(SimSceneFile, RoundTripEveryPreset) {
  for (const auto& name : PresetNames()) {
    SCOPED_TRACE(name);
    Scene s = Preset(name, 11);
    s.render.noise_sigma = 1.25;
    s.render.gamma = 2.2;
    s.render.bayer = true;
    s.render.jpeg_quality = 80;
    s.render.motion_blur_deg = -30;
    s.render.sharpen = 0.75;
    const std::string p = Path(name + ".yaml");
    ASSERT_TRUE(WriteScene(p, s).ok());
    const auto back = ReadScene(p);
    ASSERT_TRUE(back.ok()) << back.error().message;
    ExpectSameScene(s, *back);
    EXPECT_EQ(back->render.noise_sigma, 1.25);
    EXPECT_EQ(back->render.gamma, 2.2);
    EXPECT_TRUE(back->render.bayer);
    EXPECT_EQ(back->render.jpeg_quality, 80);
    EXPECT_EQ(back->render.motion_blur_deg, -30);
    EXPECT_EQ(back->render.sharpen, 0.75);
  }
  // No temp files left behind.
  for (const auto& e : std::filesystem::directory_iterator(dir_))
    EXPECT_EQ(e.path().extension(), ".yaml") << e.path();
}

// A minimal valid scene; tests break one key at a time.
const char* kGood = R"(name: t
cameras:
  - {id: a, width: 640, height: 480, model: pinhole-radtan, K: [500, 500, 320, 240],
     dist: [0, 0, 0, 0, 0], rig_from_camera: {q: [1, 0, 0, 0], t: [0, 0, 0]}}
  - {id: b, width: 640, height: 480, model: fisheye-equidistant, K: [300, 300, 320, 240],
     dist: [0.01, 0, 0, 0], rig_from_camera: {q: [1, 0, 0, 0], t: [0.5, 0, 0]}}
objects:
  - id: o
    markers:
      - {id: 4, size: 0.04, object_from_marker: {q: [1, 0, 0, 0], t: [0, 0, 0]}}
      - {id: 2, size: 0.04, object_from_marker: {q: [1, 0, 0, 0], t: [0.1, 0, 0]}}
    trajectory: {center: [0, 0, 1], spin_rate: 0.5}
)";

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return s.replace(at, from.size(), to);
}

TEST_F(SimSceneFile, ReadsMinimalFileWithDefaults) {
  const auto s = ReadScene(WriteText("good.yaml", kGood));
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_EQ(s->cameras.size(), 2u);
  EXPECT_EQ(s->cameras[1].camera.model, CameraModel::kFisheyeEquidistant);
  EXPECT_EQ(s->cameras[1].camera.params[4], 0.01);
  EXPECT_EQ(s->objects[0].object.markers[0].id, 2);  // sorted by id
  EXPECT_EQ(s->objects[0].object.reference_marker, 2);
  EXPECT_EQ(s->objects[0].trajectory.spin_rate, 0.5);
  EXPECT_EQ(s->objects[0].trajectory.RigFromObject(0).translation, Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(s->num_frames, 300);
  EXPECT_EQ(s->dictionary, "DICT_4X4_50");
}

TEST_F(SimSceneFile, ErrorsNameFileAndKey) {
  const std::string g = kGood;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {Replace(g, "K: [300, 300, 320, 240]", "K: [300, 300, 320]"),
       "bad.yaml: cameras[1].K: expected 4 numbers"},
      {Replace(g, "dist: [0.01, 0, 0, 0]", "dist: [0.01, 0, 0, 0, 0]"),
       "bad.yaml: cameras[1].dist: expected 4 numbers"},
      {Replace(g, "model: pinhole-radtan", "model: pinhole"),
       "bad.yaml: cameras[0].model: unknown"},
      {Replace(g, "name: t", "name: t\nframes: 3"), "bad.yaml: frames: unknown key"},
      {Replace(g, "spin_rate: 0.5", "spin_rat: 0.5"),
       "bad.yaml: objects[0].trajectory.spin_rat: unknown key"},
      {Replace(g, "size: 0.04, object_from", "size: big, object_from"),
       "bad.yaml: objects[0].markers[0].size: 'big' is not a number (m)"},
      {Replace(g, "{id: 2, size", "{id: 4, size"), "bad.yaml: objects[0].markers[1].id: duplicate"},
      {Replace(g, "{id: 2, size", "{id: 77, size"),
       "bad.yaml: objects[0].markers[1].id: must be a marker id in 0..49"},
      {Replace(g, "t: [0.5, 0, 0]", "t: [0.5, 0]"),
       "bad.yaml: cameras[1].rig_from_camera.t: expected 3"},
      {Replace(g, "q: [1, 0, 0, 0], t: [0.5", "q: [2, 0, 0, 0], t: [0.5"),
       "bad.yaml: cameras[1].rig_from_camera.q: expected a unit quaternion"},
      {Replace(g, ", rig_from_camera: {q: [1, 0, 0, 0], t: [0.5, 0, 0]}", ""),
       "bad.yaml: cameras[1].rig_from_camera: missing"},
      {Replace(g, "width: 640, height: 480, model: fisheye",
               "width: 0, height: 480, model: fisheye"),
       "bad.yaml: cameras[1]: camera 'b': image size must be positive"},
      {Replace(g, "id: b,", "id: a,"), "bad.yaml: cameras[1].id: duplicate camera id"},
      {Replace(g, "name: t", "name: t\ndictionary: DICT_9X9"), "bad.yaml: dictionary: unknown"},
      {Replace(g, "name: t", "name: t\nrender: {supersample: 0}"),
       "bad.yaml: render.supersample: must be in 1..16"},
      {Replace(g, "name: t", "name: t\nfps: -1"), "bad.yaml: fps: must be in (0, 10000]"},
      {Replace(g, "objects:", "objects: [\n"), "bad.yaml:"},
      // Regressions (issue 12): duplicate keys (the first one won) and 1e400 / .nan.
      {Replace(g, "name: t", "name: t\nname: u"), "bad.yaml: name: duplicate key (first on line"},
      {Replace(g, "spin_rate: 0.5", "spin_rate: 0.5, spin_rate: 2"),
       "bad.yaml: objects[0].trajectory.spin_rate: duplicate key"},
      {Replace(g, "K: [300, 300, 320, 240]", "K: [300, 1e400, 320, 240]"),
       "bad.yaml: cameras[1].K[1]: '1e400' is out of the range of a double"},
      {Replace(g, "spin_rate: 0.5", "spin_rate: .nan"),
       "bad.yaml: objects[0].trajectory.spin_rate: '.nan' is not a finite number"},
      {Replace(g, "name: t", "name: t\nfps: 1e308"), "bad.yaml: fps: must be in (0, 10000] (Hz)"},
      {Replace(g, "name: t", "name: t\nnum_frames: 99999999999"),
       "bad.yaml: num_frames: '99999999999' is out of range"},
  };
  for (const auto& [text, want] : cases) {
    const auto r = ReadScene(WriteText("bad.yaml", text));
    ASSERT_FALSE(r.ok()) << want;
    const std::string msg = r.error().message;
    // "bad.yaml:LINE: KEY: what": compared without the line, which must be there.
    std::string tail = msg.substr(msg.find("bad.yaml"));
    const size_t digits = tail.find_first_not_of("0123456789", 9);
    EXPECT_TRUE(tail[8] == ':' && digits > 9) << "no line: " << msg;
    if (tail[8] == ':' && digits > 9) tail.erase(8, digits - 8);
    EXPECT_EQ(tail.rfind(want, 0), 0u) << "got: " << msg << "\nwant prefix: " << want;
  }
  const auto missing = ReadScene(Path("nope.yaml"));
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("nope.yaml"), std::string::npos);
}

}  // namespace
}  // namespace mct::sim

// calibration.yaml and trajectory.csv: bit-exact round trips, fixtures, the tagslam reference
// files, and bad input (errors name the file and the YAML key path / CSV row).
#include <random>

#include <gtest/gtest.h>

#include "config/atomic_file.h"
#include "config/calibration_io.h"
#include "tests/support/config_temp_dir.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

const std::string kFixtures = std::string(MCT_SOURCE_DIR) + "/tests/data/config/";
const std::string kReference = std::string(MCT_SHARED_DATA) + "/tagslam-rig4-fisheye/reference/";

Rigid3d RandomPose(std::mt19937_64* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(*rng), n(*rng), n(*rng), n(*rng));
  q.normalize();
  return Rigid3d(q, Eigen::Vector3d(n(*rng), n(*rng), n(*rng)) * 0.37);
}

Calibration RandomCalibration(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  Calibration cal;
  cal.reference_camera = "cam1";
  for (int i = 0; i < 3; ++i) {
    CalibratedCamera c;
    c.camera.id = "cam" + std::to_string(i);
    c.camera.width = 640 + i;
    c.camera.height = 480;
    c.camera.model = i == 2 ? CameraModel::kFisheyeEquidistant : CameraModel::kPinholeRadTan;
    c.camera.params = {600 + u(rng), 600 + u(rng), 320 + u(rng), 240 + u(rng),         u(rng),
                       u(rng),       u(rng),       u(rng),       i == 2 ? 0.0 : u(rng)};
    c.rig_from_camera = i == 1 ? Rigid3d() : RandomPose(&rng);
    if (i == 2) c.response_gamma = 2.0 + u(rng);  // the others linear: no key
    cal.cameras.push_back(c);
  }
  for (const char* id : {"wand", "0"}) {  // "0" must be quoted to stay a string
    RigidObject o;
    o.id = id;
    o.reference_marker = 4;
    for (int m : {2, 4, 9, 31}) {
      MarkerPlacement p;
      p.id = m;
      p.size = m == 9 ? 0.025 : 0.04 + u(rng) * 1e-3;
      p.object_from_marker = m == 4 ? Rigid3d() : RandomPose(&rng);
      o.markers.push_back(p);
    }
    cal.objects.push_back(o);
  }
  return cal;
}

void ExpectPoseBitEqual(const Rigid3d& a, const Rigid3d& b) {
  // Files hold w >= 0; the sign flip is exact, so the values must match bit for bit.
  const Eigen::Vector4d ca = a.rotation.w() < 0.0 ? Eigen::Vector4d(-a.rotation.coeffs())
                                                  : Eigen::Vector4d(a.rotation.coeffs());
  EXPECT_EQ(ca, b.rotation.coeffs());
  EXPECT_GE(b.rotation.w(), 0.0);
  EXPECT_EQ(a.translation, b.translation);
}

TEST(ConfigCalibration, RoundTripIsBitExact) {
  ConfigTempDir dir;
  const Calibration cal = RandomCalibration(3);
  ASSERT_TRUE(WriteCalibration(dir.File("c.yaml"), cal).ok());
  auto r = ReadCalibration(dir.File("c.yaml"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->reference_camera, "cam1");
  ASSERT_EQ(r->cameras.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(r->cameras[i].camera.id, cal.cameras[i].camera.id);
    EXPECT_EQ(r->cameras[i].camera.width, cal.cameras[i].camera.width);
    EXPECT_EQ(r->cameras[i].camera.model, cal.cameras[i].camera.model);
    EXPECT_EQ(r->cameras[i].camera.params, cal.cameras[i].camera.params);
    ExpectPoseBitEqual(cal.cameras[i].rig_from_camera, r->cameras[i].rig_from_camera);
    EXPECT_EQ(r->cameras[i].response_gamma, cal.cameras[i].response_gamma);
  }
  EXPECT_EQ(CalibrationToYaml(cal).find("response_gamma"),
            CalibrationToYaml(cal).rfind("response_gamma"));  // cam2's only
  ASSERT_EQ(r->objects.size(), 2u);
  EXPECT_EQ(r->objects[1].id, "0");
  for (size_t o = 0; o < 2; ++o) {
    EXPECT_EQ(r->objects[o].reference_marker, 4);
    ASSERT_EQ(r->objects[o].markers.size(), 4u);
    for (size_t m = 0; m < 4; ++m) {
      EXPECT_EQ(r->objects[o].markers[m].id, cal.objects[o].markers[m].id);
      EXPECT_EQ(r->objects[o].markers[m].size, cal.objects[o].markers[m].size);
      ExpectPoseBitEqual(cal.objects[o].markers[m].object_from_marker,
                         r->objects[o].markers[m].object_from_marker);
    }
  }
  EXPECT_EQ(CalibrationToYaml(*r), CalibrationToYaml(cal));
}

TEST(ConfigCalibration, FixtureParsesAndSortsMarkers) {
  auto r = ReadCalibration(kFixtures + "calibration_good.yaml");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->cameras.size(), 2u);
  EXPECT_EQ(r->cameras[1].camera.model, CameraModel::kFisheyeEquidistant);
  EXPECT_EQ(r->cameras[0].camera.params,
            (Intrinsics{600.5, 601.25, 320, 240, -0.2, 0.05, 0.001, -0.001, 0}));
  EXPECT_EQ(r->cameras[1].rig_from_camera.translation, Eigen::Vector3d(0.5, -0.1, 0.25));
  ASSERT_EQ(r->objects.size(), 1u);
  ASSERT_EQ(r->objects[0].markers.size(), 2u);
  EXPECT_EQ(r->objects[0].markers[0].id, 3);  // sorted by id
  EXPECT_EQ(r->objects[0].markers[1].id, 7);
  EXPECT_EQ(r->objects[0].reference_marker, 3);
}

TEST(ConfigCalibration, ReferenceCalibrationParses) {
  auto r = ReadCalibration(kReference + "calibration.yaml");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->reference_camera, "cam0");
  ASSERT_EQ(r->cameras.size(), 4u);
  EXPECT_EQ(r->cameras[0].camera.model, CameraModel::kFisheyeEquidistant);
  EXPECT_EQ(r->cameras[1].camera.params[0], 467.815);
  ASSERT_EQ(r->objects.size(), 1u);
  EXPECT_EQ(r->objects[0].id, "perch");
  EXPECT_EQ(r->objects[0].markers.size(), 35u);
  EXPECT_EQ(r->objects[0].markers.back().id, 34);
  EXPECT_EQ(r->objects[0].markers[34].object_from_marker.translation.x(), 0.6227688365553348);
}

TEST(ConfigCalibration, BadYamlNamesKey) {
  const std::string good = ReadFileToString(kFixtures + "calibration_good.yaml").value();
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  struct Case {
    std::string name, text, expect;
  };
  const std::vector<Case> cases = {
      {"unknown_top", good + "colour: blue\n", ":32: colour: unknown key"},
      {"unknown_cam", edit("    height: 800\n", "    height: 800\n    fps: 30\n"),
       ":16: cameras[1].fps: unknown key"},
      {"unknown_pose", edit("t: [0.5, -0.1, 0.25]", "t: [0.5, -0.1, 0.25]\n      s: 1"),
       "cameras[1].rig_from_camera.s: unknown key"},
      {"missing", edit("    width: 640\n", ""), "cameras[0].width: missing"},
      {"response", edit("    height: 800\n", "    height: 800\n    response_gamma: 0.1\n"),
       "cameras[1].response_gamma"},
      {"format", edit("mctrack-calibration", "other"), ":2: format: must be"},
      {"version", edit("version: 1", "version: 2"), ":3: version: unsupported"},
      {"K", edit("[400.0, 400.0, 640.0, 400.0]", "[400.0, 400.0, 640.0]"),
       "cameras[1]: camera 'cam1': K must have 4"},
      {"K_text", edit("[400.0, 400.0, 640.0, 400.0]", "[400.0, abc, 640.0, 400.0]"),
       "cameras[1].K[1]: 'abc' is not a number"},
      {"model", edit("model: pinhole-radtan", "model: kannala"), "unknown model 'kannala'"},
      {"dist", edit("[-0.02, 0.01, -0.003, 0.0005]", "[-0.02, 0.01]"), "dist must have 4"},
      {"width", edit("width: 640", "width: 640.5"), "cameras[0].width: must be an integer"},
      {"quat", edit("[0.0, 1.0, 0.0, 0.0]", "[0.0, 2.0, 0.0, 0.0]"),
       "objects[0].markers[0].object_from_marker: q is not a unit quaternion"},
      {"ref_cam", edit("reference_camera: cam0", "reference_camera: cam9"),
       "reference_camera: 'cam9' is not in cameras"},
      {"ref_pose", edit("reference_camera: cam0", "reference_camera: cam1"),
       "the reference camera must have the identity pose"},
      {"ref_marker", edit("reference_marker: 3", "reference_marker: 5"),
       "objects[0].reference_marker: marker 5 is not in markers"},
      {"dup_cam", edit("id: cam1", "id: cam0"), "cameras[1].id: duplicate camera id 'cam0'"},
      {"dup_marker", edit("- id: 7", "- id: 3"), "objects[0].markers[1].id: duplicate marker id 3"},
      {"size", edit("size: 0.04", "size: -0.04"), "objects[0].markers[0].size: must be positive"},
      {"syntax", edit("K: [600.5,", "K: [600.5,: {"), "YAML syntax error"},
      {"ref_type", edit("reference_camera: cam0", "reference_camera: [cam0]"),
       ":4: reference_camera: must be a string"},
      {"cam_list", "format: mctrack-calibration\nversion: 1\nreference_camera: a\ncameras: 3\n",
       ":4: cameras: must be a non-empty list"},
      // Regressions (issue 12): duplicate keys were accepted (the first one won), 1e400 and
      // .nan reached the validator as inf / nan or failed as "not a number".
      {"dup_top", good + "version: 2\n", ":32: version: duplicate key (first on line 3)"},
      {"dup_cam_key", edit("    height: 800\n", "    height: 800\n    height: 900\n"),
       ":16: cameras[1].height: duplicate key (first on line 15)"},
      {"dup_pose_key", edit("t: [0.5, -0.1, 0.25]", "t: [0.5, -0.1, 0.25]\n      t: [0, 0, 0]"),
       "cameras[1].rig_from_camera.t: duplicate key"},
      {"overflow", edit("[400.0, 400.0, 640.0, 400.0]", "[400.0, 1e400, 640.0, 400.0]"),
       ":17: cameras[1].K[1]: '1e400' is out of the range of a double"},
      {"nan", edit("t: [0.5, -0.1, 0.25]", "t: [0.5, .nan, 0.25]"),
       "cameras[1].rig_from_camera.t[1]: '.nan' is not a finite number"},
      {"size_inf", edit("size: 0.04", "size: .inf"), "objects[0].markers[0].size: '.inf' is not a"},
      {"ref_line", edit("reference_camera: cam0", "reference_camera: cam9"),
       ":4: reference_camera: 'cam9' is not in cameras"},
      {"rig_frame", edit("reference_camera: cam0\n", "reference_camera: cam0\nrig_frame: kep\n"),
       ":5: rig_frame: must be reference_camera or kept"},
  };
  ConfigTempDir dir;
  for (const auto& c : cases) {
    const std::string path = dir.Write(c.name + ".yaml", c.text);
    auto r = ReadCalibration(path);
    ASSERT_FALSE(r.ok()) << c.name;
    const std::string& msg = r.error().message;
    std::printf("%-12s %s\n", c.name.c_str(), msg.c_str());
    EXPECT_EQ(msg.rfind(path, 0), 0u) << c.name << ": " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.name << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << c.name;
  }
  EXPECT_FALSE(ReadCalibration(dir.File("absent.yaml")).ok());
  // A kept rig frame (recalibrate --install) lets the reference camera off the identity, and
  // round-trips; without it the file is written as before (no rig_frame key).
  {
    std::mt19937_64 rng(4);
    Calibration k = RandomCalibration(3);
    k.cameras[1].rig_from_camera = RandomPose(&rng);  // cam1 is the reference camera
    EXPECT_FALSE(WriteCalibration(dir.File("k.yaml"), k).ok());
    k.rig_frame_kept = true;
    ASSERT_TRUE(WriteCalibration(dir.File("k.yaml"), k).ok());
    auto back = ReadCalibration(dir.File("k.yaml"));
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_TRUE(back->rig_frame_kept);
    EXPECT_EQ(CalibrationToYaml(*back), CalibrationToYaml(k));
    EXPECT_EQ(CalibrationToYaml(RandomCalibration(3)).find("rig_frame"), std::string::npos);
  }
  // The writer refuses what the reader would refuse.
  Calibration bad = RandomCalibration(1);
  bad.reference_camera = "nope";
  auto st = WriteCalibration(dir.File("w.yaml"), bad);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("reference_camera"), std::string::npos);
}

std::vector<TrajectoryRow> RandomTrajectory(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<TrajectoryRow> rows;
  for (int f = 0; f < 50; ++f) {
    TrajectoryRow r;
    r.frame = f * 2;
    r.t_ns = 1532548847117126432LL + f * 66666666LL;
    r.object = f % 3 ? "wand" : "board-2";
    r.rig_from_object = RandomPose(&rng);
    r.rms_px = std::uniform_real_distribution<double>(0.0, 3.0)(rng);
    r.cameras = f % 5;
    r.markers = f % 17;
    rows.push_back(r);
  }
  return rows;
}

TEST(ConfigTrajectory, RoundTripIsBitExact) {
  ConfigTempDir dir;
  const auto rows = RandomTrajectory(5);
  ASSERT_TRUE(WriteTrajectory(dir.File("t.csv"), rows).ok());
  auto r = ReadTrajectory(dir.File("t.csv"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->size(), rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ((*r)[i].frame, rows[i].frame);
    EXPECT_EQ((*r)[i].t_ns, rows[i].t_ns);
    EXPECT_EQ((*r)[i].object, rows[i].object);
    ExpectPoseBitEqual(rows[i].rig_from_object, (*r)[i].rig_from_object);
    EXPECT_EQ((*r)[i].rms_px, rows[i].rms_px);
    EXPECT_EQ((*r)[i].cameras, rows[i].cameras);
    EXPECT_EQ((*r)[i].markers, rows[i].markers);
  }
  const std::string text = ReadFileToString(dir.File("t.csv")).value();
  EXPECT_EQ(text.rfind("frame,t_ns,object,qw,qx,qy,qz,tx,ty,tz,rms_px,cameras,markers\n", 0), 0u);
  // An object id with a comma would break the CSV: refused.
  auto bad = rows;
  bad[3].object = "a,b";
  EXPECT_FALSE(WriteTrajectory(dir.File("bad.csv"), bad).ok());
}

TEST(ConfigTrajectory, FixtureAndReferenceParse) {
  auto f = ReadTrajectory(kFixtures + "trajectory_good.csv");
  ASSERT_TRUE(f.ok()) << f.error().message;
  ASSERT_EQ(f->size(), 2u);
  EXPECT_EQ((*f)[1].frame, 2);
  EXPECT_EQ((*f)[1].rig_from_object.translation, Eigen::Vector3d(-0.1, 0.0, 1.25));
  EXPECT_EQ((*f)[1].markers, 1);
  auto r = ReadTrajectory(kReference + "trajectory.csv");
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->size(), 1478u);
  EXPECT_EQ(r->front().t_ns, 1532548847117126432LL);
  EXPECT_EQ(r->front().object, "perch");
  EXPECT_EQ(r->front().rms_px, 0.9964);
  EXPECT_EQ(r->front().cameras, 2);
  EXPECT_EQ(r->front().markers, 41);
  EXPECT_NEAR(r->front().rig_from_object.rotation.w(), 0.716985761679, 1e-11);
}

TEST(ConfigTrajectory, BadCsvNamesRow) {
  const std::string header = "frame,t_ns,object,qw,qx,qy,qz,tx,ty,tz,rms_px,cameras,markers\n";
  const std::string row = "0,1000,box,1.0,0.0,0.0,0.0,0.1,0.2,1.5,0.25,2,3\n";
  struct Case {
    std::string name, text, expect;
  };
  const std::vector<Case> cases = {
      {"header", "frame,t,object\n" + row, ":1: header must be"},
      {"columns", header + row + "1,2,box,1,0,0,0,0,0,0,0.1,2\n", ":3: row 2: expected 13 columns"},
      {"number", header + row + row + "5,6,box,1,zero,0,0,0,0,0,0.1,2,3\n",
       ":4: row 3: column 'qx': 'zero' is not a number"},
      {"frame", header + "x,6,box,1,0,0,0,0,0,0,0.1,2,3\n", ":2: row 1: column 'frame'"},
      {"quat", header + "1,6,box,2,0,0,0,0,0,0,0.1,2,3\n", ":2: row 1: q is not a unit quaternion"},
      {"nan", header + "1,6,box,1,0,0,0,nan,0,0,0.1,2,3\n",
       ":2: row 1: column 'tx': 'nan' is not finite"},
      {"empty", "", ":1: empty file"},
  };
  ConfigTempDir dir;
  for (const auto& c : cases) {
    const std::string path = dir.Write(c.name + ".csv", c.text);
    auto r = ReadTrajectory(path);
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_NE(r.error().message.find(path + c.expect), std::string::npos)
        << c.name << ": " << r.error().message;
  }
}

}  // namespace
}  // namespace mct

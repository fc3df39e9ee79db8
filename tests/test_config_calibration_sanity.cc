// The physical sanity validator of a calibration (config/calibration_validate.h): every number
// of a calibration set to a huge or non-finite value is refused, each limit holds on both
// sides, and the messages name the key path.
#include <cmath>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "config/calibration_validate.h"

namespace mct {
namespace {

using config_internal::CalibrationLimits;
using config_internal::ValidateCalibration;

// Two pinhole cameras and a fisheye 1-2 m apart, one object with three markers on a cube.
Calibration GoodCalibration() {
  Calibration cal;
  cal.reference_camera = "cam0";
  for (int i = 0; i < 3; ++i) {
    CalibratedCamera c;
    c.camera.id = "cam" + std::to_string(i);
    c.camera.width = 640;
    c.camera.height = 480;
    c.camera.model = i == 2 ? CameraModel::kFisheyeEquidistant : CameraModel::kPinholeRadTan;
    c.camera.params = {500, 501, 320, 240, -0.1, 0.05, 0.001, -0.001, i == 2 ? 0.0 : 0.01};
    c.rig_from_camera =
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * i, Eigen::Vector3d::UnitY())),
                Eigen::Vector3d(i * 1.0, 0.1 * i, 0.0));
    cal.cameras.push_back(c);
  }
  RigidObject o;
  o.id = "cube";
  o.reference_marker = 0;
  for (int m = 0; m < 3; ++m) {
    MarkerPlacement p;
    p.id = m;
    p.size = 0.04;
    const Eigen::Vector3d axis = m == 1 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
    p.object_from_marker =
        m == 0 ? Rigid3d()
               : Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, axis)),
                         Eigen::Vector3d(m == 1 ? 0.025 : 0.0, m == 2 ? -0.025 : 0.0, -0.025));
    o.markers.push_back(p);
  }
  cal.objects.push_back(o);
  return cal;
}

std::string Why(const Calibration& cal) { return ValidateCalibration(cal); }

TEST(CalibrationSanity, GoodCalibrationPasses) { EXPECT_EQ(Why(GoodCalibration()), ""); }

// Every number that a file sets, set to each hostile value, is refused (never accepted, never
// a crash): intrinsics, distortion, camera and marker translations and rotations, sizes.
TEST(CalibrationSanity, EveryNumberRefusesHugeAndNonFinite) {
  const double kInf = std::numeric_limits<double>::infinity();
  const double kBad[] = {1e308, -1e308, kInf, -kInf, std::nan(""), 1e10, -1e10};
  std::vector<std::pair<std::string, std::function<double*(Calibration&)>>> fields;
  for (int c = 0; c < 3; ++c) {
    const int nd = c == 2 ? 4 : 5;
    for (int k = 0; k < 4 + nd; ++k)
      fields.push_back({"cameras[" + std::to_string(c) + "].params[" + std::to_string(k) + "]",
                        [c, k](Calibration& cal) { return &cal.cameras[c].camera.params[k]; }});
    for (int k = 0; k < 3; ++k)
      fields.push_back(
          {"cameras[" + std::to_string(c) + "].t[" + std::to_string(k) + "]",
           [c, k](Calibration& cal) { return &cal.cameras[c].rig_from_camera.translation[k]; }});
    for (int k = 0; k < 4; ++k)
      fields.push_back({"cameras[" + std::to_string(c) + "].q[" + std::to_string(k) + "]",
                        [c, k](Calibration& cal) {
                          return &cal.cameras[c].rig_from_camera.rotation.coeffs()[k];
                        }});
  }
  for (int m = 0; m < 3; ++m) {
    const std::string mk = "markers[" + std::to_string(m) + "]";
    fields.push_back(
        {mk + ".size", [m](Calibration& cal) { return &cal.objects[0].markers[m].size; }});
    for (int k = 0; k < 3; ++k)
      fields.push_back({mk + ".t[" + std::to_string(k) + "]", [m, k](Calibration& cal) {
                          return &cal.objects[0].markers[m].object_from_marker.translation[k];
                        }});
    for (int k = 0; k < 4; ++k)
      fields.push_back({mk + ".q[" + std::to_string(k) + "]", [m, k](Calibration& cal) {
                          return &cal.objects[0].markers[m].object_from_marker.rotation.coeffs()[k];
                        }});
  }
  int refused = 0;
  for (const auto& [name, field] : fields) {
    for (double v : kBad) {
      Calibration cal = GoodCalibration();
      *field(cal) = v;
      EXPECT_NE(Why(cal), "") << name << " = " << v << " accepted";
      ++refused;
    }
  }
  EXPECT_EQ(refused, static_cast<int>(fields.size() * std::size(kBad)));
}

// mutate(cal, x) for x just inside (ok) and just outside (refused, message has `key`).
void ExpectLimit(const std::string& key, double inside, double outside,
                 const std::function<void(Calibration&, double)>& mutate) {
  Calibration in = GoodCalibration(), out = GoodCalibration();
  mutate(in, inside);
  mutate(out, outside);
  EXPECT_EQ(Why(in), "") << key << " = " << inside;
  const std::string why = Why(out);
  EXPECT_EQ(why.rfind(key, 0), 0u) << key << " = " << outside << ": '" << why << "'";
}

TEST(CalibrationSanity, EachLimitHoldsOnBothSides) {
  using L = CalibrationLimits;
  ExpectLimit("cameras[1].rig_from_camera.t", 999.0, 1001.0, [](Calibration& c, double x) {
    c.cameras[1].rig_from_camera.translation = Eigen::Vector3d(0, 0, x);
  });
  ExpectLimit("cameras[2].rig_from_camera.t", 0.0011, 0.0009, [](Calibration& c, double x) {
    c.cameras[2].rig_from_camera.translation =
        c.cameras[1].rig_from_camera.translation + Eigen::Vector3d(x, 0, 0);
  });
  ExpectLimit("cameras[0].K", 0.051 * 640, 0.049 * 640, [](Calibration& c, double x) {
    c.cameras[0].camera.params[0] = c.cameras[0].camera.params[1] = x;
  });
  ExpectLimit("cameras[0].K", 99.0 * 640, 101.0 * 640, [](Calibration& c, double x) {
    c.cameras[0].camera.params[0] = c.cameras[0].camera.params[1] = x;
  });
  ExpectLimit("cameras[1].K", 2.9 * 501, 3.1 * 501,
              [](Calibration& c, double x) { c.cameras[1].camera.params[0] = x; });
  ExpectLimit("cameras[1].K", 640.0, 640.5,
              [](Calibration& c, double x) { c.cameras[1].camera.params[2] = x; });
  ExpectLimit("cameras[1].K", 0.0, -0.5,
              [](Calibration& c, double x) { c.cameras[1].camera.params[3] = x; });
  for (int k : {4, 5, 8})
    ExpectLimit("cameras[0].dist[" + std::to_string(k - 4) + "]", -L::kMaxRadTanRadial + 1,
                -L::kMaxRadTanRadial - 1,
                [k](Calibration& c, double x) { c.cameras[0].camera.params[k] = x; });
  for (int k : {6, 7})
    ExpectLimit("cameras[1].dist[" + std::to_string(k - 4) + "]", 0.99, 1.01,
                [k](Calibration& c, double x) { c.cameras[1].camera.params[k] = x; });
  for (int k : {4, 5, 6, 7})
    ExpectLimit("cameras[2].dist[" + std::to_string(k - 4) + "]", 99.0, 101.0,
                [k](Calibration& c, double x) { c.cameras[2].camera.params[k] = x; });
  ExpectLimit("objects[0].markers[1].size", 9.9, 10.1, [](Calibration& c, double x) {
    c.objects[0].markers[1].size = x;
    c.objects[0].markers[1].object_from_marker.translation = Eigen::Vector3d(20, 0, 0);
  });
  ExpectLimit("objects[0].markers[2].object_from_marker.t", 99.0, 101.0,
              [](Calibration& c, double x) {
                c.objects[0].markers[2].object_from_marker.translation = Eigen::Vector3d(0, x, 0);
              });
  // Coincident: same facing, centres closer than half the smaller marker (0.02 m).
  ExpectLimit("objects[0].markers[1].object_from_marker", 0.021, 0.019,
              [](Calibration& c, double x) {
                c.objects[0].markers[1].object_from_marker =
                    Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(x, 0, 0));
              });
}

TEST(CalibrationSanity, BackToBackMarkersAreNotCoincident) {
  Calibration cal = GoodCalibration();
  cal.objects[0].markers[1].object_from_marker =
      Rigid3d(Eigen::Quaterniond(0, 1, 0, 0), Eigen::Vector3d(0, 0, -0.003));  // a 3 mm board
  EXPECT_EQ(Why(cal), "");
}

TEST(CalibrationSanity, CountsAreBounded) {
  Calibration cal = GoodCalibration();
  while (cal.cameras.size() <= CalibrationLimits::kMaxCameras) {
    CalibratedCamera c = cal.cameras[1];
    c.camera.id = "extra" + std::to_string(cal.cameras.size());
    c.rig_from_camera.translation.x() = 0.01 * cal.cameras.size();
    cal.cameras.push_back(c);
  }
  EXPECT_EQ(Why(cal).rfind("cameras: 257 cameras (limit 256)", 0), 0u) << Why(cal);
  cal = GoodCalibration();
  RigidObject& o = cal.objects[0];
  while (o.markers.size() <= CalibrationLimits::kMaxMarkers) {
    MarkerPlacement p = o.markers[0];
    p.id = static_cast<int>(o.markers.size());
    p.object_from_marker.translation.x() = 0.05 * o.markers.size();
    o.markers.push_back(p);
  }
  EXPECT_EQ(Why(cal).rfind("objects: 4097 markers (limit 4096)", 0), 0u) << Why(cal);
}

}  // namespace
}  // namespace mct

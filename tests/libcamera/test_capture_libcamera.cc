// libcamera backend smoke test. Debian 12's libcamera 0.0.3 has no virtual camera, so here the
// CameraManager starts with whatever the machine has (none in CI): opening an unknown camera id
// must fail at Configure with one line naming the camera and listing the cameras present.
// Streaming needs a camera and is reported as SKIPPED (never as passed) without one.
#include <gtest/gtest.h>

#include "capture/libcamera/libcamera_source.h"

namespace mct::capture {
namespace {

SourceConfig Cam() {
  SourceConfig c;
  c.camera_id = "cam0";
  c.width = 640;
  c.height = 480;
  return c;
}

std::string Joined(const std::vector<std::string>& ids) {
  std::string s;
  for (const auto& id : ids) s += (s.empty() ? "" : ", ") + id;
  return s.empty() ? "none" : s;
}

TEST(CaptureLibcamera, UnknownCameraIsAClearErrorListingTheCameras) {
  auto ids = ListLibcameraCameras();
  ASSERT_TRUE(ids.ok()) << ids.error().message;
  LibcameraOptions o;
  o.camera = "/base/no/such/camera";
  LibcameraSource source(o);
  auto st = source.Configure(Cam());
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().message,
            "camera 'cam0': libcamera camera '/base/no/such/camera': not found "
            "(available cameras: " +
                Joined(*ids) + ")");
  EXPECT_EQ(source.state(), SourceState::kClosed);
  EXPECT_FALSE(source.Start().ok());  // never configured
}

TEST(CaptureLibcamera, BadOptionsAreRefusedAtConfigure) {
  LibcameraOptions o;
  o.camera = "x";
  o.format = "NV12";
  LibcameraSource source(o);
  auto st = source.Configure(Cam());
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("format 'NV12' is not R8, YUYV or MJPEG"), std::string::npos);
}

TEST(CaptureLibcamera, Streaming) {
  auto ids = ListLibcameraCameras();
  ASSERT_TRUE(ids.ok()) << ids.error().message;
  if (ids->empty())
    GTEST_SKIP() << "no libcamera camera on this machine (Debian's libcamera 0.0.3 has no "
                    "virtual camera): streaming is not tested";
  GTEST_SKIP() << "libcamera cameras present (" << Joined(*ids)
               << ") but their size is not known to this test: streaming is not tested";
}

}  // namespace
}  // namespace mct::capture

// The daemon's camera re-arm (CameraGroup::RestartCamera) on a V4L2 camera that is unplugged
// (the in-process fake node): the re-arm fails while the node is gone, leaving the camera
// `configured`; a later re-arm must start it again once the node is back (it used to fail for
// good with "cannot stop in state configured"). And the destructor rule of camera_group.h: the
// derived group joins its re-arm threads; the base destructor aborts if one was left.
#include <atomic>
#include <chrono>
#include <memory>
#include <thread>

#include <gtest/gtest.h>

#include "capture/v4l2/v4l2_source.h"
#include "daemon/camera_group.h"
#include "tests/v4l2/fake_v4l2_device.h"

namespace mct::daemon {
namespace {

class OneCameraGroup final : public CameraGroup {
 public:
  explicit OneCameraGroup(capture::CameraSource* s) : s_(s) {}
  ~OneCameraGroup() override { JoinRestarts(); }  // the rule of camera_group.h
  int num_cameras() const override { return 1; }
  capture::CameraSource& camera(int) override { return *s_; }
  Status Configure() override { return OkStatus(); }
  Status Start() override { return s_->Start(); }
  Status Stop() override { return s_->Stop(); }
  double fps() const override { return 30.0; }

 private:
  capture::CameraSource* s_;
};

// A group that breaks camera_group.h's rule: no JoinRestarts() in its destructor.
class ForgetfulGroup final : public CameraGroup {
 public:
  explicit ForgetfulGroup(capture::CameraSource* s) : s_(s) {}
  int num_cameras() const override { return 1; }
  capture::CameraSource& camera(int) override { return *s_; }
  Status Configure() override { return OkStatus(); }
  Status Start() override { return s_->Start(); }
  Status Stop() override { return s_->Stop(); }
  double fps() const override { return 30.0; }

 private:
  capture::CameraSource* s_;
};

struct FakeCamera {
  std::shared_ptr<capture::testing::FakeV4l2Device> fake =
      std::make_shared<capture::testing::FakeV4l2Device>(capture::testing::FakeV4l2Config{});
  std::unique_ptr<capture::V4l2Source> source;
  FakeCamera() {
    capture::V4l2Options o;
    o.device = "/dev/video0";
    o.poll_timeout_ms = 10;
    source = std::make_unique<capture::V4l2Source>(o, fake);
    capture::SourceConfig c;
    c.camera_id = "cam0";
    c.width = 64;
    c.height = 48;
    EXPECT_TRUE(source->Configure(c).ok());
  }
};

// The derived destructor joins its background re-arm while its camera(k) still exists; the
// base destructor only checks that it was done (a join there would run after the derived part
// is gone: a re-arm still running would call a pure virtual camera(k)).
TEST(DaemonCameraGroup, DerivedDestructorJoinsABackgroundRearm) {
  FakeCamera cam;
  auto group = std::make_unique<OneCameraGroup>(cam.source.get());
  ASSERT_TRUE(group->Start().ok());
  std::atomic<bool> done{false};
  ASSERT_TRUE(group->RestartCameraInBackground(0, [&](const Status&) { done = true; }));
  group.reset();  // joins: the re-arm finished before the destructor returned
  EXPECT_TRUE(done.load());
  (void)cam.source->Stop();
}

TEST(DaemonCameraGroupDeathTest, BaseDestructorAbortsWhenTheRuleIsBroken) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        FakeCamera cam;
        auto group = std::make_unique<ForgetfulGroup>(cam.source.get());
        (void)group->Start();
        (void)group->RestartCameraInBackground(0, nullptr);
        while (group->restarting(0)) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        group.reset();  // the re-arm ended, its thread not joined: the rule's check aborts
      },
      "derived destructor must call JoinRestarts");
}

TEST(DaemonCameraGroup, RearmRetriesACameraWhoseLastRearmFailed) {
  auto fake =
      std::make_shared<capture::testing::FakeV4l2Device>(capture::testing::FakeV4l2Config{});
  capture::V4l2Options o;
  o.device = "/dev/video0";
  o.poll_timeout_ms = 10;
  capture::V4l2Source source(o, fake);
  capture::SourceConfig c;
  c.camera_id = "cam0";
  c.width = 64;
  c.height = 48;
  ASSERT_TRUE(source.Configure(c).ok());
  OneCameraGroup group(&source);
  ASSERT_TRUE(group.Start().ok());
  fake->Vanish();
  for (int i = 0; i < 200 && source.state() != capture::SourceState::kError; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(source.state(), capture::SourceState::kError);
  EXPECT_FALSE(group.RestartCamera(0).ok());  // still unplugged
  EXPECT_EQ(source.state(), capture::SourceState::kConfigured);
  fake->Reappear();
  auto st = group.RestartCamera(0);
  ASSERT_TRUE(st.ok()) << st.error().message;
  EXPECT_EQ(source.state(), capture::SourceState::kStreaming);
  for (int i = 0; i < 200 && fake->queued() == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_TRUE(fake->Produce());
  EXPECT_TRUE(source.frames().PopFor(2'000'000'000));
}

}  // namespace
}  // namespace mct::daemon

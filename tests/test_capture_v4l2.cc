// V4L2 backend on the in-process fake node (tests/v4l2/fake_v4l2_device.h): every format to
// grey, multi-planar with a data offset, sequence gaps and wrap, ERROR buffers, spurious wake-ups
// (EAGAIN), a vanishing and reappearing node, controls and their ranges, timestamp sources, and
// the Configure errors (wrong format or size, not a capture node, no such node).
#include <linux/videodev2.h>

#include <chrono>
#include <memory>
#include <thread>

#include <gtest/gtest.h>

#include "capture/v4l2/v4l2_source.h"
#include "tests/v4l2/fake_v4l2_device.h"

namespace mct::capture {
namespace {

using testing::FakeFrame;
using testing::FakeV4l2Config;
using testing::FakeV4l2Device;

constexpr int64_t kWaitNs = 2'000'000'000;

SourceConfig Cam(int w = 64, int h = 48) {
  SourceConfig c;
  c.camera_id = "cam0";
  c.width = w;
  c.height = h;
  return c;
}

V4l2Options Opts(V4l2Format f = V4l2Format::kGrey) {
  V4l2Options o;
  o.device = "/dev/video0";
  o.format = f;
  o.poll_timeout_ms = 10;
  return o;
}

struct Rig {
  explicit Rig(FakeV4l2Config fc = {}, V4l2Options o = Opts())
      : fake(std::make_shared<FakeV4l2Device>(std::move(fc))), source(std::move(o), fake) {}
  Status Configure(const SourceConfig& c = Cam()) { return source.Configure(c); }
  void StartStreaming() {
    ASSERT_TRUE(Configure().ok());
    auto st = source.Start();
    ASSERT_TRUE(st.ok()) << st.error().message;
  }
  // Produces one frame once the source has a buffer queued.
  void Produce(const FakeFrame& f = {}) {
    for (int i = 0; i < 200 && fake->queued() == 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE(fake->Produce(f));
  }
  FrameHandle Next() { return source.frames().PopFor(kWaitNs); }
  std::shared_ptr<FakeV4l2Device> fake;
  V4l2Source source;
};

// Largest |decoded - expected| over the frame.
int MaxPixelError(const FrameHandle& h, uint32_t sequence) {
  int worst = 0;
  const cv::Mat img = h.image();
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      worst = std::max(
          worst, std::abs(int{img.at<uint8_t>(y, x)} - int{FakeV4l2Device::Pixel(x, y, sequence)}));
  return worst;
}

TEST(CaptureV4l2, GreyFramesCarrySequenceAndDriverTimestamp) {
  Rig r;
  r.StartStreaming();
  EXPECT_EQ(r.source.driver_buffers(), 4);
  EXPECT_FALSE(r.source.multiplanar());
  for (uint32_t i = 0; i < 3; ++i) {
    r.Produce();
    FrameHandle h = r.Next();
    ASSERT_TRUE(h) << i;
    EXPECT_EQ(h.meta().sequence, i);
    EXPECT_EQ(h.meta().source_frame, i);
    EXPECT_EQ(h.meta().trigger_ns, 1'000'000'000'000 + int64_t{i} * 10'000'000);
    EXPECT_EQ(h.meta().camera_id, "cam0");
    EXPECT_EQ(MaxPixelError(h, i), 0);
  }
  EXPECT_EQ(r.source.last_timestamp_source(), V4l2TimestampSource::kEndOfFrame);
  EXPECT_EQ(r.source.counters().frames_captured, 3u);
  EXPECT_EQ(r.source.stats().frames_lost, 0u);
  ASSERT_TRUE(r.source.Stop().ok());
  EXPECT_FALSE(r.fake->streaming());
}

class CaptureV4l2Format : public ::testing::TestWithParam<V4l2Format> {};

TEST_P(CaptureV4l2Format, ConvertsToGrey) {
  FakeV4l2Config fc;
  fc.row_padding = 8;  // bytesperline > width * bpp must be honoured
  Rig r(fc, Opts(GetParam()));
  r.StartStreaming();
  for (uint32_t i = 0; i < 2; ++i) {
    r.Produce();
    FrameHandle h = r.Next();
    ASSERT_TRUE(h);
    // MJPEG is lossy (quality 95 on a smooth ramp); the others are exact.
    EXPECT_LE(MaxPixelError(h, i), GetParam() == V4l2Format::kMjpeg ? 4 : 0)
        << V4l2FormatName(GetParam());
  }
}
INSTANTIATE_TEST_SUITE_P(AllFormats, CaptureV4l2Format,
                         ::testing::Values(V4l2Format::kGrey, V4l2Format::kY16, V4l2Format::kYuyv,
                                           V4l2Format::kMjpeg),
                         [](const auto& p) { return std::string(V4l2FormatName(p.param)); });

TEST(CaptureV4l2, MultiplanarWithDataOffset) {
  FakeV4l2Config fc;
  fc.caps = V4L2_CAP_VIDEO_CAPTURE_MPLANE | V4L2_CAP_STREAMING;
  fc.data_offset = 128;
  Rig r(fc, Opts(V4l2Format::kYuyv));
  r.StartStreaming();
  EXPECT_TRUE(r.source.multiplanar());
  r.Produce();
  FrameHandle h = r.Next();
  ASSERT_TRUE(h);
  EXPECT_EQ(MaxPixelError(h, 0), 0);
}

TEST(CaptureV4l2, SequenceGapsAreLostFramesAndTheWrapIsNot) {
  Rig r;
  r.StartStreaming();
  r.Produce({.skip = 0xFFFFFFFEu});  // driver sequence 0xFFFFFFFE
  r.Produce();                       // 0xFFFFFFFF
  r.Produce();                       // 0 (32-bit wrap)
  r.Produce({.skip = 3});            // 4: frames 1, 2, 3 lost
  std::vector<uint64_t> seq;
  for (int i = 0; i < 4; ++i) {
    FrameHandle h = r.Next();
    ASSERT_TRUE(h);
    seq.push_back(h.meta().sequence);
  }
  EXPECT_EQ(seq, (std::vector<uint64_t>{0, 1, 2, 6}));
  EXPECT_EQ(r.source.stats().frames_lost, 3u);
  EXPECT_EQ(r.source.stats().sequence_gaps, 1u);
  EXPECT_EQ(r.source.stats().timestamp_regressions, 1u);  // the fake's time wraps with it
}

TEST(CaptureV4l2, ErrorBuffersAreSkippedCountedAndRequeued) {
  Rig r;
  r.StartStreaming();
  r.Produce({.flags = V4L2_BUF_FLAG_ERROR});
  r.Produce({.flags = V4L2_BUF_FLAG_ERROR});
  r.Produce();
  FrameHandle h = r.Next();
  ASSERT_TRUE(h);
  EXPECT_EQ(h.meta().sequence, 2u);  // the error frames keep their sequence numbers
  EXPECT_EQ(r.source.stats().error_buffers, 2u);
  EXPECT_EQ(r.source.counters().frames_skipped, 2u);
  EXPECT_EQ(r.source.stats().frames_lost, 0u);
  const auto notices = r.source.TakeNotices();
  ASSERT_EQ(notices.size(), 1u);  // named once, counted always
  EXPECT_NE(notices[0].find("V4L2_BUF_FLAG_ERROR"), std::string::npos) << notices[0];
  EXPECT_EQ(r.source.state(), SourceState::kStreaming);
}

TEST(CaptureV4l2, EveryBufferIsRequeuedWhileTheConsumerHoldsFrames) {
  Rig r;
  r.StartStreaming();
  std::vector<FrameHandle> held;
  for (int i = 0; i < 6; ++i) {  // more frames than driver buffers, all held by the consumer
    r.Produce();
    held.push_back(r.Next());
    ASSERT_TRUE(held.back()) << i;
  }
  for (int i = 0; i < 200 && r.fake->queued() < 4; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(r.fake->queued(), 4);
}

TEST(CaptureV4l2, SpuriousWakeupsEndInEagainAndAreHarmless) {
  Rig r;
  r.StartStreaming();
  r.fake->SpuriousWakeups(20);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  r.Produce();
  ASSERT_TRUE(r.Next());
  EXPECT_EQ(r.source.state(), SourceState::kStreaming);
  EXPECT_EQ(r.source.counters().frames_skipped, 0u);
}

TEST(CaptureV4l2, VanishingNodeIsAnErrorAndTheNextStartReopensIt) {
  Rig r;
  r.StartStreaming();
  r.Produce();
  ASSERT_TRUE(r.Next());
  r.fake->Vanish();
  for (int i = 0; i < 200 && r.source.state() != SourceState::kError; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(r.source.state(), SourceState::kError);
  EXPECT_NE(r.source.error_message().find("camera 'cam0': /dev/video0"), std::string::npos)
      << r.source.error_message();
  EXPECT_FALSE(r.Next());  // the pool was stopped: a consumer never blocks on a dead camera
  ASSERT_TRUE(r.source.Stop().ok());
  EXPECT_FALSE(r.source.Start().ok());  // still unplugged
  r.fake->Reappear();
  auto st = r.source.Start();
  ASSERT_TRUE(st.ok()) << st.error().message;
  EXPECT_EQ(r.fake->opens(), 2);  // the failed Start could not open it
  r.Produce();
  ASSERT_TRUE(r.Next());
  EXPECT_EQ(r.source.state(), SourceState::kStreaming);
}

// Configure's error for this fake / options (empty when it succeeds).
std::string ConfigureError(FakeV4l2Config fc, V4l2Options o, SourceConfig c = Cam()) {
  Rig r(std::move(fc), std::move(o));
  auto st = r.Configure(c);
  return st.ok() ? "" : st.error().message;
}

TEST(CaptureV4l2, ConfigureErrorsNameCameraDeviceAndWhat) {
  FakeV4l2Config yuyv_only;
  yuyv_only.formats = {V4L2_PIX_FMT_YUYV};
  EXPECT_EQ(ConfigureError(yuyv_only, Opts()),
            "camera 'cam0': /dev/video0: does not offer pixel format GREY (it offers: YUYV)");
  EXPECT_EQ(ConfigureError({}, Opts(), Cam(640, 480)),
            "camera 'cam0': /dev/video0: does not offer 640x480 in GREY (the driver chose 64x48)");
  FakeV4l2Config output;
  output.caps = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;
  EXPECT_NE(ConfigureError(output, Opts())
                .find("camera 'cam0': /dev/video0: is not a video capture device (driver 'fake'"),
            std::string::npos);
  FakeV4l2Config no_streaming;
  no_streaming.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
  EXPECT_NE(ConfigureError(no_streaming, Opts()).find("does not support streaming I/O"),
            std::string::npos);
  V4l2Options other = Opts();
  other.device = "/dev/video7";
  EXPECT_EQ(ConfigureError({}, other),
            "camera 'cam0': /dev/video7: cannot open: No such file or directory");
  FakeV4l2Config one_buffer;
  one_buffer.max_buffers = 1;
  EXPECT_NE(ConfigureError(one_buffer, Opts()).find("granted 1 MMAP buffers"), std::string::npos);
}

TEST(CaptureV4l2, ExposureAndGainAreSetInRange) {
  V4l2Options o = Opts();
  o.exposure_us = 2000.0;
  o.gain = 100;
  o.fps = 15.0;
  Rig r({}, o);
  auto st = r.Configure();
  ASSERT_TRUE(st.ok()) << st.error().message;
  EXPECT_EQ(r.fake->control(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(r.fake->control(V4L2_CID_EXPOSURE_ABSOLUTE), 20);  // 100 us units
  EXPECT_EQ(r.fake->control(V4L2_CID_GAIN), 100);
  EXPECT_DOUBLE_EQ(r.fake->fps(), 15.0);
  EXPECT_DOUBLE_EQ(r.source.actual_fps(), 15.0);
}

TEST(CaptureV4l2, ControlOutOfRangeOrMissingIsAClearError) {
  V4l2Options o = Opts();
  o.gain = 300;
  EXPECT_EQ(ConfigureError({}, o),
            "camera 'cam0': /dev/video0: gain 300 is out of range: control V4L2_CID_GAIN (Fake "
            "control 9963795) takes 0..255");
  o.gain.reset();
  o.exposure_us = 1e6;  // 10000 x 100 us > 5000
  EXPECT_NE(ConfigureError({}, o).find("exposure_us 1e+06 (10000 x 100 us) is out of range"),
            std::string::npos);
  FakeV4l2Config bare;
  bare.controls.clear();
  EXPECT_EQ(ConfigureError(bare, o),
            "camera 'cam0': /dev/video0: has no control V4L2_CID_EXPOSURE_ABSOLUTE (for "
            "exposure_us 1e+06 (10000 x 100 us))");
}

TEST(CaptureV4l2, StartOfExposureFlagIsReported) {
  FakeV4l2Config fc;
  fc.timestamp_flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  Rig r(fc);
  r.StartStreaming();
  r.Produce();
  FrameHandle h = r.Next();
  ASSERT_TRUE(h);
  EXPECT_EQ(h.meta().trigger_ns, 1'000'000'000'000);
  EXPECT_EQ(r.source.last_timestamp_source(), V4l2TimestampSource::kStartOfExposure);
}

TEST(CaptureV4l2, NonMonotonicDriverClockFallsBackToHostArrival) {
  FakeV4l2Config fc;
  fc.timestamp_flags = V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN;
  Rig r(fc);
  r.StartStreaming();
  const int64_t before = MonotonicNowNs();
  r.Produce();
  FrameHandle h = r.Next();
  ASSERT_TRUE(h);
  EXPECT_GE(h.meta().trigger_ns, before);
  EXPECT_LE(h.meta().trigger_ns, h.meta().arrival_ns);
  EXPECT_EQ(r.source.last_timestamp_source(), V4l2TimestampSource::kHostArrival);
  const auto notices = r.source.TakeNotices();
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_NE(notices[0].find("not CLOCK_MONOTONIC"), std::string::npos);
}

TEST(CaptureV4l2, CorruptPayloadIsSkipped) {
  for (V4l2Format f : {V4l2Format::kMjpeg, V4l2Format::kGrey}) {
    Rig r({}, Opts(f));
    r.StartStreaming();
    r.Produce({.corrupt = true});
    r.Produce();
    FrameHandle h = r.Next();
    ASSERT_TRUE(h) << V4l2FormatName(f);
    EXPECT_EQ(h.meta().sequence, 1u);
    EXPECT_EQ(r.source.stats().bad_payload, 1u) << V4l2FormatName(f);
    EXPECT_EQ(r.source.counters().frames_skipped, 1u);
  }
}

TEST(CaptureV4l2, StallWatchdogAndTeardownReleaseEverything) {
  auto fake = std::make_shared<FakeV4l2Device>(FakeV4l2Config{});
  {
    V4l2Source s(Opts(), fake);
    SourceConfig c = Cam();
    c.stall_timeout_ns = 50'000'000;
    ASSERT_TRUE(s.Configure(c).ok());
    ASSERT_TRUE(s.Start().ok());
    for (int i = 0; i < 200 && s.state() != SourceState::kError; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    EXPECT_EQ(s.state(), SourceState::kError);  // no frame: the capture loop's watchdog fired
    EXPECT_NE(s.error_message().find("no frame for"), std::string::npos);
    EXPECT_EQ(fake->mapped(), 4);
  }
  EXPECT_EQ(fake->mapped(), 0);
  EXPECT_EQ(fake->Open("/dev/video0", 0), 42);  // closed by the destructor
}

TEST(CaptureV4l2, OptionsCheck) {
  V4l2Options o = Opts();
  EXPECT_TRUE(o.Check());
  o.buffers = 3;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why, "v4l2: buffers must be in [4, 32]");
  EXPECT_EQ(V4l2FormatFromName("MJPEG"), V4l2Format::kMjpeg);
  EXPECT_FALSE(V4l2FormatFromName("MJPG"));
}

}  // namespace
}  // namespace mct::capture

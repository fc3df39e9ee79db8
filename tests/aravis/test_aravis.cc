// AravisSource against libaravis's in-process fake GigE Vision camera (GVCP/GVSP over UDP on
// 127.0.0.1). Runs in its own network namespace (tests/aravis/in_netns.sh: the fake binds port
// 3956 on the broadcast address too). The pure helpers (frame ids, clock offset, pixel
// conversion) are tested without a camera.
#include <arv.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <vector>

#include "capture/aravis/aravis_frames.h"
#include "capture/aravis/aravis_source.h"

namespace mct::capture {
namespace {

#define ASSERT_OK(expr)                                            \
  do {                                                             \
    const Status st_ = (expr);                                     \
    ASSERT_TRUE(st_.ok()) << #expr << ": " << st_.error().message; \
  } while (0)

TEST(AravisFrameIds, GapsAndTheSixteenBitWrap) {
  FrameIdTracker t;
  EXPECT_EQ(t.Next(65533), 0u);
  EXPECT_EQ(t.Next(65534), 0u);
  EXPECT_EQ(t.Next(65535), 0u);
  EXPECT_EQ(t.Next(1), 0u);  // 65535 -> 1: 0 is never sent
  EXPECT_EQ(t.Next(4), 2u);
  EXPECT_EQ(t.Next(65534), 0u);      // an older id (camera reset): nothing seen lost
  EXPECT_EQ(t.Next(2), 2u);          // 65535 and 1 lost across the wrap
  EXPECT_EQ(t.Next(70000), 69997u);  // extended ids: plain difference
  t.Reset();
  EXPECT_EQ(t.Next(9), 0u);
}

TEST(AravisClockOffset, KeepsTheSmallestDelayAndFollowsDrift) {
  ClockOffsetEstimator e(1000);  // 1 us per s
  EXPECT_EQ(e.Update(1'000'000'000, 1'000'500'000), 500'000);
  EXPECT_EQ(e.Update(2'000'000'000, 2'000'900'000), 501'000);  // +1 us leak, later sample larger
  EXPECT_EQ(e.Update(3'000'000'000, 3'000'200'000), 200'000);  // a faster arrival wins
}

TEST(AravisPixels, MonoShiftsBayerAndRgbToGrey) {
  const uint16_t mono16[4] = {0x0000, 0x00ff, 0x1234, 0xffff};
  uint8_t out[4];
  ConvertToMono8(CameraPixels::kMono16, reinterpret_cast<const uint8_t*>(mono16), 4, 1, out, 4);
  EXPECT_EQ(out[0], 0);
  EXPECT_EQ(out[1], 0);
  EXPECT_EQ(out[2], 0x12);
  EXPECT_EQ(out[3], 0xff);
  const uint16_t mono12[2] = {0x0fff, 0x0800};
  ConvertToMono8(CameraPixels::kMono12, reinterpret_cast<const uint8_t*>(mono12), 2, 1, out, 2);
  EXPECT_EQ(out[0], 0xff);
  EXPECT_EQ(out[1], 0x80);
  const uint8_t rgb[6] = {255, 0, 0, 0, 0, 255};
  ConvertToMono8(CameraPixels::kRGB8, rgb, 2, 1, out, 2);
  EXPECT_NEAR(out[0], 76, 1);  // 0.299 * 255
  EXPECT_NEAR(out[1], 29, 1);  // 0.114 * 255
  std::vector<uint8_t> bayer(16 * 16, 100), grey(16 * 16);
  ConvertToMono8(CameraPixels::kBayerRG8, bayer.data(), 16, 16, grey.data(), 16);
  EXPECT_EQ(grey[8 * 16 + 8], 100);  // a flat mosaic stays flat
  CameraPixels p;
  EXPECT_TRUE(CameraPixelsFromName("Mono12", &p));
  EXPECT_FALSE(CameraPixelsFromName("YUV422", &p));
}

// The fake's image: pixel (x, y) = (x + 3 y + frame_id) mod 256 in the camera's format.
void Fill(ArvBuffer* buffer, void*, guint32, guint32, ArvPixelFormat format) {
  size_t size = 0;
  auto* data = static_cast<uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  const unsigned id = static_cast<unsigned>(arv_buffer_get_frame_id(buffer));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const uint8_t v = static_cast<uint8_t>(x + 3 * y + id);
      if (format == ARV_PIXEL_FORMAT_MONO_16) {
        data[2 * (y * w + x)] = 0x5a;  // low byte dropped by the >> 8
        data[2 * (y * w + x) + 1] = v;
      } else {
        data[y * w + x] = v;
      }
    }
}

class AravisFake : public ::testing::Test {
 protected:
  void SetUp() override { StartFake(); }
  void TearDown() override {
    source_.reset();
    StopFake();
  }
  void StartFake() {
    fake_ = arv_gv_fake_camera_new_full("127.0.0.1", "GV01", nullptr);
    ASSERT_TRUE(fake_ && arv_gv_fake_camera_is_running(fake_)) << "no fake camera";
    ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(fake_);
    arv_fake_camera_set_fill_pattern(fc, &Fill, nullptr);
    arv_fake_camera_set_trigger_frequency(fc, 1000.0);  // software trigger latency <= 1 ms
  }
  void StopFake() {
    if (fake_) g_object_unref(fake_);
    fake_ = nullptr;
  }
  SourceConfig Config(int w = 64, int h = 48) {
    SourceConfig c;
    c.camera_id = "cam0";
    c.width = w;
    c.height = h;
    c.pool.num_buffers = 8;
    c.pool.queue_capacity = 4;
    c.stall_timeout_ns = 400'000'000;
    return c;
  }
  AravisOptions Options() {
    AravisOptions o;
    o.device = "127.0.0.1";
    o.fps = 200;
    return o;
  }
  Status Open(const AravisOptions& o, const SourceConfig& c) {
    source_ = std::make_unique<AravisSource>(o);
    return source_->Configure(c);
  }
  ArvGvFakeCamera* fake_ = nullptr;
  std::unique_ptr<AravisSource> source_;
};

TEST_F(AravisFake, SoftwareTriggerStreamsIntoThePoolAcrossTheFrameIdWrap) {
  ASSERT_OK(Open(Options(), Config()));
  ASSERT_OK(source_->Start());
  FramePool& pool = source_->frames();
  uint64_t prev_seq = 0;
  int64_t prev_id = -1;
  bool wrapped = false;
  std::vector<int64_t> delays;     // arrival - trigger: the transport's delay
  for (int n = 0; n < 200; ++n) {  // the fake starts at frame id 65400: wraps after 135
    FrameHandle f = pool.PopFor(2'000'000'000);
    ASSERT_TRUE(f) << "frame " << n << ": " << source_->error_message();
    // Zero copy: the frame is pool memory, holds the camera's pixels, and no frame was copied
    // (frames_converted below): Aravis received them straight into the pool's buffer.
    EXPECT_EQ(f.data(), pool.buffer_address(f.buffer_index()));
    const FrameMetadata& m = f.meta();
    const auto id = static_cast<unsigned>(m.source_frame);
    EXPECT_EQ(f.data()[5 * 64 + 7], static_cast<uint8_t>(7 + 15 + id));
    if (n > 0) {
      EXPECT_EQ(m.sequence, prev_seq + 1) << "lost a frame at id " << id;
    }
    if (prev_id > static_cast<int64_t>(id)) wrapped = true;
    EXPECT_GT(m.arrival_ns, 0);
    EXPECT_LE(m.trigger_ns, m.arrival_ns);  // the camera's time on the host clock: before arrival
    delays.push_back(m.arrival_ns - m.trigger_ns);
    EXPECT_EQ(m.trigger_ns % 5'000'000, 0) << "not on the 200 Hz trigger grid";
    prev_seq = m.sequence;
    prev_id = id;
  }
  EXPECT_TRUE(wrapped);
  // A loaded machine may hold the capture thread back now and then: the median is the check.
  std::nth_element(delays.begin(), delays.begin() + delays.size() / 2, delays.end());
  EXPECT_LT(delays[delays.size() / 2], 20'000'000);
  const AravisStats s = source_->stats();
  EXPECT_EQ(s.frames_lost, 0u);
  EXPECT_EQ(s.frames_converted, 0u);
  EXPECT_GE(s.triggers, 200u);
  EXPECT_EQ(source_->state(), SourceState::kStreaming);
  EXPECT_TRUE(source_->Stop().ok());
}

TEST_F(AravisFake, Mono16IsShiftedToEightBits) {
  AravisOptions o = Options();
  o.pixel_format = "Mono16";
  ASSERT_OK(Open(o, Config()));
  ASSERT_OK(source_->Start());
  FrameHandle f = source_->frames().PopFor(2'000'000'000);
  ASSERT_TRUE(f) << source_->error_message();
  const auto id = static_cast<unsigned>(f.meta().source_frame);
  EXPECT_EQ(f.data()[5 * 64 + 7], static_cast<uint8_t>(7 + 15 + id));
  EXPECT_GE(source_->stats().frames_converted, 1u);
}

TEST_F(AravisFake, HardwareTriggerFeaturesAreWritten) {
  AravisOptions o = Options();
  o.trigger = AravisTrigger::kHardware;
  o.trigger_source = "Line0";
  ASSERT_OK(Open(o, Config()));
  EXPECT_EQ(*source_->ReadString("TriggerSelector"), "FrameStart");
  EXPECT_EQ(*source_->ReadString("TriggerMode"), "On");
  EXPECT_EQ(*source_->ReadString("TriggerSource"), "Line0");
  EXPECT_EQ(*source_->ReadString("TriggerActivation"), "RisingEdge");
  EXPECT_EQ(*source_->ReadNumber("Width"), 64);
  ASSERT_OK(source_->Start());  // Line0 never fires: no frame
  EXPECT_FALSE(source_->frames().PopFor(200'000'000));
}

// No trigger pulse is legitimate (the generator is off): several stall periods (400 ms here)
// pass without the camera entering `error` (it used to flap error -> re-arm -> error); it
// reports that it waits, confirmed by its control channel.
TEST_F(AravisFake, HardwareTriggerWithoutPulsesWaits) {
  AravisOptions o = Options();
  o.trigger = AravisTrigger::kHardware;
  ASSERT_OK(Open(o, Config()));
  ASSERT_OK(source_->Start());
  const int64_t t0 = MonotonicNowNs();
  while (MonotonicNowNs() - t0 < 1'600'000'000) {  // 4 stall periods
    EXPECT_FALSE(source_->frames().PopFor(100'000'000));
    ASSERT_EQ(source_->state(), SourceState::kStreaming) << source_->error_message();
  }
  EXPECT_NE(source_->waiting().find("waiting for trigger on Line0: no frame for"),
            std::string::npos)
      << source_->waiting();
  EXPECT_GT(source_->waiting_confirmed_ns(), t0);
  const std::vector<std::string> notices = source_->TakeNotices();
  ASSERT_FALSE(notices.empty());
  EXPECT_NE(notices[0].find("camera 'cam0': waiting for trigger on Line0"), std::string::npos);
  EXPECT_EQ(notices.size(), 1u) << "one notice per 10 s, not one per probe";
  // A gone camera (no answer on the control channel) is aravis.hardware_trigger's: each GVCP
  // request to it blocks 2.5-7 s here, too long for this executable.
}

TEST_F(AravisFake, BadSettingsNameTheCameraAndTheFeature) {
  auto error = [&](const AravisOptions& o, SourceConfig c) {
    Status st = Open(o, c);
    return st.ok() ? std::string("ok") : st.error().message;
  };
  AravisOptions o = Options();
  o.exposure_us = 1e9;
  EXPECT_EQ(error(o, Config()),
            "camera 'cam0' (127.0.0.1): ExposureTime: 1e+09 us out of range [10, 1e+07]");
  o = Options();
  o.pixel_format = "Mono12";
  EXPECT_NE(error(o, Config())
                .find("camera 'cam0' (127.0.0.1): PixelFormat: 'Mono12' not "
                      "offered"),
            std::string::npos);
  o = Options();
  o.trigger = AravisTrigger::kHardware;
  o.trigger_source = "Line3";
  EXPECT_EQ(error(o, Config()),
            "camera 'cam0' (127.0.0.1): TriggerSource: 'Line3' not offered (offers: Line0, "
            "Software)");
  o = Options();
  o.gain_db = 99;
  EXPECT_NE(error(o, Config()).find("Gain: 99 out of range"), std::string::npos);
  o = Options();
  o.device.clear();
  o.serial = "NOPE";
  EXPECT_NE(error(o, Config()).find("camera 'cam0': no Aravis device with serial 'NOPE'"),
            std::string::npos);
  EXPECT_NE(error(Options(), Config(100000, 48)).find("Width: 100000 out of range"),
            std::string::npos);
}

TEST_F(AravisFake, LostPacketsAreCountedAsDroppedFrames) {
  g_object_set(fake_, "gvsp-lost-ratio", 0.02, nullptr);
  AravisOptions o = Options();
  o.packet_resend = false;
  ASSERT_OK(Open(o, Config(320, 240)));  // 56 packets a frame: ~2/3 of frames hit
  ASSERT_OK(source_->Start());
  int got = 0;
  for (int n = 0; n < 40; ++n)
    if (source_->frames().PopFor(1'000'000'000)) ++got;
  const AravisStats s = source_->stats();
  EXPECT_GT(got, 5);
  EXPECT_GT(s.incomplete + s.id_gaps, 5u);
  EXPECT_EQ(s.frames_lost, s.incomplete + s.id_gaps);
  EXPECT_EQ(source_->state(), SourceState::kStreaming);
}

TEST_F(AravisFake, AVanishedCameraErrorsAndRejoinsAfterRestart) {
  ASSERT_OK(Open(Options(), Config()));
  ASSERT_OK(source_->Start());
  ASSERT_TRUE(source_->frames().PopFor(2'000'000'000));
  StopFake();
  const int64_t t0 = MonotonicNowNs();
  while (source_->state() != SourceState::kError && MonotonicNowNs() - t0 < 5'000'000'000)
    (void)source_->frames().PopFor(50'000'000);
  ASSERT_EQ(source_->state(), SourceState::kError);
  EXPECT_NE(source_->error_message().find("camera 'cam0'"), std::string::npos);
  // Re-armed while still gone: back in `error` (the owner retries), not stuck in `configured`.
  ASSERT_OK(source_->Stop());
  ASSERT_OK(source_->Start());
  EXPECT_EQ(source_->state(), SourceState::kError);
  EXPECT_NE(source_->error_message().find("cannot open Aravis device '127.0.0.1'"),
            std::string::npos);
  StartFake();
  const int64_t t1 = MonotonicNowNs();
  ASSERT_TRUE(source_->Stop().ok());
  ASSERT_OK(source_->Start());
  FrameHandle f = source_->frames().PopFor(2'000'000'000);
  ASSERT_TRUE(f) << source_->error_message();
  EXPECT_LT(MonotonicNowNs() - t1, 2'000'000'000) << "rejoined too slowly";
  EXPECT_GE(source_->stats().reopens, 2u);
  EXPECT_EQ(source_->counters().frames_lost, source_->stats().frames_lost);
}

}  // namespace
}  // namespace mct::capture

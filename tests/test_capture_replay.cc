// Replay backend: a small layout-A folder written here (cv::imwrite + WriteCalibXml) replayed
// in real time (recorded timestamps) and as fast as possible (never dropping), with looping.
#include <chrono>
#include <fstream>
#include <memory>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/imageio/image_io.h"
#include "capture/source/replay_source.h"
#include "config/image_folder.h"
#include "tests/support/capture_util.h"
#include "tests/support/config_temp_dir.h"

namespace mct::capture {
namespace {

using testing::RecordingConsumer;

constexpr int kW = 64, kH = 48;
constexpr int64_t kT0 = 5'000'000'000;  // recorded session clock
const std::vector<int64_t> kOffsets = {0, 10'000'000, 40'000'000, 45'000'000, 90'000'000};

uint8_t Pixel(int cam, int frame) { return static_cast<uint8_t>(20 * frame + cam + 1); }

// Two cameras, frames 0..4 (camera 1 lacks frame `missing_in_cam1` if >= 0), optional
// irregular timestamps.
void WriteSession(const std::string& dir, bool timestamps, int missing_in_cam1 = -1) {
  for (int cam = 0; cam < 2; ++cam) {
    const std::string cdir = dir + "/" + std::to_string(cam);
    std::filesystem::create_directories(cdir);
    Camera c;
    c.id = "cam" + std::to_string(cam);
    c.width = kW;
    c.height = kH;
    c.params = {50, 50, 32, 24, 0, 0, 0, 0, 0};
    ASSERT_TRUE(WriteCalibXml(cdir + "/calib.xml", c).ok());
    for (int f = 0; f < 5; ++f) {
      if (cam == 1 && f == missing_in_cam1) continue;
      cv::Mat img(kH, kW, CV_8UC1, cv::Scalar(Pixel(cam, f)));
      img.at<uint8_t>(kH - 1, kW - 1) = static_cast<uint8_t>(f);
      ASSERT_TRUE(cv::imwrite(cdir + "/" + std::to_string(f) + ".png", img));
    }
  }
  if (timestamps) {
    std::ofstream ts(dir + "/timestamps.csv");
    ts << "frame,t_ns\n";
    for (int f = 0; f < 5; ++f) ts << f << "," << kT0 + kOffsets[f] << "\n";
  }
}

std::unique_ptr<ReplaySession> Open(const std::string& dir, const ReplayOptions& o) {
  auto s = ReplaySession::Open(dir, o);
  EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().message);
  return s.ok() ? std::move(s.value()) : nullptr;
}

std::vector<std::vector<RecordingConsumer::Record>> PlayToEnd(ReplaySession* s) {
  std::vector<std::unique_ptr<RecordingConsumer>> consumers;
  for (int k = 0; k < s->num_cameras(); ++k)
    consumers.push_back(std::make_unique<RecordingConsumer>(&s->camera(k)));
  EXPECT_TRUE(s->Start().ok());
  const auto t0 = std::chrono::steady_clock::now();
  while (!s->finished() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  EXPECT_TRUE(s->finished());
  std::vector<std::vector<RecordingConsumer::Record>> out;
  for (auto& c : consumers) {
    c->Finish();  // returns once the drained pool reports end of stream
    out.push_back(c->records());
  }
  EXPECT_TRUE(s->Stop().ok());
  return out;
}

TEST(CaptureReplay, RealTimeDeliversAllFramesInOrderWithRecordedTimestamps) {
  mct::testing::ConfigTempDir tmp;
  WriteSession(tmp.path(), true);
  ReplayOptions o;
  // Room for the whole session in the queue: what is checked is the pacing and the stamps, not
  // whether the consumer thread is scheduled within 4 frame periods (on a loaded 2-core CI host
  // it sometimes is not, and the live drop policy then rightly drops the oldest frame).
  o.pool.num_buffers = 10;
  o.pool.queue_capacity = 8;
  // Likewise the one-time load of the image codecs plugin (~60 MB, first decode in the process)
  // is done before the clock starts: under load it took > 200 ms and made frames 0-1 late.
  ASSERT_TRUE(mct::imageio::DefaultImageIoPlugin().ok());
  auto s = Open(tmp.path(), o);
  ASSERT_TRUE(s);
  ASSERT_EQ(s->num_cameras(), 2);
  ASSERT_TRUE(s->Configure().ok());
  const auto rec = PlayToEnd(s.get());
  EXPECT_EQ(s->camera(0).start_ns(), s->camera(1).start_ns());  // one common start
  for (int cam = 0; cam < 2; ++cam) {
    ASSERT_EQ(rec[cam].size(), 5u) << "camera " << cam;
    for (int f = 0; f < 5; ++f) {
      const auto& m = rec[cam][f].meta;
      EXPECT_EQ(m.camera_id, "cam" + std::to_string(cam));
      EXPECT_EQ(m.camera_index, cam);
      EXPECT_EQ(m.sequence, static_cast<uint64_t>(f));
      EXPECT_EQ(m.source_frame, f);
      EXPECT_EQ(m.trigger_ns, kT0 + kOffsets[f]);
      EXPECT_EQ(rec[cam][f].first_pixel, Pixel(cam, f));
      // Paced by the recorded clock: never before start + offset (the upper bound is loose
      // for loaded test hosts; an unpaced replay would fail the lower one).
      const int64_t host = m.arrival_ns - s->camera(cam).start_ns();
      EXPECT_GE(host, kOffsets[f]) << "frame " << f;
      EXPECT_LT(host, kOffsets[f] + 200'000'000) << "frame " << f;
    }
  }
  EXPECT_EQ(s->camera(0).state(), SourceState::kConfigured);  // after Stop
}

TEST(CaptureReplay, AsFastAsPossibleNeverDropsAndLoops) {
  mct::testing::ConfigTempDir tmp;
  WriteSession(tmp.path(), true, /*missing_in_cam1=*/2);
  ReplayOptions o;
  o.pacing = ReplayPacing::kAsFastAsPossible;
  o.loop = true;
  o.pool.num_buffers = 2;
  o.pool.queue_capacity = 1;
  auto s = Open(tmp.path(), o);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->Configure().ok());
  ASSERT_TRUE(s->Start().ok());
  const int64_t period = kOffsets.back() / 4, span = kOffsets.back() + period;
  for (int cam = 0; cam < 2; ++cam) {
    const std::vector<int> frames =
        cam == 0 ? std::vector<int>{0, 1, 2, 3, 4} : std::vector<int>{0, 1, 3, 4};
    // How far the source got ahead of the recording's own clock: a paced replay never delivers
    // a frame before its time (0); this one must, by more than a period. (Judged on the frames'
    // stamps rather than on wall time, which a loaded host stretches for both.)
    int64_t first_trigger = 0, first_arrival = 0, ahead_ns = 0;
    for (int i = 0; i < 3 * static_cast<int>(frames.size()); ++i) {  // three loops
      FrameHandle f = s->camera(cam).frames().PopFor(2'000'000'000);
      ASSERT_TRUE(f) << "camera " << cam << " item " << i;
      if (i == 0) first_trigger = f.meta().trigger_ns, first_arrival = f.meta().arrival_ns;
      ahead_ns = std::max(
          ahead_ns, (f.meta().trigger_ns - first_trigger) - (f.meta().arrival_ns - first_arrival));
      const int loop = i / static_cast<int>(frames.size());
      const int frame = frames[i % frames.size()];
      EXPECT_EQ(f.meta().sequence, static_cast<uint64_t>(i));
      EXPECT_EQ(f.meta().source_frame, frame);
      EXPECT_EQ(f.meta().trigger_ns, kT0 + kOffsets[frame] + loop * span);
      EXPECT_EQ(f.data()[0], Pixel(cam, frame));
      std::this_thread::sleep_for(std::chrono::milliseconds(1));  // slower than the source
    }
    // Faster than the 3 x 112 ms of real time (this consumer sleeps 1 ms a frame).
    EXPECT_GT(ahead_ns, period) << "camera " << cam;
  }
  ASSERT_TRUE(s->Stop().ok());
  for (int cam = 0; cam < 2; ++cam) {
    const SourceCounters c = s->camera(cam).counters();
    EXPECT_EQ(c.pool.dropped_oldest, 0u);
    EXPECT_EQ(c.pool.no_free_buffer, 0u);
  }
  EXPECT_FALSE(s->finished());
}

TEST(CaptureReplay, WithoutTimestampsUsesTheFrameRateAndCanPreload) {
  mct::testing::ConfigTempDir tmp;
  WriteSession(tmp.path(), false);
  ReplayOptions o;
  o.pacing = ReplayPacing::kAsFastAsPossible;
  o.fps = 100.0;
  o.preload = true;
  o.max_preload_bytes = 2 * 5 * kW * kH - 1;  // one byte short
  auto s = Open(tmp.path(), o);
  ASSERT_TRUE(s);
  const Status st = s->Configure();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("max_preload_bytes"), std::string::npos);
  o.max_preload_bytes = 2 * 5 * kW * kH;
  s = Open(tmp.path(), o);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->Configure().ok());
  // Images were decoded at Configure: deleting the files does not matter any more.
  std::filesystem::remove(tmp.path() + "/0/3.png");
  const auto rec = PlayToEnd(s.get());
  ASSERT_EQ(rec[0].size(), 5u);
  for (int f = 0; f < 5; ++f) {
    EXPECT_EQ(rec[0][f].meta.trigger_ns, f * 10'000'000);
    EXPECT_EQ(rec[0][f].first_pixel, Pixel(0, f));
  }
}

// One unusable image in the middle of a session (truncated PNG, or the wrong size): that frame
// is skipped, counted and named once, and the replay goes on (it used to put the camera in
// `error`, and the daemon's re-arm replayed from frame 0 into the same image, forever).
void TruncateInHalf(const std::string& path) {
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
}

TEST(CaptureReplay, CorruptImageIsSkippedCountedAndNamedOnceWhileLooping) {
  mct::testing::ConfigTempDir tmp;
  WriteSession(tmp.path(), true);
  TruncateInHalf(tmp.path() + "/1/2.png");
  for (const bool preload : {false, true}) {
    ReplayOptions o;
    o.pacing = ReplayPacing::kAsFastAsPossible;
    o.loop = true;
    o.preload = preload;
    auto s = Open(tmp.path(), o);
    ASSERT_TRUE(s);
    ASSERT_TRUE(s->Configure().ok());
    ASSERT_TRUE(s->Start().ok());
    const std::vector<int> expect = {0, 1, 3, 4};
    for (int i = 0; i < 3 * 4; ++i) {  // three loops
      FrameHandle f = s->camera(1).frames().PopFor(2'000'000'000);
      ASSERT_TRUE(f) << "item " << i << " preload " << preload << ": "
                     << s->camera(1).error_message();
      EXPECT_EQ(f.meta().source_frame, expect[i % 4]);
      EXPECT_EQ(f.data()[0], Pixel(1, expect[i % 4]));
    }
    for (int i = 0; i < 3 * 5; ++i) ASSERT_TRUE(s->camera(0).frames().PopFor(2'000'000'000));
    EXPECT_EQ(s->camera(1).state(), SourceState::kStreaming);
    ASSERT_TRUE(s->Stop().ok());
    EXPECT_GE(s->camera(1).counters().frames_skipped, 3u);  // once per loop
    EXPECT_EQ(s->camera(0).counters().frames_skipped, 0u);
    const std::vector<std::string> notices = s->camera(1).TakeNotices();
    ASSERT_EQ(notices.size(), 1u) << "named once, not once per loop";
    EXPECT_NE(notices[0].find("1/2.png"), std::string::npos) << notices[0];
    EXPECT_NE(notices[0].find("skipped"), std::string::npos) << notices[0];
    EXPECT_TRUE(s->camera(0).TakeNotices().empty());
  }
}

TEST(CaptureReplay, WrongSizeImageIsSkippedAndTheSessionEnds) {
  mct::testing::ConfigTempDir tmp;
  WriteSession(tmp.path(), true);
  cv::imwrite(tmp.path() + "/1/3.png", cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)));  // wrong size
  ReplayOptions o;
  o.pacing = ReplayPacing::kAsFastAsPossible;
  auto s = Open(tmp.path(), o);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->Configure().ok());
  const auto rec = PlayToEnd(s.get());
  ASSERT_EQ(rec[1].size(), 4u);
  EXPECT_EQ(rec[1][3].meta.source_frame, 4);
  EXPECT_EQ(rec[0].size(), 5u);
  EXPECT_EQ(s->camera(1).counters().frames_skipped, 1u);
  const auto notices = s->camera(1).TakeNotices();
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_NE(notices[0].find("3.png"), std::string::npos);
  EXPECT_NE(notices[0].find("10x10"), std::string::npos);
}

// Nothing usable at all: `error` with the reason (a loop over no frame would spin forever).
TEST(CaptureReplay, NoUsableImageEntersTheErrorState) {
  mct::testing::ConfigTempDir tmp;
  WriteSession(tmp.path(), true);
  for (int f = 0; f < 5; ++f) TruncateInHalf(tmp.path() + "/1/" + std::to_string(f) + ".png");
  ReplayOptions o;
  o.pacing = ReplayPacing::kAsFastAsPossible;
  o.loop = true;
  auto s = Open(tmp.path(), o);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->Configure().ok());
  RecordingConsumer c1(&s->camera(1));
  ASSERT_TRUE(s->Start().ok());
  c1.Finish();  // woken by the error
  EXPECT_EQ(s->camera(1).state(), SourceState::kError);
  EXPECT_NE(s->camera(1).error_message().find("no usable image"), std::string::npos)
      << s->camera(1).error_message();
  EXPECT_EQ(c1.records().size(), 0u);
  EXPECT_TRUE(s->Stop().ok());
  EXPECT_EQ(s->camera(1).state(), SourceState::kConfigured);
}

TEST(CaptureReplay, OpenReportsBadFolders) {
  mct::testing::ConfigTempDir tmp;
  EXPECT_FALSE(ReplaySession::Open(tmp.path() + "/nope", ReplayOptions{}).ok());
  WriteSession(tmp.path(), false);
  std::ofstream(tmp.path() + "/timestamps.csv") << "frame,t_ns\n0,100\n1,50\n2,200\n3,300\n4,400\n";
  const auto s = ReplaySession::Open(tmp.path(), ReplayOptions{});
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("increase"), std::string::npos);
}

}  // namespace
}  // namespace mct::capture

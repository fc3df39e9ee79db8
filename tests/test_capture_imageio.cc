// Image I/O seam (capture/imageio): PNG round trips through the runtime-loaded OpenCV plugin,
// errors that name the file, plugin loading failures (bad path, not an ELF, no entry point,
// a bad MCT_IMAGEIO_PLUGIN), and decoding a small MJPG video written here with cv::VideoWriter.
#include <dlfcn.h>
#include <stdlib.h>

#include <random>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "capture/imageio/image_io.h"
#include "tests/support/config_temp_dir.h"

namespace mct::imageio {
namespace {

// gmock's HasSubstr without linking gmock.
#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

cv::Mat RandomImage(int rows, int cols, int type, uint64_t seed) {
  std::mt19937_64 rng(seed);
  cv::Mat m(rows, cols, type);
  for (int y = 0; y < rows; ++y)
    for (size_t x = 0; x < m.cols * m.elemSize(); ++x) m.ptr(y)[x] = static_cast<uint8_t>(rng());
  return m;
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(ImageIo, DefaultPluginIsTheBuiltOne) {
  auto p = DefaultImageIoPlugin();
  ASSERT_TRUE(p.ok()) << p.error().message;
  EXPECT_EQ((*p)->path(), std::string(MCT_BINARY_DIR) + "/lib/mctrack/libmct_imageio_opencv.so");
  EXPECT_CONTAINS((*p)->description(), "OpenCV");
  auto again = DefaultImageIoPlugin();
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *p);  // loaded once
}

TEST(ImageIo, PngRoundTripGrayAndBgr) {
  mct::testing::ConfigTempDir tmp;
  const cv::Mat gray = RandomImage(23, 37, CV_8UC1, 1);
  const cv::Mat bgr = RandomImage(19, 41, CV_8UC3, 2);
  ASSERT_TRUE(WriteImage(tmp.File("g.png"), gray).ok());
  ASSERT_TRUE(WriteImage(tmp.File("c.png"), bgr).ok());
  auto g = ReadImageGray(tmp.File("g.png"));
  ASSERT_TRUE(g.ok()) << g.error().message;
  EXPECT_TRUE(Equal(*g, gray));
  auto c = ReadImage(tmp.File("c.png"), Pixel::kBgr);
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_TRUE(Equal(*c, bgr));
  // Gray from a colour file: OpenCV's own conversion (what cv::imread GRAYSCALE gives for PNG).
  auto cg = ReadImageGray(tmp.File("c.png"));
  ASSERT_TRUE(cg.ok());
  cv::Mat want;
  cv::cvtColor(bgr, want, cv::COLOR_BGR2GRAY);
  EXPECT_LE(cv::norm(*cg, want, cv::NORM_INF), 1.0);
  EXPECT_EQ(cg->type(), CV_8UC1);
  // A non-continuous view (ROI) is written with its own step.
  const cv::Mat roi = bgr(cv::Rect(3, 2, 10, 7));
  ASSERT_TRUE(WriteImage(tmp.File("roi.png"), roi).ok());
  auto r = ReadImage(tmp.File("roi.png"), Pixel::kBgr);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(Equal(*r, roi));
}

TEST(ImageIo, ConcurrentReadsShareOnePlugin) {
  mct::testing::ConfigTempDir tmp;
  const cv::Mat gray = RandomImage(30, 30, CV_8UC1, 3);
  ASSERT_TRUE(WriteImage(tmp.File("g.png"), gray).ok());
  std::vector<int> ok(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < 20; ++i) {
        auto g = ReadImageGray(tmp.File("g.png"));
        ok[t] += g.ok() && Equal(*g, gray);
      }
    });
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t) EXPECT_EQ(ok[t], 20);
}

TEST(ImageIo, ReadErrorsNameTheFile) {
  mct::testing::ConfigTempDir tmp;
  const std::string missing = tmp.File("nope.png");
  auto m = ReadImageGray(missing);
  ASSERT_FALSE(m.ok());
  EXPECT_CONTAINS(m.error().message, missing);
  EXPECT_CONTAINS(m.error().message, "no such file");
  const std::string junk = tmp.Write("junk.png", "this is not a png");
  auto j = ReadImageGray(junk);
  ASSERT_FALSE(j.ok());
  EXPECT_CONTAINS(j.error().message, junk);
  EXPECT_CONTAINS(j.error().message, "not a decodable image");
  auto d = ReadImageGray(tmp.path());
  ASSERT_FALSE(d.ok());
  EXPECT_CONTAINS(d.error().message, "is a directory");
}

TEST(ImageIo, WriteErrorsNameTheFile) {
  mct::testing::ConfigTempDir tmp;
  const cv::Mat gray = RandomImage(8, 8, CV_8UC1, 4);
  const std::string bad_ext = tmp.File("x.notaformat");
  auto e = WriteImage(bad_ext, gray);
  ASSERT_FALSE(e.ok());
  EXPECT_CONTAINS(e.error().message, bad_ext);
  EXPECT_CONTAINS(e.error().message, "could not find a writer");  // OpenCV's one-line reason
  EXPECT_EQ(e.error().message.find('\n'), std::string::npos);
  const std::string no_dir = tmp.File("no/such/dir/x.png");
  auto n = WriteImage(no_dir, gray);
  ASSERT_FALSE(n.ok());
  EXPECT_CONTAINS(n.error().message, no_dir);
  EXPECT_CONTAINS(n.error().message, "no such directory");
  auto empty = WriteImage(tmp.File("e.png"), cv::Mat());
  ASSERT_FALSE(empty.ok());
  EXPECT_CONTAINS(empty.error().message, "empty");
}

TEST(ImageIoPlugin, LoadFailuresSayWhy) {
  mct::testing::ConfigTempDir tmp;
  auto missing = LoadImageIoPlugin(tmp.File("absent.so"));
  ASSERT_FALSE(missing.ok());
  EXPECT_CONTAINS(missing.error().message, tmp.File("absent.so"));
  EXPECT_CONTAINS(missing.error().message, "no such file");

  const std::string text = tmp.Write("text.so", "not an ELF file");
  auto not_elf = LoadImageIoPlugin(text);
  ASSERT_FALSE(not_elf.ok());
  EXPECT_CONTAINS(not_elf.error().message, "cannot load");

  // A real shared library without the entry point: the one holding cv::getBuildInformation.
  Dl_info info{};
  ASSERT_NE(dladdr(reinterpret_cast<void*>(&cv::getVersionMajor), &info), 0);
  auto no_entry = LoadImageIoPlugin(info.dli_fname);
  ASSERT_FALSE(no_entry.ok());
  EXPECT_CONTAINS(no_entry.error().message, "entry point");

  auto good =
      LoadImageIoPlugin(std::string(MCT_BINARY_DIR) + "/lib/mctrack/libmct_imageio_opencv.so");
  ASSERT_TRUE(good.ok()) << good.error().message;
}

TEST(ImageIoPlugin, EnvOverrideIsUsedAndReported) {
  const std::string bad = "/nonexistent/dir/libplugin.so";
  ASSERT_EQ(setenv("MCT_IMAGEIO_PLUGIN", bad.c_str(), 1), 0);
  EXPECT_EQ(ImageIoPluginCandidates(), std::vector<std::string>{bad});
  auto p = FindImageIoPlugin();
  ASSERT_FALSE(p.ok());
  EXPECT_CONTAINS(p.error().message, bad);
  EXPECT_CONTAINS(p.error().message, "MCT_IMAGEIO_PLUGIN");
  const std::string built = std::string(MCT_BINARY_DIR) + "/lib/mctrack/libmct_imageio_opencv.so";
  ASSERT_EQ(setenv("MCT_IMAGEIO_PLUGIN", built.c_str(), 1), 0);
  auto q = FindImageIoPlugin();
  ASSERT_TRUE(q.ok()) << q.error().message;
  EXPECT_EQ((*q)->path(), built);
  ASSERT_EQ(unsetenv("MCT_IMAGEIO_PLUGIN"), 0);
  // Without it: the executable-relative location, <build>/tests/../lib/mctrack.
  const auto c = ImageIoPluginCandidates();
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0], built);
}

// Frame k of the test video: a uniform gray level with a bright square moving right.
cv::Mat VideoFrame(int k) {
  cv::Mat m(48, 64, CV_8UC3, cv::Scalar::all(20 + 20 * k));
  cv::rectangle(m, cv::Rect(4 * k, 16, 16, 16), cv::Scalar(250, 250, 250), cv::FILLED);
  return m;
}

TEST(ImageIoVideo, ReadsAnMjpgAviFrameByFrame) {
  mct::testing::ConfigTempDir tmp;
  const std::string path = tmp.File("v.avi");
  constexpr int kFrames = 8;
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, cv::Size(64, 48));
    ASSERT_TRUE(w.isOpened()) << "no MJPG writer in this OpenCV";
    for (int k = 0; k < kFrames; ++k) w.write(VideoFrame(k));
  }
  auto r = VideoReader::Open(path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->frame_count(), kFrames);
  EXPECT_NEAR(r->fps(), 25.0, 1e-6);
  std::vector<cv::Mat> frames;
  for (cv::Mat f;;) {
    auto more = r->Read(&f, Pixel::kGray);
    ASSERT_TRUE(more.ok()) << more.error().message;
    if (!*more) break;
    frames.push_back(f);  // no clone: each Read gets a fresh buffer
  }
  ASSERT_EQ(frames.size(), static_cast<size_t>(kFrames));
  for (int k = 0; k < kFrames; ++k) {
    ASSERT_EQ(frames[k].type(), CV_8UC1);
    cv::Mat want;
    cv::cvtColor(VideoFrame(k), want, cv::COLOR_BGR2GRAY);
    // JPEG is lossy: compare means over the background and the square.
    EXPECT_NEAR(cv::mean(frames[k](cv::Rect(40, 2, 20, 8)))[0], 20 + 20 * k, 3.0) << k;
    EXPECT_NEAR(cv::mean(frames[k](cv::Rect(4 * k + 4, 20, 8, 8)))[0], 250, 4.0) << k;
  }
  auto more = r->Read(&frames[0]);  // still at the end
  ASSERT_TRUE(more.ok());
  EXPECT_FALSE(*more);

  auto bgr = VideoReader::Open(path);
  ASSERT_TRUE(bgr.ok());
  cv::Mat f;
  auto first = bgr->Read(&f, Pixel::kBgr);
  ASSERT_TRUE(first.ok() && *first);
  EXPECT_EQ(f.type(), CV_8UC3);
  EXPECT_EQ(f.size(), cv::Size(64, 48));
}

TEST(ImageIoVideo, OpenErrorsNameTheFile) {
  mct::testing::ConfigTempDir tmp;
  auto missing = VideoReader::Open(tmp.File("none.mp4"));
  ASSERT_FALSE(missing.ok());
  EXPECT_CONTAINS(missing.error().message, tmp.File("none.mp4"));
  EXPECT_CONTAINS(missing.error().message, "no such file");
  const std::string junk = tmp.Write("junk.mp4", "not a video at all");
  auto j = VideoReader::Open(junk);
  ASSERT_FALSE(j.ok());
  EXPECT_CONTAINS(j.error().message, junk);
  EXPECT_CONTAINS(j.error().message, "cannot open the video");
}

}  // namespace
}  // namespace mct::imageio

// Detections JSON Lines: round trip (bit-exact), the fixture, every kind of bad input (the error
// names file and line), skipped detections counted, and the real tagslam recording.
#include <chrono>
#include <random>

#include <gtest/gtest.h>

#include "config/atomic_file.h"
#include "config/detections_io.h"
#include "tests/support/config_temp_dir.h"
#include "tests/support/sanitizer.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

const std::string kFixtures = std::string(MCT_SOURCE_DIR) + "/tests/data/config/";

const std::string kHeader =
    R"({"format":"mctrack-detections","version":1,"dictionary":"ARUCO_4X4_50","marker_size":0.04,)"
    R"("cameras":[{"id":"cam0","width":640,"height":480,"model":"pinhole-radtan",)"
    R"("K":[600,600,320,240],"dist":[0.1,0,0,0,0]},{"id":"cam1","width":640,"height":480,)"
    R"("model":"fisheye-equidistant","K":[400,400,320,240],"dist":[0,0,0,0]}]})";
const std::string kFrame0 =
    R"({"frame":0,"t_ns":5,"cameras":{"cam0":[{"id":1,"corners":[[1,2],[3,4],[5,6],[7,8]]}]}})";

DetectionSession RandomSession(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> px(0.0, 1280.0), small(-0.3, 0.3);
  DetectionSession s;
  s.dictionary = "APRILTAG_36h11";
  s.marker_size = 0.1234567890123;
  s.marker_sizes = {{5, 0.0251}, {40, 1.0 / 3.0}};
  Camera a;
  a.id = "left \"quoted\"";
  a.width = 1280;
  a.height = 1024;
  a.params = {612.3456789, 611.1,      640.25,     512.125,   small(rng),
              small(rng),  small(rng), small(rng), small(rng)};
  Camera b = a;
  b.id = "right";
  b.model = CameraModel::kFisheyeEquidistant;
  b.params[8] = 0.0;
  s.cameras = {a, b};
  for (int f = 0; f < 30; ++f) {
    FrameSet fs;
    fs.frame = 3 * f + 1;
    fs.t_ns = 1532548847117126432LL + f * 33333333LL;
    fs.cameras.resize(f % 5 == 0 ? 1 : 2);  // fewer lists than cameras means empty ones
    for (auto& list : fs.cameras)
      for (int m = 0; m < f % 4; ++m) {
        MarkerObservation o;
        o.id = 3 * m + f % 3;
        for (auto& c : o.corners) c = Eigen::Vector2d(px(rng), px(rng));
        list.push_back(o);
      }
    s.frames.push_back(fs);
  }
  return s;
}

TEST(ConfigDetections, RoundTripIsBitExact) {
  ConfigTempDir dir;
  const DetectionSession s = RandomSession(7);
  ASSERT_TRUE(WriteDetections(dir.File("d.jsonl"), s).ok());
  DetectionsReadSummary sum;
  auto r = ReadDetections(dir.File("d.jsonl"), &sum);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->dictionary, s.dictionary);
  EXPECT_EQ(r->marker_size, s.marker_size);
  EXPECT_EQ(r->marker_sizes, s.marker_sizes);
  ASSERT_EQ(r->cameras.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(r->cameras[i].id, s.cameras[i].id);
    EXPECT_EQ(r->cameras[i].model, s.cameras[i].model);
    EXPECT_EQ(r->cameras[i].width, s.cameras[i].width);
    EXPECT_EQ(r->cameras[i].params, s.cameras[i].params);
  }
  ASSERT_EQ(r->frames.size(), s.frames.size());
  int total = 0;
  for (size_t f = 0; f < s.frames.size(); ++f) {
    EXPECT_EQ(r->frames[f].frame, s.frames[f].frame);
    EXPECT_EQ(r->frames[f].t_ns, s.frames[f].t_ns);
    ASSERT_EQ(r->frames[f].cameras.size(), 2u);  // always index-aligned with the cameras
    for (size_t c = 0; c < 2; ++c) {
      const auto empty = std::vector<MarkerObservation>();
      const auto& want = c < s.frames[f].cameras.size() ? s.frames[f].cameras[c] : empty;
      const auto& got = r->frames[f].cameras[c];
      ASSERT_EQ(got.size(), want.size());
      for (size_t k = 0; k < got.size(); ++k) {
        EXPECT_EQ(got[k].id, want[k].id);
        for (int i = 0; i < 4; ++i) EXPECT_EQ(got[k].corners[i], want[k].corners[i]);
      }
      total += static_cast<int>(got.size());
    }
  }
  EXPECT_EQ(sum.detections, total);
  EXPECT_EQ(sum.skipped_detections, 0);
  EXPECT_EQ(sum.frames, 30);
  EXPECT_EQ(sum.lines, 31);
  // Writing what was read gives the same bytes.
  ASSERT_TRUE(WriteDetections(dir.File("e.jsonl"), *r).ok());
  EXPECT_EQ(ReadFileToString(dir.File("d.jsonl")).value(),
            ReadFileToString(dir.File("e.jsonl")).value());
}

// The per-camera response (`mctrack detect --response-gamma`): written only for cameras whose
// response is not linear, read back bit-exact, an all-linear session has none; out of range is an
// error naming the line.
TEST(ConfigDetections, ResponseGammaRoundTrips) {
  ConfigTempDir dir;
  DetectionSession s = RandomSession(3);
  s.response_gamma = {2.1824950703238, 1.0};
  ASSERT_TRUE(WriteDetections(dir.File("d.jsonl"), s).ok());
  const std::string text = ReadFileToString(dir.File("d.jsonl")).value();
  const std::string header = text.substr(0, text.find('\n'));
  EXPECT_NE(header.find("\"response_gamma\":2.1824950703238"), std::string::npos) << header;
  EXPECT_EQ(header.find("response_gamma"), header.rfind("response_gamma"));  // cam0's only
  auto r = ReadDetections(dir.File("d.jsonl"));
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->response_gamma, s.response_gamma);
  s.response_gamma = {1.0, 1.0};
  ASSERT_TRUE(WriteDetections(dir.File("e.jsonl"), s).ok());
  EXPECT_EQ(ReadFileToString(dir.File("e.jsonl")).value().find("response_gamma"),
            std::string::npos);
  r = ReadDetections(dir.File("e.jsonl"));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->response_gamma.empty());
  s.response_gamma = {2.2};  // not one per camera
  EXPECT_FALSE(WriteDetections(dir.File("f.jsonl"), s).ok());
  std::string bad = kHeader;
  const std::string dist = "\"dist\":[0.1,0,0,0,0]";
  bad.replace(bad.find(dist), dist.size(), dist + ",\"response_gamma\":9");
  auto e = ParseDetections("bad.jsonl", bad + "\n" + kFrame0 + "\n");
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().message.find("bad.jsonl:1:"), std::string::npos) << e.error().message;
  EXPECT_NE(e.error().message.find("response_gamma"), std::string::npos) << e.error().message;
}

TEST(ConfigDetections, FixtureParses) {
  DetectionsReadSummary sum;
  auto r = ReadDetections(kFixtures + "detections_good.jsonl", &sum);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->dictionary, "ARUCO_4X4_50");
  EXPECT_EQ(r->marker_size, 0.04);
  EXPECT_EQ(r->MarkerSize(17), 0.025);
  EXPECT_EQ(r->MarkerSize(3), 0.04);
  ASSERT_EQ(r->cameras.size(), 2u);
  EXPECT_EQ(r->cameras[0].params,
            (Intrinsics{600.5, 601.25, 320, 240, -0.2, 0.05, 0.001, -0.001, 0}));
  EXPECT_EQ(r->cameras[1].model, CameraModel::kFisheyeEquidistant);
  EXPECT_EQ(r->cameras[1].params[7], 0.0005);
  ASSERT_EQ(r->frames.size(), 3u);
  EXPECT_EQ(r->frames[1].frame, 1);
  EXPECT_EQ(r->frames[1].t_ns, 34333333);
  ASSERT_EQ(r->frames[0].cameras[0].size(), 2u);
  EXPECT_EQ(r->frames[0].cameras[0][0].corners[0], Eigen::Vector2d(100.5, 200.25));
  EXPECT_TRUE(r->frames[1].cameras[0].empty());  // absent from the line
  ASSERT_EQ(r->frames[1].cameras[1].size(), 1u);
  EXPECT_EQ(r->frames[2].frame, 5);
  EXPECT_EQ(sum.detections, 3);
  EXPECT_EQ(sum.lines, 5);  // including the blank line
  EXPECT_EQ(sum.warning_count, 0);
}

struct BadCase {
  std::string name, text, expect_loc, expect_what;
};

// Each case must fail with a one-line error holding its path + location and the expected text.
void ExpectErrors(const ConfigTempDir& dir, const std::vector<BadCase>& cases) {
  for (const auto& c : cases) {
    const std::string path = dir.Write(c.name + ".jsonl", c.text);
    auto r = ReadDetections(path);
    ASSERT_FALSE(r.ok()) << c.name;
    const std::string& msg = r.error().message;
    EXPECT_NE(msg.find(path + c.expect_loc), std::string::npos) << c.name << ": " << msg;
    EXPECT_NE(msg.find(c.expect_what), std::string::npos) << c.name << ": " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << c.name << ": one line";
    std::printf("%-12s %s\n", c.name.c_str(), msg.c_str());
  }
}

TEST(ConfigDetections, BadInputNamesFileAndLine) {
  auto hdr = [](const std::string& from, const std::string& to) {
    std::string h = kHeader;
    const size_t at = h.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return h.replace(at, from.size(), to) + "\n" + kFrame0 + "\n";
  };
  const std::vector<BadCase> cases = {
      {"json", kHeader + "\n" + kFrame0 + "\n{\"frame\":1,\"t_ns\":6,\"cameras\":{\n",
       ":3:", "malformed JSON"},
      {"format", hdr("mctrack-detections", "something-else"), ":1:", "format"},
      {"version", hdr("\"version\":1", "\"version\":2"), ":1:", "version"},
      {"dictionary", hdr("ARUCO_4X4_50", "ARUCO_9X9_7"), ":1:", "unknown dictionary"},
      {"size0", hdr("\"marker_size\":0.04", "\"marker_size\":0"), ":1:", "marker_size"},
      {"size_neg", hdr("\"marker_size\":0.04", "\"marker_size\":-1"), ":1:", "marker_size"},
      {"size_str", hdr("\"marker_size\":0.04", "\"marker_size\":\"big\""), ":1:", "marker_size"},
      {"K_len", hdr("[600,600,320,240]", "[600,600,320]"), ":1:", "K"},
      {"K_neg", hdr("[600,600,320,240]", "[-600,600,320,240]"), ":1:", "focal"},
      {"K_str", hdr("[600,600,320,240]", "[600,\"x\",320,240]"), ":1:", "K"},
      {"model", hdr("pinhole-radtan", "pinhole-magic"), ":1:", "unknown model"},
      {"dist", hdr("[0.1,0,0,0,0]", "[0.1,0,0,0]"), ":1:", "dist must have 5"},
      {"fisheye_dist", hdr("[0,0,0,0]}", "[0,0,0,0,0]}"), ":1:", "dist must have 4"},
      {"dup_camera", hdr("\"id\":\"cam1\"", "\"id\":\"cam0\""), ":1:", "duplicate camera id"},
      {"no_cameras", hdr("\"cameras\":[", "\"cams\":["), ":1:", "cameras"},
      {"order", kHeader + "\n" + kFrame0 + "\n" + kFrame0 + "\n", ":3:", "does not increase"},
      {"frame_float", kHeader + "\n{\"frame\":0.5,\"t_ns\":5,\"cameras\":{}}\n",
       ":2:", "\"frame\""},
      {"no_t", kHeader + "\n{\"frame\":0,\"cameras\":{}}\n", ":2:", "t_ns"},
      {"empty", "", ":1:", "empty file"},
  };
  ConfigTempDir dir;
  ExpectErrors(dir, cases);
  auto missing = ReadDetections(dir.File("nope.jsonl"));
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("nope.jsonl"), std::string::npos);
}

// A number outside double's range anywhere (header, frame fields, corners, a line that also
// holds Python's NaN literal) is a one-line error naming file and line, not an uncaught
// exception (it was SIGABRT: nlohmann throws out_of_range 406, not parse_error).
TEST(ConfigDetections, NumberTooLargeForADoubleIsAnError) {
  auto edit = [](std::string s, const std::string& from, const std::string& to) {
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const std::string f0 = kHeader + "\n";
  const std::vector<BadCase> cases = {
      {"marker_size", edit(kHeader, "0.04", "1e400") + "\n", ":1:", "1e400"},
      {"K", edit(kHeader, "[600,600,", "[-1e400,600,") + "\n", ":1:", "1e400"},
      {"corner", f0 + edit(kFrame0, "[[1,2]", "[[1e400,2]") + "\n", ":2:", "1e400"},
      {"corner_nan", f0 + edit(kFrame0, "[[1,2],[3,4]", "[[NaN,2],[3,1E+999]") + "\n",
       ":2:", "1E+999"},
      {"frame", f0 + edit(kFrame0, "\"frame\":0", "\"frame\":1e400") + "\n", ":2:", "1e400"},
      {"t_ns", f0 + edit(kFrame0, "\"t_ns\":5", "\"t_ns\":-1e400") + "\n", ":2:", "1e400"},
      {"unknown_key", f0 + edit(kFrame0, "{\"frame\"", "{\"x\":1e400,\"frame\"") + "\n",
       ":2:", "1e400"},
  };
  ConfigTempDir dir;
  ExpectErrors(dir, cases);
}

TEST(ConfigDetections, BadDetectionsAreSkippedAndCounted) {
  const std::string good = R"({"id":1,"corners":[[1,2],[3,4],[5,6],[7,8]]})";
  const std::string text =
      kHeader + "\n" +
      // Python-style NaN literal, a null corner, a string, 3 corners, 5 corners, a negative id.
      R"({"frame":0,"t_ns":0,"cameras":{"cam0":[)" + good +
      R"(,{"id":2,"corners":[[NaN,2],[3,4],[5,6],[7,8]]},{"id":3,"corners":[[1,null],[3,4],[5,6],[7,8]]},)"
      R"({"id":4,"corners":[[1,2],["3",4],[5,6],[7,8]]},{"id":5,"corners":[[1,2],[3,4],[5,6]]},)"
      R"({"id":6,"corners":[[1,2],[3,4],[5,6],[7,8],[9,9]]},{"id":-1,"corners":[[1,2],[3,4],[5,6],[7,8]]}]}})" +
      "\n" +
      // Marker 9 twice in cam1 (both dropped, marker 1 kept); camera "cam7" unknown (2 skipped).
      R"({"frame":1,"t_ns":1,"cameras":{"cam1":[{"id":9,"corners":[[1,2],[3,4],[5,6],[7,8]]},)" +
      good + R"(,{"id":9,"corners":[[1,2],[3,4],[5,6],[7,9]]}],"cam7":[)" + good + "," + good +
      "]}}\n";
  ConfigTempDir dir;
  const std::string path = dir.Write("skips.jsonl", text);
  DetectionsReadSummary sum;
  auto r = ReadDetections(path, &sum);
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_EQ(r->frames.size(), 2u);
  ASSERT_EQ(r->frames[0].cameras[0].size(), 1u);
  EXPECT_EQ(r->frames[0].cameras[0][0].id, 1);
  ASSERT_EQ(r->frames[1].cameras[1].size(), 1u);
  EXPECT_EQ(r->frames[1].cameras[1][0].id, 1);
  EXPECT_EQ(sum.skipped_malformed, 6);
  EXPECT_EQ(sum.skipped_duplicate, 2);
  EXPECT_EQ(sum.skipped_unknown_camera, 2);
  EXPECT_EQ(sum.skipped_detections, 10);
  EXPECT_EQ(sum.detections, 2);
  ASSERT_FALSE(sum.warnings.empty());
  EXPECT_NE(sum.warnings[0].find(path + ":2:"), std::string::npos) << sum.warnings[0];
  bool named_camera = false;
  for (const auto& w : sum.warnings) named_camera |= w.find("'cam7'") != std::string::npos;
  EXPECT_TRUE(named_camera);
}

// The fast path and the full JSON parser must give identical sessions: an extra key in every
// frame line forces the JSON path.
TEST(ConfigDetections, FastPathMatchesJsonPath) {
  ConfigTempDir dir;
  DetectionSession s = RandomSession(11);
  s.frames[3].cameras[1].push_back(s.frames[3].cameras[1][0]);  // a duplicate id, dropped
  ASSERT_TRUE(WriteDetections(dir.File("fast.jsonl"), s).ok());
  std::string text = ReadFileToString(dir.File("fast.jsonl")).value(), slow;
  size_t line = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    slow += text[i];
    if (text[i] == '\n') ++line;
    if (text[i] == '{' && line > 0 && (i == 0 || text[i - 1] == '\n')) slow += "\"extra\":[1],";
  }
  ASSERT_NE(slow, text);
  dir.Write("slow.jsonl", slow);
  DetectionsReadSummary fast_sum, slow_sum;
  auto a = ReadDetections(dir.File("fast.jsonl"), &fast_sum);
  auto b = ReadDetections(dir.File("slow.jsonl"), &slow_sum);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->frames.size(), b->frames.size());
  for (size_t f = 0; f < a->frames.size(); ++f) {
    EXPECT_EQ(a->frames[f].frame, b->frames[f].frame);
    EXPECT_EQ(a->frames[f].t_ns, b->frames[f].t_ns);
    for (size_t c = 0; c < 2; ++c) {
      ASSERT_EQ(a->frames[f].cameras[c].size(), b->frames[f].cameras[c].size());
      for (size_t k = 0; k < a->frames[f].cameras[c].size(); ++k) {
        EXPECT_EQ(a->frames[f].cameras[c][k].id, b->frames[f].cameras[c][k].id);
        EXPECT_EQ(a->frames[f].cameras[c][k].corners, b->frames[f].cameras[c][k].corners);
      }
    }
  }
  EXPECT_EQ(fast_sum.detections, slow_sum.detections);
  EXPECT_EQ(fast_sum.skipped_duplicate, 2);
  EXPECT_EQ(slow_sum.skipped_duplicate, 2);
}

TEST(ConfigDetections, RealTagslamRecording) {
  const std::string path = std::string(MCT_SHARED_DATA) + "/tagslam-rig4-fisheye/detections.jsonl";
  DetectionsReadSummary sum;
  const auto t0 = std::chrono::steady_clock::now();
  auto r = ReadDetections(path, &sum);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(r.ok()) << r.error().message;
  std::printf("tagslam detections.jsonl read in %.3f s\n", seconds);
  EXPECT_LT(seconds, 1.0 * testing::SanitizerTimeScale());
  EXPECT_EQ(r->dictionary, "APRILTAG_36h11");
  EXPECT_EQ(r->marker_size, 0.125);
  ASSERT_EQ(r->cameras.size(), 4u);
  EXPECT_EQ(r->cameras[3].id, "cam3");
  EXPECT_EQ(r->cameras[0].model, CameraModel::kFisheyeEquidistant);
  EXPECT_EQ(r->cameras[0].params[4], -0.013211);
  ASSERT_EQ(r->frames.size(), 1546u);
  EXPECT_EQ(r->frames.front().frame, 0);
  EXPECT_EQ(r->frames.back().frame, 1545);
  EXPECT_EQ(r->frames.front().t_ns, 1532548847117126432LL);
  const int per_camera_want[4] = {15708, 11648, 15150, 19113};
  int total = 0;
  for (int c = 0; c < 4; ++c) {
    int n = 0;
    for (const auto& f : r->frames) n += static_cast<int>(f.cameras[c].size());
    EXPECT_EQ(n, per_camera_want[c]) << "cam" << c;
    total += n;
  }
  EXPECT_EQ(total, 61619);
  EXPECT_EQ(sum.detections, 61619);
  EXPECT_EQ(sum.skipped_detections, 0);
}

}  // namespace
}  // namespace mct

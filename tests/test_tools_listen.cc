// mctrack listen's message path (tools/listen_print.h): the sample messages decode exactly;
// every truncation and every corrupted length is rejected without an exception; hostile ids are
// printed escaped; counters fed from the network do not overflow.
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/lcm/sample_messages.h"
#include "tools/listen_print.h"

namespace mct::tools {
namespace {

template <typename Message>
std::vector<uint8_t> Encode(const Message& m) {
  std::vector<uint8_t> b(static_cast<size_t>(m.getEncodedSize()));
  EXPECT_EQ(m.encode(b.data(), 0, static_cast<int>(b.size())), static_cast<int>(b.size()));
  return b;
}

void Put16(std::vector<uint8_t>* b, size_t at, int16_t v) {
  (*b)[at] = static_cast<uint8_t>(v >> 8), (*b)[at + 1] = static_cast<uint8_t>(v);
}
void Put32(std::vector<uint8_t>* b, size_t at, int32_t v) {
  for (int k = 0; k < 4; ++k) (*b)[at + k] = static_cast<uint8_t>(uint32_t(v) >> (24 - 8 * k));
}

// Offsets in the sample pose: object_id's length, num_cameras, camera_ids[0]'s length.
constexpr size_t kIdLen = 24, kNumCameras = 383, kCam0Len = 385;

TEST(ToolsListen, SampleMessagesDecode) {
  const auto pose = lcm_test::SamplePose();
  auto b = Encode(pose);
  mctrack::object_pose_t p;
  ASSERT_TRUE(DecodePose(b.data(), b.size(), &p));
  EXPECT_EQ(p.object_id, pose.object_id);
  EXPECT_EQ(p.camera_ids, pose.camera_ids);
  EXPECT_EQ(p.marker_ids, pose.marker_ids);
  EXPECT_EQ(p.publish_mono_ns, pose.publish_mono_ns);
  ASSERT_EQ(b[kNumCameras + 1], 3);  // the offsets above match the sample
  const auto status = lcm_test::SampleStatus();
  auto s = Encode(status);
  mctrack::tracker_status_t st;
  ASSERT_TRUE(DecodeStatus(s.data(), s.size(), &st));
  EXPECT_EQ(st.calibration_id, status.calibration_id);
  ASSERT_EQ(st.cameras.size(), status.cameras.size());
  EXPECT_EQ(st.queue_depths, status.queue_depths);
  EXPECT_FALSE(DecodeStatus(b.data(), b.size(), &st));  // a pose is not a status (hash)
}

TEST(ToolsListen, MalformedMessagesAreRejectedWithoutThrowing) {
  const auto good = Encode(lcm_test::SamplePose());
  mctrack::object_pose_t p;
  for (size_t n = 0; n < good.size(); ++n) EXPECT_FALSE(DecodePose(good.data(), n, &p)) << n;
  std::vector<std::vector<uint8_t>> bad(6, good);
  Put16(&bad[0], kNumCameras, -1);
  Put16(&bad[1], kNumCameras, INT16_MAX);
  Put32(&bad[2], kIdLen, 0);
  Put32(&bad[3], kIdLen, INT32_MIN);
  Put32(&bad[4], kIdLen, INT32_MAX);
  Put32(&bad[5], kCam0Len, -5);
  for (size_t i = 0; i < bad.size(); ++i)
    EXPECT_FALSE(DecodePose(bad[i].data(), bad[i].size(), &p)) << i;
  const auto status = Encode(lcm_test::SampleStatus());
  mctrack::tracker_status_t st;
  for (size_t n = 0; n < status.size(); ++n) EXPECT_FALSE(DecodeStatus(status.data(), n, &st));
}

std::string Capture(const ListenPrintOptions& o, const std::vector<mctrack::object_pose_t>& in) {
  FILE* f = std::tmpfile();
  Listener l(o, f, f);
  for (const auto& m : in) {
    const auto b = Encode(m);
    l.OnPoseBytes(b.data(), b.size());
  }
  l.OnPoseBytes("junk", 4);
  l.MaybeDraw(true);
  l.PrintSummary(1.0);
  std::string out(static_cast<size_t>(std::ftell(f)), '\0');
  std::rewind(f);
  EXPECT_EQ(std::fread(out.data(), 1, out.size(), f), out.size());
  std::fclose(f);
  return out;
}

TEST(ToolsListen, HostileIdsAreEscapedAndCountersSaturate) {
  auto a = lcm_test::SamplePose();
  a.object_id = "evil\x1b[2J\xff";
  a.camera_ids[0] = "\x07";
  a.frame_set_seq = INT64_MIN;
  a.exposure_mono_ns = INT64_MIN + 1;
  a.publish_mono_ns = INT64_MAX;  // latency from two stamps: no int64 overflow
  auto b = a;
  b.frame_set_seq = INT64_MAX;  // a gap beyond int64
  for (bool json : {false, true}) {
    ListenPrintOptions o;
    o.json = json;
    const std::string out = Capture(o, {a, b});
    EXPECT_EQ(out.find('\x1b'), std::string::npos) << out;
    EXPECT_EQ(out.find('\x07'), std::string::npos) << out;
    EXPECT_EQ(out.find('\xff'), std::string::npos) << out;
    // Escaped text; JSON escapes its backslashes once more.
    EXPECT_NE(out.find(json ? "evil\\\\x1b[2J\\\\xff" : "evil\\x1b[2J\\xff"), std::string::npos)
        << out;
    EXPECT_NE(out.find(json ? "\"malformed_messages\":1" : "1 malformed messages skipped"),
              std::string::npos)
        << out;
  }
}

}  // namespace
}  // namespace mct::tools

// Writes the listen harness's seed corpus (tests/fuzz/corpus/listen/): the known sample pose and
// status messages of tests/lcm/sample_messages.h, LCM-encoded, behind the harness's mode byte.
// Usage: listen_corpus OUT_DIR
#include <cstdio>
#include <string>
#include <vector>

#include "tests/lcm/sample_messages.h"

namespace {

template <typename Message>
void Write(const std::string& path, unsigned char mode, const Message& m) {
  std::vector<unsigned char> buf(1 + static_cast<size_t>(m.getEncodedSize()));
  buf[0] = mode;
  m.encode(buf.data() + 1, 0, m.getEncodedSize());
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || std::fwrite(buf.data(), 1, buf.size(), f) != buf.size()) std::perror(path.c_str());
  if (f) std::fclose(f);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::string dir = argv[1];
  auto pose = mct::lcm_test::SamplePose();
  Write(dir + "/pose_text", 0, pose);
  Write(dir + "/pose_json_summary", 2 | 8, pose);
  pose.state = mctrack::object_pose_t::SEARCHING;
  pose.num_cameras = 0;
  pose.camera_ids.clear();
  Write(dir + "/pose_searching_tty", 4, pose);
  const auto status = mct::lcm_test::SampleStatus();
  Write(dir + "/status_text", 1, status);
  Write(dir + "/status_json", 1 | 2 | 8, status);
  return 0;
}

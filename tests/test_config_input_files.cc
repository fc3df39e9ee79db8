// Every reader of user files refuses what is not a regular file at once, with a one-line error
// naming the file: a directory, a FIFO (which would block a plain open/read forever) and
// /dev/zero (which never ends). Readers: detections, trajectory.csv, images and videos.
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "capture/imageio/image_io.h"
#include "config/calibration_io.h"
#include "config/detections_io.h"
#include "tests/support/config_temp_dir.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

struct Reader {
  const char* name;
  std::function<std::string(const std::string&)> read;  // "" when it read successfully
};

template <typename R>
std::string Why(const R& r) {
  return r.ok() ? std::string() : r.error().message;
}

const std::vector<Reader>& Readers() {
  static const std::vector<Reader> readers = {
      {"detections", [](const std::string& p) { return Why(ReadDetections(p)); }},
      {"trajectory", [](const std::string& p) { return Why(ReadTrajectory(p)); }},
      {"image", [](const std::string& p) { return Why(imageio::ReadImageGray(p)); }},
      {"video", [](const std::string& p) { return Why(imageio::VideoReader::Open(p)); }},
  };
  return readers;
}

TEST(ConfigInputFiles, DirectoryFifoAndDevZeroAreRefusedAtOnce) {
  ConfigTempDir tmp;
  std::filesystem::create_directories(tmp.File("a_dir"));
  ASSERT_EQ(::mkfifo(tmp.File("a_fifo").c_str(), 0600), 0);
  ASSERT_EQ(::symlink("/dev/zero", tmp.File("zero_link").c_str()), 0);
  const std::vector<std::pair<std::string, std::string>> inputs = {
      {tmp.File("a_dir"), "directory"},
      {tmp.File("a_fifo"), "FIFO"},
      {"/dev/zero", "character device"},
      {tmp.File("zero_link"), "character device"},  // symlinks are followed, then checked
  };
  // Load the image plugin first: its dlopen may take seconds on a loaded host, a hang is forever.
  ASSERT_TRUE(imageio::DefaultImageIoPlugin().ok());
  for (const Reader& r : Readers()) {
    for (const auto& [path, kind] : inputs) {
      const auto t0 = std::chrono::steady_clock::now();
      const std::string why = r.read(path);
      EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5)) << r.name;
      ASSERT_FALSE(why.empty()) << r.name << " read " << path;
      EXPECT_NE(why.find(path), std::string::npos) << r.name << ": " << why;
      EXPECT_NE(why.find(kind), std::string::npos) << r.name << ": " << why;
      EXPECT_EQ(why.find('\n'), std::string::npos) << r.name << ": " << why;
    }
  }
}

}  // namespace
}  // namespace mct

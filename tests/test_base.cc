// core/base: input files are read only when regular and within their size limit.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "core/base/clock.h"
#include "core/base/input_file.h"

namespace mct {
namespace {

namespace fs = std::filesystem;

class InputFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("mct_base_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(InputFileTest, ReadsARegularFile) {
  const std::string path = dir_ / "a.txt";
  std::ofstream(path) << "hello\n";
  auto r = ReadInputFile(path, kMaxConfigFileBytes);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(*r, "hello\n");
  EXPECT_TRUE(CheckInputFile(path, kMaxConfigFileBytes).ok());
}

TEST_F(InputFileTest, RefusesDirectoriesFifosAndDevices) {
  const std::string fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  struct Case {
    std::string path, kind;
  };
  for (const Case& c : {Case{dir_.string(), "a directory"}, Case{fifo, "a FIFO"},
                        Case{"/dev/zero", "a character device"}}) {
    auto r = ReadInputFile(c.path, kMaxConfigFileBytes);  // must not block on the FIFO
    ASSERT_FALSE(r.ok()) << c.path;
    EXPECT_NE(r.error().message.find(c.kind), std::string::npos) << r.error().message;
    auto s = CheckInputFile(c.path, kMaxConfigFileBytes);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.error().message.find(c.kind), std::string::npos) << s.error().message;
  }
}

TEST_F(InputFileTest, RefusesFilesOverTheLimitAndMissingFiles) {
  const std::string path = dir_ / "big";
  std::ofstream(path) << std::string(5000, 'x');
  auto r = ReadInputFile(path, 4096);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("limit"), std::string::npos) << r.error().message;
  EXPECT_FALSE(CheckInputFile(path, 4096).ok());
  auto missing = ReadInputFile(dir_ / "nope", 4096);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message.find("No such file"), std::string::npos);
}

TEST(Clock, MonotonicAndSleepUntil) {
  const int64_t t0 = MonotonicNowNs();
  SleepUntilMonotonicNs(t0 + 2'000'000);
  EXPECT_GE(MonotonicNowNs() - t0, 2'000'000);
}

}  // namespace
}  // namespace mct

// core/base: input files are read only when regular and within their size limit; untrusted
// text is printed escaped.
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
#include "core/base/printable_text.h"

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

// Printable UTF-8 passes; control bytes, invalid UTF-8 (overlong, surrogate, truncated, stray
// continuation) and bidi overrides become \xNN per byte.
TEST(PrintableText, EscapesControlBytesInvalidUtf8AndBidi) {
  EXPECT_EQ(PrintableText("cam0 wand_2"), "cam0 wand_2");
  EXPECT_EQ(PrintableText("rig3-\xce\xb1-\xe2\x82\xac-\xf0\x9f\x98\x80"),
            "rig3-\xce\xb1-\xe2\x82\xac-\xf0\x9f\x98\x80");
  EXPECT_EQ(PrintableText("a\x1b[2Jb\r\n\x07\x7f"), "a\\x1b[2Jb\\x0d\\x0a\\x07\\x7f");
  EXPECT_EQ(PrintableText(std::string("x\0y", 3)), "x\\x00y");
  EXPECT_EQ(PrintableText("\xc2\x9b"), "\\xc2\\x9b");           // C1 CSI
  EXPECT_EQ(PrintableText("\xe2\x80\xae"), "\\xe2\\x80\\xae");  // U+202E
  EXPECT_EQ(PrintableText("\xff\xc0\xaf"), "\\xff\\xc0\\xaf");  // invalid, overlong '/'
  EXPECT_EQ(PrintableText("\xed\xa0\x80"), "\\xed\\xa0\\x80");  // surrogate
  EXPECT_EQ(PrintableText("ok\xe2\x82"), "ok\\xe2\\x82");       // truncated
  EXPECT_EQ(PrintableText("\x80z"), "\\x80z");                  // stray continuation
  EXPECT_EQ(PrintableText("a,b\"c", ",\""), "a\\x2cb\\x22c");
}

}  // namespace
}  // namespace mct

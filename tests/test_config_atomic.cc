// WriteFileAtomic: content lands complete, no temp file is left behind, failures name the path
// and leave the target untouched, and a concurrent reader never sees a partial file.
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "config/atomic_file.h"
#include "tests/support/config_temp_dir.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

TEST(ConfigAtomic, WritesAndReplacesWithoutTempFiles) {
  ConfigTempDir dir;
  const std::string path = dir.File("out.txt");
  ASSERT_TRUE(WriteFileAtomic(path, "first version, long content\n").ok());
  EXPECT_EQ(ReadFileToString(path).value(), "first version, long content\n");
  ASSERT_TRUE(WriteFileAtomic(path, "2nd").ok());  // shorter: no stale tail may remain
  EXPECT_EQ(ReadFileToString(path).value(), "2nd");
  ASSERT_TRUE(WriteFileAtomic(path, "").ok());
  EXPECT_EQ(ReadFileToString(path).value(), "");
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"out.txt"});
}

TEST(ConfigAtomic, FailureNamesPathAndLeavesNoTrace) {
  ConfigTempDir dir;
  // Missing directory: the temp file cannot be created.
  const std::string missing = dir.File("no/such/dir/out.txt");
  auto st = WriteFileAtomic(missing, "x");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find(missing), std::string::npos) << st.error().message;
  // Target is a non-empty directory: the rename fails after the temp file was written.
  const std::string target = dir.File("target");
  dir.Write("target/keep.txt", "old");
  st = WriteFileAtomic(target, "new content");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find(target), std::string::npos) << st.error().message;
  EXPECT_EQ(ReadFileToString(target + "/keep.txt").value(), "old");
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"target"});  // temp file removed
  auto r = ReadFileToString(dir.File("absent"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("absent"), std::string::npos);
}

TEST(ConfigAtomic, ReaderNeverSeesPartialFile) {
  ConfigTempDir dir;
  const std::string path = dir.File("shared.txt");
  const std::string a(1 << 20, 'a'), b(3 << 19, 'b');
  ASSERT_TRUE(WriteFileAtomic(path, a).ok());
  std::atomic<bool> done{false};
  std::atomic<int> reads{0}, bad{0};
  std::thread reader([&] {
    while (!done) {
      auto r = ReadFileToString(path);
      if (!r.ok() || (*r != a && *r != b)) ++bad;
      ++reads;
    }
  });
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(WriteFileAtomic(path, i % 2 ? a : b).ok());
  done = true;
  reader.join();
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(bad.load(), 0);
  EXPECT_EQ(dir.Entries(), std::vector<std::string>{"shared.txt"});
}

// A symlink planted where the old code put its temp file ("<path>.tmp.<pid>") must not be
// written through: the temp file is created with O_EXCL|O_NOFOLLOW under an unpredictable name.
TEST(ConfigAtomic, PlantedSymlinkIsNotWrittenThrough) {
  ConfigTempDir dir;
  const std::string victim = dir.Write("victim.txt", "precious");
  const std::string path = dir.File("out.txt");
  const std::string planted = path + ".tmp." + std::to_string(::getpid());
  ASSERT_EQ(::symlink(victim.c_str(), planted.c_str()), 0);
  ASSERT_TRUE(WriteFileAtomic(path, "new content").ok());
  EXPECT_EQ(ReadFileToString(victim).value(), "precious");
  EXPECT_EQ(ReadFileToString(path).value(), "new content");
  struct stat st {};
  ASSERT_EQ(::lstat(path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISREG(st.st_mode));
  ASSERT_EQ(::lstat(planted.c_str(), &st), 0);  // left alone, still the attacker's symlink
  EXPECT_TRUE(S_ISLNK(st.st_mode));
}

// The target itself being a symlink: rename replaces the link, the file it pointed to is kept.
TEST(ConfigAtomic, SymlinkTargetIsReplacedNotFollowed) {
  ConfigTempDir dir;
  const std::string victim = dir.Write("victim.txt", "precious");
  const std::string path = dir.File("out.txt");
  ASSERT_EQ(::symlink(victim.c_str(), path.c_str()), 0);
  ASSERT_TRUE(WriteFileAtomic(path, "new").ok());
  EXPECT_EQ(ReadFileToString(victim).value(), "precious");
  EXPECT_EQ(ReadFileToString(path).value(), "new");
}

TEST(ConfigAtomic, ReadRefusesNonRegularFiles) {
  ConfigTempDir dir;
  ASSERT_EQ(::mkfifo(dir.File("fifo").c_str(), 0600), 0);
  auto r = ReadFileToString(dir.File("fifo"));  // must not block
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("FIFO"), std::string::npos) << r.error().message;
  r = ReadFileToString(dir.path());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("directory"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace mct

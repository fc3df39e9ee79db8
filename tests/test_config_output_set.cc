// OutputSet / PrepareOutputFile: an output directory is always wholly old or wholly new, an
// existing one is kept unless overwrite (then it becomes DIR.prev), and nothing is left behind.
#include <algorithm>
#include <filesystem>

#include <gtest/gtest.h>

#include "config/atomic_file.h"
#include "config/output_set.h"
#include "tests/support/config_temp_dir.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

std::vector<std::string> Sorted(std::vector<std::string> v) {
  std::sort(v.begin(), v.end());
  return v;
}

std::string Read(const std::string& path) {
  auto r = ReadFileToString(path);
  return r.ok() ? *r : "<" + r.error().message + ">";
}

// Writes a set with files a.txt = content, sub/b.txt = content.
Status WriteSet(const std::string& dir, const std::string& content, bool overwrite) {
  auto set = OutputSet::Begin(dir, overwrite);
  if (!set.ok()) return set.error();
  std::filesystem::create_directories((*set)->File("sub"));
  if (auto s = WriteFileAtomic((*set)->File("a.txt"), content); !s.ok()) return s;
  if (auto s = WriteFileAtomic((*set)->File("sub/b.txt"), content); !s.ok()) return s;
  return (*set)->Commit();
}

TEST(ConfigOutputSet, NewSetAppearsWholeAtCommit) {
  ConfigTempDir tmp;
  const std::string dir = tmp.File("out");
  auto set = OutputSet::Begin(dir, false);
  ASSERT_TRUE(set.ok()) << set.error().message;
  ASSERT_TRUE(WriteFileAtomic((*set)->File("a.txt"), "new").ok());
  EXPECT_FALSE(std::filesystem::exists(dir));  // nothing visible before the commit
  ASSERT_TRUE((*set)->Commit().ok());
  EXPECT_EQ(Read(dir + "/a.txt"), "new");
  EXPECT_EQ((*set)->backup(), "");
  set = MakeError("released");
  EXPECT_EQ(tmp.Entries(), std::vector<std::string>{"out"});
}

TEST(ConfigOutputSet, ExistingSetIsKeptWithoutOverwrite) {
  ConfigTempDir tmp;
  const std::string dir = tmp.File("out");
  ASSERT_TRUE(WriteSet(dir, "old", false).ok());
  const Status st = WriteSet(dir, "new", false);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("'" + dir + "'"), std::string::npos) << st.error().message;
  EXPECT_NE(st.error().message.find("--overwrite"), std::string::npos) << st.error().message;
  EXPECT_EQ(st.error().message.find('\n'), std::string::npos);
  EXPECT_EQ(Read(dir + "/a.txt"), "old");
  EXPECT_EQ(tmp.Entries(), std::vector<std::string>{"out"});
}

TEST(ConfigOutputSet, OverwriteKeepsThePreviousSetAsBackup) {
  ConfigTempDir tmp;
  const std::string dir = tmp.File("out");
  ASSERT_TRUE(WriteSet(dir, "v1", false).ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/only_in_v1.txt", "x").ok());
  ASSERT_TRUE(WriteSet(dir, "v2", true).ok());
  EXPECT_EQ(Read(dir + "/a.txt"), "v2");
  EXPECT_EQ(Read(dir + "/sub/b.txt"), "v2");
  EXPECT_FALSE(std::filesystem::exists(dir + "/only_in_v1.txt"));  // a set, not a merge
  EXPECT_EQ(Read(dir + ".prev/a.txt"), "v1");
  EXPECT_EQ(Read(dir + ".prev/only_in_v1.txt"), "x");
  ASSERT_TRUE(WriteSet(dir, "v3", true).ok());
  EXPECT_EQ(Read(dir + "/a.txt"), "v3");
  EXPECT_EQ(Read(dir + ".prev/a.txt"), "v2");  // one backup: the set just replaced
  EXPECT_EQ(Sorted(tmp.Entries()), (std::vector<std::string>{"out", "out.prev"}));
}

TEST(ConfigOutputSet, AbandonedSetLeavesTheOldOneAndNoLitter) {
  ConfigTempDir tmp;
  const std::string dir = tmp.File("out");
  ASSERT_TRUE(WriteSet(dir, "old", false).ok());
  {
    auto set = OutputSet::Begin(dir, true);
    ASSERT_TRUE(set.ok());
    ASSERT_TRUE(WriteFileAtomic((*set)->File("a.txt"), "half").ok());
  }  // a late error: never committed
  EXPECT_EQ(Read(dir + "/a.txt"), "old");
  EXPECT_EQ(tmp.Entries(), std::vector<std::string>{"out"});
}

TEST(ConfigOutputSet, EmptyDirectoryIsReplacedAndAFileIsRefused) {
  ConfigTempDir tmp;
  std::filesystem::create_directories(tmp.File("empty"));
  ASSERT_TRUE(WriteSet(tmp.File("empty"), "new", false).ok());
  EXPECT_EQ(Read(tmp.File("empty/a.txt")), "new");
  tmp.Write("file", "data");
  const auto set = OutputSet::Begin(tmp.File("file"), true);
  ASSERT_FALSE(set.ok());
  EXPECT_NE(set.error().message.find("not a directory"), std::string::npos);
  EXPECT_EQ(Read(tmp.File("file")), "data");
  ASSERT_TRUE(WriteSet(tmp.File("deep/er/out/"), "n", false).ok());  // parents created
  EXPECT_EQ(Read(tmp.File("deep/er/out/a.txt")), "n");
}

TEST(ConfigOutputSet, StagingLeftByAKilledRunIsRemoved) {
  ConfigTempDir tmp;
  // pid 999999999 cannot exist (pid_max <= 2^22); a live process's staging is left alone.
  tmp.Write(".out.partial-999999999-0123/a.txt", "stale");
  const std::string live = ".out.partial-" + std::to_string(::getppid()) + "-0123";
  tmp.Write(live + "/a.txt", "busy");
  ASSERT_TRUE(WriteSet(tmp.File("out"), "new", false).ok());
  EXPECT_EQ(Sorted(tmp.Entries()), (std::vector<std::string>{live, "out"}));
}

TEST(ConfigOutputSet, SingleOutputFileNeedsOverwriteAndKeepsABackup) {
  ConfigTempDir tmp;
  const std::string path = tmp.File("det.jsonl");
  EXPECT_TRUE(CheckOutputFile(path, false).ok());  // absent: fine
  std::string backup;
  ASSERT_TRUE(KeepBackup(path, &backup).ok());  // nothing to keep
  EXPECT_EQ(backup, "");
  tmp.Write("det.jsonl", "old");
  const Status st = CheckOutputFile(path, false);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find(path), std::string::npos);
  EXPECT_NE(st.error().message.find("--overwrite"), std::string::npos);
  ASSERT_TRUE(CheckOutputFile(path, true).ok());
  ASSERT_TRUE(KeepBackup(path, &backup).ok());
  EXPECT_EQ(backup, path + ".prev");
  ASSERT_TRUE(WriteFileAtomic(path, "new").ok());
  EXPECT_EQ(Read(path), "new");
  EXPECT_EQ(Read(path + ".prev"), "old");
  ASSERT_TRUE(KeepBackup(path).ok());  // the next round: the backup is the file just replaced
  ASSERT_TRUE(WriteFileAtomic(path, "newer").ok());
  EXPECT_EQ(Read(path + ".prev"), "new");
  EXPECT_FALSE(CheckOutputFile(tmp.path(), true).ok());  // a directory
}

}  // namespace
}  // namespace mct

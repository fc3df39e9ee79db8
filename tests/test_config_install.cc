// InstallFile / RollbackFile (config/install_file.h): the previous content kept, a rollback that
// is an exchange (twice = undone), the old file's mode kept, links refused and left alone, and
// a killed install's temp files removed by the next one. Kills at each step: tests/cli/install.sh.
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "config/atomic_file.h"
#include "config/install_file.h"
#include "tests/support/config_temp_dir.h"

namespace mct {
namespace {

using testing::ConfigTempDir;

std::string Read(const std::string& p) { return ReadFileToString(p).value(); }

TEST(ConfigInstall, KeepsThePreviousAndRollsBackByExchange) {
  ConfigTempDir dir;
  const std::string path = dir.File("calibration.yaml");
  bool had = true;
  ASSERT_TRUE(InstallFile(path, "one\n", {}, &had).ok());
  EXPECT_FALSE(had);
  EXPECT_EQ(Read(path), "one\n");
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);  // readable by the service's user whatever the umask
  ASSERT_EQ(::chmod(path.c_str(), 0640), 0);
  std::vector<std::string> steps;
  InstallFileOptions o;
  o.after_step = [&](const char* s) { steps.push_back(s); };
  ASSERT_TRUE(InstallFile(path, "two\n", o, &had).ok());
  EXPECT_TRUE(had);
  EXPECT_EQ(Read(path), "two\n");
  EXPECT_EQ(Read(PreviousPath(path)), "one\n");
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
  EXPECT_EQ(steps, (std::vector<std::string>{"previous written", "previous kept", "new written",
                                             "new renamed", "directory synced"}));
  ASSERT_TRUE(RollbackFile(path).ok());
  EXPECT_EQ(Read(path), "one\n");
  EXPECT_EQ(Read(PreviousPath(path)), "two\n");
  ASSERT_TRUE(RollbackFile(path).ok());  // undone
  EXPECT_EQ(Read(path), "two\n");
  EXPECT_EQ(dir.Entries(), (std::vector<std::string>{"calibration.yaml", "calibration.yaml.prev"}));
}

TEST(ConfigInstall, RefusesLinksAndCleansLeftovers) {
  ConfigTempDir dir;
  const std::string real = dir.Write("real.yaml", "real\n");
  const std::string link = dir.File("calibration.yaml");
  ASSERT_EQ(::symlink(real.c_str(), link.c_str()), 0);
  auto st = InstallFile(link, "new\n");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("is a symbolic link"), std::string::npos);
  EXPECT_EQ(Read(real), "real\n");                 // not written through
  EXPECT_TRUE(std::filesystem::is_symlink(link));  // nor replaced
  EXPECT_FALSE(RollbackFile(link).ok());
  // A link as NAME.prev is refused too (the install would replace it).
  const std::string path = dir.File("other.yaml");
  ASSERT_TRUE(InstallFile(path, "a").ok());
  ASSERT_EQ(::symlink(real.c_str(), PreviousPath(path).c_str()), 0);
  EXPECT_FALSE(InstallFile(path, "b").ok());
  EXPECT_EQ(Read(path), "a");
  std::filesystem::remove(PreviousPath(path));
  // No previous: rollback says so. A killed install's temp file goes with the next install.
  auto r = RollbackFile(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("no previous version"), std::string::npos);
  const std::string stale = dir.Write(".other.yaml.install-0123456789abcdef", "half");
  const std::string foreign = dir.Write(".other.yaml.install-keep", "not ours");
  ASSERT_TRUE(InstallFile(path, "b").ok());
  EXPECT_FALSE(std::filesystem::exists(stale));
  EXPECT_TRUE(std::filesystem::exists(foreign));
}

}  // namespace
}  // namespace mct

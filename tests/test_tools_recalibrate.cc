// `mctrack recalibrate`'s decisions beside an installed calibration and a running service: each
// camera's response carried over from the installed calibration (tools/install_response.h) and
// the priority its threads run at (tools/service_yield.h). The command's side:
// tests/cli/install.sh, tests/cli/detect_response.sh.
#include <sys/resource.h>

#include <cerrno>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "tools/install_response.h"
#include "tools/service_yield.h"

namespace mct::tools {
namespace {

Calibration Installed() {
  Calibration cal;
  for (const char* id : {"cam0", "cam1", "cam2"}) {
    CalibratedCamera c;
    c.camera.id = id;
    cal.cameras.push_back(c);
  }
  cal.cameras[1].response_gamma = 1.8;
  cal.cameras[2].response_gamma = 2.2;
  return cal;
}

TEST(InstallResponse, InstalledListsOnlyCamerasWithAResponse) {
  const auto m = InstalledResponses(Installed());
  EXPECT_EQ(m, (std::map<std::string, double>{{"cam1", 1.8}, {"cam2", 2.2}}));
}

TEST(InstallResponse, NoneGivenTakesTheInstalledOnesById) {
  std::vector<std::string> kept;
  // Folder order differs from the installed one; cam3 is new (linear).
  const auto g = ChooseResponses({"cam2", "cam0", "cam3", "cam1"}, {}, {},
                                 InstalledResponses(Installed()), &kept);
  EXPECT_EQ(g, (std::vector<double>{2.2, 1.0, 1.0, 1.8}));
  EXPECT_EQ(kept, (std::vector<std::string>{"cam2", "cam1"}));
}

TEST(InstallResponse, GivenWinsEvenWhenLinear) {
  std::vector<std::string> kept;
  const auto g = ChooseResponses({"cam0", "cam1", "cam2"}, {1.0, 1.0, 2.0}, {},
                                 InstalledResponses(Installed()), &kept);
  EXPECT_EQ(g, (std::vector<double>{1.0, 1.0, 2.0}));
  EXPECT_TRUE(kept.empty());
}

TEST(InstallResponse, AnEstimateWinsAFailedOneTakesTheInstalled) {
  std::vector<ResponseEstimateSummary> est(3);
  est[0].ok = true;  // estimated 2.0
  est[0].gamma = 2.0;
  est[1].ok = true;  // linear: an estimate too
  est[1].linear = true;
  est[2].why = "no markers";  // failed
  std::vector<std::string> kept;
  const auto g =
      ChooseResponses({"cam0", "cam1", "cam2"}, {}, est, InstalledResponses(Installed()), &kept);
  EXPECT_EQ(g, (std::vector<double>{2.0, 1.0, 2.2}));
  EXPECT_EQ(kept, (std::vector<std::string>{"cam2"}));
}

TEST(InstallResponse, DetectionsStatingNoneTakeTheInstalled) {
  DetectionSession s;
  for (const char* id : {"cam0", "cam1", "cam2", "cam9"}) {
    Camera c;
    c.id = id;
    s.cameras.push_back(c);
  }
  s.response_gamma = {1.0, 1.5, 1.0, 1.0};  // cam1 states its own
  const auto kept = KeepInstalledResponses(InstalledResponses(Installed()), &s);
  EXPECT_EQ(kept, (std::vector<std::string>{"cam2"}));
  EXPECT_EQ(s.response_gamma, (std::vector<double>{1.0, 1.5, 2.2, 1.0}));
  DetectionSession linear = s;
  linear.response_gamma.clear();  // a header stating none at all
  EXPECT_EQ(KeepInstalledResponses(InstalledResponses(Installed()), &linear),
            (std::vector<std::string>{"cam1", "cam2"}));
  EXPECT_EQ(linear.response_gamma, (std::vector<double>{1.0, 1.8, 2.2, 1.0}));
  EXPECT_TRUE(KeepInstalledResponses({}, &s).empty());
}

TEST(InstallResponse, TheLineSaysWhetherTheCornersWereMadeWithIt) {
  EXPECT_EQ(KeptResponseLine("cam2", 2.2, ""),
            "cam2: response gamma 2.2 kept from the installed calibration (its images detected "
            "with it)");
  const std::string d = KeptResponseLine("cam2", 2.2, "s/detections.jsonl");
  EXPECT_NE(d.find("kept from the installed calibration, but its corners in "
                   "s/detections.jsonl were made linear"),
            std::string::npos)
      << d;
  EXPECT_NE(d.find("--response-gamma 2.2"), std::string::npos) << d;
}

int NiceOfThisThread() {
  errno = 0;
  return getpriority(PRIO_PROCESS, 0);
}

// Every thread runs at nice 10 after it: one that existed already (as a library's own) and one
// started after it (Linux: per thread, inherited); a nicer process stays as nice as it was. Each
// test case runs in its own process (gtest_discover_tests).
TEST(ServiceYield, EveryThreadRunsAtItAfter) {
  const int before = NiceOfThisThread();
  std::mutex mu;
  std::condition_variable cv;
  int step = 0, earlier_nice = -100;
  std::thread earlier([&] {  // started before, asked after
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return step == 1; });
    earlier_nice = NiceOfThisThread();
    step = 2;
    cv.notify_all();
  });
  auto n = LowerPriority();
  ASSERT_TRUE(n.ok()) << n.error().message;
  EXPECT_EQ(*n, std::max(before, kYieldNice));
  EXPECT_EQ(NiceOfThisThread(), *n);
  {
    std::unique_lock<std::mutex> lock(mu);
    step = 1;
    cv.notify_all();
    cv.wait(lock, [&] { return step == 2; });
  }
  earlier.join();
  EXPECT_EQ(earlier_nice, *n);
  int later_nice = -100;
  std::thread([&] { later_nice = NiceOfThisThread(); }).join();
  EXPECT_EQ(later_nice, *n);
  auto again = LowerPriority(5);  // never raises the priority back
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *n);
  EXPECT_EQ(NiceOfThisThread(), *n);
}

}  // namespace
}  // namespace mct::tools

// mctrackd's steady state must not touch the heap on its detection and tracker threads, except
// inside OpenCV (aruco's region / full-frame search; solvePnP's IPPE for a marker no prediction
// covers) and inside LCM. The real Service runs in-process on the sim rig (LCM memq://); every
// malloc-family call made while counting is attributed to a thread (by its stack, once per
// thread) and a stage (the library it happened in, or ours). It fails on the code before the
// detections, the assembled sets and the publish buffers were recycled.
#include <dlfcn.h>
#include <errno.h>
#include <execinfo.h>
#include <link.h>
#include <signal.h>
#include <unistd.h>

#include <cxxabi.h>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

#include "capture/sim/scene.h"
#include "config/calibration_io.h"
#include "daemon/daemon_config.h"
#include "daemon/service.h"
#include "daemon/signals.h"
#include "tests/support/config_temp_dir.h"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define MCT_ALLOC_HOOKS 0  // the sanitizers own malloc
#else
#define MCT_ALLOC_HOOKS 1
#endif

namespace {

enum Kind { kDetection, kTracker, kOther, kNumKinds };
enum Stage { kAruco, kIppe, kLcm, kOurs, kNumStages };
const char* const kKindNames[] = {"detection", "tracker", "other"};
const char* const kStageNames[] = {"opencv-aruco", "opencv-ippe", "lcm", "ours"};

constexpr int kDepth = 32;
constexpr int kMaxRecords = 16384;
struct Record {
  int kind = kOther;
  int depth = 0;
  void* frames[kDepth];
};

std::atomic<bool> g_counting{false};
std::atomic<long> g_counts[kNumKinds][kNumStages];
std::atomic<int> g_num_records{0};
Record g_records[kMaxRecords];  // our allocations on the detection / tracker threads
thread_local bool t_in_hook = false;
thread_local int t_kind = -1;

// Executable segments of the libraries whose internals may allocate.
struct Range {
  uintptr_t begin, end;
  Stage stage;
};
Range g_ranges[64];
int g_num_ranges = 0;

int FindRanges(dl_phdr_info* info, size_t, void*) {
  const char* name = info->dlpi_name ? info->dlpi_name : "";
  Stage stage = kOurs;
  if (std::strstr(name, "libopencv_aruco")) stage = kAruco;   // region and full-frame searches
  if (std::strstr(name, "libopencv_calib3d")) stage = kIppe;  // SolveMarkerPose's solvePnP
  if (std::strstr(name, "liblcm")) stage = kLcm;
  if (stage == kOurs) return 0;
  for (int i = 0; i < info->dlpi_phnum && g_num_ranges < 64; ++i) {
    const ElfW(Phdr)& p = info->dlpi_phdr[i];
    if (p.p_type != PT_LOAD || !(p.p_flags & PF_X)) continue;
    const uintptr_t b = info->dlpi_addr + p.p_vaddr;
    g_ranges[g_num_ranges++] = {b, b + p.p_memsz, stage};
  }
  return 0;
}

// The thread's role from its whole stack (the thread entry names the stage's class).
int ClassifyThread() {
  void* f[128];
  const int n = backtrace(f, 128);
  for (int i = n - 1; i >= 0; --i) {
    Dl_info info;
    if (!dladdr(f[i], &info) || !info.dli_sname) continue;
    if (std::strstr(info.dli_sname, "15DetectionWorker")) return kDetection;
    if (std::strstr(info.dli_sname, "13TrackingStage")) return kTracker;
  }
  return kOther;
}

void CountAllocation() {
  if (!g_counting.load(std::memory_order_relaxed) || t_in_hook) return;
  t_in_hook = true;
  if (t_kind < 0) t_kind = ClassifyThread();
  void* f[kDepth];
  const int n = backtrace(f, kDepth);
  Stage stage = kOurs;
  for (int i = 0; i < n && stage == kOurs; ++i)
    for (int r = 0; r < g_num_ranges; ++r) {
      const auto a = reinterpret_cast<uintptr_t>(f[i]);
      if (a >= g_ranges[r].begin && a < g_ranges[r].end) stage = g_ranges[r].stage;
    }
  g_counts[t_kind][stage].fetch_add(1, std::memory_order_relaxed);
  if (stage == kOurs && t_kind != kOther) {
    const int i = g_num_records.fetch_add(1, std::memory_order_relaxed);
    if (i < kMaxRecords) {
      g_records[i].kind = t_kind;
      g_records[i].depth = n;
      std::memcpy(g_records[i].frames, f, sizeof(void*) * n);
    }
  }
  t_in_hook = false;
}

}  // namespace

#if MCT_ALLOC_HOOKS
// Every allocation of the process (operator new, OpenCV's fastMalloc, glib's g_malloc) ends in
// one of these; they forward to glibc's allocator, so glibc's free() frees them.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void* __libc_valloc(size_t);
void* __libc_pvalloc(size_t);
void* malloc(size_t n) {
  CountAllocation();
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t s) {
  CountAllocation();
  return __libc_calloc(n, s);
}
void* realloc(void* p, size_t n) {
  CountAllocation();
  return __libc_realloc(p, n);
}
void* memalign(size_t a, size_t n) {
  CountAllocation();
  return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) { return memalign(a, n); }
void* valloc(size_t n) {
  CountAllocation();
  return __libc_valloc(n);
}
void* pvalloc(size_t n) {
  CountAllocation();
  return __libc_pvalloc(n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  if (a < sizeof(void*) || (a & (a - 1)) != 0) return EINVAL;
  void* p = memalign(a, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}
#endif

namespace mct {
namespace {

// Keeps the daemon's log lines; notices the "ready:" line.
class CaptureSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::atomic<bool> ready{false};
  std::vector<std::string> lines;  // read after the service stopped

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    std::string s(msg.payload.data(), msg.payload.size());
    if (s.rfind("ready:", 0) == 0) ready = true;
    lines.push_back(std::move(s));
  }
  void flush_() override {}
};

std::string Demangle(const char* name) {
  int st = 0;
  char* d = abi::__cxa_demangle(name, nullptr, nullptr, &st);
  std::string out = st == 0 && d ? d : name;
  std::free(d);
  return out.substr(0, out.find('('));
}

// The innermost function of ours in a record's stack (its stage), and the stack's first frames.
std::string Describe(const Record& r, std::string* stack) {
  std::string stage;
  for (int i = 0; i < r.depth; ++i) {
    Dl_info info;
    std::string name = "?";
    if (dladdr(r.frames[i], &info) && info.dli_sname) name = Demangle(info.dli_sname);
    if (i < 12) *stack += "    " + name + "\n";
    if (stage.empty() && name.rfind("mct::", 0) == 0) stage = name;
  }
  return stage.empty() ? "(no mct:: frame)" : stage;
}

// freerun: the sim cameras free-run 2 ms apart (frame sets by nearest time stamps, skew
// compensation in the tracker).
std::string WriteConfig(const testing::ConfigTempDir& dir, int fps, bool freerun) {
  auto scene = sim::MakePreset("paper-r0.9", 1);
  EXPECT_TRUE(scene.ok());
  EXPECT_TRUE(WriteCalibration(dir.File("calibration.yaml"), scene->GroundTruthCalibration()).ok());
  std::string yaml = "calibration: calibration.yaml\nlcm: {url: \"memq://\"}\ncameras:\n";
  int k = 0;
  for (const auto& c : scene->cameras)
    yaml += "  - {id: " + c.camera.id +
            ", backend: sim, params: {preset: paper-r0.9, fps: " + std::to_string(fps) +
            ", preload_frames: 60, seed: 1" +
            (freerun ? ", trigger: freerun, time_offset_ms: " + std::to_string(2 * k++) : "") +
            "}}\n";
  if (freerun) yaml += "frame_sets: {tolerance_fraction: 0.4}\n";
  // Triggered: with the auto-heal on, which adds nothing to the tracker thread while no camera
  // is suspect (daemon/camera_healer.h).
  if (!freerun) yaml += "tracker: {auto_heal: true}\n";
  return dir.Write("mctrackd.yaml", yaml);
}

// Runs mctrackd's service, counts allocations for count_s seconds of steady tracking.
void CountSteadyTracking(bool freerun, int count_s) {
  for (auto& kind : g_counts)  // a previous test's run in this process
    for (auto& c : kind) c = 0;
  g_num_records = 0;
  g_num_ranges = 0;
  // Signals blocked before any thread exists, as mctrackd's main does; SIGTERM ends Run().
  sigset_t set;
  sigemptyset(&set);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&set, s);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &set, nullptr), 0);
  auto sink = std::make_shared<CaptureSink>();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("alloc", sink));
  spdlog::set_level(spdlog::level::debug);  // the 1 Hz "status:" lines

  testing::ConfigTempDir dir;
  auto options = ReadDaemonConfig(WriteConfig(dir, 30, freerun));
  ASSERT_TRUE(options.ok()) << options.error().message;
  auto service = daemon::Service::Create(*options);
  ASSERT_TRUE(service.ok()) << service.error().message;
  dl_iterate_phdr(FindRanges, nullptr);
  ASSERT_GE(g_num_ranges, 3) << "libopencv_aruco / _calib3d / liblcm not loaded";
  void* warm[4];
  (void)backtrace(warm, 4);  // loads libgcc_s now, not inside a hook

  int rc = -1;
  daemon::ServiceRunOptions run_options;
  run_options.signals = &daemon::Signals::Start();  // takes the SIGTERM below, as in mctrackd
  std::thread run([&] { rc = (*service)->Run(run_options); });
  for (int i = 0; i < 600 && !sink->ready; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const bool ready = sink->ready;
  if (ready) {
    std::this_thread::sleep_for(std::chrono::seconds(3));  // predictions settle
    g_counting = true;
    std::this_thread::sleep_for(std::chrono::seconds(count_s));
    g_counting = false;
  }
  kill(getpid(), SIGTERM);
  run.join();
  ASSERT_TRUE(ready) << "the service never became ready";
  EXPECT_EQ(rc, 0);

  long ours = 0;
  for (int k = 0; k < kNumKinds; ++k)
    for (int s = 0; s < kNumStages; ++s) {
      std::printf("allocations over %d s: %-9s thread, %-12s %ld\n", count_s, kKindNames[k],
                  kStageNames[s], g_counts[k][s].load());
      if (k != kOther && s == kOurs) ours += g_counts[k][s].load();
    }
  std::map<std::string, int> by_stage;
  std::map<std::string, std::string> sample;
  for (int i = 0; i < std::min(g_num_records.load(), kMaxRecords); ++i) {
    std::string stack;
    const std::string key =
        std::string(kKindNames[g_records[i].kind]) + ": " + Describe(g_records[i], &stack);
    ++by_stage[key];
    sample.emplace(key, stack);
  }
  for (const auto& [key, n] : by_stage)
    std::printf("ours %5d x %s\n%s", n, key.c_str(), sample[key].c_str());
  EXPECT_EQ(ours, 0) << "our code allocated on the detection / tracker threads (stages above)";

  // The window was steady tracking: every status line of the run tracks every object.
  int status = 0, tracked = 0;
  for (const std::string& l : sink->lines)
    if (l.rfind("status: ", 0) == 0) {
      ++status;
      int have = 0, want = 0;
      if (std::sscanf(l.c_str(), "status: tracking %d/%d", &have, &want) == 2 && have == want &&
          want > 0)
        ++tracked;
    }
  for (const std::string& l : sink->lines)
    if (l.rfind("stopped after", 0) == 0) std::printf("%s\n", l.c_str());
  EXPECT_GE(status, count_s + 2);
  EXPECT_GE(tracked, status - 1);  // the first status may precede the first pose
}

TEST(DaemonAlloc, SteadyTrackingAllocatesOnlyInArucoAndLcm) {
#if !MCT_ALLOC_HOOKS
  GTEST_SKIP() << "malloc hooks are off under a sanitizer";
#endif
  CountSteadyTracking(false, 10);
}

// Free-running cameras: nearest-time assembly and skew compensation allocate nothing either
// (a shorter window: the code above the assembler is the same).
TEST(DaemonAlloc, FreeRunningTrackingAllocatesOnlyInArucoAndLcm) {
#if !MCT_ALLOC_HOOKS
  GTEST_SKIP() << "malloc hooks are off under a sanitizer";
#endif
  CountSteadyTracking(true, 4);
}

}  // namespace
}  // namespace mct

// The service's `record` / `snapshot` requests (daemon/recorder.h) in process: a Recorder behind
// a real ControlSocket, fed synthetic frame sets the way the tracker thread feeds it, and a
// client that speaks the protocol (capture/record/session_transfer.h). Without the recorder
// nothing would answer, write or hand over a session.
#include "daemon/recorder.h"
#include "tests/support/sanitizer.h"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "capture/record/session_transfer.h"
#include "config/detections_io.h"
#include "core/base/clock.h"

namespace fs = std::filesystem;

namespace mct::daemon {
namespace {

int Connect(const std::string& path) {
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

Calibration TwoCameras() {
  Calibration c;
  for (int k = 0; k < 2; ++k) {
    CalibratedCamera cc;
    cc.camera.id = "cam" + std::to_string(k);
    cc.camera.width = 160;
    cc.camera.height = 120;
    cc.camera.params = {150, 150, 80, 60, 0, 0, 0, 0, 0};
    c.cameras.push_back(cc);
  }
  RigidObject ob;
  ob.id = "tool";
  MarkerPlacement m;
  m.id = 3;
  m.size = 0.04;
  ob.markers.push_back(m);
  c.objects.push_back(ob);
  return c;
}

class RecorderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("mct_recorder_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "state");
    RecorderOptions o;
    o.sessions_dir = (dir_ / "state/sessions").string();
    o.camera_ids = {"cam0", "cam1"};
    o.image_sizes = {{160, 120}, {160, 120}};
    auto header = capture::SessionHeaderFor(TwoCameras(), o.camera_ids, "DICT_4X4_50");
    ASSERT_TRUE(header.ok()) << header.error().message;
    std::ofstream(dir_ / "mctrackd.yaml") << "calibration: c.yaml\n";
    std::ofstream(dir_ / "c.yaml") << "x\n";
    o.header = {*header, (dir_ / "mctrackd.yaml").string(), (dir_ / "c.yaml").string()};
    o.progress_period_s = 0.1;
    Tweak(&o);
    recorder_ = std::make_unique<Recorder>(o, [this](int k) {
      return k == 1 && camera1_lost_.load() ? std::string("no frames for 2 s") : std::string();
    });
    ControlSocketOptions co;
    co.path = (dir_ / "ctl.sock").string();
    co.group = "root";
    auto s = ControlSocket::Open(co, [this](const std::string& r, const PeerCredentials& p,
                                            ControlConnection& c) { recorder_->Handle(r, p, c); });
    ASSERT_TRUE(s.ok()) << s.error().message;
    socket_ = std::move(*s);
    feeder_ = std::thread([this] { Feed(); });
  }
  void TearDown() override {
    socket_.reset();
    quit_ = true;
    feeder_.join();
    recorder_.reset();
    fs::remove_all(dir_);
  }
  // The tracker thread's part at 100 Hz: a set of both cameras, images only when wanted (as the
  // detection threads copy them), a blurred square with its "detected" corners.
  void Feed() {
    cv::Mat img(120, 160, CV_8UC1, cv::Scalar(220));
    cv::rectangle(img, cv::Rect(50, 30, 60, 60), cv::Scalar(20), cv::FILLED);
    cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
    MarkerObservation m;
    m.id = 3;
    m.corners = {Eigen::Vector2d(49.5, 29.5), Eigen::Vector2d(109.5, 29.5),
                 Eigen::Vector2d(109.5, 89.5), Eigen::Vector2d(49.5, 89.5)};
    uint64_t seq = 0;
    while (!quit_) {
      capture::AssembledSet<CameraDetections> set;
      set.trigger_ns = MonotonicNowNs();
      for (int k = 0; k < 2; ++k) {
        CameraDetections d;
        d.camera = k;
        d.sequence = seq;
        d.trigger_ns = d.arrival_ns = set.trigger_ns;
        d.markers = {m};
        if (recorder_->WantImage(k)) {
          img.copyTo(d.image);
          ++images_copied_;
        }
        set.items.emplace_back(std::move(d));
        set.camera_trigger_ns.push_back(set.trigger_ns);
      }
      ++seq;
      if (per_frame_) {  // a detection node: frames one by one, no sets
        for (auto& d : set.items) recorder_->OnFrame(*d);
      } else {
        recorder_->OnSet(set);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  virtual void Tweak(RecorderOptions*) {}
  std::string path() const { return (dir_ / "ctl.sock").string(); }
  bool SessionsEmpty() const {
    const fs::path s = dir_ / "state/sessions";
    return !fs::exists(s) || fs::is_empty(s);
  }

  fs::path dir_;
  std::unique_ptr<Recorder> recorder_;
  std::unique_ptr<ControlSocket> socket_;
  std::thread feeder_;
  std::atomic<bool> quit_{false}, camera1_lost_{false}, per_frame_{false};
  std::atomic<int> images_copied_{0};
};

struct Reply {
  std::vector<std::string> lines;  // before the files
  int64_t files = 0;
  std::string error;  // ReceiveFolder / protocol
};

// Sends `request`, collects the lines, receives the files into `out` and acknowledges.
Reply Ask(const std::string& socket, const std::string& request, const fs::path& out) {
  Reply r;
  const int fd = Connect(socket);
  if (fd < 0) return {{}, 0, "connect"};
  capture::SendAll(fd, request + "\n");
  capture::LineReader in(fd);
  for (;;) {
    auto line = in.ReadLine(10'000);
    if (!line.ok()) {
      r.error = line.error().message;
      break;
    }
    if (line->rfind("file ", 0) == 0 || line->rfind("end ", 0) == 0) {
      fs::create_directories(out);
      Status st = capture::ReceiveFolder(in, *line, out.string(), {}, &r.files);
      if (!st.ok()) r.error = st.error().message;
      capture::SendAll(fd, "received\n");
      auto ok = in.ReadLine(5000);
      if (ok.ok()) r.lines.push_back(*ok);
      break;
    }
    r.lines.push_back(*line);
  }
  close(fd);
  return r;
}

bool Has(const Reply& r, const std::string& prefix) {
  for (const auto& l : r.lines)
    if (l.rfind(prefix, 0) == 0) return true;
  return false;
}

TEST_F(RecorderTest, NothingIsCopiedWhileNothingRecords) {
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(images_copied_.load(), 0);
  EXPECT_FALSE(recorder_->WantImage(0));
}

TEST_F(RecorderTest, RecordsHandsOverAndDeletesItsCopy) {
  const Reply r = Ask(path(), "record duration_s=0.5", dir_ / "out");
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_TRUE(Has(r, "info: recording in mctrackd"));
  EXPECT_TRUE(Has(r, "progress: "));
  EXPECT_TRUE(Has(r, "stopped: --duration reached"));
  EXPECT_FALSE(Has(r, "fault: "));
  EXPECT_EQ(r.lines.back(), "ok");
  // Layout A plus the session files, written by the same writer as standalone record.
  for (const char* f : {"timestamps.csv", "cameras.yaml", "frames.csv", "detections.jsonl",
                        "mctrackd.yaml", "calibration.yaml", "0/calib.xml", "1/calib.xml"})
    EXPECT_TRUE(fs::exists(dir_ / "out" / f)) << f;
  int pngs = 0;
  for (auto& e : fs::directory_iterator(dir_ / "out/0")) pngs += e.path().extension() == ".png";
  // ~50 sets at 100 Hz; the writer queue may drop some. Under TSan the feeder itself runs at
  // a fraction of its rate (6 sets in 0.5 s at load 6): several sets, not one, are the point.
  EXPECT_GE(pngs, mct::testing::UnderSanitizer() ? 3 : 10);
  EXPECT_GT(r.files, 2 * pngs);
  EXPECT_TRUE(SessionsEmpty());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const int after = images_copied_.load();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(images_copied_.load(), after) << "images still copied after the recording";
}

TEST_F(RecorderTest, ASecondRecordingIsRefusedWhileOneRuns) {
  std::thread first([&] { Ask(path(), "record duration_s=0.8", dir_ / "first"); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const Reply second = Ask(path(), "record duration_s=0.2", dir_ / "second");
  first.join();
  ASSERT_EQ(second.lines.size(), 1u);
  EXPECT_EQ(second.lines[0].rfind("error: a recording is already running", 0), 0u)
      << second.lines[0];
  EXPECT_FALSE(fs::exists(dir_ / "second"));
  EXPECT_TRUE(fs::exists(dir_ / "first/timestamps.csv"));
}

TEST_F(RecorderTest, ClientGoneStopsAndDeletes) {
  const int fd = Connect(path());
  ASSERT_GE(fd, 0);
  capture::SendAll(fd, "record\n");  // no duration: until stopped
  capture::LineReader in(fd);
  auto info = in.ReadLine(5000);
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->rfind("info: ", 0), 0u);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(SessionsEmpty());
  close(fd);
  for (int i = 0; i < 300 && !SessionsEmpty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_TRUE(SessionsEmpty());
  EXPECT_FALSE(recorder_->WantImage(0));
  // The recorder is free again.
  const Reply r = Ask(path(), "record duration_s=0.2", dir_ / "again");
  EXPECT_TRUE(Has(r, "stopped: --duration reached")) << (r.lines.empty() ? r.error : r.lines[0]);
}

// A client told "ok" may record again at once (scripts record back to back): the recorder is
// free before that last word, not some time after it.
TEST_F(RecorderTest, RecordingsBackToBackAreNeverRefusedAsBusy) {
  for (int i = 0; i < 8; ++i) {
    const fs::path out = dir_ / ("run" + std::to_string(i));
    const Reply r = Ask(path(), "record duration_s=0.05", out);
    ASSERT_TRUE(r.error.empty()) << i << ": " << r.error << " / "
                                 << (r.lines.empty() ? "" : r.lines[0]);
    EXPECT_EQ(r.lines.back(), "ok") << i;
  }
  EXPECT_TRUE(SessionsEmpty());
}

// A session whose hand-over failed stays in the state directory under its name; the next
// recording, started within the same second, must not collide with it.
TEST_F(RecorderTest, AFailedHandOverDoesNotBlockTheNextRecording) {
  const int fd = Connect(path());
  ASSERT_GE(fd, 0);
  capture::SendAll(fd, "record duration_s=0.05\n");
  capture::LineReader in(fd);
  for (;;) {  // read up to the folder and go away without "received"
    auto line = in.ReadLine(5000);
    ASSERT_TRUE(line.ok()) << line.error().message;
    if (line->rfind("file ", 0) == 0 || line->rfind("end ", 0) == 0) break;
  }
  close(fd);
  for (int i = 0; i < 300 && recorder_->WantImage(0); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the server sees the EOF
  EXPECT_FALSE(SessionsEmpty());                               // the failed one stays
  const Reply r = Ask(path(), "record duration_s=0.05", dir_ / "next");
  ASSERT_TRUE(r.error.empty()) << r.error << " / " << (r.lines.empty() ? "" : r.lines[0]);
  EXPECT_EQ(r.lines.back(), "ok");
  EXPECT_TRUE(fs::exists(dir_ / "next/timestamps.csv"));
}

TEST_F(RecorderTest, StopFromTheClientStillHandsOver) {
  const int fd = Connect(path());
  ASSERT_GE(fd, 0);
  capture::SendAll(fd, "record\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  capture::SendAll(fd, "stop\n");
  capture::LineReader in(fd);
  bool stopped = false;
  for (;;) {
    auto line = in.ReadLine(5000);
    ASSERT_TRUE(line.ok()) << line.error().message;
    stopped |= *line == "stopped: stopped by the client";
    if (line->rfind("file ", 0) == 0) {
      fs::create_directories(dir_ / "stop");
      ASSERT_TRUE(capture::ReceiveFolder(in, *line, (dir_ / "stop").string()).ok());
      break;
    }
  }
  EXPECT_TRUE(stopped);
  capture::SendAll(fd, "received\n");
  auto ok = in.ReadLine(5000);
  EXPECT_TRUE(ok.ok() && *ok == "ok");
  close(fd);
}

TEST_F(RecorderTest, ACameraLostStopsWithAFaultAndTheSessionSoFar) {
  std::thread lose([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    camera1_lost_ = true;
  });
  const Reply r = Ask(path(), "record duration_s=5", dir_ / "lost");
  lose.join();
  EXPECT_TRUE(Has(r, "fault: camera cam1 lost: no frames for 2 s"));
  EXPECT_TRUE(fs::exists(dir_ / "lost/timestamps.csv"));
  EXPECT_TRUE(SessionsEmpty());
}

TEST_F(RecorderTest, BadRequestsAreAnswered) {
  EXPECT_EQ(Ask(path(), "record duration_s=-1", dir_ / "x").lines.at(0).rfind("error: record: ", 0),
            0u);
  EXPECT_EQ(Ask(path(), "record bogus=1", dir_ / "x").lines.at(0).rfind("error: record: ", 0), 0u);
  EXPECT_EQ(Ask(path(), "fly", dir_ / "x").lines.at(0).rfind("error: unknown request", 0), 0u);
  EXPECT_EQ(Ask(path(), "snapshot camera=cam9", dir_ / "x").lines.at(0),
            "error: snapshot: no camera 'cam9' (cam0, cam1)");
  RecordRequest q;
  EXPECT_EQ(q.Parse("duration_s=2.5 until_covered=1 min_pair_observations=50"), "");
  EXPECT_EQ(q.duration_s, 2.5);
  EXPECT_TRUE(q.until_covered);
  EXPECT_EQ(q.min_pair_observations, 50);
  EXPECT_FALSE(q.Parse("duration_s=nan").empty());
}

TEST_F(RecorderTest, SnapshotHasTheFocusFigureAndThePicture) {
  const Reply r = Ask(path(), "snapshot camera=cam1", dir_ / "snap");
  ASSERT_TRUE(r.error.empty()) << r.error;
  ASSERT_FALSE(r.lines.empty());
  // Blur sigma 1 px: a 10-90 % edge width of 2.56 px.
  double w = 0;
  ASSERT_EQ(std::sscanf(r.lines[0].c_str(), "focus: cam1: 1 markers, edge width %lf px", &w), 1)
      << r.lines[0];
  EXPECT_NEAR(w, 2.56, 0.4);
  EXPECT_EQ(r.files, 1);
  EXPECT_GT(fs::file_size(dir_ / "snap/snapshot.png"), 1000u);
  EXPECT_TRUE(SessionsEmpty());
  EXPECT_FALSE(recorder_->WantImage(1));
}

// role detect: the sender thread offers each frame (no frame sets); the picture is the same.
TEST_F(RecorderTest, SnapshotOnADetectionNodeFromSingleFrames) {
  per_frame_ = true;
  const Reply r = Ask(path(), "snapshot camera=cam0", dir_ / "snap");
  ASSERT_TRUE(r.error.empty()) << r.error;
  ASSERT_FALSE(r.lines.empty());
  EXPECT_EQ(r.lines[0].rfind("focus: cam0: 1 markers, edge width ", 0), 0u) << r.lines[0];
  EXPECT_EQ(r.files, 1);
  EXPECT_FALSE(recorder_->WantImage(0));
}

// The service stopping (SIGTERM closes the control socket first) ends a recording as a fault
// and still hands over what was recorded.
TEST_F(RecorderTest, TheServiceStoppingEndsARecordingAndHandsItOver) {
  Reply r;
  std::thread client([&] { r = Ask(path(), "record", dir_ / "stopping"); });
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  socket_.reset();  // joins the connection thread: the hand-over happened by then
  client.join();
  EXPECT_TRUE(Has(r, "fault: mctrackd is stopping")) << r.error;
  EXPECT_TRUE(fs::exists(dir_ / "stopping/timestamps.csv"));
  EXPECT_TRUE(SessionsEmpty());
}

// The response each camera's live corners are made with is asked for when a recording starts
// (the service: the running calibration's, as its detection workers follow a reload) and
// stated in that session's detections header, which `recalibrate` copies into calibration.yaml.
class RecorderResponseTest : public RecorderTest {
  void Tweak(RecorderOptions* o) override {
    o->response_gamma = [this] {
      std::lock_guard<std::mutex> lock(response_mu_);
      return response_;
    };
  }

 protected:
  void SetResponse(std::vector<double> g) {
    std::lock_guard<std::mutex> lock(response_mu_);
    response_ = std::move(g);
  }
  std::mutex response_mu_;  // the recorder asks from its connection's thread
  std::vector<double> response_;
};

TEST_F(RecorderResponseTest, EachRecordingStatesTheResponseInUseThen) {
  auto header = [&](const fs::path& out) {
    std::ifstream in(out / "detections.jsonl");
    std::string line;
    std::getline(in, line);
    return line;
  };
  SetResponse({1.0, 2.2});
  ASSERT_TRUE(Ask(path(), "record duration_s=0.2", dir_ / "a").error.empty());
  auto a = ReadDetections((dir_ / "a/detections.jsonl").string());
  ASSERT_TRUE(a.ok()) << a.error().message;
  EXPECT_EQ(a->response_gamma, (std::vector<double>{1.0, 2.2})) << header(dir_ / "a");
  SetResponse({});  // a reload back to linear cameras
  ASSERT_TRUE(Ask(path(), "record duration_s=0.2", dir_ / "b").error.empty());
  auto b = ReadDetections((dir_ / "b/detections.jsonl").string());
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_TRUE(b->response_gamma.empty()) << header(dir_ / "b");
}

// A full disk (the writer's free-space check, made to fail at once): a fault, said, and the
// (empty but valid) session still handed over.
class RecorderDiskFullTest : public RecorderTest {
  void Tweak(RecorderOptions* o) override { o->writer.free_space_margin = 1e12; }
};

TEST_F(RecorderDiskFullTest, ADiskFullStopsWithAFault) {
  const Reply r = Ask(path(), "record duration_s=5", dir_ / "full");
  std::string fault;
  for (const auto& l : r.lines)
    if (l.rfind("fault: ", 0) == 0) fault = l;
  EXPECT_NE(fault.find("free"), std::string::npos) << fault << " / " << r.error;
  EXPECT_TRUE(SessionsEmpty());
  EXPECT_FALSE(recorder_->WantImage(0));
}

}  // namespace
}  // namespace mct::daemon

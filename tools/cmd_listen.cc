// mctrack listen: subscribes to the tracking service's LCM channels and shows its poses live.
// Poses are rig_from_object (m, unit quaternion [w,x,y,z]); shown in mm and as a rotation vector
// (axis * angle, deg); latency = publish_mono_ns - exposure_mono_ns (both the publisher's clock).
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>

#include "config/lcm_config.h"
#include "mctrack/object_pose_t.hpp"
#include "mctrack/tracker_status_t.hpp"
#include "tools/common.h"

namespace mct::tools {
namespace {

using Clock = std::chrono::steady_clock;
const std::string kCmd = "listen";
volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

struct ListenArgs {
  std::string url = LcmOptions().url;
  std::string config;
  std::vector<std::string> objects;
  double duration_s = 0.0;  // 0 = until Ctrl-C
  long count = 0;           // 0 = no limit
  double interval_s = 1.0;
  std::string csv;
  bool json = false;
};

std::string RegexEscape(const std::string& s) {
  std::string r;
  for (char c : s) {
    if (std::string_view(".^$|()[]{}*+?\\").find(c) != std::string_view::npos) r += '\\';
    r += c;
  }
  return r;
}

const char* StateName(int8_t s) {
  switch (s) {
    case mctrack::object_pose_t::SEARCHING:
      return "SEARCHING";
    case mctrack::object_pose_t::TRACKING:
      return "TRACKING";
    case mctrack::object_pose_t::LOST:
      return "LOST";
    default:
      return "UNKNOWN";
  }
}
const char* CameraStateName(int8_t s) {
  switch (s) {
    case mctrack::camera_status_t::OK:
      return "OK";
    case mctrack::camera_status_t::ERROR:
      return "ERROR";
    case mctrack::camera_status_t::STOPPED:
      return "STOPPED";
    default:
      return "UNKNOWN";
  }
}

// Rotation vector (axis * angle) of [w,x,y,z], deg; angle in [0, 180].
Eigen::Vector3d RotvecDeg(const double* q) {
  Eigen::Quaterniond e(q[0], q[1], q[2], q[3]);
  if (!(e.norm() > 0.0)) return Eigen::Vector3d::Constant(NAN);
  const Eigen::AngleAxisd aa(e.normalized());  // Eigen gives angle = 2 atan2(|v|, |w|)
  return aa.axis() * aa.angle() * 180.0 / M_PI;
}

double LatencyMs(const mctrack::object_pose_t& m) {
  if (m.exposure_mono_ns <= 0 || m.publish_mono_ns <= 0) return NAN;
  return static_cast<double>(m.publish_mono_ns - m.exposure_mono_ns) * 1e-6;
}

template <typename... T>
std::string Format(const char* fmt, T... args) {
  const int n = std::snprintf(nullptr, 0, fmt, args...);
  std::string out(static_cast<size_t>(std::max(n, 0)), '\0');
  std::snprintf(out.data(), out.size() + 1, fmt, args...);
  return out;
}

// Same text in the C++ and Python writers: %.17g round-trips a double, %.9g a float.
std::string CsvRow(const mctrack::object_pose_t& m) {
  const double* p = m.rig_from_object_position;
  const double* q = m.rig_from_object_quaternion;
  return Format(
      "%lld,%s,%s,%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.9g,%d,%d,%lld,%lld,%lld,"
      "%lld,%lld\n",
      static_cast<long long>(m.frame_set_seq), m.object_id.c_str(), StateName(m.state),
      static_cast<long long>(m.utime), p[0], p[1], p[2], q[0], q[1], q[2], q[3],
      static_cast<double>(m.rms_reprojection_px), m.num_cameras, m.num_markers,
      static_cast<long long>(m.exposure_mono_ns), static_cast<long long>(m.arrival_mono_ns),
      static_cast<long long>(m.detection_done_mono_ns),
      static_cast<long long>(m.solve_done_mono_ns), static_cast<long long>(m.publish_mono_ns));
}
constexpr const char* kCsvHeader =
    "frame_set_seq,object,state,utime,x_m,y_m,z_m,qw,qx,qy,qz,rms_px,num_cameras,num_markers,"
    "exposure_mono_ns,arrival_mono_ns,detection_done_mono_ns,solve_done_mono_ns,publish_mono_ns\n";

struct ObjectStats {
  mctrack::object_pose_t last;
  long messages = 0;
  long state_counts[4] = {0, 0, 0, 0};  // SEARCHING, TRACKING, LOST, other
  long seq_gaps = 0;                    // frame sets missing between consecutive messages
  long seq_backwards = 0;               // repeated or out-of-order seq
  Clock::time_point first, latest;
  std::deque<Clock::time_point> window;  // receive times of the last 2 s (rate)
  bool fresh = false;                    // received since the last printed block
  double RateHz() const {
    if (window.size() < 2) return 0.0;
    const double span = std::chrono::duration<double>(window.back() - window.front()).count();
    return span > 0.0 ? static_cast<double>(window.size() - 1) / span : 0.0;
  }
};

class Listener {
 public:
  Listener(const ListenArgs& a, FILE* csv) : args_(a), csv_(csv), tty_(isatty(STDOUT_FILENO)) {}

  void OnPose(const lcm::ReceiveBuffer*, const std::string&, const mctrack::object_pose_t* m) {
    if (args_.count > 0 && total_ >= args_.count) return;  // several messages in one handle()
    const Clock::time_point now = Clock::now();
    ObjectStats& s = objects_[m->object_id];
    if (s.messages == 0) s.first = now;
    if (s.messages > 0) {
      const int64_t d = m->frame_set_seq - s.last.frame_set_seq;
      if (d > 1) s.seq_gaps += d - 1;
      if (d < 1) ++s.seq_backwards;
    }
    s.last = *m;
    ++s.messages;
    ++s.state_counts[m->state >= 0 && m->state <= 2 ? m->state : 3];
    s.latest = now;
    s.window.push_back(now);
    while (now - s.window.front() > std::chrono::seconds(2)) s.window.pop_front();
    s.fresh = true;
    ++total_;
    if (csv_) {
      std::fputs(CsvRow(*m).c_str(), csv_);
      std::fflush(csv_);  // per line: a killed listener keeps every row it printed
    }
    if (args_.json) PrintPoseJson(s);
  }

  void OnStatus(const lcm::ReceiveBuffer*, const std::string&, const mctrack::tracker_status_t* m) {
    status_ = *m;
    status_fresh_ = true;
    ++status_messages_;
    if (args_.json) PrintStatusJson();
  }

  // Terminal: the block is redrawn in place (10 Hz); otherwise one block per interval.
  void MaybeDraw(bool final_block) {
    if (args_.json) return;
    const Clock::time_point now = Clock::now();
    const double period = tty_ ? 0.1 : args_.interval_s;
    if (!final_block && std::chrono::duration<double>(now - last_draw_).count() < period) return;
    last_draw_ = now;
    std::vector<std::string> lines;
    for (auto& [id, s] : objects_) {
      if (!tty_ && !s.fresh) continue;
      lines.push_back(PoseLine(s));
      s.fresh = false;
    }
    if (status_ && (tty_ || status_fresh_)) lines.push_back(StatusLine());
    status_fresh_ = false;
    if (tty_ && drawn_lines_ > 0) std::printf("\x1b[%dF", drawn_lines_);  // back to the top
    for (auto& l : lines) {
      if (tty_) FitToTerminal(&l);  // a wrapped line would break the cursor-up count
      std::printf(tty_ ? "\x1b[2K%s\n" : "%s\n", l.c_str());
    }
    if (tty_) drawn_lines_ = static_cast<int>(lines.size());
    std::fflush(stdout);
  }

  void PrintSummary(double elapsed_s) const {
    if (args_.json) {
      nlohmann::ordered_json j{{"type", "summary"},
                               {"elapsed_s", elapsed_s},
                               {"poses", total_},
                               {"status_messages", status_messages_},
                               {"objects", nlohmann::ordered_json::object()}};
      for (const auto& [id, s] : objects_)
        j["objects"][id] = {{"messages", s.messages},         {"rate_hz", MeanRate(s)},
                            {"searching", s.state_counts[0]}, {"tracking", s.state_counts[1]},
                            {"lost", s.state_counts[2]},      {"seq_gaps", s.seq_gaps}};
      std::printf("%s\n", j.dump().c_str());
      return;
    }
    std::printf("summary: %ld poses, %ld status messages in %.1f s\n", total_, status_messages_,
                elapsed_s);
    for (const auto& [id, s] : objects_)
      std::printf(
          "  %s: %ld messages, %.1f Hz, TRACKING %ld, LOST %ld, SEARCHING %ld, seq gaps %ld\n",
          id.c_str(), s.messages, MeanRate(s), s.state_counts[1], s.state_counts[2],
          s.state_counts[0], s.seq_gaps);
    std::fflush(stdout);
  }

  long total() const { return total_; }

 private:
  static void FitToTerminal(std::string* line) {
    winsize ws{};
    if (ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) != 0 || ws.ws_col < 2) return;
    size_t n = ws.ws_col - 1;
    if (line->size() <= n) return;
    while (n > 0 && ((*line)[n] & 0xC0) == 0x80) --n;  // not inside a UTF-8 sequence
    line->resize(n);
  }

  static double MeanRate(const ObjectStats& s) {
    const double span = std::chrono::duration<double>(s.latest - s.first).count();
    return s.messages > 1 && span > 0.0 ? static_cast<double>(s.messages - 1) / span : 0.0;
  }

  // Most useful first: a terminal line is cut at the window width.
  static std::string PoseLine(const ObjectStats& s) {
    const auto& m = s.last;
    std::string l = Format("%-12s %-9s", m.object_id.c_str(), StateName(m.state));
    if (m.state == mctrack::object_pose_t::SEARCHING) {
      l += "  no pose";
    } else {
      const double* p = m.rig_from_object_position;
      const Eigen::Vector3d r = RotvecDeg(m.rig_from_object_quaternion);
      l += Format("  pos %8.1f %8.1f %8.1f mm  rot %7.2f %7.2f %7.2f deg  rms %.2f px", p[0] * 1e3,
                  p[1] * 1e3, p[2] * 1e3, r.x(), r.y(), r.z(),
                  static_cast<double>(m.rms_reprojection_px));
    }
    l += Format("  cams %d markers %d  %.1f Hz  latency %.3f ms  seq %lld", m.num_cameras,
                m.num_markers, s.RateHz(), LatencyMs(m), static_cast<long long>(m.frame_set_seq));
    return l;
  }

  std::string StatusLine() const {
    const auto& m = *status_;
    std::string line =
        Format("status: calibration %s, objects %d/%d tracked, solve p50 %.1f us p99 %.1f us",
               m.calibration_id.c_str(), m.objects_tracked, m.objects_configured,
               static_cast<double>(m.solve_us_p50), static_cast<double>(m.solve_us_p99));
    for (const auto& c : m.cameras)
      line += Format(" | %s %s %.1f fps drops %lld late %lld", c.camera_id.c_str(),
                     CameraStateName(c.state), static_cast<double>(c.fps),
                     static_cast<long long>(c.drops), static_cast<long long>(c.late_frames));
    return line;
  }

  void PrintPoseJson(const ObjectStats& s) const {
    const auto& m = s.last;
    const Eigen::Vector3d r = RotvecDeg(m.rig_from_object_quaternion);
    const double lat = LatencyMs(m);
    nlohmann::ordered_json j{
        {"type", "pose"},
        {"object", m.object_id},
        {"frame_set_seq", m.frame_set_seq},
        {"state", StateName(m.state)},
        {"utime", m.utime},
        {"position_m",
         std::vector<double>(m.rig_from_object_position, m.rig_from_object_position + 3)},
        {"quaternion_wxyz",
         std::vector<double>(m.rig_from_object_quaternion, m.rig_from_object_quaternion + 4)},
        {"rotvec_deg", {r.x(), r.y(), r.z()}},
        {"rms_px", m.rms_reprojection_px},
        {"camera_ids", m.camera_ids},
        {"marker_ids", m.marker_ids},
        {"latency_ms", std::isfinite(lat) ? nlohmann::ordered_json(lat) : nullptr},
        {"rate_hz", s.RateHz()}};
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
  }

  void PrintStatusJson() const {
    const auto& m = *status_;
    nlohmann::ordered_json cams = nlohmann::ordered_json::array();
    for (const auto& c : m.cameras)
      cams.push_back({{"id", c.camera_id},
                      {"state", CameraStateName(c.state)},
                      {"fps", c.fps},
                      {"frames", c.frames},
                      {"drops", c.drops},
                      {"late_frames", c.late_frames}});
    nlohmann::ordered_json j{{"type", "status"},
                             {"utime", m.utime},
                             {"calibration_id", m.calibration_id},
                             {"objects_configured", m.objects_configured},
                             {"objects_tracked", m.objects_tracked},
                             {"solve_us_p50", m.solve_us_p50},
                             {"solve_us_p99", m.solve_us_p99},
                             {"cameras", cams}};
    std::printf("%s\n", j.dump().c_str());
    std::fflush(stdout);
  }

  const ListenArgs& args_;
  FILE* csv_;
  bool tty_;
  std::map<std::string, ObjectStats> objects_;
  std::optional<mctrack::tracker_status_t> status_;
  bool status_fresh_ = false;
  long total_ = 0, status_messages_ = 0;
  Clock::time_point last_draw_ = Clock::now();
  int drawn_lines_ = 0;
};

Result<LcmOptions> ResolveLcm(ListenArgs* a, bool url_given) {
  LcmOptions lcm;
  if (!a->config.empty()) {
    auto r = ReadLcmSection(a->config);
    if (!r.ok()) return r.error();
    lcm = r->lcm;
    if (a->objects.empty()) a->objects = r->objects;  // --object wins over the config
  }
  if (url_given || a->config.empty()) lcm.url = a->url;  // --url wins over the config
  if (std::string why; !lcm.Check(&why))
    return MakeError(why.rfind("url: ", 0) == 0 ? "--url: " + why.substr(5) : "lcm." + why);
  if (lcm.url.rfind("memq://", 0) == 0)
    return MakeError("--url '" + lcm.url +
                     "': memq:// is in-process only, another process never receives it (use the "
                     "service's udpm:// url)");
  return lcm;
}

int Listen(ListenArgs a, bool url_given) {
  if (!(a.interval_s > 0.0)) return Fail(kCmd, "--interval must be > 0");
  if (a.duration_s < 0.0) return Fail(kCmd, "--duration must be >= 0");
  if (a.count < 0) return Fail(kCmd, "--count must be >= 0");
  auto lr = ResolveLcm(&a, url_given);
  if (!lr.ok()) return Fail(kCmd, lr.error().message);
  const LcmOptions& opt = *lr;
  lcm::LCM lcm(opt.url);
  if (!lcm.good()) return Fail(kCmd, "cannot open LCM url '" + opt.url + "'");

  std::unique_ptr<FILE, int (*)(FILE*)> csv(nullptr, &std::fclose);
  if (!a.csv.empty()) {
    csv.reset(std::fopen(a.csv.c_str(), "w"));
    if (!csv) return Fail(kCmd, "cannot write " + a.csv + ": " + std::strerror(errno));
    std::fputs(kCsvHeader, csv.get());
    std::fflush(csv.get());
  }
  Listener listener(a, csv.get());
  std::vector<std::string> channels;
  if (a.objects.empty()) channels.push_back(RegexEscape(opt.pose_channel_prefix) + ".*");
  for (const auto& id : a.objects) channels.push_back(RegexEscape(opt.pose_channel_prefix + id));
  for (const auto& c : channels) lcm.subscribe(c, &Listener::OnPose, &listener);
  lcm.subscribe(RegexEscape(opt.status_channel), &Listener::OnStatus, &listener);

  struct sigaction sa = {};
  sa.sa_handler = OnSignal;  // no SA_RESTART: the signal ends handleTimeout's select
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  if (!a.json)
    std::fprintf(stderr, "mctrack listen: %s on %s%s\n", opt.url.c_str(), channels[0].c_str(),
                 channels.size() > 1 ? " ..." : "");

  const Clock::time_point start = Clock::now();
  std::string lcm_error;
  while (!g_stop && (a.count == 0 || listener.total() < a.count)) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (a.duration_s > 0.0 && elapsed >= a.duration_s) break;
    int wait_ms = 100;
    if (a.duration_s > 0.0)
      wait_ms = std::clamp(static_cast<int>((a.duration_s - elapsed) * 1e3) + 1, 1, 100);
    if (lcm.handleTimeout(wait_ms) < 0 && !g_stop && errno != EINTR) {
      // file:// logs end here; a udpm socket error is fatal.
      if (opt.url.rfind("file://", 0) != 0) lcm_error = "LCM receive failed on '" + opt.url + "'";
      break;
    }
    listener.MaybeDraw(false);
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  listener.MaybeDraw(true);
  listener.PrintSummary(elapsed);
  if (!lcm_error.empty()) return Fail(kCmd, lcm_error);
  if (a.count > 0 && listener.total() == 0)
    return Fail(kCmd, "no pose received on " + channels[0] + " (url " + opt.url + ") within " +
                          std::to_string(elapsed).substr(0, 4) + " s");
  if (a.count > 0 && listener.total() < a.count)
    std::fprintf(stderr, "mctrack listen: warning: %ld of %ld poses received\n", listener.total(),
                 a.count);
  return 0;
}

}  // namespace

void RegisterListen(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<ListenArgs>();
  CLI::App* sub = app.add_subcommand(
      "listen",
      "Subscribe to the tracking service's LCM channels (poses MCTRACK_POSE_<object>, status "
      "MCTRACK_STATUS) and print them live: one line per object - state, frame-set seq, "
      "rig_from_object position in mm, rotation as a rotation vector (axis * angle, deg), "
      "reprojection RMS px, cameras and markers used, receive rate Hz, latency exposure -> "
      "publish ms - and the latest status (cameras' fps, drops, late frames). Redrawn in place "
      "on a terminal, one block per --interval otherwise. Ctrl-C / SIGTERM stop with a summary "
      "(messages, rate and state counts per object). Exit 1 on a bad url, or when --count was "
      "given and no pose arrived within --duration.");
  auto* url = sub->add_option("--url", a->url,
                              "LCM url (udpm:// or file:// log; memq:// is refused); wins over "
                              "--config")
                  ->capture_default_str();
  sub->add_option("--config", a->config,
                  "mctrackd config: take lcm.url and the channel names from its lcm section "
                  "and --objects from its objects list; nothing else is read, so the calibration "
                  "it names need not exist here")
      ->check(CLI::ExistingFile);
  sub->add_option("--objects", a->objects, "Only these object ids (comma separated); default all")
      ->delimiter(',');
  sub->add_option("--duration", a->duration_s, "Stop after SECONDS (default: until Ctrl-C)");
  sub->add_option("--count", a->count, "Stop after N pose messages");
  sub->add_option("--interval", a->interval_s,
                  "Seconds between printed blocks when stdout is not a terminal (a terminal "
                  "redraws at 10 Hz)")
      ->capture_default_str();
  sub->add_option("--csv", a->csv,
                  "Write every received pose to FILE, flushed per line: frame_set_seq, object, "
                  "state, utime, x_m,y_m,z_m, qw,qx,qy,qz, rms_px, num_cameras, num_markers, "
                  "exposure/arrival/detection_done/solve_done/publish _mono_ns");
  sub->add_flag("--json", a->json,
                "Print JSON lines instead: one per pose (type pose), per status (type status) and "
                "a final summary (type summary)");
  sub->callback([a, url, exit_code] { *exit_code = Listen(*a, url->count() > 0); });
}

}  // namespace mct::tools

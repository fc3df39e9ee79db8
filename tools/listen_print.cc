// mctrack listen's message path (see listen_print.h): a bounds check of the LCM wire format
// before the generated decoder runs, then the text / JSON / CSV output of poses and status.
// Poses are rig_from_object (m, unit quaternion [w,x,y,z]); shown in mm and as a rotation vector
// (axis * angle, deg); latency = publish_mono_ns - exposure_mono_ns (both the publisher's clock).
#include "tools/listen_print.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <exception>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "core/base/printable_text.h"

namespace mct::tools {

std::string RegexEscape(const std::string& s) {
  std::string r;
  for (char c : s) {
    if (std::string_view(".^$|()[]{}*+?\\").find(c) != std::string_view::npos) r += '\\';
    r += c;
  }
  return r;
}

namespace {

// A hostile sender could otherwise grow the per-object table without bound.
constexpr size_t kMaxObjects = 256;

// Walks the LCM encoding (big-endian; lcmtypes/*.lcm) checking every length against the bytes
// left, so that the generated decoder never sees a negative count or a string length that
// overflows (INT32_MIN - 1 in its `len - 1`) or that makes it allocate before it fails.
class Wire {
 public:
  Wire(const void* data, size_t size) : p_(static_cast<const uint8_t*>(data)), n_(size) {}
  bool Skip(size_t bytes) {
    if (bytes > n_ - pos_) return false;
    pos_ += bytes;
    return true;
  }
  bool Count(int16_t* c) {  // an array length: non-negative
    if (!Skip(2)) return false;
    *c = static_cast<int16_t>((p_[pos_ - 2] << 8) | p_[pos_ - 1]);
    return *c >= 0;
  }
  bool String() {  // int32 length including the NUL, then the bytes
    if (!Skip(4)) return false;
    const uint32_t len = (uint32_t{p_[pos_ - 4]} << 24) | (uint32_t{p_[pos_ - 3]} << 16) |
                         (uint32_t{p_[pos_ - 2]} << 8) | p_[pos_ - 1];
    return len >= 1 && len <= INT32_MAX && Skip(len);
  }
  bool Strings(int16_t n) {
    for (int16_t i = 0; i < n; ++i)
      if (!String()) return false;
    return true;
  }

 private:
  const uint8_t* p_;
  size_t n_, pos_ = 0;
};

bool PoseWireOk(const void* data, size_t size) {
  Wire w(data, size);
  int16_t cams = 0, markers = 0;
  return w.Skip(8 + 16) && w.String() && w.Skip(8 * (3 + 4 + 36) + 4) && w.Count(&cams) &&
         w.Strings(cams) && w.Count(&markers) && w.Skip(4 * size_t(markers)) && w.Skip(1 + 5 * 8);
}

bool StatusWireOk(const void* data, size_t size) {
  Wire w(data, size);
  int16_t cams = 0, queues = 0;
  if (!(w.Skip(8 + 8) && w.String() && w.Skip(8) && w.Count(&cams))) return false;
  for (int16_t i = 0; i < cams; ++i)  // camera_status_t, nested without its hash
    if (!(w.String() && w.Skip(1 + 4 + 3 * 8 + 2 * 4))) return false;
  return w.Count(&queues) && w.Strings(queues) && w.Skip(4 * size_t(queues)) && w.Skip(2 + 2);
}

template <typename Message>
bool Decode(bool wire_ok, const void* data, size_t size, Message* out) {
  if (!wire_ok || size > INT_MAX) return false;
  try {  // the checks above make this unreachable; kept so a future field cannot crash listen
    return out->decode(data, 0, static_cast<int>(size)) >= 0;
  } catch (const std::exception&) {
    return false;
  }
}

std::string Text(const std::string& s) { return PrintableText(s); }

// The LCM constants are 0, 1, 2 in this order (lcmtypes/*.lcm); anything else is UNKNOWN.
static_assert(mctrack::object_pose_t::SEARCHING == 0 && mctrack::object_pose_t::TRACKING == 1 &&
              mctrack::object_pose_t::LOST == 2);
static_assert(mctrack::camera_status_t::OK == 0 && mctrack::camera_status_t::ERROR == 1 &&
              mctrack::camera_status_t::STOPPED == 2);
const char* StateName(int8_t s) {
  static const char* const kNames[] = {"SEARCHING", "TRACKING", "LOST"};
  return s >= 0 && s < 3 ? kNames[s] : "UNKNOWN";
}
const char* CameraStateName(int8_t s) {
  static const char* const kNames[] = {"OK", "ERROR", "STOPPED"};
  return s >= 0 && s < 3 ? kNames[s] : "UNKNOWN";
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
  // In double: the difference of two int64 stamps from the network can overflow int64.
  return (static_cast<double>(m.publish_mono_ns) - static_cast<double>(m.exposure_mono_ns)) * 1e-6;
}

template <typename... T>
std::string Format(const char* fmt, T... args) {
  const int n = std::snprintf(nullptr, 0, fmt, args...);
  std::string out(static_cast<size_t>(std::max(n, 0)), '\0');
  std::snprintf(out.data(), out.size() + 1, fmt, args...);
  return out;
}

void FitToTerminal(int fd, std::string* line) {
  winsize ws{};
  if (ioctl(fd, TIOCGWINSZ, &ws) != 0 || ws.ws_col < 2) return;
  size_t n = ws.ws_col - 1;
  if (line->size() <= n) return;
  while (n > 0 && ((*line)[n] & 0xC0) == 0x80) --n;  // not inside a UTF-8 sequence
  line->resize(n);
}

// Saturating: counters fed from the network must not overflow.
long AddClamped(long a, int64_t b) {
  return b > LONG_MAX - a ? LONG_MAX : a + static_cast<long>(b);
}

}  // namespace

const char* const kListenCsvHeader =
    "frame_set_seq,object,state,utime,x_m,y_m,z_m,qw,qx,qy,qz,rms_px,num_cameras,num_markers,"
    "exposure_mono_ns,arrival_mono_ns,detection_done_mono_ns,solve_done_mono_ns,publish_mono_ns\n";

// Same text in the C++ and Python writers: %.17g round-trips a double, %.9g a float. The
// object id is escaped (a comma or quote would shift the columns).
std::string ListenCsvRow(const mctrack::object_pose_t& m) {
  const double* p = m.rig_from_object_position;
  const double* q = m.rig_from_object_quaternion;
  return Format(
      "%lld,%s,%s,%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.9g,%d,%d,%lld,%lld,%lld,"
      "%lld,%lld\n",
      static_cast<long long>(m.frame_set_seq), PrintableText(m.object_id, ",\"").c_str(),
      StateName(m.state), static_cast<long long>(m.utime), p[0], p[1], p[2], q[0], q[1], q[2], q[3],
      static_cast<double>(m.rms_reprojection_px), m.num_cameras, m.num_markers,
      static_cast<long long>(m.exposure_mono_ns), static_cast<long long>(m.arrival_mono_ns),
      static_cast<long long>(m.detection_done_mono_ns),
      static_cast<long long>(m.solve_done_mono_ns), static_cast<long long>(m.publish_mono_ns));
}

bool DecodePose(const void* data, size_t size, mctrack::object_pose_t* out) {
  return Decode(PoseWireOk(data, size), data, size, out);
}
bool DecodeStatus(const void* data, size_t size, mctrack::tracker_status_t* out) {
  return Decode(StatusWireOk(data, size), data, size, out);
}

double Listener::ObjectStats::RateHz() const {
  if (window.size() < 2) return 0.0;
  const double span = std::chrono::duration<double>(window.back() - window.front()).count();
  return span > 0.0 ? static_cast<double>(window.size() - 1) / span : 0.0;
}

void Listener::Malformed(const char* type) {
  if (malformed_++ == 0)
    std::fprintf(stderr,
                 "mctrack listen: warning: malformed %s message skipped (counted in the "
                 "summary)\n",
                 type);
}

void Listener::OnPoseBytes(const void* data, size_t size) {
  mctrack::object_pose_t m;
  if (!DecodePose(data, size, &m)) return Malformed("object_pose_t");
  OnPose(m);
}

void Listener::OnStatusBytes(const void* data, size_t size) {
  mctrack::tracker_status_t m;
  if (!DecodeStatus(data, size, &m)) return Malformed("tracker_status_t");
  OnStatus(m);
}

void Listener::OnPose(const mctrack::object_pose_t& m) {
  if (o_.count > 0 && total_ >= o_.count) return;  // several messages in one handle()
  if (objects_.size() >= kMaxObjects && !objects_.count(m.object_id)) {
    if (ignored_objects_++ == 0)
      std::fprintf(stderr,
                   "mctrack listen: warning: more than %zu object ids; poses of further "
                   "ids are ignored\n",
                   kMaxObjects);
    return;
  }
  const Clock::time_point now = Clock::now();
  ObjectStats& s = objects_[m.object_id];
  if (s.messages == 0) s.first = now;
  if (s.messages > 0) {
    int64_t d = 0;
    if (__builtin_sub_overflow(m.frame_set_seq, s.last.frame_set_seq, &d))
      d = m.frame_set_seq > s.last.frame_set_seq ? INT64_MAX : INT64_MIN;
    if (d > 1) s.seq_gaps = AddClamped(s.seq_gaps, d - 1);
    if (d < 1) ++s.seq_backwards;
  }
  s.last = m;
  ++s.messages;
  ++s.state_counts[m.state >= 0 && m.state <= 2 ? m.state : 3];
  s.latest = now;
  s.window.push_back(now);
  while (now - s.window.front() > std::chrono::seconds(2)) s.window.pop_front();
  s.fresh = true;
  ++total_;
  if (csv_) {
    std::fputs(ListenCsvRow(m).c_str(), csv_);
    std::fflush(csv_);  // per line: a killed listener keeps every row it printed
  }
  if (o_.json) PrintPoseJson(s);
}

void Listener::OnStatus(const mctrack::tracker_status_t& m) {
  status_ = m;
  status_fresh_ = true;
  ++status_messages_;
  if (o_.json) PrintStatusJson();
}

// Terminal: the block is redrawn in place (10 Hz); otherwise one block per interval.
void Listener::MaybeDraw(bool final_block) {
  if (o_.json) return;
  const Clock::time_point now = Clock::now();
  const double period = o_.tty ? 0.1 : o_.interval_s;
  if (!final_block && std::chrono::duration<double>(now - last_draw_).count() < period) return;
  last_draw_ = now;
  std::vector<std::string> lines;
  for (auto& [id, s] : objects_) {
    if (!o_.tty && !s.fresh) continue;
    lines.push_back(PoseLine(s));
    s.fresh = false;
  }
  if (status_ && (o_.tty || status_fresh_)) lines.push_back(StatusLine());
  status_fresh_ = false;
  if (o_.tty && drawn_lines_ > 0) std::fprintf(out_, "\x1b[%dF", drawn_lines_);  // to the top
  for (auto& l : lines) {
    if (o_.tty) FitToTerminal(fileno(out_), &l);  // a wrapped line would break the cursor-up
    std::fprintf(out_, o_.tty ? "\x1b[2K%s\n" : "%s\n", l.c_str());
  }
  if (o_.tty) drawn_lines_ = static_cast<int>(lines.size());
  std::fflush(out_);
}

void Listener::PrintSummary(double elapsed_s) const {
  if (o_.json) {
    nlohmann::ordered_json j{{"type", "summary"},
                             {"elapsed_s", elapsed_s},
                             {"poses", total_},
                             {"status_messages", status_messages_},
                             {"malformed_messages", malformed_},
                             {"objects", nlohmann::ordered_json::object()}};
    for (const auto& [id, s] : objects_)
      j["objects"][Text(id)] = {{"messages", s.messages},         {"rate_hz", MeanRate(s)},
                                {"searching", s.state_counts[0]}, {"tracking", s.state_counts[1]},
                                {"lost", s.state_counts[2]},      {"seq_gaps", s.seq_gaps}};
    std::fprintf(out_, "%s\n", j.dump().c_str());
    return;
  }
  std::fprintf(out_, "summary: %ld poses, %ld status messages in %.1f s", total_, status_messages_,
               elapsed_s);
  if (malformed_ > 0) std::fprintf(out_, ", %ld malformed messages skipped", malformed_);
  std::fprintf(out_, "\n");
  for (const auto& [id, s] : objects_)
    std::fprintf(out_,
                 "  %s: %ld messages, %.1f Hz, TRACKING %ld, LOST %ld, SEARCHING %ld, seq gaps "
                 "%ld\n",
                 Text(id).c_str(), s.messages, MeanRate(s), s.state_counts[1], s.state_counts[2],
                 s.state_counts[0], s.seq_gaps);
  std::fflush(out_);
}

double Listener::MeanRate(const ObjectStats& s) {
  const double span = std::chrono::duration<double>(s.latest - s.first).count();
  return s.messages > 1 && span > 0.0 ? static_cast<double>(s.messages - 1) / span : 0.0;
}

// Most useful first: a terminal line is cut at the window width.
std::string Listener::PoseLine(const ObjectStats& s) {
  const auto& m = s.last;
  std::string l = Format("%-12s %-9s", Text(m.object_id).c_str(), StateName(m.state));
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

std::string Listener::StatusLine() const {
  const auto& m = *status_;
  std::string line =
      Format("status: calibration %s, objects %d/%d tracked, solve p50 %.1f us p99 %.1f us",
             Text(m.calibration_id).c_str(), m.objects_tracked, m.objects_configured,
             static_cast<double>(m.solve_us_p50), static_cast<double>(m.solve_us_p99));
  for (const auto& c : m.cameras)
    line += Format(" | %s %s %.1f fps drops %lld late %lld", Text(c.camera_id).c_str(),
                   CameraStateName(c.state), static_cast<double>(c.fps),
                   static_cast<long long>(c.drops), static_cast<long long>(c.late_frames));
  return line;
}

void Listener::PrintPoseJson(const ObjectStats& s) const {
  const auto& m = s.last;
  const Eigen::Vector3d r = RotvecDeg(m.rig_from_object_quaternion);
  const double lat = LatencyMs(m);
  std::vector<std::string> camera_ids;
  for (const auto& c : m.camera_ids) camera_ids.push_back(Text(c));
  nlohmann::ordered_json j{
      {"type", "pose"},
      {"object", Text(m.object_id)},
      {"frame_set_seq", m.frame_set_seq},
      {"state", StateName(m.state)},
      {"utime", m.utime},
      {"position_m",
       std::vector<double>(m.rig_from_object_position, m.rig_from_object_position + 3)},
      {"quaternion_wxyz",
       std::vector<double>(m.rig_from_object_quaternion, m.rig_from_object_quaternion + 4)},
      {"rotvec_deg", {r.x(), r.y(), r.z()}},
      {"rms_px", m.rms_reprojection_px},
      {"camera_ids", camera_ids},
      {"marker_ids", m.marker_ids},
      {"latency_ms", std::isfinite(lat) ? nlohmann::ordered_json(lat) : nullptr},
      {"rate_hz", s.RateHz()}};
  std::fprintf(out_, "%s\n", j.dump().c_str());
  std::fflush(out_);
}

void Listener::PrintStatusJson() const {
  const auto& m = *status_;
  nlohmann::ordered_json cams = nlohmann::ordered_json::array();
  for (const auto& c : m.cameras)
    cams.push_back({{"id", Text(c.camera_id)},
                    {"state", CameraStateName(c.state)},
                    {"fps", c.fps},
                    {"frames", c.frames},
                    {"drops", c.drops},
                    {"late_frames", c.late_frames}});
  nlohmann::ordered_json j{{"type", "status"},
                           {"utime", m.utime},
                           {"calibration_id", Text(m.calibration_id)},
                           {"objects_configured", m.objects_configured},
                           {"objects_tracked", m.objects_tracked},
                           {"solve_us_p50", m.solve_us_p50},
                           {"solve_us_p99", m.solve_us_p99},
                           {"cameras", cams}};
  std::fprintf(out_, "%s\n", j.dump().c_str());
  std::fflush(out_);
}

}  // namespace mct::tools

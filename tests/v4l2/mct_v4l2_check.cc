// mct_v4l2_check: streams N frames from a real V4L2 node through V4l2Source (the daemon's V4L2
// backend) and prints one JSON line: frames, format, size, sequence gaps and lost frames,
// whether timestamps were monotonic and increasing, errors. Exit 0 when N frames arrived with
// increasing driver timestamps and no source error; 1 otherwise; 2 on a bad command line.
// Used by the qemu + vivid test (a Debian kernel booted under TCG). Usage:
//   mct_v4l2_check --device /dev/video0 --format GREY|YUYV|Y16|MJPEG --width W --height H
//                  --frames N [--fps F] [--timeout-s S]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "capture/v4l2/v4l2_source.h"

namespace {

using mct::capture::V4l2Format;

int Usage(const char* why) {
  std::fprintf(stderr,
               "mct_v4l2_check: %s\nusage: mct_v4l2_check --device /dev/videoN --format "
               "GREY|YUYV|Y16|MJPEG --width W --height H --frames N [--fps F] [--timeout-s S]\n",
               why);
  return 2;
}

std::string JsonString(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      o += b;
    } else {
      o += c;
    }
  }
  return o + "\"";
}

}  // namespace

int main(int argc, char** argv) {
  std::string device, format;
  long width = 0, height = 0, frames = 0;
  double fps = 0.0, timeout_s = 10.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return Usage(("missing value after " + a).c_str());
    const char* v = argv[++i];
    char* end = nullptr;
    if (a == "--device") {
      device = v;
    } else if (a == "--format") {
      format = v;
    } else if (a == "--width" || a == "--height" || a == "--frames") {
      const long n = std::strtol(v, &end, 10);
      if (*end || n <= 0 || n > 100000) return Usage((a + ": not a positive integer").c_str());
      (a == "--width" ? width : a == "--height" ? height : frames) = n;
    } else if (a == "--fps" || a == "--timeout-s") {
      const double d = std::strtod(v, &end);
      if (*end || !(d > 0) || d > 1e4) return Usage((a + ": not a positive number").c_str());
      (a == "--fps" ? fps : timeout_s) = d;
    } else {
      return Usage(("unknown option " + a).c_str());
    }
  }
  const auto fmt = mct::capture::V4l2FormatFromName(format);
  if (device.empty() || !fmt || width == 0 || height == 0 || frames == 0)
    return Usage("give --device, --format (GREY, YUYV, Y16, MJPEG), --width, --height, --frames");

  mct::capture::V4l2Options o;
  o.device = device;
  o.format = *fmt;
  o.fps = fps;
  mct::capture::V4l2Source source(o);
  mct::capture::SourceConfig c;
  c.camera_id = "v4l2";
  c.width = static_cast<int>(width);
  c.height = static_cast<int>(height);
  c.stall_timeout_ns = static_cast<int64_t>(timeout_s * 1e9);
  std::vector<std::string> errors;
  long got = 0;
  bool increasing = true;
  int64_t last_t = 0, first_t = 0;
  uint64_t last_seq = 0;
  double mean = 0.0;
  if (auto st = source.Configure(c); !st.ok()) {
    errors.push_back(st.error().message);
  } else if (auto st2 = source.Start(); !st2.ok()) {
    errors.push_back(st2.error().message);
  } else {
    while (got < frames) {
      mct::capture::FrameHandle h = source.frames().PopFor(static_cast<int64_t>(timeout_s * 1e9));
      if (!h) {
        errors.push_back(source.state() == mct::capture::SourceState::kError
                             ? source.error_message()
                             : "no frame within " + std::to_string(timeout_s) + " s");
        break;
      }
      const int64_t t = h.meta().trigger_ns;
      if (got > 0 && t <= last_t) increasing = false;
      if (got == 0) first_t = t;
      last_t = t;
      last_seq = h.meta().sequence;
      mean = cv::mean(h.image())[0];
      ++got;
    }
    (void)source.Stop();
  }
  for (const std::string& n : source.TakeNotices()) errors.push_back("notice: " + n);
  const auto s = source.stats();
  const auto ts = source.last_timestamp_source();
  const bool monotonic = ts == mct::capture::V4l2TimestampSource::kEndOfFrame ||
                         ts == mct::capture::V4l2TimestampSource::kStartOfExposure;
  const bool ok = got == frames && increasing && monotonic &&
                  source.state() != mct::capture::SourceState::kError &&
                  s.timestamp_regressions == 0;
  std::string err_json = "[";
  for (size_t i = 0; i < errors.size(); ++i) err_json += (i ? "," : "") + JsonString(errors[i]);
  err_json += "]";
  const double span_s = got > 1 ? static_cast<double>(last_t - first_t) * 1e-9 : 0.0;
  std::printf(
      "{\"ok\":%s,\"device\":%s,\"format\":%s,\"width\":%ld,\"height\":%ld,\"frames\":%ld,"
      "\"frames_requested\":%ld,\"last_sequence\":%llu,\"sequence_gaps\":%llu,\"frames_lost\":%llu,"
      "\"error_buffers\":%llu,\"bad_payload\":%llu,\"timestamp_regressions\":%llu,"
      "\"timestamps_monotonic\":%s,\"timestamps_increasing\":%s,\"timestamp_source\":\"%s\","
      "\"measured_fps\":%.3f,\"driver_fps\":%.3f,\"multiplanar\":%s,\"buffers\":%d,"
      "\"mean_pixel\":%.2f,\"errors\":%s}\n",
      ok ? "true" : "false", JsonString(device).c_str(), JsonString(format).c_str(), width, height,
      got, frames, static_cast<unsigned long long>(last_seq),
      static_cast<unsigned long long>(s.sequence_gaps),
      static_cast<unsigned long long>(s.frames_lost),
      static_cast<unsigned long long>(s.error_buffers),
      static_cast<unsigned long long>(s.bad_payload),
      static_cast<unsigned long long>(s.timestamp_regressions), monotonic ? "true" : "false",
      increasing ? "true" : "false", mct::capture::V4l2TimestampSourceName(ts),
      span_s > 0 ? (got - 1) / span_s : 0.0, source.actual_fps(),
      source.multiplanar() ? "true" : "false", source.driver_buffers(), mean, err_json.c_str());
  return ok ? 0 : 1;
}

// V4L2 backend: frame rate (VIDIOC_S_PARM) and the exposure / gain controls, each checked
// against VIDIOC_QUERYCTRL first so an unsupported control or a value out of the driver's range
// is one clear error naming the camera, the device and the control.
#include <linux/videodev2.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "capture/v4l2/v4l2_source.h"

namespace mct::capture {

Status V4l2Source::SetFrameRate() {
  v4l2_streamparm p{};
  p.type = buf_type_;
  actual_fps_ = 0.0;
  if (Xioctl(VIDIOC_G_PARM, &p) < 0 || !(p.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
    if (options_.fps > 0)
      ReportNotice(options_.device + ": the driver cannot set the frame rate " +
                   "(no V4L2_CAP_TIMEPERFRAME); it runs at its own rate");
    return OkStatus();
  }
  if (options_.fps > 0) {
    p.parm.capture.timeperframe.numerator = 1000;
    p.parm.capture.timeperframe.denominator =
        static_cast<uint32_t>(std::lround(options_.fps * 1000.0));
    if (Xioctl(VIDIOC_S_PARM, &p) < 0) return Errno("VIDIOC_S_PARM");
  }
  const v4l2_fract tpf = p.parm.capture.timeperframe;  // the driver writes back what it chose
  if (tpf.numerator > 0 && tpf.denominator > 0)
    actual_fps_ = static_cast<double>(tpf.denominator) / tpf.numerator;
  if (options_.fps > 0 && std::abs(actual_fps_ - options_.fps) > 0.01 * options_.fps) {
    char m[160];
    std::snprintf(m, sizeof m, ": asked for %.3f fps, the driver runs at %.3f fps", options_.fps,
                  actual_fps_);
    ReportNotice(options_.device + m);
  }
  return OkStatus();
}

// Sets control `id` to `value` after checking it exists, is writable and in range. `what`
// names the value as the user gave it ("exposure_us 500 = V4L2_CID_EXPOSURE_ABSOLUTE 5").
Status V4l2Source::SetControl(uint32_t id, const char* name, int64_t value,
                              const std::string& what) {
  v4l2_queryctrl q{};
  q.id = id;
  if (Xioctl(VIDIOC_QUERYCTRL, &q) < 0 || (q.flags & V4L2_CTRL_FLAG_DISABLED))
    return Fail(std::string("has no control ") + name + " (for " + what + ")");
  if (q.flags & V4L2_CTRL_FLAG_READ_ONLY)
    return Fail(std::string("control ") + name + " is read-only (for " + what + ")");
  if (value < q.minimum || value > q.maximum)
    return Fail(what + " is out of range: control " + name + " (" +
                reinterpret_cast<const char*>(q.name) + ") takes " + std::to_string(q.minimum) +
                ".." + std::to_string(q.maximum));
  v4l2_control c{};
  c.id = id;
  c.value = static_cast<int32_t>(value);
  if (Xioctl(VIDIOC_S_CTRL, &c) < 0) return Errno(std::string("VIDIOC_S_CTRL ") + name);
  return OkStatus();
}

namespace {

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

}  // namespace

Status V4l2Source::SetControls() {
  if (options_.exposure_us) {
    // Manual exposure first where the driver has an auto mode (UVC); EXPOSURE_ABSOLUTE is in
    // 100 us units.
    v4l2_queryctrl q{};
    q.id = V4L2_CID_EXPOSURE_AUTO;
    if (Xioctl(VIDIOC_QUERYCTRL, &q) == 0 && !(q.flags & V4L2_CTRL_FLAG_DISABLED))
      if (auto st = SetControl(V4L2_CID_EXPOSURE_AUTO, "V4L2_CID_EXPOSURE_AUTO",
                               V4L2_EXPOSURE_MANUAL, "exposure_us (manual exposure)");
          !st.ok())
        return st;
    const int64_t units = std::llround(*options_.exposure_us / 100.0);
    if (auto st = SetControl(V4L2_CID_EXPOSURE_ABSOLUTE, "V4L2_CID_EXPOSURE_ABSOLUTE", units,
                             "exposure_us " + Num(*options_.exposure_us) + " (" +
                                 std::to_string(units) + " x 100 us)");
        !st.ok())
      return st;
  }
  if (options_.gain) {
    v4l2_queryctrl q{};
    q.id = V4L2_CID_AUTOGAIN;
    if (Xioctl(VIDIOC_QUERYCTRL, &q) == 0 && !(q.flags & V4L2_CTRL_FLAG_DISABLED))
      if (auto st = SetControl(V4L2_CID_AUTOGAIN, "V4L2_CID_AUTOGAIN", 0, "gain (manual gain)");
          !st.ok())
        return st;
    if (auto st = SetControl(V4L2_CID_GAIN, "V4L2_CID_GAIN", *options_.gain,
                             "gain " + std::to_string(*options_.gain));
        !st.ok())
      return st;
  }
  return OkStatus();
}

}  // namespace mct::capture

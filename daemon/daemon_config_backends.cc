// The camera backends' `params:` keys of mctrackd.yaml (docs/daemon.md), one table per backend,
// bound with mct::bind. Where a key is not the field's name the row maps it: params.gain ->
// gain_db, params.scene -> scene_file, params.time_offset_ms -> time_offset_ns.
#include "daemon/daemon_config_backends.h"

#include <cstdint>
#include <limits>

namespace mct {
namespace {

using bind::Binder;
using bind::Range;

// Choice table for string-valued enums (the name is the value).
std::vector<std::pair<std::string, std::string>> Names(std::initializer_list<const char*> names) {
  std::vector<std::pair<std::string, std::string>> v;
  for (const char* n : names) v.emplace_back(n, n);
  return v;
}

// The Aravis backend's pixel formats (capture/aravis/aravis_frames.h converts each to grey).
std::vector<std::pair<std::string, std::string>> PixelFormatNames() {
  return Names({"Mono8", "Mono10", "Mono12", "Mono16", "BayerRG8", "BayerGR8", "BayerGB8",
                "BayerBG8", "RGB8", "BGR8"});
}

}  // namespace

Status BindBackendParams(const Binder& b, const YAML::Node& n, const std::string& key, int backend,
                         const std::function<std::string(const std::string&)>& resolve,
                         BackendOptions* out) {
  const YAML::Node empty(YAML::NodeType::Map);
  const YAML::Node& p = n ? n : empty;
  const std::string context = std::string(" for backend '") + kBackends[backend] + "'";
  Status st = OkStatus();
  if (backend == 0) {
    SimBackendOptions s;
    st =
        b.Map(p, key,
              {b.String("preset", &s.preset), b.String("scene", &s.scene_file),
               b.Number("fps", &s.fps, Range::Closed(0, kMaxFps), "Hz; 0 = the scene's rate"),
               b.Integer("preload_frames", &s.preload_frames, 0), b.Integer("seed", &s.seed),
               b.Choice("trigger", &s.trigger,
                        {{"software", capture::SimTrigger::kSoftware},
                         {"freerun", capture::SimTrigger::kFreerun}},
                        "sim trigger"),
               b.Boolean("realtime_grid", &s.realtime_grid),
               b.Scaled("time_offset_ms", &s.time_offset_ns, 1e6, Range::Closed(-1000, 1000), "ms"),
               b.Number("rate_ppm", &s.rate_ppm, Range::Open(-1e5, 1e5), "ppm")},
              context);
    s.scene_file = resolve(s.scene_file);
    *out = s;
  } else if (backend == 1) {
    ReplayBackendOptions r;
    st = b.Map(
        p, key,
        {b.String("path", &r.path), b.Number("fps", &r.fps, Range::AboveUpTo(0, kMaxFps), "Hz"),
         b.Boolean("realtime", &r.realtime), b.Boolean("loop", &r.loop)},
        context);
    r.path = resolve(r.path);
    *out = r;
  } else if (backend == 2) {
    AravisBackendOptions a;
    st = b.Map(
        p, key,
        {b.String("device", &a.device), b.String("serial", &a.serial),
         b.Choice("trigger", &a.trigger,
                  {{"software", TriggerMode::kSoftware},
                   {"hardware", TriggerMode::kHardware},
                   {"freerun", TriggerMode::kFreerun}},
                  "trigger mode"),
         b.Number("fps", &a.fps, Range::AboveUpTo(0, kMaxFps), "Hz"),
         b.String("trigger_source", &a.trigger_source),
         b.Choice("trigger_activation", &a.trigger_activation,
                  {{"RisingEdge", std::string("RisingEdge")},
                   {"FallingEdge", std::string("FallingEdge")},
                   {"AnyEdge", std::string("AnyEdge")},
                   {"LevelHigh", std::string("LevelHigh")},
                   {"LevelLow", std::string("LevelLow")}},
                  "trigger activation"),
         b.Number("exposure_us", &a.exposure_us, Range::Above(0), "us"),
         b.Number("gain", &a.gain_db, Range::AtLeast(0), "dB"),
         b.Choice("pixel_format", &a.pixel_format, PixelFormatNames(), "pixel format"),
         b.Integer("offset_x", &a.offset_x, 0, 65535), b.Integer("offset_y", &a.offset_y, 0, 65535),
         b.Integer("binning", &a.binning, 1, 16),
         b.Integer("packet_size", &a.packet_size, 0, 16384, "bytes; 0 = negotiate"),
         b.Integer("packet_delay_ns", &a.packet_delay_ns, 0, 1'000'000'000),
         b.Boolean("packet_resend", &a.packet_resend)},
        context);
    *out = a;
  } else if (backend == 3) {
    V4l2BackendOptions v;
    st = b.Map(p, key,
               {b.String("device", &v.device),
                b.Choice("format", &v.format, Names({"GREY", "Y16", "YUYV", "MJPEG"}),
                         "V4L2 pixel format"),
                b.Integer("width", &v.width, 1, 65535), b.Integer("height", &v.height, 1, 65535),
                b.Number("fps", &v.fps, Range::AboveUpTo(0, kMaxFps), "Hz"),
                b.Integer("buffers", &v.buffers, 4, 32),
                b.Number("exposure_us", &v.exposure_us, Range::Above(0), "us"),
                b.Integer("gain", &v.gain, std::numeric_limits<int32_t>::min(),
                          std::numeric_limits<int32_t>::max(), "a V4L2 control value")},
               context);
    *out = v;
  } else {
    LibcameraBackendOptions l;
    st = b.Map(
        p, key,
        {b.String("camera", &l.camera),
         b.Choice("role", &l.role, Names({"raw", "viewfinder"}), "stream role"),
         b.Choice("format", &l.format, Names({"R8", "YUYV", "MJPEG"}), "libcamera pixel format"),
         b.Integer("width", &l.width, 1, 65535), b.Integer("height", &l.height, 1, 65535),
         b.Number("fps", &l.fps, Range::AboveUpTo(0, kMaxFps), "Hz"),
         b.Integer("buffers", &l.buffers, 2, 32),
         b.Number("exposure_us", &l.exposure_us, Range::Above(0), "us"),
         b.Number("gain", &l.gain, Range::AtLeast(1), "analogue gain factor")},
        context);
    *out = l;
  }
  return st;
}

}  // namespace mct

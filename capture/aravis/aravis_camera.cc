// Opening, configuring and streaming one Aravis camera (aravis_camera.h).
#include "capture/aravis/aravis_camera.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace mct::capture {
namespace {

std::mutex& DeviceListMutex() {  // arv_update_device_list / arv_get_device_* share global state
  static std::mutex mu;
  return mu;
}

std::string Take(GError*& err) {
  std::string m = err ? err->message : "unknown error";
  g_clear_error(&err);
  return m;
}

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// The names in a g_free()-able array of strings Aravis returns (array only, not the strings);
// `n` is read here, after the call that sets it (argument order is unspecified).
std::vector<std::string> Names(const char** v, const unsigned* n) {
  std::vector<std::string> out;
  for (unsigned i = 0; v && i < *n; ++i) out.emplace_back(v[i]);
  g_free(v);
  return out;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& e : v) s += (s.empty() ? "" : ", ") + e;
  return s.empty() ? "none" : s;
}

Result<std::string> FindSerial(const std::string& serial) {
  std::lock_guard<std::mutex> lock(DeviceListMutex());
  arv_update_device_list();
  std::vector<std::string> seen;
  for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
    const char* s = arv_get_device_serial_nbr(i);
    const char* id = arv_get_device_id(i);
    if (s && serial == s && id) return std::string(id);
    if (s) seen.emplace_back(s);
  }
  return MakeError("no Aravis device with serial '" + serial + "' (found: " + Join(seen) + ")");
}

}  // namespace

Error AravisCamera::Fail(const std::string& feature, const std::string& what) const {
  return MakeError("camera '" + camera_id_ + "' (" + device_id_ + "): " + feature + ": " + what);
}

Status AravisCamera::Check(const std::string& feature, GError* err) const {
  if (!err) return OkStatus();
  return Fail(feature, Take(err));
}

void AravisCamera::OnControlLost(void*, void* self) {
  static_cast<AravisCamera*>(self)->lost_.store(true);  // heartbeat thread: a flag only
}

Status AravisCamera::Open(const AravisOptions& o, const SourceConfig& config) {
  Close();
  camera_id_ = config.camera_id;
  device_id_ = o.device;
  if (!o.serial.empty()) {
    Result<std::string> id = FindSerial(o.serial);
    if (!id.ok()) return MakeError("camera '" + camera_id_ + "': " + id.error().message);
    device_id_ = *id;
  }
  GError* err = nullptr;
  ArvCamera* cam = nullptr;
  {
    std::lock_guard<std::mutex> lock(DeviceListMutex());
    cam = arv_camera_new(device_id_.c_str(), &err);
  }
  if (!cam)
    return MakeError("camera '" + camera_id_ + "': cannot open Aravis device '" + device_id_ +
                     "': " + Take(err));
  std::lock_guard<std::mutex> lock(mu_);
  camera_ = cam;
  lost_ = false;
  lost_handler_ = g_signal_connect(arv_camera_get_device(cam), "control-lost",
                                   G_CALLBACK(&AravisCamera::OnControlLost), this);
  return Configure(o, config);
}

void AravisCamera::Close() {
  DestroyStream();
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return;
  if (lost_handler_) g_signal_handler_disconnect(arv_camera_get_device(camera_), lost_handler_);
  lost_handler_ = 0;
  g_object_unref(camera_);
  camera_ = nullptr;
}

// Order matters: format and binning change the sensor's size limits, the ROI then fits them;
// the frame rate before the trigger (arv_camera_set_frame_rate clears triggers).
Status AravisCamera::Configure(const AravisOptions& o, const SourceConfig& config) {
  GError* err = nullptr;
  CameraPixels px = CameraPixels::kMono8;
  (void)CameraPixelsFromName(o.pixel_format, &px);  // checked by AravisOptions::Check
  unsigned n = 0;
  std::vector<std::string> formats =
      Names(arv_camera_dup_available_enumerations_as_strings(camera_, "PixelFormat", &n, &err), &n);
  if (err) return Check("PixelFormat", err);
  if (std::find(formats.begin(), formats.end(), o.pixel_format) == formats.end())
    return Fail("PixelFormat",
                "'" + o.pixel_format + "' not offered (offers: " + Join(formats) + ")");
  arv_camera_set_pixel_format_from_string(camera_, o.pixel_format.c_str(), &err);
  if (auto st = Check("PixelFormat", err); !st.ok()) return st;
  pixels_ = px;
  if (o.binning != 1) {
    if (!arv_camera_is_binning_available(camera_, nullptr))
      return Fail("BinningHorizontal", "the camera has no binning");
    arv_camera_set_binning(camera_, o.binning, o.binning, &err);
    if (auto st = Check("BinningHorizontal", err); !st.ok()) return st;
  }
  int lo = 0, hi = 0;
  arv_camera_get_width_bounds(camera_, &lo, &hi, nullptr);
  if (config.width < lo || config.width > hi)
    return Fail("Width", std::to_string(config.width) + " out of range [" + std::to_string(lo) +
                             ", " + std::to_string(hi) + "]");
  arv_camera_get_height_bounds(camera_, &lo, &hi, nullptr);
  if (config.height < lo || config.height > hi)
    return Fail("Height", std::to_string(config.height) + " out of range [" + std::to_string(lo) +
                              ", " + std::to_string(hi) + "]");
  arv_camera_set_region(camera_, o.offset_x, o.offset_y, config.width, config.height, &err);
  if (auto st = Check("Width/Height/OffsetX/OffsetY", err); !st.ok()) return st;
  int x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera_, &x, &y, &w, &h, &err);
  if (auto st = Check("Width", err); !st.ok()) return st;
  if (w != config.width || h != config.height)
    return Fail("Width", "camera kept " + std::to_string(w) + "x" + std::to_string(h) +
                             ", the rig expects " + std::to_string(config.width) + "x" +
                             std::to_string(config.height));
  if (o.exposure_us) {
    if (!arv_camera_is_exposure_time_available(camera_, nullptr))
      return Fail("ExposureTime", "the camera has no exposure time feature");
    double mn = 0, mx = 0;
    arv_camera_get_exposure_time_bounds(camera_, &mn, &mx, nullptr);
    if (*o.exposure_us < mn || *o.exposure_us > mx)
      return Fail("ExposureTime",
                  Num(*o.exposure_us) + " us out of range [" + Num(mn) + ", " + Num(mx) + "]");
    arv_camera_set_exposure_time(camera_, *o.exposure_us, &err);
    if (auto st = Check("ExposureTime", err); !st.ok()) return st;
  }
  if (o.gain_db) {
    if (!arv_camera_is_gain_available(camera_, nullptr))
      return Fail("Gain", "the camera has no gain feature");
    double mn = 0, mx = 0;
    arv_camera_get_gain_bounds(camera_, &mn, &mx, nullptr);
    if (*o.gain_db < mn || *o.gain_db > mx)
      return Fail("Gain", Num(*o.gain_db) + " out of range [" + Num(mn) + ", " + Num(mx) + "]");
    arv_camera_set_gain(camera_, *o.gain_db, &err);
    if (auto st = Check("Gain", err); !st.ok()) return st;
  }
  arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
  if (auto st = Check("AcquisitionMode", err); !st.ok()) return st;
  if (auto st = SetTrigger(o); !st.ok()) return st;
  return SetGigE(o);
}

Status AravisCamera::SetTrigger(const AravisOptions& o) {
  GError* err = nullptr;
  if (o.trigger == AravisTrigger::kFreerun) {
    arv_camera_clear_triggers(camera_, &err);
    if (auto st = Check("TriggerMode", err); !st.ok()) return st;
    if (!arv_camera_is_frame_rate_available(camera_, nullptr)) return OkStatus();
    double mn = 0, mx = 0;
    arv_camera_get_frame_rate_bounds(camera_, &mn, &mx, nullptr);
    if (o.fps < mn || o.fps > mx)
      return Fail("AcquisitionFrameRate",
                  Num(o.fps) + " Hz out of range [" + Num(mn) + ", " + Num(mx) + "]");
    arv_camera_set_frame_rate(camera_, o.fps, &err);
    return Check("AcquisitionFrameRate", err);
  }
  const std::string source = o.trigger == AravisTrigger::kSoftware ? "Software" : o.trigger_source;
  unsigned n = 0;
  std::vector<std::string> sources =
      Names(arv_camera_dup_available_trigger_sources(camera_, &n, &err), &n);
  if (err) return Check("TriggerSource", err);
  if (std::find(sources.begin(), sources.end(), source) == sources.end())
    return Fail("TriggerSource", "'" + source + "' not offered (offers: " + Join(sources) + ")");
  if (o.trigger == AravisTrigger::kSoftware &&
      !arv_camera_is_software_trigger_supported(camera_, nullptr))
    return Fail("TriggerSoftware", "not supported by the camera");
  arv_camera_set_trigger(camera_, source.c_str(), &err);  // FrameStart, TriggerMode=On, source
  if (auto st = Check("TriggerMode", err); !st.ok()) return st;
  if (o.trigger != AravisTrigger::kHardware) return OkStatus();
  if (!arv_camera_is_feature_available(camera_, "TriggerActivation", nullptr)) {
    if (o.trigger_activation == "RisingEdge") return OkStatus();
    return Fail("TriggerActivation", "the camera has no such feature");
  }
  n = 0;
  std::vector<std::string> acts = Names(
      arv_camera_dup_available_enumerations_as_strings(camera_, "TriggerActivation", &n, &err), &n);
  if (err) return Check("TriggerActivation", err);
  if (std::find(acts.begin(), acts.end(), o.trigger_activation) == acts.end())
    return Fail("TriggerActivation",
                "'" + o.trigger_activation + "' not offered (offers: " + Join(acts) + ")");
  arv_camera_set_string(camera_, "TriggerActivation", o.trigger_activation.c_str(), &err);
  return Check("TriggerActivation", err);
}

Status AravisCamera::SetGigE(const AravisOptions& o) {
  if (!arv_camera_is_gv_device(camera_)) return OkStatus();
  GError* err = nullptr;
  if (o.packet_size > 0) {
    arv_camera_gv_set_packet_size(camera_, o.packet_size, &err);
    if (auto st = Check("GevSCPSPacketSize", err); !st.ok()) return st;
  } else {
    arv_camera_gv_auto_packet_size(camera_, &err);  // probes with test packets if it can
    if (auto st = Check("GevSCPSPacketSize", err); !st.ok()) return st;
  }
  if (o.packet_delay_ns > 0) {
    arv_camera_gv_set_packet_delay(camera_, o.packet_delay_ns, &err);
    if (auto st = Check("GevSCPD", err); !st.ok()) return st;
  }
  return OkStatus();
}

// Aravis's GVSP receive thread (packet reassembly into our buffers) calls this once at its start
// (ARV_STREAM_CALLBACK_TYPE_INIT): it is on every frame's path, so it takes the camera's
// SCHED_FIFO priority too (docs/cameras.md, "Real-time threads"); every other call is a no-op.
void AravisCamera::OnStreamThread(void* self, ArvStreamCallbackType type, ArvBuffer*) {
  auto* me = static_cast<AravisCamera*>(self);
  if (type != ARV_STREAM_CALLBACK_TYPE_INIT || me->stream_rt_priority_ <= 0) return;
  sched_param sp{};
  sp.sched_priority = me->stream_rt_priority_;
  me->stream_rt_error_ = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
}

Status AravisCamera::CreateStream(const AravisOptions& o, const SourceConfig& config, int staging) {
  DestroyStream();
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return MakeError("camera '" + camera_id_ + "': not open");
  GError* err = nullptr;
  const unsigned payload = arv_camera_get_payload(camera_, &err);
  if (auto st = Check("PayloadSize", err); !st.ok()) return st;
  stream_rt_priority_ = config.rt_priority.value_or(0);
  stream_ = arv_camera_create_stream(camera_, &AravisCamera::OnStreamThread, this, &err);
  if (!stream_) return Fail("stream", Take(err));
  if (ARV_IS_GV_STREAM(stream_))
    g_object_set(
        stream_, "packet-resend",
        o.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER,
        nullptr);
  const size_t pool_bytes = static_cast<size_t>(config.width) * config.height;
  zero_copy_ = pixels_ == CameraPixels::kMono8 && payload <= pool_bytes;
  if (zero_copy_) return OkStatus();
  const int n = o.stream_buffers > 0 ? o.stream_buffers : staging;
  for (int i = 0; i < n; ++i) arv_stream_push_buffer(stream_, arv_buffer_new_allocate(payload));
  return OkStatus();
}

void AravisCamera::PollUnderruns() {
  if (stream_) live_underruns_ = arv_stream_get_info_uint64_by_name(stream_, "n_underruns");
}

void AravisCamera::DestroyStream() {
  if (!stream_) return;
  PollUnderruns();
  underruns_ += live_underruns_.exchange(0);
  g_object_unref(stream_);  // stops its thread; unrefs the buffers still queued
  stream_ = nullptr;
}

Status AravisCamera::StartAcquisition() {
  std::lock_guard<std::mutex> lock(mu_);
  GError* err = nullptr;
  arv_camera_start_acquisition(camera_, &err);
  return Check("AcquisitionStart", err);
}

void AravisCamera::StopAcquisition() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return;
  GError* err = nullptr;
  arv_camera_stop_acquisition(camera_, &err);
  g_clear_error(&err);
}

Status AravisCamera::SoftwareTrigger() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return MakeError("camera '" + camera_id_ + "': not open");
  GError* err = nullptr;
  arv_camera_software_trigger(camera_, &err);
  return Check("TriggerSoftware", err);
}

AravisCamera::ProbeResult AravisCamera::Probe() {
  constexpr guint64 kCcpRegister = 0x0A00;  // GigE Vision bootstrap: Control Channel Privilege
  constexpr guint32 kCcpAccess = 0x3;       // exclusive (bit 0) or control (bit 1) access
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return ProbeResult::kNoAnswer;
  GError* err = nullptr;
  guint32 v = 0;
  const bool ok = arv_device_read_register(arv_camera_get_device(camera_), kCcpRegister, &v, &err);
  g_clear_error(&err);
  if (!ok) return ProbeResult::kNoAnswer;
  // USB3 Vision has no CCP: the read answers (its own register map) and is not judged.
  if (!arv_camera_is_gv_device(camera_)) return ProbeResult::kControl;
  return (v & kCcpAccess) ? ProbeResult::kControl : ProbeResult::kNoPrivilege;
}

Result<std::string> AravisCamera::ReadString(const std::string& feature) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return MakeError("camera '" + camera_id_ + "': not open");
  GError* err = nullptr;
  const char* v = arv_camera_get_string(camera_, feature.c_str(), &err);
  if (err) return Fail(feature, Take(err));
  return std::string(v ? v : "");
}

Result<double> AravisCamera::ReadNumber(const std::string& feature) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!camera_) return MakeError("camera '" + camera_id_ + "': not open");
  GError* err = nullptr;
  const double v = arv_camera_get_float(camera_, feature.c_str(), &err);
  if (!err) return v;
  g_clear_error(&err);
  const gint64 i = arv_camera_get_integer(camera_, feature.c_str(), &err);
  if (err) return Fail(feature, Take(err));
  return static_cast<double>(i);
}

}  // namespace mct::capture

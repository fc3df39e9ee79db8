// mct_fake_gige: our fake GigE Vision camera for the Aravis tests and benchmarks. It runs
// libaravis's in-process fake (GVCP on IFACE:3956 and the broadcast address, so one per network
// namespace) and serves one camera's images of a simulated session (`mctrack simulate`'s
// OUT/images/<camera index>/<n>.png, cycled frame by frame), honours software triggers within 1 ms
// (trigger tick 1 kHz instead of the fake's 25 Hz) and can drop a ratio of its GVSP packets.
// --scene-fps F: the images are a moving scene on a clock instead: during the CLOCK_MONOTONIC
// interval [k P, (k + 1) P), P = 1e9 / F ns (integer, as mctrackd's software trigger grid), it
// shows image SceneFrame(k, N): 0, 1, .., N-1, N-2, .., 1, 0, 1, .. (back and forth, so the
// object never jumps). Every camera shows the same scene instant for one trigger, whichever
// frames were lost or when the fake was (re)started. Usage:
// --fill-log FILE: at exit, the CLOCK_MONOTONIC ns at which each frame's fill began (the fake's
// thread took the trigger) and ended (its packets are sent next), one "begin end" line per frame
// (bench/aravis.sh: how far apart the fakes start one trigger's frames). Usage:
// mct_fake_gige --iface ADDR [--serial S] [--images DIR] [--lost-ratio R] [--scene-fps F]
//                      [--trigger-hz F] [--ready FILE] [--fill-log FILE]; runs until SIGINT /
//                      SIGTERM.
#include <arv.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

namespace {

struct Images {
  std::vector<cv::Mat> frames;  // CV_8UC1
  size_t next = 0;              // the fake's thread only (its fill callback)
  int64_t scene_period_ns = 0;  // > 0: image by the clock (--scene-fps), not by the count
  bool log_fills = false;       // --fill-log: keep each fill's begin and end
  std::vector<std::pair<int64_t, int64_t>> fills;
};

int64_t NowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Grid instant k of a back-and-forth cycle over n frames (tests/lcm/compare_trajectory.py
// --scene-period-ns maps a pose's time the same way).
size_t SceneFrame(int64_t k, size_t n) {
  if (n < 2) return 0;
  const size_t i = static_cast<size_t>(k) % (2 * n - 2);
  return i < n ? i : 2 * n - 2 - i;
}

size_t NextImage(Images* images) {
  if (images->scene_period_ns <= 0) return images->next++ % images->frames.size();
  return SceneFrame(NowNs() / images->scene_period_ns, images->frames.size());
}

// Copies the next image into the buffer (clipped / zero-padded to the camera's ROI).
void Fill(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat format) {
  auto* images = static_cast<Images*>(data);
  const int64_t begin = images->log_fills ? NowNs() : 0;
  // The fake checked the buffer holds its payload; arv_buffer_get_data's size is not set yet.
  auto* out = static_cast<uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  const int bpp = format == ARV_PIXEL_FORMAT_MONO_16 ? 2 : 1;
  std::memset(out, 0, static_cast<size_t>(w) * h * bpp);
  if (!images->frames.empty()) {
    const cv::Mat& img = images->frames[NextImage(images)];
    const int cw = std::min(w, img.cols), ch = std::min(h, img.rows);
    for (int y = 0; y < ch; ++y) {
      uint8_t* row = out + static_cast<size_t>(y) * w * bpp;
      if (bpp == 1) {
        std::memcpy(row, img.ptr<uint8_t>(y), cw);
        continue;
      }
      for (int x = 0; x < cw; ++x) row[x * bpp + bpp - 1] = img.at<uint8_t>(y, x);
    }
  }
  if (images->log_fills) images->fills.emplace_back(begin, NowNs());
}

bool LoadImages(const std::string& dir, Images* images) {
  std::vector<std::filesystem::path> pngs;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".png") pngs.push_back(e.path());
  if (ec) {
    std::fprintf(stderr, "mct_fake_gige: %s: %s\n", dir.c_str(), ec.message().c_str());
    return false;
  }
  std::sort(pngs.begin(), pngs.end(), [](const auto& a, const auto& b) {
    return std::stol(a.stem().string()) < std::stol(b.stem().string());
  });
  for (const auto& p : pngs) {
    cv::Mat m = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
    if (m.empty()) {
      std::fprintf(stderr, "mct_fake_gige: %s: not an image\n", p.c_str());
      return false;
    }
    images->frames.push_back(m);
  }
  if (images->frames.empty()) std::fprintf(stderr, "mct_fake_gige: %s: no PNG\n", dir.c_str());
  return !images->frames.empty();
}

int Usage() {
  std::fprintf(stderr,
               "usage: mct_fake_gige --iface ADDR [--serial S] [--images DIR] [--lost-ratio R] "
               "[--scene-fps F] [--trigger-hz F] [--ready FILE] [--fill-log FILE]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string iface, serial = "GV01", dir, ready, fill_log;
  double lost = 0.0, trigger_hz = 1000.0, scene_fps = 0.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--iface")
      iface = v;
    else if (k == "--serial")
      serial = v;
    else if (k == "--images")
      dir = v;
    else if (k == "--lost-ratio")
      lost = std::stod(v);
    else if (k == "--scene-fps")
      scene_fps = std::stod(v);
    else if (k == "--trigger-hz")
      trigger_hz = std::stod(v);
    else if (k == "--ready")
      ready = v;
    else if (k == "--fill-log")
      fill_log = v;
    else
      return Usage();
  }
  if (iface.empty() || argc % 2 == 0) return Usage();
  Images images;
  if (!dir.empty() && !LoadImages(dir, &images)) return 1;
  if (scene_fps > 0) images.scene_period_ns = static_cast<int64_t>(1e9 / scene_fps);
  images.log_fills = !fill_log.empty();
  if (images.log_fills) images.fills.reserve(1 << 20);  // ~4.8 h at 60 Hz: never reallocated
  // Block the stop signals before the fake's threads start, then wait for one here.
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGINT);
  sigaddset(&stop, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop, nullptr);
  ArvGvFakeCamera* gv = arv_gv_fake_camera_new_full(iface.c_str(), serial.c_str(), nullptr);
  if (!gv || !arv_gv_fake_camera_is_running(gv)) {
    std::fprintf(stderr, "mct_fake_gige: cannot start a fake camera on %s (port 3956 in use?)\n",
                 iface.c_str());
    return 1;
  }
  ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(gv);
  arv_fake_camera_set_fill_pattern(fc, &Fill, &images);
  arv_fake_camera_set_trigger_frequency(fc, trigger_hz);
  if (lost > 0) g_object_set(gv, "gvsp-lost-ratio", lost, nullptr);
  std::fprintf(stderr, "mct_fake_gige: serial %s on %s, %zu images, lost ratio %g\n",
               serial.c_str(), iface.c_str(), images.frames.size(), lost);
  if (!ready.empty())
    if (FILE* f = std::fopen(ready.c_str(), "w")) std::fclose(f);
  int sig = 0;
  sigwait(&stop, &sig);
  // The FrameStart trigger registers as the client left them (tests read them back: the fake
  // never fires Line0, so a hardware-trigger setup shows only here).
  guint32 mode = 0, source = 0, activation = 0;
  arv_fake_camera_read_register(fc, ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE, &mode);
  arv_fake_camera_read_register(fc, ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOURCE, &source);
  arv_fake_camera_read_register(fc, ARV_FAKE_CAMERA_REGISTER_TRIGGER_ACTIVATION, &activation);
  std::fprintf(stderr,
               "mct_fake_gige: FrameStart TriggerMode=%s TriggerSource=%s "
               "TriggerActivation=%s\n",
               mode == 1 ? "On" : "Off",
               source == 0   ? "Line0"
               : source == 1 ? "Software"
                             : "?",
               activation == 0 ? "RisingEdge" : "?");
  g_object_unref(gv);  // its thread is joined: `fills` is ours now
  if (FILE* f = images.log_fills ? std::fopen(fill_log.c_str(), "w") : nullptr) {
    for (const auto& [b, e] : images.fills)
      std::fprintf(f, "%lld %lld\n", static_cast<long long>(b), static_cast<long long>(e));
    std::fclose(f);
  }
  return 0;
}

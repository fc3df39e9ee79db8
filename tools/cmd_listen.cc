// mctrack listen: subscribes to the tracking service's LCM channels and shows its poses live.
// What is printed and how messages are checked: listen_print.h.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "config/lcm_config.h"
#include "core/base/printable_text.h"
#include "tools/common.h"
#include "tools/listen_print.h"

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

// Raw subscriptions: the bytes go to Listener, which checks them before decoding (lcm-cpp's
// typed handlers would run the generated decoder on them unchecked).
struct RawHandlers {
  Listener* listener;
  void Pose(const lcm::ReceiveBuffer* rb, const std::string&) {
    listener->OnPoseBytes(rb->data, rb->data_size);
  }
  void Status(const lcm::ReceiveBuffer* rb, const std::string&) {
    listener->OnStatusBytes(rb->data, rb->data_size);
  }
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
    std::fputs(kListenCsvHeader, csv.get());
    std::fflush(csv.get());
  }
  ListenPrintOptions po;
  po.json = a.json;
  po.tty = isatty(STDOUT_FILENO);
  po.interval_s = a.interval_s;
  po.count = a.count;
  Listener listener(po, stdout, csv.get());
  RawHandlers raw{&listener};
  std::vector<std::string> channels;
  if (a.objects.empty()) channels.push_back(RegexEscape(opt.pose_channel_prefix) + ".*");
  for (const auto& id : a.objects) channels.push_back(RegexEscape(opt.pose_channel_prefix + id));
  for (const auto& c : channels) lcm.subscribe(c, &RawHandlers::Pose, &raw);
  lcm.subscribe(RegexEscape(opt.status_channel), &RawHandlers::Status, &raw);

  struct sigaction sa = {};
  sa.sa_handler = OnSignal;  // no SA_RESTART: the signal ends handleTimeout's select
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  if (!a.json)
    std::fprintf(stderr, "mctrack listen: %s on %s%s\n", PrintableText(opt.url).c_str(),
                 PrintableText(channels[0]).c_str(), channels.size() > 1 ? " ..." : "");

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

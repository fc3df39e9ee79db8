// Reporting of the tracker's bumped-camera detection (core/tracking/bump_detector.h): the
// camera_health_t LCM message (1 Hz, and at once on a change), one journal sentence when a camera
// becomes suspect or clears, and the text the 1 Hz status line appends.
// Threads: Reset() and Observe() on the tracker thread; StatusText() from the supervisor.
// No heap allocation in Observe() while no camera is suspect (the message's vectors and
// strings are sized in Reset() and keep their capacity).
#pragma once

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "core/tracking/bump_detector.h"
#include "daemon/pipeline_types.h"
#include "daemon/publisher.h"

namespace mct::daemon {

// tracker.auto_heal's progress on a suspect camera (daemon/camera_healer.h): frame sets collected
// of those it needs, then the solve. camera -1: no heal under way.
struct HealProgress {
  int camera = -1;
  int sets = 0, of = 0;
  bool solving = false;
};

class CameraHealthReporter {
 public:
  explicit CameraHealthReporter(Publisher* publisher) : publisher_(publisher) {}
  // A new calibration (start, reload): the detector starts over, so does the report.
  void Reset(const RigSnapshot& rig);
  // After every frame set with the tracker's detector (empty when disabled: nothing reported)
  // and the heal's progress, said after the suspect camera's sentence ("cam0 healing: 45 of 150
  // frame sets").
  void Observe(const BumpDetector& detector, int64_t t_ns, const HealProgress& heal = {});
  // Camera c was healed (daemon/camera_healer.h, whose journal line says so): no "no longer
  // appears moved" sentence for it, the message published at once.
  void Healed(int c);
  // "cam2 appears to have moved: 2.3 px above its baseline for 4 s" for every suspect camera,
  // "; "-separated, then the heal's progress; empty when no camera is suspect. The same text is
  // camera_health_t's message (docs/lcm.md).
  std::string StatusText() const;

 private:
  // The sentence for a suspect camera c at t_ns (appended to *out).
  void AppendSentence(const BumpDetector& detector, int c, int64_t t_ns, std::string* out) const;
  void Publish(const BumpDetector& detector, int64_t t_ns);

  Publisher* publisher_;
  std::vector<CameraHealthState> last_state_;
  int64_t last_publish_ns_ = 0;
  HealProgress heal_;
  bool publish_now_ = false;
  mctrack::camera_health_t message_;
  mutable std::mutex mu_;  // guards status_text_
  std::string status_text_;
};

}  // namespace mct::daemon

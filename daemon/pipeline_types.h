// Items passed between the daemon's stages (camera -> detection -> tracker -> publisher) and
// the calibration snapshot they share. Times CLOCK_MONOTONIC ns; corners raw (distorted) px.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/geometry/calibration.h"
#include "core/markers/detection.h"
#include "core/markers/ippe.h"
#include "core/markers/roi_detector.h"

namespace mct::daemon {

// Detections of one camera frame, detection thread -> tracker thread, and back empty through
// the queue's spare pool (bounded_queue.h): the vectors are reused, never reallocated per frame.
struct CameraDetections {
  int camera = -1;  // daemon camera index (config order)
  uint64_t sequence = 0;
  int64_t source_frame = -1;
  int64_t trigger_ns = 0;
  int64_t arrival_ns = 0;
  int64_t detect_done_ns = 0;
  // Where the frame waited (MCTRACKD_TEST_TRACE only, daemon/frame_trace.h; else unread): the
  // detection thread took it from the pool, started its detection (after the slot wait), and
  // the next stage (the node's sender, the tracker) took the detections from the queue.
  int64_t frame_popped_ns = 0;
  int64_t detect_start_ns = 0;
  int64_t queue_popped_ns = 0;
  bool full_frame = true;
  // RigSnapshot::generation of the calibration the markers were searched (predictions) and
  // their hypotheses solved with: after a reload the tracker thread keeps such a frame set on
  // the tracker of that calibration (daemon/tracking_stage.h, "Reload").
  uint64_t rig_generation = 0;
  std::vector<MarkerObservation> markers;
  // hypotheses[j]: IPPE solutions of markers[j], solved on the detection thread for markers no
  // prediction covered (the tracker will need them for a cold start); nullopt otherwise, and
  // empty when no marker needed one.
  std::vector<std::optional<MarkerPoseHypotheses>> hypotheses;
  // A copy of the frame, only while a recording or a snapshot wants it (daemon/recorder.h);
  // empty otherwise (released when the worker reuses this storage).
  cv::Mat image;

  // Room for this many markers per frame from the start (more grow the vectors once, and the
  // grown storage stays in circulation).
  static constexpr int kReservedMarkers = 16;
  void Reserve() {
    markers.reserve(kReservedMarkers);
    hypotheses.reserve(kReservedMarkers);
  }
  bool has_storage() const { return markers.capacity() > 0; }
};

// The calibration in use. Replaced as a whole on reload (SIGHUP); stages hold a shared_ptr to
// the snapshot they started a frame with, so a reload never changes data under a running solve.
struct RigSnapshot {
  Calibration calibration;             // only the configured objects
  std::vector<int> calibration_index;  // daemon camera k -> calibration.cameras index
  std::string calibration_id;          // content hash of the calibration file
  // Which load of a calibration this is (MakeRigSnapshot counts them, from 1): unlike the id it
  // also tells a reload of the same file apart. Tags detections and predictions.
  uint64_t generation = 0;
  // The load before this one when its predictions may still place this one's search regions
  // (0: none). A reload changes the calibration, not the scene: the markers are where the
  // previous tracker predicted them in the images, so the detection threads search there instead
  // of the full frame on every camera at once (a 100-200 ms stall of all cameras on 2 cores,
  // partial frame sets, docs/benchmarks.md). Only when this load tracks no marker the previous
  // one did not (RegionsFromGeneration): an object the reload adds is not predicted, so the full
  // frame is searched for it as at start.
  uint64_t regions_from_generation = 0;
  const Camera& camera(int k) const { return calibration.cameras[calibration_index[k]].camera; }
  // Side length of a tracked object's marker; 0 if no configured object has it.
  double MarkerSize(int marker_id) const {
    for (const RigidObject& o : calibration.objects)
      if (const MarkerPlacement* m = o.Find(marker_id)) return m->size;
    return 0.0;
  }
};

// One reader's copy of the current snapshot (a detection thread's): Get() calls fetch() (the
// owner's mutex) only when version() (a counter the owner bumps after each replacement, read
// without a lock) changed since the last Get, and otherwise returns the copy it holds. Every
// camera's thread reads the snapshot at the same moment after a trigger, and on SCHED_FIFO
// threads one contended mutex costs the waiter a whole other detection (docs/benchmarks.md,
// scale-out "set phases"). One reader per cache (not thread-safe itself).
class SnapshotCache {
 public:
  template <typename Version, typename Fetch>
  const std::shared_ptr<const RigSnapshot>& Get(const Version& version, const Fetch& fetch) {
    // Read before fetching: a replacement between the two is fetched at the next Get.
    const uint64_t v = version();
    if (!rig_ || v != version_) {
      rig_ = fetch();
      version_ = v;
    }
    return rig_;
  }

 private:
  std::shared_ptr<const RigSnapshot> rig_;
  uint64_t version_ = 0;
};

// Where the tracked objects' markers are expected in the next frame of each camera (tracker ->
// detection threads). One slot per camera; the writer replaces, readers copy, under a mutex.
// Each prediction carries the generation of the calibration it was made with: a reader on
// another one gets none (it searches the full frame, as at start: the tracker of the previous
// calibration does not predict the markers of an object the new one adds), unless its snapshot
// names that generation as regions_from_generation (then the quads place regions only).
using PredictedQuad = PredictedMarker;  // core/markers/roi_detector.h

class PredictionBoard {
 public:
  explicit PredictionBoard(int num_cameras) : slots_(num_cameras) {}
  void Write(int camera, const std::vector<PredictedQuad>& quads, int64_t for_t_ns,
             uint64_t generation) {
    std::lock_guard<std::mutex> lock(slots_[camera].mu);
    slots_[camera].quads.assign(quads.begin(), quads.end());
    slots_[camera].t_ns = for_t_ns;
    slots_[camera].generation = generation;
  }
  // Copies the camera's prediction into *out (capacity reused) if it was made with calibration
  // `generation` (else *out empty); returns its time (0: none).
  int64_t Read(int camera, uint64_t generation, std::vector<PredictedQuad>* out) const {
    bool carried = false;
    return Read(camera, generation, 0, out, &carried);
  }
  // The same, or one made with `regions_from` (!= 0, RigSnapshot::regions_from_generation): then
  // *carried is set and every quad is imprecise (it places a region; the previous calibration's
  // corners are not refined in place).
  int64_t Read(int camera, uint64_t generation, uint64_t regions_from,
               std::vector<PredictedQuad>* out, bool* carried) const {
    std::lock_guard<std::mutex> lock(slots_[camera].mu);
    out->clear();
    const uint64_t made = slots_[camera].generation;
    *carried = made != generation && regions_from != 0 && made == regions_from;
    if (made != generation && !*carried) return 0;
    out->assign(slots_[camera].quads.begin(), slots_[camera].quads.end());
    if (*carried)
      for (PredictedQuad& q : *out) q.precise = false;
    return slots_[camera].t_ns;
  }

 private:
  struct Slot {
    mutable std::mutex mu;
    std::vector<PredictedQuad> quads;
    int64_t t_ns = 0;
    uint64_t generation = 0;
  };
  std::vector<Slot> slots_;
};

}  // namespace mct::daemon

// Several rigid objects in one session (issue 11 item 7). Each object is mapped alone by
// RunMapper on the session's detections of its markers; the objects' rigs are brought into one
// rig frame through a camera they share, and one bundle adjustment (bundle.h with a gauge per
// object) then refines the shared cameras, every object's markers and one pose per (frame,
// object): the eq. 7 model unchanged, with a "frame" per (frame set, object) that sees only that
// object's markers. add-object maps a new object with an installed rig held fixed.
#pragma once

#include <set>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/calibration.h"
#include "core/mapping/mapper.h"
#include "core/markers/detection.h"

namespace mct {
namespace mapping {
struct HypothesisSet;
}  // namespace mapping

struct ObjectMarkers {
  std::string id;
  std::vector<int> markers;  // sorted, unique
};

// "tool1:0-7,tool2:10-17": objects separated by ','; a token without ':' adds ids or a range to
// the object before it ("tool1:0-3,5,tool2:10-17"). Refuses empty ids, repeated object ids, a
// marker id on two objects (naming both), an object with fewer than 2 markers.
Result<std::vector<ObjectMarkers>> ParseObjectMarkers(const std::string& text);

struct RigidityOptions {
  // A marker pair is judged from the images that see both (at least min_pair_images of them):
  // per image, the distance between the two markers' IPPE centres and their relative rotation.
  // Rigid: the median absolute deviation of the distance stays within distance_mad_m +
  // depth_fraction * (their mean depth) (IPPE's depth error grows with depth: 1-2 % of it for
  // 4 cm markers at 1 m), and the relative rotation is constant within its measurement noise:
  // each image's relative rotation is compared with the pair's mean in that camera (a camera's
  // systematic error is constant, not a motion) in the metric of its
  // expected covariance (both markers' IPPE rotation covariances from their corner geometry and
  // the session's corner noise, estimated from the IPPE residuals), and the median squared
  // Mahalanobis distance (chi-square, 3 dof, median 2.366 for a rigid pair) must stay within
  // rotation_noise_factor times that median. A fixed angle limit would be too tight for small
  // markers far away (IPPE's tilt noise grows with depth^2 / side^2: tens of degrees) and too
  // loose for big near ones.
  int min_pair_images = 5;
  double distance_mad_m = 0.01;
  double depth_fraction = 0.02;
  double rotation_noise_factor = 3.0;
  double min_corner_noise_px = kCornerNoiseFloorPx;  // floor of the estimated corner noise
  // Detections and pairs measured on this many threads, each alone (MapperOptions'; 0: one per
  // core): the same pairs for every count.
  int geometry_threads = 0;
  bool Check(std::string* why) const;
};

struct PairRigidity {
  int a = -1, b = -1;
  int images = 0;
  double distance_mad_m = 0.0, tolerance_m = 0.0;
  double rotation_mad_deg = -1.0;  // -1: too few unambiguous images (shown, not judged)
  // Median squared Mahalanobis distance of the relative rotation from its mean over the
  // chi-square(3) median: ~1 for a rigid pair; -1: no camera saw the pair in min_pair_images
  // images with usable rotations.
  double rotation_noise_ratio = -1.0;
  bool rigid = false;
};

// Every marker pair seen together in at least min_pair_images images.
Result<std::vector<PairRigidity>> MeasurePairRigidity(const DetectionSession& session,
                                                      const RigidityOptions& options, double tau_e);
// The same from the session's hypotheses (mapping::BuildHypotheses, rare markers kept).
Result<std::vector<PairRigidity>> MeasurePairRigidity(const DetectionSession& session,
                                                      const mapping::HypothesisSet& hyps,
                                                      const RigidityOptions& options);

// The loose pairs (!rigid) whose markers GroupRigidMarkers leaves in different groups; the
// others are outweighed by rigid pairs with more images joining their groups. Empty: the pairs
// give no evidence of several objects.
std::vector<PairRigidity> SeparatingLoosePairs(const std::vector<PairRigidity>& pairs);

// Markers grouped by which move rigidly together (connected components of rigid pairs, two
// groups joined when their rigid pairs have more images than their loose ones); groups
// of one marker are left out (a false detection or a marker never seen with another). Objects
// are named object1, object2, ... in the order of their smallest marker id.
Result<std::vector<ObjectMarkers>> GroupRigidMarkers(const DetectionSession& session,
                                                     const RigidityOptions& options, double tau_e,
                                                     std::vector<std::string>* warnings);
// The same from the session's pairs measured already (MeasurePairRigidity).
Result<std::vector<ObjectMarkers>> GroupRigidMarkers(const DetectionSession& session,
                                                     const std::vector<PairRigidity>& pairs,
                                                     std::vector<std::string>* warnings);

struct MultiObjectOptions {
  MapperOptions mapper;                // object_id and reference_marker are per object here
  std::vector<ObjectMarkers> objects;  // empty: GroupRigidMarkers
  RigidityOptions rigidity;
  bool Check(std::string* why) const;
};

struct MultiObjectResult {
  // Every object in one calibration; trajectory rows per (frame, object); the summary of the
  // joint adjustment (cameras and markers of all objects).
  MapperResult result;
  std::vector<MapperSummary> objects;  // each object's own mapping, in result's object order
  std::vector<ObjectMarkers> groups;   // the objects mapped (as given or as found)
};

// Object k of a several-object result as a one-object result of the session's detections of
// its markers (both returned): the joint cameras, object k, its trajectory rows, and a summary
// of its detections under the joint solution (what ComputeCertificate judges one object by).
// The session with only the detections of `markers`.
DetectionSession SessionWithMarkers(const DetectionSession& session, const std::set<int>& markers);

struct ObjectView {
  DetectionSession session;
  MapperResult result;
};
ObjectView ViewOfObject(const DetectionSession& session, const MultiObjectResult& result, size_t k);

// Errors name the object: listed markers that do not move rigidly together, an object never
// seen or with fewer than 2 mapped markers, an object no camera connects to the others.
// pairs (may be null): MeasurePairRigidity's of this session with options.rigidity and
// options.mapper.tau_e (the several-objects check measured them), not measured again.
Result<MultiObjectResult> RunMultiObjectMapper(const DetectionSession& session,
                                               const MultiObjectOptions& options,
                                               const std::vector<PairRigidity>* pairs = nullptr);

struct AddObjectOptions {
  MapperOptions mapper;
  std::string id;
  std::vector<int> markers;  // empty: every marker seen that is on no installed object
  RigidityOptions rigidity;
};

// Maps one new object with `installed`'s cameras (poses and intrinsics) held fixed and returns
// `installed` with the object appended (its other objects unchanged). Refuses an id or a marker
// already in `installed` (naming both objects) and session cameras it does not hold.
Result<MultiObjectResult> AddObjectToCalibration(const DetectionSession& session,
                                                 const Calibration& installed,
                                                 const AddObjectOptions& options);

}  // namespace mct

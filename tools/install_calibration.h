// `mctrack recalibrate --install`: keep the installed calibration's world frame (the new rig
// expressed in the installed one's rig frame, aligned on the cameras that did not move,
// core/geometry/frame_alignment.h) and say what moved, per camera and per marker.
//
// What "did not move" means comes from the recalibration's certificate and one stated bound,
// not from a tuned number. Each calibration's camera orientation is taken as known to one
// corner's angular noise sigma_c / f_c (sigma_c the camera's corner noise from the certificate,
// f_c its focal length in px; measured on the rig3 simulation: 0.025 deg mean error for
// sigma / f = 0.031 deg), its position lateral to its line of sight (the mean direction of the
// markers it saw) to that angle times its working distance Z_c (the median distance of the
// markers it saw); two calibrations differ by sqrt(2) times that, and a camera agrees with the
// alignment within 3 such sigmas: rotation 3 sqrt(2) sigma_c / f_c, lateral position that times
// Z_c. Its distance along its line of sight also takes a corner size bias of the detector: a
// marker that looks a fraction b larger puts the camera b Z_c nearer, no residual shows it
// (docs/benchmarks.md: up to 0.21 % per camera on the simulated service), so that component
// gets b Z_c more, b = ToleranceOptions::size_bias. Its turns about and across its line of sight,
// and the point it looks at aside, are judged against the camera's pose covariance from the
// session (core/geometry/pose_information.h: every detection's corners, the frame sets' poses
// and the map estimated with it, the other cameras held; the noise the larger of the
// certificate's noise and fit RMS, a detection counted once), 3 sqrt(2) of its standard
// deviation, never below the rule above: a pan about the point a camera looks at moves that
// point hardly at all, only its turn shows it.
// A marker: position 3 sqrt(2) sigma Z_m / f (its median distance and focal length), rotation
// the angle that moves its corners by that much (position / half its side).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/base/result.h"
#include "core/geometry/frame_alignment.h"
#include "core/mapping/certificate.h"
#include "core/mapping/mapper.h"
#include "core/mapping/multi_object.h"
#include "tools/install_trajectory.h"
#include "tools/report_compare.h"

namespace mct::tools {

struct InstallTolerances {
  FrameAlignmentOptions cameras, markers;
};
struct ToleranceOptions {
  double sigmas = 3.0;  // "within 3 sigma" of the difference of two calibrations
  // Bound on the relative marker size bias of the detector between two calibrations of a
  // camera (--size-bias-bound): its distance along its line of sight is judged to this fraction
  // of its working distance more. 0.4 %: twice the largest measured (0.21 %), and a 15 mm move
  // at 1 m still shows.
  double size_bias = 0.004;
  bool Check(std::string* why) const;
};
InstallTolerances TolerancesFromCertificate(const DetectionSession& session,
                                            const MapperResult& result, const Certificate& cert,
                                            const ToleranceOptions& options = {});
// Several objects: each judged on its own (its detections, its one-object view of the joint
// result, multi_object.h ViewOfObject, and its certificate). A camera's depth is over every
// object's detections, its noise the certificate's of the object it saw most.
struct JudgedObject {
  const DetectionSession* session = nullptr;
  const MapperResult* result = nullptr;
  const Certificate* cert = nullptr;
};
InstallTolerances TolerancesFromCertificates(const std::vector<JudgedObject>& objects,
                                             const ToleranceOptions& options = {});

struct KeepFrameOptions {
  std::vector<std::string> align_on;  // --align-on: the cameras the user says did not move
  bool new_frame = false;             // --new-frame: install in the new calibration's own frame
  // The session mapped: the world frame is then kept on the object's poses
  // (install_trajectory.h), the cameras' alignment only choosing the unmoved cameras.
  const DetectionSession* session = nullptr;
};

struct KeptFrame {
  FrameAlignment cameras;  // installed (previous) -> new (current)
  CalibrationComparison comparison;
  bool aligned = false;                           // *result re-expressed in the installed rig frame
  std::optional<TrajectoryAlignment> trajectory;  // the frame kept on the object's poses
  std::string trajectory_note;                    // else why not
};

// Aligns *result (calibration and trajectory) onto `installed`. Refuses (error) when the cameras
// give no unique consensus, unless options say which cameras to align on or to take the new
// frame; the message says which and why, and each camera's change under the best alignment
// found is printed first.
Result<KeptFrame> KeepFrame(const Calibration& installed, const InstallTolerances& tolerances,
                            const KeepFrameOptions& options, MapperResult* result);

// Several objects. Objects grouped automatically (named object1, object2, ...) take the id of the
// installed object they share the most markers with, so that mctrackd's config still names
// them; returns a line per renamed object.
std::vector<std::string> NameAfterInstalled(const Calibration& installed, MultiObjectResult* r);

// Installed objects that *cal does not hold (by id) are appended unchanged: an object's map does
// not depend on the cameras, and a recalibration from a session that did not see a tool must not
// drop it. Refused when one of their markers is on a recalibrated object (a marker id on two
// objects: every detection of it ambiguous), naming both. Returns a line per kept object.
Result<std::vector<std::string>> KeepInstalledObjects(const Calibration& installed,
                                                      Calibration* cal);

// "cam2 moved 14.2 mm, 1.30 deg" / "cam3 unchanged: ..." per camera, then per marker of each
// object in both.
void PrintComparison(const KeptFrame& k, const InstallTolerances& tolerances);

}  // namespace mct::tools

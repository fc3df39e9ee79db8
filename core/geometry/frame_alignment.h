// Aligning two estimates of the same set of frames (the cameras of two calibrations of one rig,
// the markers of two maps of one object) that are expressed in different reference frames, on
// the items that did not move between them, found by consensus rather than assumed.
//
// Each estimate has its own frame (the rig frame is the reference camera's), so when the
// reference camera itself moved every item seems to have moved "as written". An item agrees with
// an alignment (current_from_previous) when, mapped by it, its previous pose is within the item's
// tolerances of its current one, judged in the item's own frame: its rotation, and the position
// (of its origin, or of the point it looks at) lateral to its axis and along it, each against its
// own tolerance. A camera's distance along its line of sight is what a detector's corner size
// bias moves, by a fraction of its working distance that no residual shows: that component gets
// a looser tolerance, the lateral one stays tight (isotropic when along_axis_m is 0). Maximum
// consensus: every item and every pair of items proposes the alignment fitted on it (a pair's
// lateral positions fix the translation that one item's biased depth would not); the proposal
// the most items agree with wins (ties: the smaller sum of normalised changes) and is refitted
// on its agreeing items (weighted least squares of the same normalised changes) until the set is
// stable, then grown one item at a time (fitted with it, kept when more items agree). The consensus
// is unique when it holds >= 2 items, at least half of those in common, and no set of as many items
// outside it agrees on another alignment; with one common item, or two that disagree, nothing tells
// which one moved.
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/rigid.h"

namespace mct {

using NamedPoses = std::vector<std::pair<std::string, Rigid3d>>;

struct FrameTolerance {
  double translation_m = 0.001;  // lateral to `axis` (in every direction when along_axis_m is 0)
  double rotation_rad = 0.1 * 3.14159265358979323846 / 180.0;
  double along_axis_m = 0.0;                        // along `axis`; 0: translation_m
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unit, in the item's own (current) frame
  // > 0: the position compared is not the item's origin but that of the point this far along
  // its axis (what a camera looks at) in the item's frame: a camera turned about what it looks
  // at, the pose its few-centimetre markers leave least determined, sees it in the same place.
  double sight_m = 0.0;
  // > 0: rotation_rad is the turn about `axis` (roll) and this the turn about the axes across it
  // (tilt), which for a camera and its point of sight trade with its lateral position.
  double tilt_rad = 0.0;
  double AlongAxis() const { return along_axis_m > 0.0 ? along_axis_m : translation_m; }
  double Tilt() const { return tilt_rad > 0.0 ? tilt_rad : rotation_rad; }
};

struct FrameAlignmentOptions {
  FrameTolerance tolerance;                        // for items not in per_item
  std::map<std::string, FrameTolerance> per_item;  // by id
  // Non-empty: align on exactly these ids (the user says they did not move); no consensus search.
  std::vector<std::string> align_on;
  int max_refits = 10;
  bool Check(std::string* why) const;
};

enum class Consensus {
  kUnique,     // >= 2 items agree and no other set of as many does
  kSingle,     // only one item in common: aligned on it, nothing checked
  kAmbiguous,  // another, disjoint set of as many items agrees on another alignment
  // The largest agreeing set holds fewer than half of the items in common (say 2 of 5): that
  // most of a rig moved, each its own way, is less likely than tolerances too tight for this
  // recalibration (a corner size bias above the bound), so nothing is chosen.
  kMinority,
  kNone,   // no two items agree on any alignment
  kGiven,  // options.align_on
  kEmpty,  // no item in common
};
const char* ConsensusName(Consensus c);

struct AlignedItem {
  std::string id;
  double written_translation_m = 0.0;  // as written: both in their own file's frame
  double written_rotation_rad = 0.0;
  double aligned_translation_m = 0.0;  // previous mapped by current_from_previous vs current
  double aligned_rotation_rad = 0.0;
  // The position the tolerances judge (the item's origin, or the point it looks at,
  // FrameTolerance::sight_m, in its frame): lateral to its axis and along it (+: the item is now
  // nearer to that point).
  double aligned_lateral_m = 0.0;
  double aligned_along_axis_m = 0.0;
  double aligned_roll_rad = 0.0, aligned_tilt_rad = 0.0;  // of aligned_rotation_rad, about `axis`
  FrameTolerance tolerance;
  bool agrees = false;  // one of the items the alignment was fitted on
  bool within = false;  // within its tolerance under the alignment (= agrees unless kGiven)
};

struct FrameAlignment {
  std::vector<AlignedItem> items;  // ids in both, in the current order
  std::vector<std::string> only_previous, only_current;
  Rigid3d current_from_previous;
  Consensus consensus = Consensus::kEmpty;
  int agreeing = 0;      // items in the consensus
  int rival = 0;         // the largest agreeing set among the other items (kAmbiguous: >= agreeing)
  double lever_m = 1.0;  // RMS distance of the current items from their centroid (1 m if none)
  bool Usable() const { return consensus == Consensus::kUnique || consensus == Consensus::kGiven; }
};

FrameAlignment AlignFrames(const NamedPoses& previous, const NamedPoses& current,
                           const FrameAlignmentOptions& options = {});

}  // namespace mct

// Aligning two estimates of the same set of frames (the cameras of two calibrations of one rig,
// the markers of two maps of one object) that are expressed in different reference frames, on
// the items that did not move between them, found by consensus rather than assumed.
//
// Each estimate has its own frame (the rig frame is the reference camera's), so when the
// reference camera itself moved every item seems to have moved "as written". A single common
// item already fixes a rigid alignment (current_from_previous = current_i * previous_i^-1); each
// item in turn proposes one, and an item agrees with a proposal when, mapped by it, its previous
// pose is within the item's tolerances (translation and rotation) of its current one. The
// proposal with the most agreeing items wins (ties: the smaller sum of normalised changes); it is
// refitted on its agreeing items (Horn on each frame's origin and axis tips) and the agreement is
// re-evaluated until the set is stable. The consensus is unique when it holds >= 2 items and no
// set of as many items outside it agrees on another alignment; with one common item, or two that
// disagree, nothing tells which one moved.
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/geometry/rigid.h"

namespace mct {

using NamedPoses = std::vector<std::pair<std::string, Rigid3d>>;

struct FrameTolerance {
  double translation_m = 0.001;
  double rotation_rad = 0.1 * 3.14159265358979323846 / 180.0;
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
  kNone,       // no two items agree on any alignment
  kGiven,      // options.align_on
  kEmpty,      // no item in common
};
const char* ConsensusName(Consensus c);

struct AlignedItem {
  std::string id;
  double written_translation_m = 0.0;  // as written: both in their own file's frame
  double written_rotation_rad = 0.0;
  double aligned_translation_m = 0.0;  // previous mapped by current_from_previous vs current
  double aligned_rotation_rad = 0.0;
  FrameTolerance tolerance;
  bool agrees = false;  // within tolerance under the alignment (one of the items it was fitted on)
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

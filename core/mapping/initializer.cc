// Pair-wise hypotheses are gathered per node pair in std::map (ordered: deterministic), reduced
// to their sampled medoid, weighted by eq. 16 and fed to the MST.
#include "core/mapping/initializer.h"

#include <algorithm>
#include <array>
#include <utility>

#include "core/mapping/medoid.h"
#include "core/mapping/parallel.h"
#include "core/mapping/pose_graph.h"

namespace mct::mapping {
namespace {

// Seed per pair so that adding a pair does not reshuffle the samples of the others.
uint64_t PairSeed(uint64_t seed, int a, int b) {
  return seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(a) * 1000003ull +
         static_cast<uint64_t>(b);
}

using PairLists = std::map<std::pair<int, int>, std::vector<Rigid3d>>;

std::vector<GraphEdge> BuildEdges(const PairLists& pairs, double probe_scale,
                                  const MapperOptions& options, uint64_t salt = 0) {
  const auto probes = ProbePoints(probe_scale);
  // Each pair's medoid alone (its own seed) on the threads, one pair per chunk (a pair of cameras
  // holds thousands of hypotheses), the edges in the map's order.
  std::vector<const PairLists::value_type*> list;
  for (const auto& entry : pairs) list.push_back(&entry);
  std::vector<MedoidResult> medoid(list.size());
  ForEachIndex(
      static_cast<int>(list.size()), ResolveThreads(options.geometry_threads),
      [&](int i) {
        const auto& [key, hyps] = *list[i];
        medoid[i] = SampledMedoid(hyps, probes, options.medoid_samples,
                                  PairSeed(options.seed + salt, key.first, key.second));
      },
      /*chunk=*/1);
  std::vector<GraphEdge> edges;
  for (size_t i = 0; i < list.size(); ++i) {
    const auto& [key, hyps] = *list[i];
    const MedoidResult& m = medoid[i];
    if (m.index < 0) continue;
    edges.push_back(
        {key.first, key.second, EdgeWeight(m.distance_sum, m.count, options.tau_n), hyps[m.index]});
  }
  return edges;
}

}  // namespace

// Hypotheses of a pair from observations with at most `tier` ambiguous detections, for the
// lowest tier that has kMinTierHypotheses of them: an unambiguous detection's single solution is
// right far more often than either solution of an ambiguous one, so these medoids are cleaner.
constexpr int kMinTierHypotheses = 6;

Result<MarkerMapInit> InitMarkerMap(const HypothesisSet& hyps, const MapperOptions& options,
                                    const MarkerMapVariant& variant) {
  MarkerMapInit out;
  std::vector<int> ids;
  for (const auto& [id, n] : hyps.marker_detections) ids.push_back(id);
  if (ids.empty()) return MakeError("no usable marker detection in the session");
  std::map<int, int> node;
  for (size_t i = 0; i < ids.size(); ++i) node[ids[i]] = static_cast<int>(i);

  // Eq. 18-21: markers i < j in the same image, every hypothesis combination: i_from_j.
  PairLists pairs;
  std::array<PairLists, 2> tiers;  // [t]: observations with <= t ambiguous detections
  double side_sum = 0.0;
  const auto& det = hyps.detections;
  size_t begin = 0;
  while (begin < det.size()) {
    size_t end = begin;
    while (end < det.size() && det[end].frame == det[begin].frame &&
           det[end].camera == det[begin].camera)
      ++end;
    for (size_t i = begin; i < end; ++i) {
      side_sum += det[i].side;
      for (size_t j = i + 1; j < end; ++j) {
        const std::pair<int, int> key{node[det[i].marker], node[det[j].marker]};
        auto& list = pairs[key];
        const int tier = (det[i].num_hypotheses > 1) + (det[j].num_hypotheses > 1);
        for (int a = 0; a < det[i].num_hypotheses; ++a)
          for (int b = 0; b < det[j].num_hypotheses; ++b) {
            list.push_back(det[i].camera_from_marker[a].Inverse() * det[j].camera_from_marker[b]);
            for (int t = tier; t < 2 && variant.prefer_unambiguous; ++t)
              tiers[t][key].push_back(list.back());
          }
      }
    }
    begin = end;
  }
  const double mean_side = side_sum / static_cast<double>(det.size());
  // Probes at the marker scale (tried 5x and 25x on 2 cm markers: no better).
  if (variant.prefer_unambiguous)
    for (auto& [key, list] : pairs)
      for (const PairLists& tier : tiers) {
        auto it = tier.find(key);
        if (it != tier.end() && static_cast<int>(it->second.size()) >= kMinTierHypotheses) {
          list = it->second;
          break;
        }
      }
  const auto edges = BuildEdges(pairs, mean_side, options, variant.seed_salt);

  int root = -1;
  if (options.reference_marker >= 0) {
    auto it = node.find(options.reference_marker);
    if (it == node.end())
      return MakeError("reference marker " + std::to_string(options.reference_marker) +
                       " was never detected");
    root = it->second;
  } else {
    // Largest component by detections; ties to the smaller id (few markers: one walk each).
    std::vector<int> comp(ids.size(), -1);
    int best_count = -1;
    for (size_t s = 0; s < ids.size(); ++s) {
      if (comp[s] >= 0) continue;
      const SpanningTree t =
          MinimumSpanningTree(static_cast<int>(ids.size()), edges, static_cast<int>(s));
      int count = 0;
      for (size_t k = 0; k < ids.size(); ++k)
        if (t.reached[k]) {
          comp[k] = static_cast<int>(s);
          count += hyps.marker_detections.at(ids[k]);
        }
      if (count > best_count) {
        best_count = count;
        root = static_cast<int>(s);
      }
    }
  }
  const int n = static_cast<int>(ids.size());
  SpanningTree tree = MinimumSpanningTree(n, edges, root);
  out.reference_marker = ids[root];
  if (variant.tree_root_rank > 0) {
    std::vector<int> members;
    for (int k = 0; k < n; ++k)
      if (tree.reached[k]) members.push_back(k);
    const int alt = members[variant.tree_root_rank % static_cast<int>(members.size())];
    tree = MinimumSpanningTree(n, edges, alt);
    // Same component, other root: re-express in the reference marker's frame.
    const Rigid3d ref_from_alt = tree.root_from_node[root].Inverse();
    for (int k = 0; k < n; ++k)
      if (tree.reached[k]) tree.root_from_node[k] = ref_from_alt * tree.root_from_node[k];
    tree.root_from_node[root] = Rigid3d();
  }
  for (int k = 0; k < n; ++k)
    if (tree.reached[k]) out.object_from_marker[ids[k]] = tree.root_from_node[k];
  // The rest by component, each rooted at its smallest id (ids are sorted).
  std::vector<bool> placed = tree.reached;
  for (int s = 0; s < n; ++s) {
    if (placed[s]) continue;
    const SpanningTree t = MinimumSpanningTree(n, edges, s);
    auto& component = out.loose_components.emplace_back();
    for (int k = 0; k < n; ++k)
      if (t.reached[k]) {
        component[ids[k]] = t.root_from_node[k];
        placed[k] = true;
      }
  }
  return out;
}

RigInit InitRig(const HypothesisSet& hyps, const MarkerMapInit& markers, int num_cameras,
                int reference_camera, const MapperOptions& options) {
  // camera_from_object hypotheses per (frame, camera), then for camera pairs i < j in the same
  // frame every combination camera_i_from_camera_j = ci_from_o * (cj_from_o)^-1. For a marker
  // seen by both cameras this is exactly eq. 10; other markers add the links of method-note 8.
  // Component 0 is the object (linked markers), 1.. the loose components.
  std::map<int, std::pair<int, Rigid3d>> piece;  // marker -> component, component_from_marker
  for (const auto& [id, o_from_m] : markers.object_from_marker) piece[id] = {0, o_from_m};
  for (size_t c = 0; c < markers.loose_components.size(); ++c)
    for (const auto& [id, c_from_m] : markers.loose_components[c])
      piece[id] = {static_cast<int>(c) + 1, c_from_m};
  std::map<std::pair<int, int>, std::vector<Rigid3d>> pairs;
  const auto& det = hyps.detections;
  // (camera, component) -> camera_from_component hypotheses of the frame.
  std::map<std::pair<int, int>, std::vector<Rigid3d>> per_camera;
  for (size_t f = 0; f + 1 < hyps.frame_begin.size(); ++f) {
    per_camera.clear();
    for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1]; ++k) {
      auto it = piece.find(det[k].marker);
      if (it == piece.end()) continue;
      const auto& [component, c_from_m] = it->second;
      const Rigid3d marker_from_component = c_from_m.Inverse();
      auto& list = per_camera[{det[k].camera, component}];
      for (int h = 0; h < det[k].num_hypotheses; ++h)
        list.push_back(det[k].camera_from_marker[h] * marker_from_component);
    }
    for (const auto& [ki, hi] : per_camera)
      for (const auto& [kj, hj] : per_camera) {
        if (ki.second != kj.second || ki.first >= kj.first) continue;
        auto& list = pairs[{ki.first, kj.first}];
        for (const auto& ci_from_o : hi)
          for (const auto& cj_from_o : hj) list.push_back(ci_from_o * cj_from_o.Inverse());
      }
  }
  const auto edges = BuildEdges(pairs, /*probe_scale=*/1.0, options);
  const SpanningTree tree = MinimumSpanningTree(num_cameras, edges, reference_camera);
  RigInit out;
  out.mapped = tree.reached;
  out.rig_from_camera = tree.root_from_node;
  return out;
}

int PlaceMarkersThroughRig(const HypothesisSet& hyps, const RigInit& rig,
                           const MapperOptions& options, MarkerMapInit* markers) {
  if (markers->loose_components.empty()) return 0;
  std::map<int, std::pair<int, Rigid3d>> loose;  // marker -> component, component_from_marker
  for (size_t c = 0; c < markers->loose_components.size(); ++c)
    for (const auto& [id, c_from_m] : markers->loose_components[c])
      loose[id] = {static_cast<int>(c), c_from_m};
  const auto& det = hyps.detections;
  // Per frame: rig_from_object through each mapped camera (linked markers) and rig_from_C through
  // each mapped camera (loose components); one camera never sees both in one image (they would
  // be linked), so every candidate pairs two cameras.
  PairLists candidates;  // key {-1, component}: object_from_component
  std::vector<Rigid3d> rig_from_object;
  std::vector<std::pair<int, Rigid3d>> rig_from_loose;
  double side_sum = 0.0;
  for (const Detection& d : det) side_sum += d.side;
  for (size_t f = 0; f + 1 < hyps.frame_begin.size(); ++f) {
    rig_from_object.clear();
    rig_from_loose.clear();
    for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1]; ++k) {
      const Detection& d = det[k];
      if (!rig.mapped[d.camera]) continue;
      const Rigid3d& rig_from_cam = rig.rig_from_camera[d.camera];
      const auto linked = markers->object_from_marker.find(d.marker);
      const auto piece = loose.find(d.marker);
      for (int h = 0; h < d.num_hypotheses; ++h) {
        const Rigid3d rig_from_marker = rig_from_cam * d.camera_from_marker[h];
        if (linked != markers->object_from_marker.end())
          rig_from_object.push_back(rig_from_marker * linked->second.Inverse());
        else if (piece != loose.end())
          rig_from_loose.push_back(
              {piece->second.first, rig_from_marker * piece->second.second.Inverse()});
      }
    }
    for (const Rigid3d& r_from_o : rig_from_object)
      for (const auto& [c, r_from_c] : rig_from_loose)
        candidates[{-1, c}].push_back(r_from_o.Inverse() * r_from_c);
  }
  if (candidates.empty()) return 0;
  const auto edges =
      BuildEdges(candidates, side_sum / static_cast<double>(det.size()), options, /*salt=*/1);
  int placed = 0;
  std::vector<std::map<int, Rigid3d>> still;
  for (size_t c = 0; c < markers->loose_components.size(); ++c) {
    const auto e = std::find_if(edges.begin(), edges.end(),
                                [c](const GraphEdge& g) { return g.b == static_cast<int>(c); });
    if (e == edges.end()) {
      still.push_back(std::move(markers->loose_components[c]));
      continue;
    }
    for (const auto& [id, c_from_m] : markers->loose_components[c]) {
      markers->object_from_marker[id] = e->a_from_b * c_from_m;
      ++placed;
    }
  }
  markers->loose_components = std::move(still);
  return placed;
}

std::vector<int> UnconnectedMarkers(const MarkerMapInit& markers) {
  std::vector<int> ids;
  for (const auto& component : markers.loose_components)
    for (const auto& [id, unused] : component) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  return ids;
}

Result<MapRigInit> InitMapAndRig(const HypothesisSet& hyps, const MapperOptions& options,
                                 const MarkerMapVariant& variant, int num_cameras,
                                 int reference_camera) {
  auto markers = InitMarkerMap(hyps, options, variant);
  if (!markers) return markers.error();
  MapRigInit out;
  out.markers = std::move(*markers);
  out.rig = InitRig(hyps, out.markers, num_cameras, reference_camera, options);
  // Each round places the loose markers some mapped camera sees beside a mapped camera seeing
  // the object, then links the cameras that see them; at most one round per marker.
  for (size_t round = 0; round < hyps.marker_detections.size(); ++round) {
    const int placed = PlaceMarkersThroughRig(hyps, out.rig, options, &out.markers);
    if (placed == 0) break;
    out.placed_through_rig += placed;
    out.rig = InitRig(hyps, out.markers, num_cameras, reference_camera, options);
  }
  return out;
}

}  // namespace mct::mapping

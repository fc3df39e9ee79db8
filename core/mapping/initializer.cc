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
  for (int k = 0; k < n; ++k) {
    if (tree.reached[k])
      out.object_from_marker[ids[k]] = tree.root_from_node[k];
    else
      out.unconnected.push_back(ids[k]);
  }
  return out;
}

RigInit InitRig(const HypothesisSet& hyps, const MarkerMapInit& markers, int num_cameras,
                int reference_camera, const MapperOptions& options) {
  // camera_from_object hypotheses per (frame, camera), then for camera pairs i < j in the same
  // frame every combination camera_i_from_camera_j = ci_from_o * (cj_from_o)^-1. For a marker
  // seen by both cameras this is exactly eq. 10; other markers add the links of method-note 8.
  std::map<std::pair<int, int>, std::vector<Rigid3d>> pairs;
  const auto& det = hyps.detections;
  std::vector<std::vector<Rigid3d>> per_camera(num_cameras);
  for (size_t f = 0; f + 1 < hyps.frame_begin.size(); ++f) {
    for (auto& v : per_camera) v.clear();
    for (int k = hyps.frame_begin[f]; k < hyps.frame_begin[f + 1]; ++k) {
      auto it = markers.object_from_marker.find(det[k].marker);
      if (it == markers.object_from_marker.end()) continue;
      const Rigid3d marker_from_object = it->second.Inverse();
      for (int h = 0; h < det[k].num_hypotheses; ++h)
        per_camera[det[k].camera].push_back(det[k].camera_from_marker[h] * marker_from_object);
    }
    for (int i = 0; i < num_cameras; ++i) {
      if (per_camera[i].empty()) continue;
      for (int j = i + 1; j < num_cameras; ++j) {
        if (per_camera[j].empty()) continue;
        auto& list = pairs[{i, j}];
        for (const auto& ci_from_o : per_camera[i])
          for (const auto& cj_from_o : per_camera[j])
            list.push_back(ci_from_o * cj_from_o.Inverse());
      }
    }
  }
  const auto edges = BuildEdges(pairs, /*probe_scale=*/1.0, options);
  const SpanningTree tree = MinimumSpanningTree(num_cameras, edges, reference_camera);
  RigInit out;
  out.mapped = tree.reached;
  out.rig_from_camera = tree.root_from_node;
  return out;
}

}  // namespace mct::mapping

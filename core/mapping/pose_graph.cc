// Kruskal + union-find; the tree is then walked from the root to compose transforms.
#include "core/mapping/pose_graph.h"

#include <algorithm>
#include <cassert>
#include <numeric>
#include <queue>
#include <tuple>

namespace mct::mapping {
namespace {

int FindRoot(std::vector<int>& up, int x) {
  while (up[x] != x) {
    up[x] = up[up[x]];
    x = up[x];
  }
  return x;
}

}  // namespace

SpanningTree MinimumSpanningTree(int num_nodes, std::vector<GraphEdge> edges, int root) {
  assert(root >= 0 && root < num_nodes);
  for (auto& e : edges)  // canonical orientation a < b for the tie-break
    if (e.a > e.b) {
      std::swap(e.a, e.b);
      e.a_from_b = e.a_from_b.Inverse();
    }
  std::sort(edges.begin(), edges.end(), [](const GraphEdge& x, const GraphEdge& y) {
    return std::tie(x.weight, x.a, x.b) < std::tie(y.weight, y.a, y.b);
  });
  std::vector<int> up(num_nodes);
  std::iota(up.begin(), up.end(), 0);
  // adjacency[n] = (neighbour, neighbour_from_n... stored as n_from_neighbour)
  std::vector<std::vector<std::pair<int, Rigid3d>>> adjacency(num_nodes);
  for (const auto& e : edges) {
    if (e.a == e.b || !(e.weight == e.weight)) continue;  // self loops, NaN weights
    const int ra = FindRoot(up, e.a), rb = FindRoot(up, e.b);
    if (ra == rb) continue;
    up[ra] = rb;
    adjacency[e.a].push_back({e.b, e.a_from_b});
    adjacency[e.b].push_back({e.a, e.a_from_b.Inverse()});
  }
  for (auto& adj : adjacency)
    std::sort(adj.begin(), adj.end(),
              [](const auto& x, const auto& y) { return x.first < y.first; });

  SpanningTree tree;
  tree.reached.assign(num_nodes, false);
  tree.parent.assign(num_nodes, -1);
  tree.root_from_node.assign(num_nodes, Rigid3d());
  std::queue<int> open;
  open.push(root);
  tree.reached[root] = true;
  while (!open.empty()) {
    const int n = open.front();
    open.pop();
    for (const auto& [m, n_from_m] : adjacency[n]) {
      if (tree.reached[m]) continue;
      tree.reached[m] = true;
      tree.parent[m] = n;
      tree.root_from_node[m] = tree.root_from_node[n] * n_from_m;  // eq. 17
      open.push(m);
    }
  }
  return tree;
}

}  // namespace mct::mapping

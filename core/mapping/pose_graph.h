// Minimum spanning tree of a pose graph (paper III-C3, eq. 17): nodes are cameras or markers,
// an edge (a, b) carries a_from_b and the eq. 16 weight; root_from_node composes along the tree.
#pragma once

#include <vector>

#include "core/geometry/rigid.h"

namespace mct::mapping {

struct GraphEdge {
  int a = 0;
  int b = 0;
  double weight = 0.0;
  Rigid3d a_from_b;
};

struct SpanningTree {
  std::vector<bool> reached;            // connected to the root
  std::vector<int> parent;              // -1 for the root and unreached nodes
  std::vector<Rigid3d> root_from_node;  // identity for unreached nodes
};

// Kruskal with ties broken by (weight, min(a,b), max(a,b)), then a breadth-first walk from the
// root in node order: deterministic for a given edge set whatever its order.
SpanningTree MinimumSpanningTree(int num_nodes, std::vector<GraphEdge> edges, int root);

}  // namespace mct::mapping

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "mocap/types.h"

namespace mocap {

// Edges are found by sorting the 3F directed half-edges by their (smaller, larger) vertex pair
// rather than with a hash map: it is simpler, needs one allocation, and makes the result
// independent of any hashing, so the edge order (and hence the order of the contour fragments
// synthesised from it) is deterministic. The resulting edges are sorted by (v0, v1) with
// v0 < v1; face0 < face1 are the two lowest-numbered triangles using the edge.
//
// Non-manifold edges (shared by more than two triangles) keep only their first two faces (the
// two lowest triangle indices): the contour test only ever compares two faces, and a clean body
// mesh has none, so silently dropping the rest is preferable to failing on a slightly broken
// mesh. Degenerate triangle sides (a vertex repeated) produce no edge.
void Mesh::BuildEdges() {
  const int num_vertices = static_cast<int>(vertices.size());
  struct HalfEdge {
    int lo, hi, face;
  };
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(triangles.size() * 3);
  for (int f = 0; f < static_cast<int>(triangles.size()); ++f) {
    const Eigen::Vector3i& t = triangles[f];
    for (int k = 0; k < 3; ++k) {
      const int a = t[k];
      const int b = t[(k + 1) % 3];
      // Checked here (once per topology) so the per-sample hot paths need not check indices.
      if (a < 0 || a >= num_vertices || b < 0 || b >= num_vertices) {
        throw std::out_of_range("Mesh::BuildEdges: triangle " + std::to_string(f) +
                                " references a vertex outside [0, " + std::to_string(num_vertices) +
                                ")");
      }
      if (a == b) continue;
      half_edges.push_back({std::min(a, b), std::max(a, b), f});
    }
  }
  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    if (x.lo != y.lo) return x.lo < y.lo;
    if (x.hi != y.hi) return x.hi < y.hi;
    return x.face < y.face;
  });

  edges.clear();
  // A closed manifold mesh has exactly 3F/2 edges; a border only adds to that.
  edges.reserve(half_edges.size() / 2 + 1);
  for (size_t i = 0; i < half_edges.size();) {
    size_t j = i + 1;
    while (j < half_edges.size() && half_edges[j].lo == half_edges[i].lo &&
           half_edges[j].hi == half_edges[i].hi) {
      ++j;
    }
    Edge e;
    e.v0 = half_edges[i].lo;
    e.v1 = half_edges[i].hi;
    e.face0 = half_edges[i].face;
    // A triangle listing the same side twice (degenerate) must not pose as its own neighbour.
    e.face1 = -1;
    for (size_t k = i + 1; k < j; ++k) {
      if (half_edges[k].face != e.face0) {
        e.face1 = half_edges[k].face;
        break;
      }
    }
    edges.push_back(e);
    i = j;
  }
}

}  // namespace mocap

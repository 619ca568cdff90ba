// Basic value types shared by every part of mocap.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace mocap {

// A full pose: the concatenation of every link's subspace X_i (paper §3.2).
// Units: translation in mm, angles in radians.
using State = Eigen::VectorXd;

// An oriented edge fragment (x, y, theta) in pixel coordinates of one camera (paper §3.3).
// theta is the tangent direction modulo pi, in [0, pi). `link` is the body link that produced
// it for model fragments (Eq. 10), -1 for observation fragments.
struct Fragment {
  float x = 0.f;
  float y = 0.f;
  float theta = 0.f;
  int link = -1;
};

// A triangle mesh in world coordinates (mm). Each vertex carries the link that owns it
// (argmax skinning weight for skinned meshes). `edges` lists every undirected edge once with
// its two adjacent faces (face1 = -1 on a border), which the contour synthesis needs.
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> vertex_link;
  struct Edge {
    int v0, v1, face0, face1;
  };
  std::vector<Edge> edges;

  // Fills `edges` from `triangles`. Call once after the topology is set.
  void BuildEdges();
};

}  // namespace mocap

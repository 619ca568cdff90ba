// Software rendering of a posed body mesh into one camera: z-buffer, link labels, shading, and
// the synthesis of the model's oriented edge fragments Pi^c(X) (METHOD.md §3, "Model set").
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "mocap/camera.h"
#include "mocap/types.h"

namespace mocap {

// Per-pixel result of rasterizing a mesh. Depth is camera z in mm (+inf where empty); `labels`
// holds the link of the visible surface (argmax over the triangle's vertex links, by the
// barycentric nearest vertex), -1 where empty. `normals` (optional) are world-space unit
// normals, CV_32FC3.
struct RenderBuffers {
  cv::Mat depth;    // CV_32F
  cv::Mat labels;   // CV_32S
  cv::Mat normals;  // CV_32FC3, filled only when requested
};

struct RasterOptions {
  int scale_down = 1;      // render at (width / scale_down, height / scale_down)
  bool want_normals = false;
};

// Rasterizes every triangle of `mesh` (world mm) through `camera` (with distortion applied at
// the vertices; triangles are drawn straight in the image). Triangles with a vertex behind the
// camera are skipped.
RenderBuffers RasterizeMesh(const Mesh& mesh, const Camera& camera, const RasterOptions& options);

struct ContourOptions {
  double spacing_px = 2.0;     // one fragment per this many pixels along a contour edge
  bool occlusion_test = true;  // drop fragments hidden behind other surfaces (low-res z-buffer)
  int zbuffer_scale_down = 4;  // resolution divisor of the occlusion z-buffer
  double depth_tolerance_mm = 30.0;  // a fragment is visible if within this of the z-buffer
};

// The model's oriented edge fragments Pi^c(X): the occluding-contour edges of the posed mesh
// (the two adjacent faces face opposite ways relative to the camera centre; border edges count),
// projected and sampled every `spacing_px`, theta = projected edge direction mod pi,
// label = the link of the nearer end vertex. With `occlusion_test`, fragments farther than the
// z-buffer by more than the tolerance are removed. Fragments outside the image are dropped.
// Deterministic; thread-safe (no shared state).
std::vector<Fragment> SynthesizeContourFragments(const Mesh& mesh, const Camera& camera,
                                                 const ContourOptions& options);

}  // namespace mocap

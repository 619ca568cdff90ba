// Software rendering of a posed body mesh into one camera: z-buffer, link labels, shading, and
// the synthesis of the model's oriented edge fragments Pi^c(X) (docs/method.md §3, "Model set").
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "mocap/camera.h"
#include "mocap/types.h"

namespace mocap {

// One vertex as seen by a camera: pixel position (distortion applied) and camera-space depth z
// (mm). `valid` is false when the point is at or behind the camera plane.
struct ProjectedVertex {
  double u = 0, v = 0, z = 0;
  bool valid = false;
};
ProjectedVertex ProjectVertex(const Camera& camera, const Eigen::Vector3f& world);

// The scan conversion every rasterizer of the project uses (RasterizeMesh, the contour
// z-buffer, the synthesizer's body and shadow): the pixel centres covered by one triangle given
// in pixel coordinates of a cols x rows image, pixel (x, y)'s centre at (x, y). A centre is
// covered when its three barycentric coordinates are >= 0, up to 1e-9 px along the row, so that
// a centre exactly on an edge shared by two triangles is drawn by both rather than by neither.
// Degenerate triangles (|signed area| <= 1e-12 px^2, or NaN) and triangles whose bounding box
// holds no pixel centre of the image cover nothing.
class TriangleScan {
 public:
  TriangleScan(double x0, double y0, double x1, double y1, double x2, double y2, int cols,
               int rows);
  bool empty() const { return empty_; }
  // The triangle's bounding box clipped to the image (empty Rect when empty()).
  cv::Rect box() const;
  int y_begin() const { return static_cast<int>(by0_); }
  int y_end() const { return static_cast<int>(by1_); }  // inclusive
  // The covered span [*xs, *xe] of row y (false: none), and r[k] = b[k] y + c[k], so that
  // w_k(x, y) = a[k] x + r[k].
  bool Row(int y, int* xs, int* xe, double r[3]) const;
  // Barycentric coordinate w_k(x, y) = a[k] x + b[k] y + c[k], positive inside whatever the
  // winding (w_k is 1 at vertex k).
  double a[3], b[3], c[3];

 private:
  double bx0_ = 0, bx1_ = -1, by0_ = 0, by1_ = -1;
  double inv_a_[3] = {0, 0, 0};
  bool empty_ = true;
};

// Calls pixel(x, y, w0, w1, w2) for every covered pixel centre (TriangleScan) with its
// barycentric coordinates (w2 = 1 - w0 - w1), row by row; returns TriangleScan::box().
template <typename PixelFn>
cv::Rect ScanTriangle(double x0, double y0, double x1, double y1, double x2, double y2, int cols,
                      int rows, PixelFn&& pixel) {
  const TriangleScan scan(x0, y0, x1, y1, x2, y2, cols, rows);
  if (scan.empty()) return cv::Rect();
  double r[3];
  int xs = 0, xe = -1;
  for (int y = scan.y_begin(); y <= scan.y_end(); ++y) {
    if (!scan.Row(y, &xs, &xe, r)) continue;
    for (int x = xs; x <= xe; ++x) {
      const double w0 = scan.a[0] * x + r[0];
      const double w1 = scan.a[1] * x + r[1];
      pixel(x, y, w0, w1, 1.0 - w0 - w1);
    }
  }
  return scan.box();
}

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
  int scale_down = 1;  // render at (width / scale_down, height / scale_down)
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

// Working memory of SynthesizeContourFragments, kept between poses so that the per-pose path
// allocates nothing once the sizes have been seen (one per thread).
struct ContourScratch {
  std::vector<uint8_t> back_facing;           // per face
  std::vector<int> contour_edges;             // indices into mesh.edges
  std::vector<ProjectedVertex> pv;            // per vertex
  std::vector<uint8_t> projected;             // per vertex, without the occlusion test
  cv::Mat zbuffer;                            // CV_32F, (height / s) x (width / s)
  std::vector<Eigen::Vector3f> face_normals;  // when the caller gives none
};
// Where a model fragment sits on the mesh: the point (1 - t) v0 + t v1 of a contour edge, so
// that a local refinement can move it with the pose (visibility and labels kept fixed).
struct ContourSample {
  int v0 = 0, v1 = 0;  // vertex indices of the contour edge
  double t = 0.5;      // in (0, 1)
};
// The same fragments, into `*out` (cleared first), with `scratch`'s buffers. `face_normals`
// (optional) are ComputeFaceNormals of `mesh`: they do not depend on the camera, so a caller
// that synthesizes one posed mesh in several cameras computes them once. `samples` (optional)
// receives, for out[k], where it sits on the mesh.
void SynthesizeContourFragments(const Mesh& mesh, const Camera& camera,
                                const ContourOptions& options, ContourScratch* scratch,
                                std::vector<Fragment>* out,
                                const std::vector<Eigen::Vector3f>* face_normals = nullptr,
                                std::vector<ContourSample>* samples = nullptr);

// n_f = (v1 - v0) x (v2 - v0) for every triangle (not normalised; its sign gives the facing).
void ComputeFaceNormals(const Mesh& mesh, std::vector<Eigen::Vector3f>* normals);

// Points on a posed surface, about `spacing` mm apart: every triangle cut into n x n smaller
// ones (n from its longest edge), one point at the centroid of each upright one, on the link of
// its nearest corner. Independent of how finely the mesh is tessellated. `frames` are the
// links' frames of the pose the mesh is posed in (BodyModel::ForwardKinematics); each point also
// keeps its place and its triangle's unit normal in its link's frame, where they are rigid.
struct SurfacePoint {
  Eigen::Vector3d world;
  int link = 0;
  Eigen::Vector3d local;         // in the link's frame
  Eigen::Vector3d local_normal;  // the triangle's outward unit normal, in the link's frame
};
std::vector<SurfacePoint> SampleSurface(const Mesh& mesh, double spacing,
                                        const std::vector<Eigen::Isometry3d>& frames);

// Whether a surface point of `link` at `world`, at pixel (u, v) of `render` (RasterizeMesh of
// the same posed mesh in `camera`), is seen (within depth_mm of the rendered depth) and well
// inside its own link's region (the pixels inside_px left, right, above and below are the
// link's too): its pixel shows that link, not a neighbour or the background.
bool SeenInsideLink(const RenderBuffers& render, const Camera& camera, const Eigen::Vector3d& world,
                    int link, int u, int v, double depth_mm, int inside_px);

}  // namespace mocap

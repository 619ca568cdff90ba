#include "mocap/render.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace mocap {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr double kPi = 3.14159265358979323846;

// Pixels exactly on a shared edge are drawn by both triangles instead of by neither.
constexpr double kSpanEps = 1e-9;

void CheckLinks(const Mesh& mesh, const char* caller) {
  if (mesh.vertex_link.size() != mesh.vertices.size()) {
    throw std::invalid_argument(std::string(caller) + ": mesh has " +
                                std::to_string(mesh.vertices.size()) + " vertices but " +
                                std::to_string(mesh.vertex_link.size()) + " vertex links");
  }
}

}  // namespace

ProjectedVertex ProjectVertex(const Camera& camera, const Eigen::Vector3f& world) {
  const Eigen::Vector3d x = world.cast<double>();
  ProjectedVertex p;
  Eigen::Vector2d uv;
  p.valid = camera.Project(x, &uv);
  if (p.valid) {
    p.u = uv.x();
    p.v = uv.y();
    p.z = camera.R.row(2).dot(x) + camera.T.z();
  }
  return p;
}

TriangleScan::TriangleScan(double x0, double y0, double x1, double y1, double x2, double y2,
                           int cols, int rows) {
  // Clamp in floating point before converting: vertices just in front of the camera plane
  // project to coordinates far outside the int range. Tested first because most triangles of
  // the low-res occlusion z-buffer enclose no pixel centre at all.
  bx0_ = std::max(0.0, std::ceil(std::min({x0, x1, x2})));
  bx1_ = std::min(cols - 1.0, std::floor(std::max({x0, x1, x2})));
  if (!(bx0_ <= bx1_)) return;
  by0_ = std::max(0.0, std::ceil(std::min({y0, y1, y2})));
  by1_ = std::min(rows - 1.0, std::floor(std::max({y0, y1, y2})));
  if (!(by0_ <= by1_)) return;
  const double area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0);
  if (!(std::abs(area) > 1e-12)) return;  // degenerate (or NaN): covers no pixel centre
  // Dividing by the signed area makes the coordinates positive inside whatever the winding.
  const double inv_area = 1.0 / area;
  a[0] = -(y2 - y1) * inv_area, a[1] = -(y0 - y2) * inv_area, a[2] = -(y1 - y0) * inv_area;
  b[0] = (x2 - x1) * inv_area, b[1] = (x0 - x2) * inv_area, b[2] = (x1 - x0) * inv_area;
  c[0] = ((y2 - y1) * x1 - (x2 - x1) * y1) * inv_area;
  c[1] = ((y0 - y2) * x2 - (x0 - x2) * y2) * inv_area;
  c[2] = ((y1 - y0) * x0 - (x1 - x0) * y0) * inv_area;
  // Reciprocals, so the per-row span needs no division (a zero stays a flag: inf * 0 unused).
  for (int k = 0; k < 3; ++k) inv_a_[k] = a[k] != 0 ? 1.0 / a[k] : 0.0;
  empty_ = false;
}

cv::Rect TriangleScan::box() const {
  if (empty_) return cv::Rect();
  return cv::Rect(static_cast<int>(bx0_), static_cast<int>(by0_), static_cast<int>(bx1_ - bx0_) + 1,
                  static_cast<int>(by1_ - by0_) + 1);
}

// The row of the bounding box is reduced analytically to the span where all three (linear)
// barycentric coordinates are >= 0, so no time goes to testing empty pixels.
bool TriangleScan::Row(int y, int* xs, int* xe, double r[3]) const {
  double lo = bx0_, hi = bx1_;
  bool empty = false;
  for (int k = 0; k < 3; ++k) {
    r[k] = b[k] * y + c[k];
    if (a[k] > 0) {
      lo = std::max(lo, -r[k] * inv_a_[k]);
    } else if (a[k] < 0) {
      hi = std::min(hi, -r[k] * inv_a_[k]);
    } else if (r[k] < 0) {
      empty = true;
    }
  }
  if (empty) return false;
  lo = std::ceil(lo - kSpanEps);
  hi = std::floor(hi + kSpanEps);
  if (lo > hi) return false;
  *xs = static_cast<int>(lo);
  *xe = static_cast<int>(hi);
  return true;
}

namespace {

// Scan-converts every triangle whose three vertices are in front of the camera into `depth`
// (pre-filled with +inf, size (height / scale_down, width / scale_down)), and into `labels` /
// `normals` when they are non-null. Triangles f with `skip` non-null and skip[f] != 0 are left
// out. Positions `pv` are in full-resolution pixels; a pixel
// centre u' of the reduced image sits at full-resolution u = (u' + 0.5) s - 0.5.
//
// Coverage is TriangleScan's; depth and barycentrics are stepped linearly along each span.
// Depth is interpolated linearly in image space rather than perspective-correctly: the error is
// second order in the triangle's depth range over its distance, negligible for body-mesh triangles
// a few cm across at metres.
void RasterizeProjected(const Mesh& mesh, const std::vector<ProjectedVertex>& pv, int scale_down,
                        const uint8_t* skip, cv::Mat* depth, cv::Mat* labels, cv::Mat* normals) {
  const int rows = depth->rows;
  const int cols = depth->cols;
  if (rows == 0 || cols == 0) return;
  const double inv_s = 1.0 / scale_down;
  const double offset = 0.5 * inv_s - 0.5;  // u' = u / s + offset

  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (skip != nullptr && skip[f]) continue;
    const Eigen::Vector3i& tri = mesh.triangles[f];
    const ProjectedVertex& p0 = pv[tri[0]];
    const ProjectedVertex& p1 = pv[tri[1]];
    const ProjectedVertex& p2 = pv[tri[2]];
    if (!p0.valid || !p1.valid || !p2.valid) continue;
    const double x0 = p0.u * inv_s + offset, y0 = p0.v * inv_s + offset;
    const double x1 = p1.u * inv_s + offset, y1 = p1.v * inv_s + offset;
    const double x2 = p2.u * inv_s + offset, y2 = p2.v * inv_s + offset;
    const TriangleScan scan(x0, y0, x1, y1, x2, y2, cols, rows);
    if (scan.empty()) continue;
    const double* a = scan.a;
    const double* b = scan.b;
    const double* c = scan.c;
    const double za = a[0] * p0.z + a[1] * p1.z + a[2] * p2.z;
    const double zb = b[0] * p0.z + b[1] * p1.z + b[2] * p2.z;
    const double zc = c[0] * p0.z + c[1] * p1.z + c[2] * p2.z;

    int tri_links[3] = {0, 0, 0};
    bool uniform_label = true;
    if (labels != nullptr) {
      for (int k = 0; k < 3; ++k) tri_links[k] = mesh.vertex_link[tri[k]];
      uniform_label = tri_links[0] == tri_links[1] && tri_links[1] == tri_links[2];
    }
    cv::Vec3f normal(0.f, 0.f, 0.f);
    if (normals != nullptr) {
      const Eigen::Vector3f& v0 = mesh.vertices[tri[0]];
      Eigen::Vector3f n = (mesh.vertices[tri[1]] - v0).cross(mesh.vertices[tri[2]] - v0);
      const float len = n.norm();
      if (len > 0.f) n /= len;
      normal = cv::Vec3f(n.x(), n.y(), n.z());
    }

    for (int y = scan.y_begin(); y <= scan.y_end(); ++y) {
      double r[3];
      int xs = 0, xe = -1;
      if (!scan.Row(y, &xs, &xe, r)) continue;
      float* depth_row = depth->ptr<float>(y);
      int* label_row = labels != nullptr ? labels->ptr<int>(y) : nullptr;
      cv::Vec3f* normal_row = normals != nullptr ? normals->ptr<cv::Vec3f>(y) : nullptr;
      const double z_row = zb * y + zc;
      for (int x = xs; x <= xe; ++x) {
        const float z = static_cast<float>(z_row + za * x);
        if (!(z < depth_row[x])) continue;
        depth_row[x] = z;
        if (label_row != nullptr) {
          if (uniform_label) {
            label_row[x] = tri_links[0];
          } else {
            const double w0 = a[0] * x + r[0];
            const double w1 = a[1] * x + r[1];
            const double w2 = 1.0 - w0 - w1;
            const int k = w0 >= w1 ? (w0 >= w2 ? 0 : 2) : (w1 >= w2 ? 1 : 2);
            label_row[x] = tri_links[k];
          }
        }
        if (normal_row != nullptr) normal_row[x] = normal;
      }
    }
  }
}

// Liang-Barsky: narrows [*t0, *t1] to the part of p(t) = (u0 + t du, v0 + t dv) inside the
// rectangle [xmin, xmax] x [ymin, ymax]. Returns false if nothing is left.
bool ClipSegment(double u0, double v0, double du, double dv, double xmin, double xmax, double ymin,
                 double ymax, double* t0, double* t1) {
  const double p[4] = {-du, du, -dv, dv};
  const double q[4] = {u0 - xmin, xmax - u0, v0 - ymin, ymax - v0};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0) {
      if (q[k] < 0) return false;
      continue;
    }
    const double t = q[k] / p[k];
    if (p[k] < 0) {
      *t0 = std::max(*t0, t);
    } else {
      *t1 = std::min(*t1, t);
    }
  }
  return *t0 <= *t1;
}

}  // namespace

RenderBuffers RasterizeMesh(const Mesh& mesh, const Camera& camera, const RasterOptions& options) {
  if (options.scale_down < 1) {
    throw std::invalid_argument("RasterizeMesh: scale_down must be >= 1, got " +
                                std::to_string(options.scale_down));
  }
  CheckLinks(mesh, "RasterizeMesh");
  std::vector<ProjectedVertex> pv(mesh.vertices.size());
  for (size_t i = 0; i < pv.size(); ++i) pv[i] = ProjectVertex(camera, mesh.vertices[i]);

  const int rows = camera.height / options.scale_down;
  const int cols = camera.width / options.scale_down;
  RenderBuffers out;
  // Filled with std::fill: cv::Mat's Scalar assignment was a quarter of the full-res time.
  out.depth.create(rows, cols, CV_32F);
  out.labels.create(rows, cols, CV_32S);
  std::fill(out.depth.ptr<float>(), out.depth.ptr<float>() + out.depth.total(), kInf);
  std::fill(out.labels.ptr<int>(), out.labels.ptr<int>() + out.labels.total(), -1);
  if (options.want_normals) out.normals = cv::Mat::zeros(rows, cols, CV_32FC3);
  RasterizeProjected(mesh, pv, options.scale_down, nullptr, &out.depth, &out.labels,
                     options.want_normals ? &out.normals : nullptr);
  return out;
}

std::vector<Fragment> SynthesizeContourFragments(const Mesh& mesh, const Camera& camera,
                                                 const ContourOptions& options) {
  ContourScratch scratch;
  std::vector<Fragment> fragments;
  SynthesizeContourFragments(mesh, camera, options, &scratch, &fragments);
  return fragments;
}

void ComputeFaceNormals(const Mesh& mesh, std::vector<Eigen::Vector3f>* normals) {
  normals->resize(mesh.triangles.size());
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3i& tri = mesh.triangles[f];
    const Eigen::Vector3f& v0 = mesh.vertices[tri[0]];
    (*normals)[f] = (mesh.vertices[tri[1]] - v0).cross(mesh.vertices[tri[2]] - v0);
  }
}

void SynthesizeContourFragments(const Mesh& mesh, const Camera& camera,
                                const ContourOptions& options, ContourScratch* scratch,
                                std::vector<Fragment>* out,
                                const std::vector<Eigen::Vector3f>* face_normals,
                                std::vector<ContourSample>* samples) {
  if (!(options.spacing_px > 0) || !std::isfinite(options.spacing_px)) {
    throw std::invalid_argument("SynthesizeContourFragments: spacing_px must be > 0");
  }
  if (options.occlusion_test && options.zbuffer_scale_down < 1) {
    throw std::invalid_argument("SynthesizeContourFragments: zbuffer_scale_down must be >= 1");
  }
  CheckLinks(mesh, "SynthesizeContourFragments");
  // Failing loudly beats returning an empty model set that would look like total occlusion.
  if (mesh.edges.empty() && !mesh.triangles.empty()) {
    throw std::invalid_argument(
        "SynthesizeContourFragments: mesh.edges is empty; call Mesh::BuildEdges() after "
        "setting the triangles");
  }

  // Facing of every face, once: the sign of n . (v - c) does not depend on which vertex v of
  // the (planar) face is used. Float is plenty for a sign at body-to-camera distances.
  const Eigen::Vector3f centre = camera.Center().cast<float>();
  std::vector<uint8_t>& back_facing = scratch->back_facing;
  back_facing.resize(mesh.triangles.size());
  if (face_normals != nullptr && face_normals->size() != mesh.triangles.size()) {
    throw std::invalid_argument(
        "SynthesizeContourFragments: " + std::to_string(face_normals->size()) +
        " face normals for " + std::to_string(mesh.triangles.size()) + " triangles");
  }
  if (face_normals == nullptr) {
    ComputeFaceNormals(mesh, &scratch->face_normals);
    face_normals = &scratch->face_normals;
  }
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3f& v0 = mesh.vertices[mesh.triangles[f][0]];
    back_facing[f] = (*face_normals)[f].dot(v0 - centre) > 0.f;
  }

  std::vector<int>& contour_edges = scratch->contour_edges;
  contour_edges.clear();
  for (size_t i = 0; i < mesh.edges.size(); ++i) {
    const Mesh::Edge& e = mesh.edges[i];
    if (e.face1 < 0 || back_facing[e.face0] != back_facing[e.face1]) {
      contour_edges.push_back(static_cast<int>(i));
    }
  }

  // The z-buffer needs every vertex; without it only the contour vertices (a small fraction)
  // are projected, lazily.
  std::vector<ProjectedVertex>& pv = scratch->pv;
  pv.resize(mesh.vertices.size());
  std::vector<uint8_t>& projected = scratch->projected;
  projected.clear();
  cv::Mat& zbuffer = scratch->zbuffer;
  const int zs = options.zbuffer_scale_down;
  if (options.occlusion_test) {
    for (size_t i = 0; i < pv.size(); ++i) pv[i] = ProjectVertex(camera, mesh.vertices[i]);
    zbuffer.create(camera.height / zs, camera.width / zs, CV_32F);
    std::fill(zbuffer.ptr<float>(), zbuffer.ptr<float>() + zbuffer.total(), kInf);
    // Back faces are culled: on a closed, outward-wound surface they always lie behind its
    // front faces, so this halves the work without changing the z-buffer. Where the mesh has a
    // hole (or inward winding) culling can only make the buffer farther, i.e. keep a fragment
    // that a full buffer would remove, never remove a visible one.
    RasterizeProjected(mesh, pv, zs, back_facing.data(), &zbuffer, nullptr, nullptr);
  } else {
    projected.assign(mesh.vertices.size(), 0);
  }
  auto vertex = [&](int i) -> const ProjectedVertex& {
    if (!projected.empty() && !projected[i]) {
      pv[i] = ProjectVertex(camera, mesh.vertices[i]);
      projected[i] = 1;
    }
    return pv[i];
  };

  const double inv_zs = 1.0 / zs;
  const int zrows = zbuffer.rows;
  const int zcols = zbuffer.cols;
  // Occluded only if every z-buffer pixel of the 3x3 low-res neighbourhood lies in front by more
  // than the tolerance: the most favourable neighbour decides (the minimum occlusion, i.e. the
  // neighbourhood's farthest depth). Near silhouettes a low-res pixel centre can sit up to a few
  // full-res pixels inside the surface that owns the contour, where that same surface is
  // already nearer than the rim by ~sqrt(2 r d) (44 mm for r = 60 mm, d = 16 mm), more than the
  // tolerance. Measured on unoccluded cylinders (r = 60..150 mm, 3.5 m, f = 1000 px, s = 4),
  // the centre pixel alone kept only 79-97% of their own contour and the nearest depth of the
  // 3x3 block ~21%; the farthest keeps 100%, because the block always reaches past the rim to
  // the background (farther or +inf). A contour behind another surface is still removed unless
  // it lies within about one low-res pixel of that surface's silhouette.
  auto visible = [&](double x, double y, double z) {
    const int cx = std::clamp(static_cast<int>(std::floor((x + 0.5) * inv_zs)), 0, zcols - 1);
    const int cy = std::clamp(static_cast<int>(std::floor((y + 0.5) * inv_zs)), 0, zrows - 1);
    // z <= max(zbuffer) + tol, with an early exit on the first neighbour that lets it through.
    const float limit = static_cast<float>(z - options.depth_tolerance_mm);
    if (zbuffer.ptr<float>(cy)[cx] >= limit) return true;
    for (int yy = std::max(0, cy - 1); yy <= std::min(zrows - 1, cy + 1); ++yy) {
      const float* row = zbuffer.ptr<float>(yy);
      for (int xx = std::max(0, cx - 1); xx <= std::min(zcols - 1, cx + 1); ++xx) {
        if (row[xx] >= limit) return true;
      }
    }
    return false;
  };

  std::vector<Fragment>& fragments = *out;
  fragments.clear();
  if (samples != nullptr) samples->clear();
  const double xmin = -0.5, xmax = camera.width - 0.5;
  const double ymin = -0.5, ymax = camera.height - 0.5;
  const bool occlusion_test = options.occlusion_test && zrows > 0 && zcols > 0;
  for (int edge_index : contour_edges) {
    const Mesh::Edge& e = mesh.edges[edge_index];
    const ProjectedVertex& p0 = vertex(e.v0);
    const ProjectedVertex& p1 = vertex(e.v1);
    if (!p0.valid || !p1.valid) continue;
    const double du = p1.u - p0.u;
    const double dv = p1.v - p0.v;
    // sqrt(du^2 + dv^2) is within an ulp of hypot and several times cheaper. The length only
    // decides n = round(length / spacing) and the end-on test below, so hypot is taken where an
    // ulp could change either (and where du^2 + dv^2 could under- or overflow): the same n.
    double length = std::sqrt(du * du + dv * dv);
    {
      const double q = length / options.spacing_px;
      if (!(length > 1e-150 && length < 1e150) || std::fabs(q - std::floor(q) - 0.5) < 1e-6 ||
          std::fabs(length - 1e-9) < 1e-12) {
        length = std::hypot(du, dv);
      }
    }
    // An edge seen end-on has no image direction; its neighbours along the contour cover it.
    if (!(length > 1e-9)) continue;
    // Only the part inside the image is sampled, so an edge whose end projects absurdly far
    // (just in front of the camera plane) costs no more than one crossing the image.
    double t_lo = 0.0, t_hi = 1.0;
    if (!ClipSegment(p0.u, p0.v, du, dv, xmin, xmax, ymin, ymax, &t_lo, &t_hi)) continue;
    const double n = std::max(1.0, std::round(length / options.spacing_px));
    // Samples sit at t_k = (k + 0.5) / n; keep the k whose t_k falls in [t_lo, t_hi].
    const int64_t k_lo = static_cast<int64_t>(std::max(0.0, std::ceil(t_lo * n - 0.5)));
    const int64_t k_hi = static_cast<int64_t>(std::min(n - 1.0, std::floor(t_hi * n - 0.5)));
    if (k_lo > k_hi) continue;

    double theta = std::atan2(dv, du);
    if (theta < 0) theta += kPi;
    float theta_f = static_cast<float>(theta);
    // float(pi) > pi, so a value just below pi can round up onto it; that direction is 0.
    if (!(theta_f < static_cast<float>(kPi)) || theta_f < 0.f) theta_f = 0.f;
    const int link0 = mesh.vertex_link[e.v0];
    const int link1 = mesh.vertex_link[e.v1];
    const double dz = p1.z - p0.z;
    for (int64_t k = k_lo; k <= k_hi; ++k) {
      const double t = (static_cast<double>(k) + 0.5) / n;
      // Checked on the stored floats, so that rounding cannot push a kept fragment outside.
      const float x = static_cast<float>(p0.u + t * du);
      const float y = static_cast<float>(p0.v + t * dv);
      if (!(x >= xmin && y >= ymin && x < xmax && y < ymax)) continue;
      if (occlusion_test && !visible(x, y, p0.z + t * dz)) continue;
      Fragment fragment;
      fragment.x = x;
      fragment.y = y;
      fragment.theta = theta_f;
      fragment.link = t <= 0.5 ? link0 : link1;
      fragments.push_back(fragment);
      if (samples != nullptr) samples->push_back(ContourSample{e.v0, e.v1, t});
    }
  }
}

std::vector<SurfacePoint> SampleSurface(const Mesh& mesh, double spacing,
                                        const std::vector<Eigen::Isometry3d>& frames) {
  std::vector<Eigen::Isometry3d> inverse;
  for (const Eigen::Isometry3d& f : frames) inverse.push_back(f.inverse());
  std::vector<SurfacePoint> out;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>(),
                          b = mesh.vertices[t[1]].cast<double>(),
                          c = mesh.vertices[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const Eigen::Vector3d normal = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : n;
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    const int cuts = std::max(1, static_cast<int>(std::ceil(longest / spacing)));
    for (int i = 0; i < cuts; ++i) {
      for (int j = 0; i + j < cuts; ++j) {
        const double wb = (i + 1.0 / 3) / cuts, wc = (j + 1.0 / 3) / cuts, wa = 1 - wb - wc;
        const int corner = wa >= wb && wa >= wc ? 0 : (wb >= wc ? 1 : 2);
        const Eigen::Vector3d p = wa * a + wb * b + wc * c;
        const int link = mesh.vertex_link[t[corner]];
        out.push_back({p, link, inverse[link] * p, inverse[link].linear() * normal});
      }
    }
  }
  return out;
}

bool SeenInsideLink(const RenderBuffers& render, const Camera& camera, const Eigen::Vector3d& world,
                    int link, int u, int v, double depth_mm, int inside_px) {
  auto label = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= render.labels.cols || y >= render.labels.rows) return -1;
    return render.labels.at<int>(y, x);
  };
  if (label(u, v) != link) return false;
  const double z = (camera.R * world + camera.T).z();
  if (z > render.depth.at<float>(v, u) + depth_mm) return false;
  const int r = inside_px;
  return label(u - r, v) == link && label(u + r, v) == link && label(u, v - r) == link &&
         label(u, v + r) == link;
}

}  // namespace mocap

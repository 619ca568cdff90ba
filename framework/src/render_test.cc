#include "mocap/render.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <set>
#include <utility>
#include <vector>

#include "mocap/camera.h"
#include "mocap/types.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Flips every triangle of a convex mesh so that its normal (v1 - v0) x (v2 - v0) points away
// from `inside`, which lets the shape builders below list vertices in any order.
void OrientOutward(Mesh* mesh, size_t first_triangle, const Eigen::Vector3f& inside) {
  for (size_t f = first_triangle; f < mesh->triangles.size(); ++f) {
    Eigen::Vector3i& t = mesh->triangles[f];
    const Eigen::Vector3f& a = mesh->vertices[t[0]];
    const Eigen::Vector3f n = (mesh->vertices[t[1]] - a).cross(mesh->vertices[t[2]] - a);
    const Eigen::Vector3f centroid = (a + mesh->vertices[t[1]] + mesh->vertices[t[2]]) / 3.f;
    if (n.dot(centroid - inside) < 0) std::swap(t[1], t[2]);
  }
}

// Appends an axis-aligned cube (12 triangles) to `mesh`.
void AddCube(Mesh* mesh, const Eigen::Vector3f& centre, float half, int link) {
  const int base = static_cast<int>(mesh->vertices.size());
  const size_t first_triangle = mesh->triangles.size();
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.push_back(
        centre + half * Eigen::Vector3f(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1));
    mesh->vertex_link.push_back(link);
  }
  // Each face as a quad of corner indices (bit 0 = x, bit 1 = y, bit 2 = z), split on 0-2.
  const int quads[6][4] = {{0, 2, 6, 4}, {1, 3, 7, 5}, {0, 1, 5, 4},
                           {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 5, 7, 6}};
  for (const auto& q : quads) {
    mesh->triangles.emplace_back(base + q[0], base + q[1], base + q[2]);
    mesh->triangles.emplace_back(base + q[0], base + q[2], base + q[3]);
  }
  OrientOutward(mesh, first_triangle, centre);
}

// Appends a closed cylinder from p0 to p1: `segments` around, `rings` axial subdivisions, two
// capped fans. Triangles: 2 * segments * (rings + 1). Vertex links are `link0` on the rings
// nearer p0 (axial position < half) and `link1` on the others, so a single part uses one link
// by passing it twice.
void AddCylinder(Mesh* mesh, const Eigen::Vector3f& p0, const Eigen::Vector3f& p1, float radius,
                 int segments, int rings, int link0, int link1) {
  const int base = static_cast<int>(mesh->vertices.size());
  const size_t first_triangle = mesh->triangles.size();
  const Eigen::Vector3f axis = p1 - p0;
  const Eigen::Vector3f dir = axis.normalized();
  const Eigen::Vector3f e1 = dir.unitOrthogonal();
  const Eigen::Vector3f e2 = dir.cross(e1);
  for (int j = 0; j <= rings; ++j) {
    const float s = static_cast<float>(j) / rings;
    for (int k = 0; k < segments; ++k) {
      const float a = static_cast<float>(2 * kPi * k / segments);
      mesh->vertices.push_back(p0 + s * axis + radius * (std::cos(a) * e1 + std::sin(a) * e2));
      mesh->vertex_link.push_back(s < 0.5f ? link0 : link1);
    }
  }
  const int cap0 = static_cast<int>(mesh->vertices.size());
  mesh->vertices.push_back(p0);
  mesh->vertex_link.push_back(link0);
  mesh->vertices.push_back(p1);
  mesh->vertex_link.push_back(link1);
  auto ring_vertex = [&](int j, int k) { return base + j * segments + (k % segments); };
  for (int j = 0; j < rings; ++j) {
    for (int k = 0; k < segments; ++k) {
      mesh->triangles.emplace_back(ring_vertex(j, k), ring_vertex(j, k + 1),
                                   ring_vertex(j + 1, k + 1));
      mesh->triangles.emplace_back(ring_vertex(j, k), ring_vertex(j + 1, k + 1),
                                   ring_vertex(j + 1, k));
    }
  }
  for (int k = 0; k < segments; ++k) {
    mesh->triangles.emplace_back(cap0, ring_vertex(0, k), ring_vertex(0, k + 1));
    mesh->triangles.emplace_back(cap0 + 1, ring_vertex(rings, k), ring_vertex(rings, k + 1));
  }
  OrientOutward(mesh, first_triangle, 0.5f * (p0 + p1));
}

// The default camera: at the world origin looking down +z, f = 500 px, 656 x 490.
Camera AxisCamera() { return Camera(); }

// A camera 2.5 m away on +z looking back at the origin, image y along world -y.
Camera FrontCamera(double focal_px = 800) {
  return MakeLookAtCamera("F", Eigen::Vector3d(0, 0, 2500), Eigen::Vector3d::Zero(),
                          Eigen::Vector3d(0, 1, 0), 656, 490, focal_px);
}

cv::Mat MaskOf(const cv::Mat& labels, int link = -2) {
  return link == -2 ? labels >= 0 : labels == link;
}

// Silhouette boundary pixels: in the mask, with a 4-neighbour outside it (or off the image).
std::vector<cv::Point> BoundaryPixels(const cv::Mat& mask) {
  std::vector<cv::Point> boundary;
  auto in = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < mask.cols && y < mask.rows && mask.at<uchar>(y, x) != 0;
  };
  for (int y = 0; y < mask.rows; ++y) {
    for (int x = 0; x < mask.cols; ++x) {
      if (in(x, y) && (!in(x - 1, y) || !in(x + 1, y) || !in(x, y - 1) || !in(x, y + 1))) {
        boundary.emplace_back(x, y);
      }
    }
  }
  return boundary;
}

// Exact Euclidean distance from a sub-pixel point to the nearest boundary pixel centre, via a
// distance transform (to find the nearest pixel cheaply) refined over a small window.
class BoundaryDistance {
 public:
  explicit BoundaryDistance(const cv::Mat& mask) {
    boundary_ = cv::Mat(mask.size(), CV_8U, cv::Scalar(255));
    for (const cv::Point& p : BoundaryPixels(mask)) boundary_.at<uchar>(p) = 0;
    count_ = static_cast<int>(BoundaryPixels(mask).size());
  }
  int count() const { return count_; }
  double operator()(double x, double y) const {
    double best = std::numeric_limits<double>::infinity();
    const int cx = static_cast<int>(std::lround(x));
    const int cy = static_cast<int>(std::lround(y));
    for (int yy = std::max(0, cy - 4); yy <= std::min(boundary_.rows - 1, cy + 4); ++yy) {
      for (int xx = std::max(0, cx - 4); xx <= std::min(boundary_.cols - 1, cx + 4); ++xx) {
        if (boundary_.at<uchar>(yy, xx) == 0) best = std::min(best, std::hypot(xx - x, yy - y));
      }
    }
    return best;
  }

 private:
  cv::Mat boundary_;
  int count_ = 0;
};

void ExpectValidFragments(const std::vector<Fragment>& fragments, const Camera& camera) {
  for (const Fragment& f : fragments) {
    ASSERT_TRUE(std::isfinite(f.x) && std::isfinite(f.y) && std::isfinite(f.theta));
    ASSERT_TRUE(camera.Inside(Eigen::Vector2d(f.x, f.y))) << f.x << ", " << f.y;
    ASSERT_GE(f.theta, 0.f);
    ASSERT_LT(f.theta, kPi);
  }
}

double AngleDiffModPi(double a, double b) {
  const double d = std::fmod(std::abs(a - b), kPi);
  return std::min(d, kPi - d);
}

Eigen::Vector2d ProjectOrDie(const Camera& camera, const Eigen::Vector3f& x) {
  Eigen::Vector2d uv;
  EXPECT_TRUE(camera.Project(x.cast<double>(), &uv));
  return uv;
}

// --- Mesh::BuildEdges ---------------------------------------------------------------------

TEST(BuildEdgesTest, ClosedCubeHasEighteenInteriorEdges) {
  Mesh mesh;
  AddCube(&mesh, Eigen::Vector3f(0, 0, 0), 1.f, 0);
  ASSERT_EQ(mesh.triangles.size(), 12u);
  mesh.BuildEdges();
  ASSERT_EQ(mesh.edges.size(), 18u);
  std::set<std::pair<int, int>> seen;
  for (const Mesh::Edge& e : mesh.edges) {
    EXPECT_TRUE(seen.insert({std::min(e.v0, e.v1), std::max(e.v0, e.v1)}).second)
        << "edge listed twice";
    ASSERT_GE(e.face0, 0);
    ASSERT_GE(e.face1, 0) << "a closed cube has no border edge";
    EXPECT_NE(e.face0, e.face1);
    for (int f : {e.face0, e.face1}) {
      const Eigen::Vector3i& t = mesh.triangles[f];
      EXPECT_TRUE((t.array() == e.v0).any() && (t.array() == e.v1).any())
          << "face " << f << " does not contain edge " << e.v0 << "-" << e.v1;
    }
  }
}

TEST(BuildEdgesTest, ClosedCylinderSatisfiesEuler) {
  Mesh mesh;
  AddCylinder(&mesh, Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(0, 0, 100), 10.f, 12, 3, 0, 0);
  mesh.BuildEdges();
  EXPECT_EQ(mesh.edges.size(), mesh.triangles.size() * 3 / 2);
  // V - E + F = 2 for a closed genus-0 surface.
  EXPECT_EQ(static_cast<int>(mesh.vertices.size()) - static_cast<int>(mesh.edges.size()) +
                static_cast<int>(mesh.triangles.size()),
            2);
  for (const Mesh::Edge& e : mesh.edges) EXPECT_GE(e.face1, 0);
}

TEST(BuildEdgesTest, BorderAndNonManifoldEdges) {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  mesh.vertex_link.assign(5, 0);
  mesh.triangles = {{0, 1, 2}};
  mesh.BuildEdges();
  ASSERT_EQ(mesh.edges.size(), 3u);
  for (const Mesh::Edge& e : mesh.edges) {
    EXPECT_EQ(e.face0, 0);
    EXPECT_EQ(e.face1, -1);
  }
  // Three triangles on edge 0-1: only the first two faces are kept.
  mesh.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  mesh.BuildEdges();
  EXPECT_EQ(mesh.edges.size(), 7u);
  int shared = 0;
  for (const Mesh::Edge& e : mesh.edges) {
    if (std::min(e.v0, e.v1) == 0 && std::max(e.v0, e.v1) == 1) {
      ++shared;
      EXPECT_EQ(e.face0, 0);
      EXPECT_EQ(e.face1, 1);
    } else {
      EXPECT_EQ(e.face1, -1);
    }
  }
  EXPECT_EQ(shared, 1);
}

TEST(BuildEdgesTest, RejectsOutOfRangeVertex) {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.vertex_link.assign(3, 0);
  mesh.triangles = {{0, 1, 3}};
  EXPECT_THROW(mesh.BuildEdges(), std::out_of_range);
}

// --- RasterizeMesh ------------------------------------------------------------------------

TEST(RasterizeMeshTest, FaceOnCubeCoversItsFrontFace) {
  Mesh mesh;
  AddCube(&mesh, Eigen::Vector3f(0, 0, 1000), 100.f, 5);
  const Camera camera = AxisCamera();
  for (int s : {1, 2}) {
    SCOPED_TRACE(s);
    RasterOptions options;
    options.scale_down = s;
    options.want_normals = true;
    const RenderBuffers out = RasterizeMesh(mesh, camera, options);
    ASSERT_EQ(out.depth.rows, 490 / s);
    ASSERT_EQ(out.depth.cols, 656 / s);
    ASSERT_EQ(out.labels.size(), out.depth.size());
    ASSERT_EQ(out.normals.size(), out.depth.size());
    // Front face z = 900: corners at (+-100, +-100, 900), in reduced pixels u' = (u+.5)/s - .5.
    const Eigen::Vector2d lo = ProjectOrDie(camera, Eigen::Vector3f(-100, -100, 900));
    const Eigen::Vector2d hi = ProjectOrDie(camera, Eigen::Vector3f(100, 100, 900));
    const double u0 = (lo.x() + 0.5) / s - 0.5, u1 = (hi.x() + 0.5) / s - 0.5;
    const double v0 = (lo.y() + 0.5) / s - 0.5, v1 = (hi.y() + 0.5) / s - 0.5;
    const cv::Rect box = cv::boundingRect(MaskOf(out.labels));
    EXPECT_NEAR(box.x, std::ceil(u0), 1.0);
    EXPECT_NEAR(box.x + box.width - 1, std::floor(u1), 1.0);
    EXPECT_NEAR(box.y, std::ceil(v0), 1.0);
    EXPECT_NEAR(box.y + box.height - 1, std::floor(v1), 1.0);
    int wrong = 0;
    for (int y = 0; y < out.depth.rows; ++y) {
      for (int x = 0; x < out.depth.cols; ++x) {
        const bool surely_in = x > u0 + 1 && x < u1 - 1 && y > v0 + 1 && y < v1 - 1;
        const bool surely_out = x < u0 - 1 || x > u1 + 1 || y < v0 - 1 || y > v1 + 1;
        const float d = out.depth.at<float>(y, x);
        const int label = out.labels.at<int>(y, x);
        if (surely_in) {
          wrong += !(std::abs(d - 900.f) < 1e-2f) || label != 5;
          const cv::Vec3f n = out.normals.at<cv::Vec3f>(y, x);
          wrong += std::abs(n[2] + 1.f) > 1e-4f;  // front face normal points at the camera
        } else if (surely_out) {
          wrong += !std::isinf(d) || label != -1;
        }
      }
    }
    EXPECT_EQ(wrong, 0);
  }
}

TEST(RasterizeMeshTest, OutputSizeRoundsDown) {
  Mesh mesh;
  AddCube(&mesh, Eigen::Vector3f(0, 0, 1000), 100.f, 0);
  RasterOptions options;
  options.scale_down = 4;
  const RenderBuffers out = RasterizeMesh(mesh, AxisCamera(), options);
  EXPECT_EQ(out.depth.rows, 122);
  EXPECT_EQ(out.depth.cols, 164);
  EXPECT_TRUE(out.normals.empty());
  options.scale_down = 0;
  EXPECT_THROW(RasterizeMesh(mesh, AxisCamera(), options), std::invalid_argument);
}

TEST(RasterizeMeshTest, NearerObjectOccludesFartherInEitherOrder) {
  for (bool near_first : {true, false}) {
    SCOPED_TRACE(near_first);
    Mesh mesh;
    if (near_first) AddCube(&mesh, Eigen::Vector3f(0, 0, 800), 50.f, 1);
    AddCube(&mesh, Eigen::Vector3f(0, 0, 1500), 300.f, 0);
    if (!near_first) AddCube(&mesh, Eigen::Vector3f(0, 0, 800), 50.f, 1);
    const RenderBuffers out = RasterizeMesh(mesh, AxisCamera(), RasterOptions());
    // Near cube front at z = 750 covers +-33 px around the centre; far front at z = 1200 covers
    // +-125 px.
    EXPECT_EQ(out.labels.at<int>(245, 328), 1);
    EXPECT_NEAR(out.depth.at<float>(245, 328), 750.f, 1e-2f);
    EXPECT_EQ(out.labels.at<int>(245, 328 + 80), 0);
    EXPECT_NEAR(out.depth.at<float>(245, 328 + 80), 1200.f, 1e-2f);
    EXPECT_EQ(out.labels.at<int>(245 - 100, 328), 0);
    // The near cube is not cut by the far one: its whole front square (~67 px wide) shows.
    EXPECT_NEAR(cv::countNonZero(MaskOf(out.labels, 1)), 66.7 * 66.7, 2 * 67 + 4);
  }
}

TEST(RasterizeMeshTest, LabelIsTheBarycentricNearestVertex) {
  Mesh mesh;
  mesh.vertices = {{-200, -150, 1000}, {250, -100, 1000}, {0, 200, 1000}};
  mesh.vertex_link = {4, 5, 6};
  mesh.triangles = {{0, 1, 2}};
  const Camera camera = AxisCamera();
  const RenderBuffers out = RasterizeMesh(mesh, camera, RasterOptions());
  Eigen::Vector2d p[3];
  for (int k = 0; k < 3; ++k) p[k] = ProjectOrDie(camera, mesh.vertices[k]);
  auto cross = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() * b.y() - a.y() * b.x();
  };
  const double area = cross(p[1] - p[0], p[2] - p[0]);
  int checked = 0, wrong = 0, seen[3] = {0, 0, 0};
  for (int y = 0; y < out.labels.rows; ++y) {
    for (int x = 0; x < out.labels.cols; ++x) {
      const int label = out.labels.at<int>(y, x);
      if (label < 0) continue;
      const Eigen::Vector2d q(x, y);
      const double w[3] = {cross(p[2] - p[1], q - p[1]) / area, cross(p[0] - p[2], q - p[2]) / area,
                           cross(p[1] - p[0], q - p[0]) / area};
      const int best = static_cast<int>(std::max_element(w, w + 3) - w);
      std::vector<double> sorted(w, w + 3);
      std::sort(sorted.begin(), sorted.end());
      if (sorted[2] - sorted[1] < 1e-6) continue;  // a tie: either label is right
      ++checked;
      ++seen[best];
      wrong += label != mesh.vertex_link[best];
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(checked, 10000);
  for (int k = 0; k < 3; ++k) EXPECT_GT(seen[k], 1000);
}

TEST(RasterizeMeshTest, SkipsTrianglesBehindTheCamera) {
  Mesh mesh;
  // Straddles the camera plane: only the far face (z = 150, all four corners in front) remains.
  AddCube(&mesh, Eigen::Vector3f(0, 0, 50), 100.f, 0);
  const RenderBuffers out = RasterizeMesh(mesh, AxisCamera(), RasterOptions());
  int drawn = 0, wrong = 0;
  for (int y = 0; y < out.depth.rows; ++y) {
    for (int x = 0; x < out.depth.cols; ++x) {
      const float d = out.depth.at<float>(y, x);
      if (std::isinf(d)) continue;
      ++drawn;
      wrong += std::abs(d - 150.f) > 1e-2f;
    }
  }
  EXPECT_GT(drawn, 1000);
  EXPECT_EQ(wrong, 0);

  mesh.BuildEdges();
  const std::vector<Fragment> fragments =
      SynthesizeContourFragments(mesh, AxisCamera(), ContourOptions());
  ExpectValidFragments(fragments, AxisCamera());
}

// --- SynthesizeContourFragments -----------------------------------------------------------

struct SideOnCylinder {
  Mesh mesh;
  Camera camera;
  Eigen::Vector2d a0, a1;  // projected axis end points
};

// A cylinder 600 mm long, radius 60, with its axis tilted in the image plane of FrontCamera.
SideOnCylinder MakeSideOnCylinder(int rings, int link0, int link1) {
  SideOnCylinder c;
  c.camera = FrontCamera();
  const Eigen::Vector3f dir = Eigen::Vector3f(1, 0.5f, 0).normalized();
  const Eigen::Vector3f p0 = -300.f * dir, p1 = 300.f * dir;
  AddCylinder(&c.mesh, p0, p1, 60.f, 24, rings, link0, link1);
  c.mesh.BuildEdges();
  c.a0 = ProjectOrDie(c.camera, p0);
  c.a1 = ProjectOrDie(c.camera, p1);
  return c;
}

// Position of a fragment along the projected axis: 0 at a0, 1 at a1.
double AxialPosition(const SideOnCylinder& c, const Fragment& f) {
  const Eigen::Vector2d d = c.a1 - c.a0;
  return (Eigen::Vector2d(f.x, f.y) - c.a0).dot(d) / d.squaredNorm();
}

TEST(ContourTest, SideOnCylinderFragmentsLieOnTheSilhouette) {
  for (bool distorted : {false, true}) {
    SCOPED_TRACE(distorted);
    SideOnCylinder c = MakeSideOnCylinder(4, 2, 2);
    if (distorted) {
      c.camera.kc << -0.25, 0.1, 0.001, -0.001, 0.0;
      c.camera.alpha_c = 0.001;
    }
    const std::vector<Fragment> fragments =
        SynthesizeContourFragments(c.mesh, c.camera, ContourOptions());
    ExpectValidFragments(fragments, c.camera);
    ASSERT_GT(fragments.size(), 200u);
    const cv::Mat mask = MaskOf(RasterizeMesh(c.mesh, c.camera, RasterOptions()).labels);
    const BoundaryDistance distance(mask);
    double worst = 0;
    for (const Fragment& f : fragments) {
      EXPECT_EQ(f.link, 2);
      worst = std::max(worst, distance(f.x, f.y));
    }
    EXPECT_LE(worst, 1.5);

    // Conversely the fragments cover the whole silhouette boundary.
    cv::Mat fragment_image(mask.size(), CV_8U, cv::Scalar(255));
    for (const Fragment& f : fragments) {
      fragment_image.at<uchar>(static_cast<int>(std::lround(f.y)),
                               static_cast<int>(std::lround(f.x))) = 0;
    }
    cv::Mat to_fragment;
    cv::distanceTransform(fragment_image, to_fragment, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    int uncovered = 0;
    const std::vector<cv::Point> boundary = BoundaryPixels(mask);
    for (const cv::Point& p : boundary) uncovered += to_fragment.at<float>(p) > 2.5f;
    EXPECT_LE(uncovered, static_cast<int>(boundary.size()) / 100) << boundary.size();
  }
}

TEST(ContourTest, LongSidesFollowTheProjectedAxis) {
  const SideOnCylinder c = MakeSideOnCylinder(4, 0, 0);
  ContourOptions options;
  const std::vector<Fragment> fragments = SynthesizeContourFragments(c.mesh, c.camera, options);
  const Eigen::Vector2d d = c.a1 - c.a0;
  const double axis_theta = std::atan2(d.y(), d.x());
  int sides = 0;
  for (const Fragment& f : fragments) {
    const double s = AxialPosition(c, f);
    if (s < 0.15 || s > 0.85) continue;
    ++sides;
    EXPECT_LT(AngleDiffModPi(f.theta, axis_theta), 0.01) << f.x << ", " << f.y;
  }
  // Two sides, each ~|d| * 0.7 px long, one fragment per 2 px.
  EXPECT_NEAR(sides, 2 * 0.7 * d.norm() / options.spacing_px, 6);

  // Halving the spacing doubles the density.
  options.spacing_px = 1.0;
  const size_t dense = SynthesizeContourFragments(c.mesh, c.camera, options).size();
  EXPECT_NEAR(static_cast<double>(dense) / fragments.size(), 2.0, 0.15);
}

TEST(ContourTest, BorderEdgesAreContours) {
  // An open square facing the camera: its four border edges are contours; the diagonal shared
  // by its two (same-facing) triangles is not.
  Mesh mesh;
  mesh.vertices = {{-100, -100, 1000}, {100, -100, 1000}, {100, 100, 1000}, {-100, 100, 1000}};
  mesh.vertex_link.assign(4, 0);
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  mesh.BuildEdges();
  const Camera camera = AxisCamera();
  ContourOptions options;
  options.occlusion_test = false;
  const std::vector<Fragment> fragments = SynthesizeContourFragments(mesh, camera, options);
  const Eigen::Vector2d lo = ProjectOrDie(camera, mesh.vertices[0]);
  const Eigen::Vector2d hi = ProjectOrDie(camera, mesh.vertices[2]);
  const double side = hi.x() - lo.x();  // 111 px
  int on_vertical = 0, on_horizontal = 0;
  for (const Fragment& f : fragments) {
    const bool vertical = std::abs(f.x - lo.x()) < 1e-3 || std::abs(f.x - hi.x()) < 1e-3;
    const bool horizontal = std::abs(f.y - lo.y()) < 1e-3 || std::abs(f.y - hi.y()) < 1e-3;
    ASSERT_TRUE(vertical || horizontal) << f.x << ", " << f.y;
    on_vertical += vertical;
    on_horizontal += horizontal;
    EXPECT_NEAR(AngleDiffModPi(f.theta, 0.0), vertical ? kPi / 2 : 0.0, 1e-5);
  }
  EXPECT_NEAR(on_vertical, 2 * side / options.spacing_px, 2);
  EXPECT_NEAR(on_horizontal, 2 * side / options.spacing_px, 2);
}

TEST(ContourTest, DeterministicAndEmptyEdgesRejected) {
  SideOnCylinder c = MakeSideOnCylinder(3, 0, 1);
  const std::vector<Fragment> a = SynthesizeContourFragments(c.mesh, c.camera, {});
  const std::vector<Fragment> b = SynthesizeContourFragments(c.mesh, c.camera, {});
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].x, b[i].x);
    EXPECT_EQ(a[i].y, b[i].y);
    EXPECT_EQ(a[i].theta, b[i].theta);
    EXPECT_EQ(a[i].link, b[i].link);
  }
  c.mesh.edges.clear();
  EXPECT_THROW(SynthesizeContourFragments(c.mesh, c.camera, {}), std::invalid_argument);
}

TEST(ContourTest, OccludedCylinderBehindBoxIsRemoved) {
  Mesh mesh;
  AddCube(&mesh, Eigen::Vector3f(0, 0, 500), 200.f, 0);  // front face 1800 mm from the camera
  AddCylinder(&mesh, Eigen::Vector3f(-150, 0, -500), Eigen::Vector3f(150, 0, -500), 40.f, 24, 4, 1,
              1);
  mesh.BuildEdges();
  const Camera camera = FrontCamera();
  ContourOptions options;
  options.occlusion_test = false;
  const std::vector<Fragment> all = SynthesizeContourFragments(mesh, camera, options);
  options.occlusion_test = true;
  const std::vector<Fragment> visible = SynthesizeContourFragments(mesh, camera, options);
  auto count = [](const std::vector<Fragment>& fragments, int link) {
    return std::count_if(fragments.begin(), fragments.end(),
                         [link](const Fragment& f) { return f.link == link; });
  };
  EXPECT_GT(count(all, 1), 100);
  EXPECT_EQ(count(visible, 1), 0);
  // The box's own silhouette is untouched by the test.
  EXPECT_EQ(count(visible, 0), count(all, 0));
  EXPECT_GT(count(visible, 0), 100);
}

TEST(ContourTest, PartlyOccludedCylinderKeepsOnlyItsVisiblePart) {
  Mesh box;
  AddCube(&box, Eigen::Vector3f(0, 0, 500), 200.f, 0);
  Mesh mesh = box;
  AddCylinder(&mesh, Eigen::Vector3f(0, 0, -500), Eigen::Vector3f(700, 0, -500), 40.f, 24, 8, 1, 1);
  mesh.BuildEdges();
  const Camera camera = FrontCamera();
  ContourOptions options;
  const std::vector<Fragment> visible = SynthesizeContourFragments(mesh, camera, options);
  const cv::Mat box_mask = MaskOf(RasterizeMesh(box, camera, RasterOptions()).labels);
  // Deeper than the 3x3 low-res neighbourhood (1.5 low-res pixels) plus a margin.
  const int margin = 2 * options.zbuffer_scale_down + 2;
  cv::Mat deep_inside;
  cv::erode(box_mask, deep_inside,
            cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)));
  int outside = 0, deep = 0;
  for (const Fragment& f : visible) {
    if (f.link != 1) continue;
    const cv::Point p(static_cast<int>(std::lround(f.x)), static_cast<int>(std::lround(f.y)));
    deep += deep_inside.at<uchar>(p) != 0;
    outside += box_mask.at<uchar>(p) == 0;
  }
  EXPECT_EQ(deep, 0);
  EXPECT_GT(outside, 100);
}

TEST(ContourTest, OcclusionTestKeepsALargeSurfacesOwnSilhouette) {
  // A torso-sized cylinder at HumanEva-like scale: just inside its rim the surface is already
  // well over the 30 mm tolerance nearer than the rim, which must not erase the rim itself.
  // Several viewpoints, because whether a low-res pixel centre falls just inside the rim
  // depends on where the rim crosses the pixel grid.
  Mesh mesh;
  AddCylinder(&mesh, Eigen::Vector3f(0, -300, 0), Eigen::Vector3f(0, 300, 0), 150.f, 32, 6, 0, 0);
  mesh.BuildEdges();
  for (int view = 0; view < 12; ++view) {
    SCOPED_TRACE(view);
    const double azimuth = 0.37 * view;
    const Eigen::Vector3d eye(3500 * std::sin(azimuth), 40.0 * (view - 6),
                              3500 * std::cos(azimuth));
    const Camera camera = MakeLookAtCamera("T", eye, Eigen::Vector3d(7.0 * view, 0, 0),
                                           Eigen::Vector3d(0.03 * view, 1, 0), 656, 490, 1000);
    ContourOptions options;
    options.occlusion_test = false;
    const size_t all = SynthesizeContourFragments(mesh, camera, options).size();
    options.occlusion_test = true;
    const size_t visible = SynthesizeContourFragments(mesh, camera, options).size();
    EXPECT_GT(all, 200u);
    EXPECT_EQ(visible, all);
  }
}

TEST(ContourTest, TwoLinksEachNearTheirOwnPart) {
  // A T: link 3 along x, link 7 hanging from its middle along -y, overlapping at the joint.
  Mesh parts[2];
  AddCylinder(&parts[0], Eigen::Vector3f(-300, 0, 0), Eigen::Vector3f(300, 0, 0), 50.f, 24, 6, 3,
              3);
  AddCylinder(&parts[1], Eigen::Vector3f(0, 40, 0), Eigen::Vector3f(0, -400, 0), 40.f, 24, 6, 7, 7);
  Mesh mesh;
  for (const Mesh& part : parts) {
    const int base = static_cast<int>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
    mesh.vertex_link.insert(mesh.vertex_link.end(), part.vertex_link.begin(),
                            part.vertex_link.end());
    for (const Eigen::Vector3i& t : part.triangles) {
      mesh.triangles.push_back(t + Eigen::Vector3i::Constant(base));
    }
  }
  mesh.BuildEdges();
  const Camera camera = FrontCamera();
  for (bool occlusion_test : {false, true}) {
    SCOPED_TRACE(occlusion_test);
    ContourOptions options;
    options.occlusion_test = occlusion_test;
    const std::vector<Fragment> fragments = SynthesizeContourFragments(mesh, camera, options);
    ExpectValidFragments(fragments, camera);
    int counts[2] = {0, 0};
    for (int part = 0; part < 2; ++part) {
      const int link = part == 0 ? 3 : 7;
      // Each fragment lies on the silhouette of the part that its label names.
      const BoundaryDistance distance(
          MaskOf(RasterizeMesh(parts[part], camera, RasterOptions()).labels));
      for (const Fragment& f : fragments) {
        if (f.link != link) continue;
        ++counts[part];
        EXPECT_LE(distance(f.x, f.y), 1.5) << "link " << link << " at " << f.x << ", " << f.y;
      }
    }
    EXPECT_GT(counts[0], 100);
    EXPECT_GT(counts[1], 100);
    EXPECT_EQ(counts[0] + counts[1], static_cast<int>(fragments.size()));
  }
}

TEST(ContourTest, LabelComesFromTheNearerEndVertex) {
  // One ring: every long side is a single edge from a link-0 vertex to a link-1 vertex.
  const SideOnCylinder c = MakeSideOnCylinder(1, 0, 1);
  const std::vector<Fragment> fragments =
      SynthesizeContourFragments(c.mesh, c.camera, ContourOptions());
  int checked = 0;
  for (const Fragment& f : fragments) {
    const double s = AxialPosition(c, f);
    if (std::abs(s - 0.5) < 0.02 || s < 0.1 || s > 0.9) continue;
    ++checked;
    EXPECT_EQ(f.link, s < 0.5 ? 0 : 1) << "s = " << s;
  }
  EXPECT_GT(checked, 100);
}

}  // namespace
}  // namespace mocap

#include "mocap/initialization.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "mocap/dataset.h"
#include "mocap/likelihood.h"
#include "mocap/observation.h"
#include "mocap/skeleton.h"
#include "mocap/tracker.h"

namespace mocap {

namespace {

constexpr double kDegree = M_PI / 180.0;
// The hull's centroid moving further than this over the first frames gives the walking direction.
constexpr double kMinMotionMm = 50;

double WrapAngle(double a) {
  a = std::fmod(a + M_PI, 2 * M_PI);
  if (a <= 0) a += 2 * M_PI;
  return a - M_PI;  // (-pi, pi]
}

// A voxel grid: occupancy and the world position of each cell's centre.
struct Grid {
  Eigen::Vector3d origin;  // centre of cell (0, 0, 0)
  double step = 0;
  int nx = 0, ny = 0, nz = 0;
  std::vector<unsigned char> occupied;
  int Index(int x, int y, int z) const { return (z * ny + y) * nx + x; }
  Eigen::Vector3d Centre(int x, int y, int z) const {
    return origin + step * Eigen::Vector3d(x, y, z);
  }
};

// Seen by at least two cameras and foreground in every one of them, except one when three or
// more see it: a hole in one view's foreground (hair against a dark wall, a face the colour of
// the background) must not carve the head away.
// Returns 0 (empty), 1 (occupied, one view missed) or 2 (occupied in every view).
int Occupied(const Eigen::Vector3d& p, const std::vector<Camera>& cameras,
             const std::vector<cv::Mat>& masks) {
  int seen = 0, missed = 0;
  for (size_t c = 0; c < cameras.size(); ++c) {
    Eigen::Vector2d uv;
    if (!cameras[c].Project(p, &uv) || !cameras[c].Inside(uv)) continue;
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= masks[c].cols || v >= masks[c].rows) continue;
    ++seen;
    if (masks[c].at<unsigned char>(v, u) == 0 && ++missed > 1) return 0;
  }
  if (seen - missed < 2 || (missed > 0 && seen < 3)) return 0;
  return missed == 0 ? 2 : 1;
}

void Carve(Grid* g, const std::vector<Camera>& cameras, const std::vector<cv::Mat>& masks) {
  g->occupied.assign(static_cast<size_t>(g->nx) * g->ny * g->nz, 0);
  for (int z = 0; z < g->nz; ++z) {
    for (int y = 0; y < g->ny; ++y) {
      for (int x = 0; x < g->nx; ++x) {
        g->occupied[g->Index(x, y, z)] =
            static_cast<unsigned char>(Occupied(g->Centre(x, y, z), cameras, masks));
      }
    }
  }
}

// Occupied cells closer than this belong to one blob: a foreground hole across the waist (a belt
// the colour of the wall) or a gap in a body model must not cut the legs off the person.
constexpr double kBlobGapMm = 100;

// The cells of the largest blob of occupied cells, cells within kBlobGapMm (in each axis) of
// each other connected.
std::vector<int> LargestBlob(const Grid& g) {
  const int r = std::max(1, static_cast<int>(std::ceil(kBlobGapMm / g.step)));
  std::vector<int> label(g.occupied.size(), -1);
  std::vector<int> best, current, stack;
  for (size_t start = 0; start < g.occupied.size(); ++start) {
    if (!g.occupied[start] || label[start] >= 0) continue;
    current.clear();
    stack.assign(1, static_cast<int>(start));
    label[start] = static_cast<int>(start);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      current.push_back(i);
      const int x = i % g.nx, y = (i / g.nx) % g.ny, z = i / (g.nx * g.ny);
      for (int dz = -r; dz <= r; ++dz) {
        for (int dy = -r; dy <= r; ++dy) {
          for (int dx = -r; dx <= r; ++dx) {
            const int X = x + dx, Y = y + dy, Z = z + dz;
            if (X < 0 || Y < 0 || Z < 0 || X >= g.nx || Y >= g.ny || Z >= g.nz) continue;
            const int j = g.Index(X, Y, Z);
            if (g.occupied[j] && label[j] < 0) {
              label[j] = static_cast<int>(start);
              stack.push_back(j);
            }
          }
        }
      }
    }
    if (current.size() > best.size()) best = current;
  }
  return best;
}

// The lowest and highest z of the posed surface (mm): what the silhouettes, and so the visual
// hull, see of the body's extent.
Eigen::Vector2d SurfaceExtent(const BodyModel& model, const State& x) {
  Mesh mesh;
  model.PoseMesh(x, &mesh);
  Eigen::Vector2d z(INFINITY, -INFINITY);
  for (const Eigen::Vector3f& v : mesh.vertices) {
    z.x() = std::min(z.x(), static_cast<double>(v.z()));
    z.y() = std::max(z.y(), static_cast<double>(v.z()));
  }
  return z;
}

// For every arm and leg of the model: the limb's poses of a coarse grid over the upper link's
// flexion and abduction and the lower link's hinge, each scored in one batch by the likelihood's
// per-link costs (the frame prepared); the cheapest replaces the limb of `x` when it costs less.
// Likelihoods without per-link costs leave `x` as it is.
State LimbGrid(Tracker* tracker, const State& x) {
  const BodyModel& model = tracker->model();
  if (!tracker->likelihood().decomposable()) return x;
  State out = x;
  struct Limb {
    const char *upper, *lower;
    double side;  // +1 left (abduction c > 0 is outwards), -1 right
    std::vector<double> flexion, abduction, hinge;  // degrees
  };
  const std::vector<double> arm_flex = {-40, 0, 40, 90}, arm_abd = {5, 40, 80},
                            arm_hinge = {10, 60, 110};
  const std::vector<double> leg_flex = {-20, 0, 25, 60, 90}, leg_abd = {0, 15},
                            leg_hinge = {5, 45, 90};
  const std::vector<Limb> limbs = {
      {"left_upper_arm", "left_lower_arm", 1, arm_flex, arm_abd, arm_hinge},
      {"right_upper_arm", "right_lower_arm", -1, arm_flex, arm_abd, arm_hinge},
      {"left_upper_leg", "left_lower_leg", 1, leg_flex, leg_abd, leg_hinge},
      {"right_upper_leg", "right_lower_leg", -1, leg_flex, leg_abd, leg_hinge}};
  for (const Limb& limb : limbs) {
    const int u = model.LinkIndex(limb.upper), l = model.LinkIndex(limb.lower);
    if (u < 0 || l < 0 || model.links()[u].dof_count != 3 || model.links()[l].dof_count != 1)
      continue;
    const int ou = model.links()[u].dof_offset, ol = model.links()[l].dof_offset;
    std::vector<State> poses = {out};
    for (double f : limb.flexion) {
      for (double a : limb.abduction) {
        for (double h : limb.hinge) {
          State p = out;
          p[ou] = 0;
          p[ou + 1] = f * kDegree;
          p[ou + 2] = limb.side * a * kDegree;
          p[ol] = h * kDegree;
          model.ReflectIntoLimits(&p);
          poses.push_back(p);
        }
      }
    }
    CostBatch b;
    tracker->likelihood().Evaluate(poses, &b);
    if (b.link.cols() <= std::max(u, l)) return out;
    size_t best = 0;
    for (size_t i = 1; i < poses.size(); ++i) {
      if (b.link(i, u) + b.link(i, l) < b.link(best, u) + b.link(best, l)) best = i;
    }
    out = poses[best];
  }
  return out;
}

void CheckAutoOptions(const AutoStartOptions& o) {
  for (const std::string& t : o.templates) {
    if (std::find(kPostureTemplates.begin(), kPostureTemplates.end(), t) == kPostureTemplates.end())
      throw std::invalid_argument("unknown posture template \"" + t + "\"");
  }
}

}  // namespace

const std::vector<std::string> kPostureTemplates = {"standing", "walking", "arms_out", "seated"};

StartOptions ReadStartOptions(const ConfigNode& block) {
  StartOptions s;
  ConfigReader r(block);
  const bool has_pose = r.Has("pose");
  s.method_given = r.Has("method");
  const std::string method =
      r.Choice("method", has_pose ? "pose" : "truth", {"truth", "pose", "auto"});
  s.method = method == "pose"   ? StartMethod::kPose
             : method == "auto" ? StartMethod::kAuto
                                : StartMethod::kTruth;
  const ConfigNode pose = r.Child("pose");
  if (has_pose && !pose.json().is_object()) {
    pose.Fail("must be an object of named links, e.g. {\"torso\": [0, 0, 930, 0, 0, 0]}");
  }
  if (s.method == StartMethod::kPose && !has_pose) {
    throw ConfigError(block.pointer() + "/pose",
                      "missing key (method \"pose\" starts from it: named links, degrees and mm)");
  }
  s.pose = pose.json();
  ConfigReader a(r.Child("auto"));
  AutoStartOptions& o = s.automatic;
  o.frames = a.Int("frames", o.frames, 1, 1000);
  if (a.Has("templates")) {
    const ConfigNode t = a.Require("templates");
    if (!t.json().is_array() || t.json().empty()) t.Fail("must be a non-empty array of names");
    o.templates.clear();
    for (size_t i = 0; i < t.json().size(); ++i) {
      const Json& name = t.json()[i];
      const std::string where = t.pointer() + "/" + std::to_string(i);
      std::string list;
      for (const auto& n : kPostureTemplates) list += " " + n;
      if (!name.is_string() || std::find(kPostureTemplates.begin(), kPostureTemplates.end(),
                                         name.get<std::string>()) == kPostureTemplates.end()) {
        throw ConfigError(where, "must be one of" + list + ", got " + name.dump());
      }
      o.templates.push_back(name.get<std::string>());
    }
  }
  o.searched = a.Int("searched", o.searched, 1, 100);
  o.passes = a.Int("passes", o.passes, 0, 100);
  o.voxel_mm = a.Double("voxel_mm", o.voxel_mm, 5, 200);
  o.area_mm = a.Double("area_mm", o.area_mm, 500, 50000);
  o.max_height_mm = a.Double("max_height_mm", o.max_height_mm, 500, 5000);
  o.estimate_dimensions = a.Bool("estimate_dimensions", o.estimate_dimensions);
  a.Finish();
  ConfigReader g(r.Child("girth"));
  s.girth.fit = g.Bool("fit", s.girth.fit);
  s.girth.min = g.Double("min", s.girth.min, 0.5, 2.0);
  s.girth.max = g.Double("max", s.girth.max, 0.5, 2.0);
  s.girth.step = g.Double("step", s.girth.step, 0.005, 1.0);
  if (s.girth.max < s.girth.min) {
    throw ConfigError(block.pointer() + "/girth/max", "must be >= min");
  }
  g.Finish();
  r.Finish();
  return s;
}

State StateFromNamedLinks(const Json& links, const BodyModel& model, const std::string& where) {
  if (!links.is_object()) throw ConfigError(where, "must be an object of named links");
  State x = model.DefaultPose();
  for (const auto& [name, values] : links.items()) {
    const int link = model.LinkIndex(name);
    const std::string at = where + "/" + name;
    if (link < 0) {
      std::string names;
      for (const auto& l : model.links()) names += " " + l.name;
      throw ConfigError(at, "the model has no such link (links:" + names + ")");
    }
    const LinkInfo& info = model.links()[link];
    if (!values.is_array() || static_cast<int>(values.size()) != info.dof_count) {
      throw ConfigError(at, "expected " + std::to_string(info.dof_count) +
                                " numbers (degrees; the torso's first three in mm)");
    }
    for (int k = 0; k < info.dof_count; ++k) {
      if (!values[k].is_number() || !std::isfinite(values[k].get<double>())) {
        throw ConfigError(at + "/" + std::to_string(k), "must be a finite number");
      }
      const int i = info.dof_offset + k;
      const double v = values[k].get<double>();
      x[i] = model.dof_kinds()[i] == DofKind::kTranslation ? v : v * kDegree;
    }
  }
  return x;
}

StartMethod ResolveStartMethod(const StartOptions& start, const SequenceReader& sequence) {
  if (start.method != StartMethod::kTruth || sequence.has_ground_truth()) return start.method;
  const std::string hint =
      std::string(start.method_given ? " (/start/method is \"truth\")" : "") +
      ": give a starting pose in /start/pose (named links, degrees and mm) or set /start/method "
      "to \"auto\" (initialisation from the silhouettes)";
  if (sequence.header().extra.contains("humaneva")) {
    try {
      RequireGroundTruth(sequence, false);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(e.what() + hint);
    }
  }
  throw std::runtime_error(sequence.dir() +
                           ": no ground truth (ground_truth/endpoints.csv) to start from" + hint);
}

State PostureTemplate(const BodyModel& model, const std::string& name) {
  // Degrees over the default pose; a link the model lacks is skipped. Euler blocks are (a about
  // z, b about x: forward flexion of arms and hips, c about y: abduction, + for the left side).
  Json links;
  if (name == "standing") {
    links = Json::object();
  } else if (name == "walking") {
    links = {{"left_upper_leg", {0, 20, 0}},   {"right_upper_leg", {0, -15, 0}},
             {"left_lower_leg", {5}},          {"right_lower_leg", {25}},
             {"left_upper_arm", {0, -15, 10}}, {"right_upper_arm", {0, 15, -10}},
             {"left_lower_arm", {20}},         {"right_lower_arm", {20}}};
  } else if (name == "arms_out") {
    links = {{"left_upper_arm", {0, 0, 80}},
             {"right_upper_arm", {0, 0, -80}},
             {"left_lower_arm", {5}},
             {"right_lower_arm", {5}}};
  } else if (name == "seated") {
    links = {{"left_upper_leg", {0, 90, 0}},  {"right_upper_leg", {0, 90, 0}},
             {"left_lower_leg", {90}},        {"right_lower_leg", {90}},
             {"left_upper_arm", {0, 15, 10}}, {"right_upper_arm", {0, 15, -10}},
             {"left_lower_arm", {60}},        {"right_lower_arm", {60}}};
  } else {
    throw std::invalid_argument("unknown posture template \"" + name + "\"");
  }
  Json present = Json::object();
  for (const auto& [link, v] : links.items()) {
    if (model.LinkIndex(link) >= 0) present[link] = v;
  }
  State x = StateFromNamedLinks(present, model, "posture template " + name);
  // Feet on the floor: the surface's lowest point at z = 0.
  x[2] -= SurfaceExtent(model, x).x();
  return x;
}

Eigen::Vector3d RigCentre(const std::vector<Camera>& cameras) {
  // Minimises sum_c |(I - d d^T)(p - C)|^2 over p: the point nearest every optical axis.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Camera& cam : cameras) {
    const Eigen::Vector3d d = cam.R.transpose().col(2).normalized();  // the optical axis in world
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * cam.Center();
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  if (cameras.size() >= 2 && std::abs(a.determinant()) > 1e-9) centre = a.ldlt().solve(b);
  centre.z() = 0;
  return centre;
}

VisualHull CarveVisualHull(const std::vector<Camera>& cameras,
                           const std::vector<cv::Mat>& foregrounds,
                           const AutoStartOptions& options) {
  if (cameras.size() != foregrounds.size() || cameras.size() < 2) {
    throw std::invalid_argument("CarveVisualHull: needs one foreground per camera, >= 2 cameras");
  }
  for (size_t c = 0; c < cameras.size(); ++c) {
    if (foregrounds[c].type() != CV_8U || foregrounds[c].cols != cameras[c].width ||
        foregrounds[c].rows != cameras[c].height) {
      throw std::invalid_argument("CarveVisualHull: foreground of camera " + cameras[c].name +
                                  " is not CV_8U of the camera's size");
    }
  }
  const Eigen::Vector3d centre = RigCentre(cameras);
  // Coarse: 4 x the voxel, against foregrounds dilated by the coarse voxel's half diagonal as the
  // nearest camera sees it, so that no cell the person touches is carved away.
  const double coarse = 4 * options.voxel_mm;
  std::vector<cv::Mat> dilated(cameras.size());
  for (size_t c = 0; c < cameras.size(); ++c) {
    const double distance =
        std::max(1000.0, (cameras[c].Center() - centre).norm() - options.area_mm);
    const int r = std::clamp(
        static_cast<int>(std::ceil(cameras[c].fc.maxCoeff() * coarse * 0.87 / distance)), 1, 60);
    cv::dilate(foregrounds[c], dilated[c],
               cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
  }
  Grid g;
  g.step = coarse;
  g.nx = g.ny = static_cast<int>(std::ceil(2 * options.area_mm / coarse));
  g.nz = static_cast<int>(std::ceil(options.max_height_mm / coarse));
  g.origin = centre + Eigen::Vector3d(-options.area_mm + coarse / 2, -options.area_mm + coarse / 2,
                                      coarse / 2);
  Carve(&g, cameras, dilated);
  const std::vector<int> blob = LargestBlob(g);
  VisualHull hull;
  hull.voxel_mm = options.voxel_mm;
  if (blob.empty()) return hull;
  // Fine: the coarse blob's box, one coarse cell wider, against the foregrounds themselves.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (int i : blob) {
    const Eigen::Vector3d p = g.Centre(i % g.nx, (i / g.nx) % g.ny, i / (g.nx * g.ny));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo -= Eigen::Vector3d::Constant(coarse);
  hi += Eigen::Vector3d::Constant(coarse);
  lo.z() = std::max(lo.z(), 0.0);
  hi.z() = std::min(hi.z(), options.max_height_mm);
  Grid f;
  f.step = options.voxel_mm;
  f.origin = lo + Eigen::Vector3d::Constant(f.step / 2);
  f.nx = static_cast<int>(std::ceil((hi.x() - lo.x()) / f.step));
  f.ny = static_cast<int>(std::ceil((hi.y() - lo.y()) / f.step));
  f.nz = static_cast<int>(std::ceil((hi.z() - lo.z()) / f.step));
  Carve(&f, cameras, foregrounds);
  for (int i : LargestBlob(f)) {
    hull.voxels.push_back(f.Centre(i % f.nx, (i / f.nx) % f.ny, i / (f.nx * f.ny)));
    hull.unanimous.push_back(f.occupied[i] == 2);
  }
  if (hull.voxels.empty()) return hull;
  // The extent in z to a millimetre, not a voxel: from the top (bottom) cells' centres, the
  // highest (lowest) occupied point of their vertical lines, by bisection within a voxel.
  double top = -INFINITY, bottom = INFINITY;
  for (const auto& v : hull.voxels) {
    top = std::max(top, v.z());
    bottom = std::min(bottom, v.z());
  }
  auto bisect = [&](const Eigen::Vector3d& inside, double outside_z) {
    double in = inside.z(), out = outside_z;
    for (int k = 0; k < 10; ++k) {
      const double mid = 0.5 * (in + out);
      if (Occupied({inside.x(), inside.y(), mid}, cameras, foregrounds) != 0) {
        in = mid;
      } else {
        out = mid;
      }
    }
    return in;
  };
  hull.top_mm = top;
  hull.bottom_mm = bottom;
  for (const auto& v : hull.voxels) {
    if (v.z() == top) hull.top_mm = std::max(hull.top_mm, bisect(v, top + f.step));
    if (v.z() == bottom) {
      hull.bottom_mm = std::min(hull.bottom_mm, bisect(v, std::max(0.0, bottom - f.step)));
    }
  }
  return hull;
}

SubjectEstimate EstimateSubject(const std::vector<VisualHull>& hulls, const std::string& where) {
  if (hulls.empty()) throw std::invalid_argument("EstimateSubject: no hulls");
  for (size_t k = 0; k < hulls.size(); ++k) {
    if (hulls[k].voxels.size() < 8) {
      throw std::runtime_error(where + ": the silhouettes of frame " + std::to_string(k) +
                               " of the initialisation intersect in no volume (" +
                               std::to_string(hulls[k].voxels.size()) +
                               " voxels): is the person in every view, the background right "
                               "and the calibration's world z = 0 the floor?");
    }
  }
  auto centroid = [](const VisualHull& h) {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (const auto& v : h.voxels) s += v;
    return Eigen::Vector3d(s / static_cast<double>(h.voxels.size()));
  };
  SubjectEstimate e;
  const VisualHull& h0 = hulls[0];
  e.voxels = static_cast<int>(h0.voxels.size());
  e.position = centroid(h0).head<2>();
  // The body's extent in z, median over the frames; the feet are where the hull ends below.
  std::vector<double> heights, bottoms;
  for (const auto& h : hulls) {
    heights.push_back(h.top_mm - h.bottom_mm);
    bottoms.push_back(h.bottom_mm);
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  e.height_mm = median(heights);
  e.floor_mm = median(bottoms);
  // The shoulders' principal axis: the horizontal spread of the chest band is widest from one
  // shoulder to the other, so the person faces one of its two normals.
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int n = 0;
  // Only cells every view agrees on: the ones a single view let in widen the cross-section
  // along that view's direction.
  auto in_band = [&](size_t i) {
    const double z = h0.voxels[i].z() - h0.bottom_mm;
    return z >= 0.6 * e.height_mm && z <= 0.85 * e.height_mm &&
           (h0.unanimous.empty() || h0.unanimous[i]);
  };
  for (size_t i = 0; i < h0.voxels.size(); ++i) {
    if (!in_band(i)) continue;
    mean += h0.voxels[i].head<2>();
    ++n;
  }
  std::vector<double> headings;
  // Torso rotation a faces (-sin a, cos a): a = atan2(-fx, fy) for the facing direction f.
  auto heading_of = [](const Eigen::Vector2d& f) { return std::atan2(-f.x(), f.y()); };
  if (hulls.size() > 1) {
    const Eigen::Vector2d d = centroid(hulls.back()).head<2>() - e.position;
    if (d.norm() > kMinMotionMm) {  // walking forward
      e.motion_heading = heading_of(d);
      headings.push_back(*e.motion_heading);
    }
  }
  if (n >= 4) {
    mean /= n;
    for (size_t i = 0; i < h0.voxels.size(); ++i) {
      if (!in_band(i)) continue;
      const Eigen::Vector2d q = h0.voxels[i].head<2>() - mean;
      cov += q * q.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    const Eigen::Vector2d across = eig.eigenvectors().col(1);  // the largest eigenvalue's
    const Eigen::Vector2d facing(-across.y(), across.x());
    for (const Eigen::Vector2d& f :
         {facing, Eigen::Vector2d(-facing), across, Eigen::Vector2d(-across)})
      headings.push_back(heading_of(f));
  } else {
    for (int k = 0; k < 4; ++k) headings.push_back(k * M_PI / 2);
  }
  for (double a : headings) {
    a = WrapAngle(a);
    bool near = false;
    for (double b : e.headings) near = near || std::abs(WrapAngle(a - b)) < 20 * kDegree;
    if (!near) e.headings.push_back(a);
  }
  return e;
}

double StandingHeight(const BodyModel& model) {
  const Eigen::Vector2d z = SurfaceExtent(model, model.DefaultPose());
  return z.y() - z.x();
}

Json ScaledDimensionOptions(const Json& options, const BodyModel& model, double height_mm,
                            std::string* why) {
  const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(&model);
  if (skeleton == nullptr) {
    if (why) *why = "the model is not built on the shared skeleton; its dimensions are kept";
    return options;
  }
  const Json lengths = skeleton->dimensions().MeasuredToJson();
  for (auto it = lengths.begin(); it != lengths.end(); ++it) {
    if (options.is_object() && options.contains(it.key())) {
      if (why) *why = "the model's options give " + it.key() + "; its dimensions are kept";
      return options;
    }
  }
  const double scale = height_mm / StandingHeight(model);
  Json out = options.is_object() ? options : Json::object();
  for (auto it = lengths.begin(); it != lengths.end(); ++it) {
    out[it.key()] = it.value().get<double>() * scale;
  }
  if (why) {
    char buf[160];
    std::snprintf(buf, sizeof(buf),
                  "body dimensions scaled by %.3f: the visual hull is %.0f mm tall, the model "
                  "%.0f mm",
                  scale, height_mm, StandingHeight(model));
    *why = buf;
  }
  return out;
}

std::vector<cv::Mat> HullForegrounds(const std::vector<cv::Mat>& images,
                                     const std::vector<cv::Mat>& backgrounds,
                                     const std::vector<cv::Mat>& masks) {
  std::vector<cv::Mat> out(images.size());
  for (size_t c = 0; c < images.size(); ++c) {
    out[c] = ExtractForeground(images[c], backgrounds[c], ForegroundOptions{},
                               c < masks.size() ? masks[c] : cv::Mat());
  }
  return out;
}

SubjectEstimate EstimateSubject(const SequenceReader& sequence, int first,
                                const std::vector<cv::Mat>& backgrounds,
                                const std::vector<cv::Mat>& masks,
                                const AutoStartOptions& options) {
  CheckAutoOptions(options);
  std::vector<VisualHull> hulls;
  const int last = std::min(sequence.header().frame_count, first + options.frames);
  for (int f = first; f < last; ++f) {
    hulls.push_back(CarveVisualHull(
        sequence.cameras(), HullForegrounds(sequence.Images(f), backgrounds, masks), options));
  }
  return EstimateSubject(hulls, sequence.dir() + " (from frame " + std::to_string(first) + ")");
}

State AutoStartState(Tracker* tracker, const SequenceReader& sequence, int first,
                     const SubjectEstimate& subject, const AutoStartOptions& options,
                     std::string* description) {
  CheckAutoOptions(options);
  const BodyModel& model = tracker->model();
  struct Candidate {
    State x;
    std::string name;
    double heading = 0;
    double cost = 0;
  };
  // Each heading also 20 degrees either way: a visual hull from few views pulls the shoulders'
  // axis towards the viewing directions.
  std::vector<double> headings;
  for (double a : subject.headings) {
    for (double d : {0.0, -20 * kDegree, 20 * kDegree}) headings.push_back(WrapAngle(a + d));
  }
  // Silhouettes hardly tell front from back; a person who moves over the first frames walks
  // forwards, so headings against the motion are dropped.
  if (subject.motion_heading) {
    std::vector<double> kept;
    for (double a : headings) {
      if (std::abs(WrapAngle(a - *subject.motion_heading)) <= 100 * kDegree) kept.push_back(a);
    }
    headings = kept;
  }
  std::vector<Candidate> candidates;
  for (const std::string& t : options.templates) {
    const State base = PostureTemplate(model, t);
    for (double a : headings) {
      Candidate c{base, t, a, 0};
      c.x[0] = subject.position.x();
      c.x[1] = subject.position.y();
      c.x[2] += subject.floor_mm;
      c.x[3] = a;
      candidates.push_back(std::move(c));
    }
  }
  // Score every candidate on the first frame (prepared around the standing one), then search
  // the best few with the run's stages and keep the cheapest estimate.
  const std::vector<cv::Mat> images = sequence.Images(first);
  tracker->Start(candidates[0].x, "the automatic initialisation's first candidate");
  tracker->PrepareFrame(first, images);
  std::vector<State> poses;
  for (const auto& c : candidates) poses.push_back(c.x);
  CostBatch costs;
  tracker->likelihood().Evaluate(poses, &costs);
  for (size_t i = 0; i < candidates.size(); ++i) candidates[i].cost = costs.total[i];
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.cost < b.cost; });
  const size_t searched = std::min<size_t>(options.searched, candidates.size());
  size_t best = 0;
  double best_cost = INFINITY;
  std::vector<State> results;
  for (size_t i = 0; i < searched; ++i) {
    tracker->Start(candidates[i].x,
                   "the automatic initialisation's candidate " + candidates[i].name);
    const FrameEstimate e = tracker->Track(first, images);
    CostBatch b;
    tracker->likelihood().Evaluate({e.estimate}, &b);
    results.push_back(e.estimate);
    if (b.total[0] < best_cost) {
      best_cost = b.total[0];
      best = i;
    }
  }
  // Each limb on its own (the decomposed likelihood's per-link costs, paper Eq. 7): arm and leg
  // poses from a coarse grid, kept where the limb's links cost less than the winner's, so that
  // a limb far from every template is not left to the search.
  State start = LimbGrid(tracker, results[best]);
  {
    CostBatch b;
    tracker->likelihood().Evaluate({start}, &b);
    if (b.total[0] < best_cost) {
      best_cost = b.total[0];
    } else {
      start = results[best];
    }
  }
  // Polish the winner: the first frame searched again from its own estimate, a few times, so
  // that limbs the template had wrong converge before the motion starts.
  for (int pass = 0; pass < options.passes; ++pass) {
    tracker->Start(start, "the automatic initialisation's estimate");
    const FrameEstimate e = tracker->Track(first, images);
    CostBatch b;
    tracker->likelihood().Evaluate({e.estimate}, &b);
    if (b.total[0] < best_cost) {
      best_cost = b.total[0];
      start = e.estimate;
    }
  }
  if (description != nullptr) {
    char buf[256];
    std::snprintf(buf, sizeof(buf),
                  "automatic initialisation: %s facing %.0f deg at (%.0f, %.0f) mm, hull %.0f mm "
                  "tall; cost %.3f before and %.3f after the search (%zu of %zu candidates "
                  "searched)",
                  candidates[best].name.c_str(), candidates[best].heading / kDegree,
                  subject.position.x(), subject.position.y(), subject.height_mm,
                  candidates[best].cost, best_cost, searched, candidates.size());
    *description = buf;
  }
  return start;
}

Json GirthModelOptions(const Json& model_options, double girth,
                       const std::function<void(const Json&)>& build) {
  if (model_options.contains("girth")) {
    throw ConfigError("/start/girth/fit", "the model's options already give a girth (" +
                                              model_options["girth"].dump() + ")");
  }
  Json o = model_options;
  o["girth"] = girth;
  try {
    build(o);
  } catch (const ConfigError& e) {
    throw ConfigError("/start/girth/fit",
                      std::string("the model cannot change its girth: ") + e.what());
  }
  return o;
}

Json FitGirth(const std::function<std::unique_ptr<Tracker>(const Json&)>& make_tracker,
              const Json& model_options, const SequenceReader& sequence, int first,
              const std::vector<cv::Mat>& backgrounds, const std::vector<cv::Mat>& masks,
              const State& start, const GirthFitOptions& options, std::string* description) {
  const std::vector<cv::Mat> images = sequence.Images(first);
  const int n = 1 + static_cast<int>(std::floor((options.max - options.min) / options.step + 1e-9));
  std::vector<double> girths, costs;
  for (int i = 0; i < n; ++i) {
    const double g = options.min + i * options.step;
    std::unique_ptr<Tracker> tracker;
    GirthModelOptions(model_options, g, [&](const Json& o) { tracker = make_tracker(o); });
    tracker->StartSequence(sequence.cameras(), backgrounds, masks);
    tracker->Start(start, "the girth fit's start");
    tracker->PrepareFrame(first, images);
    CostBatch b;
    tracker->likelihood().Evaluate({start}, &b);
    girths.push_back(g);
    costs.push_back(b.total[0]);
  }
  const int best = static_cast<int>(std::min_element(costs.begin(), costs.end()) - costs.begin());
  double girth = girths[best];
  // The vertex of the parabola through the cheapest and its neighbours (when it is inside).
  if (best > 0 && best + 1 < n) {
    const double a = costs[best - 1], b = costs[best], c = costs[best + 1];
    const double curvature = a - 2 * b + c;
    if (curvature > 0) girth += 0.5 * options.step * (a - c) / curvature;
  }
  Json out = model_options;
  out["girth"] = girth;  // GirthModelOptions accepted the options with a girth above
  if (description) {
    std::ostringstream d;
    d << "girth " << std::fixed << std::setprecision(3) << girth
      << " (psi of the start pose on frame " << first << ":";
    for (int i = 0; i < n; ++i) {
      d << " " << std::setprecision(2) << girths[i] << " " << std::setprecision(4) << costs[i];
    }
    d << ")";
    if (best == 0 || best + 1 == n) {
      d << "; the cheapest is at the range's " << (best == 0 ? "lower" : "upper")
        << " end: widen /start/girth/" << (best == 0 ? "min" : "max");
    }
    *description = d.str();
  }
  return out;
}

}  // namespace mocap

// Tracked motion out: BVH, joints CSV, TRC, drawings and the overlay video (motion_export.h).
#include "mocap/motion_export.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <stdexcept>

#include "mocap/dataset.h"
#include "mocap/io.h"
#include "mocap/overlay.h"
#include "mocap/render.h"
#include "mocap/skeleton.h"
#include "mocap/tracker.h"

namespace mocap {

namespace fs = std::filesystem;

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

std::string Fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  // "-0.000" and "0.000" are the same number; print it once.
  if (std::string(buf).find_first_not_of("-0.") == std::string::npos && buf[0] == '-') {
    return std::string(buf + 1);
  }
  return buf;
}

// World axes -> BVH file axes: the inverse of BvhFrameConvention's default (bvh.h).
const Eigen::Matrix3d& FileFromWorld() {
  static const Eigen::Matrix3d a = BvhFrameConvention().axes.transpose();
  return a;
}

// R = Rz(a) Rx(b) Ry(c), with a well-defined answer at cos b = 0 (c = 0 there), where
// MatrixToEulerZXY's atan2(0, 0) would lose the rotation.
Eigen::Vector3d EulerZXY(const Eigen::Matrix3d& r) {
  const double sb = std::max(-1.0, std::min(1.0, r(2, 1)));
  const double b = std::asin(sb);
  if (std::hypot(r(0, 1), r(1, 1)) < 1e-9) return {std::atan2(r(1, 0), r(0, 0)), b, 0.0};
  return MatrixToEulerZXY(r);
}

// The link tree as BVH writes it: each link's local transform (in its parent's frame).
std::vector<Eigen::Isometry3d> LocalTransforms(const BodyModel& model, const State& x) {
  const auto global = model.ForwardKinematics(x);
  std::vector<Eigen::Isometry3d> local(global.size());
  for (size_t i = 0; i < global.size(); ++i) {
    const int p = model.links()[i].parent;
    local[i] = p < 0 ? global[i] : global[p].inverse() * global[i];
  }
  return local;
}

// What stands at each endpoint in the exported hierarchy, and each leaf's End Site (link frame,
// mm; NaN when the link gets none).
struct ExportLayout {
  std::vector<Eigen::Vector3d> offsets;   // per link, in the parent's frame (rest pose)
  std::vector<Eigen::Vector3d> end_site;  // per link
  EndpointJointMap endpoint_map;
};

ExportLayout Layout(const BodyModel& model) {
  const auto& links = model.links();
  const int n = static_cast<int>(links.size());
  const State rest = State::Zero(model.StateSize());
  const auto local = LocalTransforms(model, rest);
  const auto global = model.ForwardKinematics(rest);
  const Endpoints endpoints = model.ComputeEndpoints(rest);
  ExportLayout layout;
  layout.end_site.assign(n, Eigen::Vector3d::Constant(std::nan("")));
  for (int i = 0; i < n; ++i) layout.offsets.push_back(local[i].translation());
  std::vector<bool> leaf(n, true);
  for (int i = 0; i < n; ++i) {
    if (links[i].parent >= 0) leaf[links[i].parent] = false;
  }
  // Endpoints in their link's frame.
  std::vector<Eigen::Vector3d> q(kNumEndpoints);
  for (int e = 0; e < kNumEndpoints; ++e) {
    q[e] = global[model.EndpointLink(e)].inverse() * Eigen::Vector3d(endpoints.col(e));
  }
  // A leaf's End Site: its farthest endpoint, or the skeleton's link end.
  const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(&model);
  for (int i = 0; i < n; ++i) {
    if (!leaf[i]) continue;
    double best = 1e-6;
    for (int e = 0; e < kNumEndpoints; ++e) {
      if (model.EndpointLink(e) == i && q[e].allFinite() && q[e].norm() > best) {
        best = q[e].norm();
        layout.end_site[i] = q[e];
      }
    }
    if (!layout.end_site[i].allFinite() && skeleton != nullptr) {
      layout.end_site[i] = skeleton->LinkAxis(i) * skeleton->LinkLength(i);
    }
  }
  for (int e = 0; e < kNumEndpoints; ++e) {
    const int l = model.EndpointLink(e);
    if (!q[e].allFinite()) continue;
    std::string joint;
    if (q[e].norm() < 1e-6) joint = links[l].name;
    for (int c = 0; c < n && joint.empty(); ++c) {
      if (links[c].parent == l && (layout.offsets[c] - q[e]).norm() < 1e-6) joint = links[c].name;
    }
    if (joint.empty() && layout.end_site[l].allFinite() &&
        (layout.end_site[l] - q[e]).norm() < 1e-6) {
      joint = links[l].name + "_End";
    }
    if (!joint.empty()) layout.endpoint_map[EndpointName(e)] = joint;
  }
  return layout;
}

std::string Vec(const Eigen::Vector3d& v) {
  return Fixed(v.x(), 6) + " " + Fixed(v.y(), 6) + " " + Fixed(v.z(), 6);
}

void CheckMotion(const Motion& m) {
  if (!m.model) throw std::invalid_argument("motion export: no body model");
  if (m.frames.size() != m.states.size()) {
    throw std::invalid_argument("motion export: " + std::to_string(m.frames.size()) +
                                " frame numbers for " + std::to_string(m.states.size()) +
                                " states");
  }
  if (!(m.fps > 0)) throw std::invalid_argument("motion export: fps must be > 0");
  for (size_t k = 0; k < m.states.size(); ++k) {
    if (m.states[k].size() != m.model->StateSize()) {
      throw std::invalid_argument("motion export: frame " + std::to_string(m.frames[k]) + ": " +
                                  std::to_string(m.states[k].size()) +
                                  " coordinates, the model has " +
                                  std::to_string(m.model->StateSize()));
    }
  }
}

double TimeOf(const Motion& m, size_t k) { return (m.frames[k] - m.frames.front()) / m.fps; }

}  // namespace

std::array<Eigen::Vector3d, kNumJoints> VirtualJoints(const Endpoints& e) {
  auto p = [&](int i) { return Eigen::Vector3d(e.col(i)); };
  auto pair = [&](int a, int b) -> Eigen::Vector3d {
    if (!p(a).allFinite()) return p(b);
    if (!p(b).allFinite()) return p(a);
    return 0.5 * (p(a) + p(b));
  };
  return {
      pair(kTorsoProximal, kHeadProximal),                 // thorax
      p(kTorsoDistal),                                     // pelvis
      p(kLeftUpperArmProximal),                            // left shoulder
      p(kRightUpperArmProximal),                           // right shoulder
      pair(kLeftUpperArmDistal, kLeftLowerArmProximal),    // left elbow
      pair(kRightUpperArmDistal, kRightLowerArmProximal),  // right elbow
      p(kLeftLowerArmDistal),                              // left wrist
      p(kRightLowerArmDistal),                             // right wrist
      p(kLeftUpperLegProximal),                            // left hip
      p(kRightUpperLegProximal),                           // right hip
      pair(kLeftUpperLegDistal, kLeftLowerLegProximal),    // left knee
      pair(kRightUpperLegDistal, kRightLowerLegProximal),  // right knee
      p(kLeftLowerLegDistal),                              // left ankle
      p(kRightLowerLegDistal),                             // right ankle
      p(kHeadDistal),                                      // head
  };
}

EndpointJointMap BvhTextEndpointMap(const BodyModel& model) { return Layout(model).endpoint_map; }

std::string BvhText(const Motion& motion) {
  CheckMotion(motion);
  const BodyModel& model = *motion.model;
  const auto& links = model.links();
  const int n = static_cast<int>(links.size());
  const ExportLayout layout = Layout(model);
  const Eigen::Matrix3d& f = FileFromWorld();
  std::vector<std::vector<int>> children(n);
  std::ostringstream out;
  out << "HIERARCHY\n";
  // Write the tree depth first, which is also the order of the channels in a motion line.
  std::vector<int> order;
  std::function<void(int, int)> write = [&](int i, int depth) {
    const std::string pad(2 * depth, ' ');
    order.push_back(i);
    out << pad << (i == 0 ? "ROOT " : "JOINT ") << links[i].name << "\n" << pad << "{\n";
    out << pad << "  OFFSET "
        << Vec(i == 0 ? Eigen::Vector3d(Eigen::Vector3d::Zero())
                      : Eigen::Vector3d(f * layout.offsets[i]))
        << "\n";
    out << pad << "  CHANNELS "
        << (i == 0 ? "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
                   : "3 Zrotation Xrotation Yrotation")
        << "\n";
    for (int c : children[i]) write(c, depth + 1);
    if (children[i].empty() && layout.end_site[i].allFinite()) {
      out << pad << "  End Site\n"
          << pad << "  {\n"
          << pad << "    OFFSET " << Vec(f * layout.end_site[i]) << "\n"
          << pad << "  }\n";
    }
    out << pad << "}\n";
  };
  // One tree with its root first; a parent may come after its child (the skeleton's chest).
  const bool one_tree = static_cast<int>(TopologicalOrder(links).size()) == n;
  for (int i = 1; i < n; ++i) {
    if (!one_tree || links[i].parent < 0 || links[i].parent >= n) {
      throw std::runtime_error(
          "BVH export: the model's links are not one tree rooted at link 0 "
          "(link " +
          links[i].name + ")");
    }
    children[links[i].parent].push_back(i);
  }
  write(0, 0);
  char frame_time[64];
  std::snprintf(frame_time, sizeof(frame_time), "%.8f", 1.0 / motion.fps);
  out << "MOTION\nFrames: " << motion.states.size() << "\nFrame Time: " << frame_time << "\n";
  for (size_t k = 0; k < motion.states.size(); ++k) {
    const auto local = LocalTransforms(model, motion.states[k]);
    std::string line;
    for (int i : order) {
      if (i == 0) {
        line += Vec(f * local[0].translation()) + " ";
      } else if ((local[i].translation() - layout.offsets[i]).norm() > 1e-6) {
        throw std::runtime_error("BVH export: frame " + std::to_string(motion.frames[k]) +
                                 ": link " + links[i].name +
                                 " moves in its parent's frame; BVH joints only rotate");
      }
      const Eigen::Vector3d zxy = EulerZXY(f * local[i].linear() * f.transpose()) * kRadToDeg;
      line += Vec(zxy) + (i == order.back() ? "" : " ");
    }
    out << line << "\n";
  }
  return out.str();
}

std::string JointsCsvText(const Motion& motion) {
  CheckMotion(motion);
  std::ostringstream out;
  out << "frame,time_s";
  for (int j = 0; j < kNumJoints; ++j) {
    for (const char* a : {"x", "y", "z"}) out << "," << JointName(j) << "_" << a << "_mm";
  }
  for (int e = 0; e < kNumEndpoints; ++e) {
    for (const char* a : {"x", "y", "z"}) out << "," << EndpointName(e) << "_" << a << "_mm";
  }
  out << "\n";
  for (size_t k = 0; k < motion.states.size(); ++k) {
    const Endpoints e = motion.model->ComputeEndpoints(motion.states[k]);
    out << motion.frames[k] << "," << Fixed(TimeOf(motion, k), 6);
    for (const auto& p : VirtualJoints(e)) {
      for (int a = 0; a < 3; ++a) out << "," << Fixed(p[a], 3);
    }
    for (int i = 0; i < kNumEndpoints; ++i) {
      for (int a = 0; a < 3; ++a) out << "," << Fixed(e(a, i), 3);
    }
    out << "\n";
  }
  return out.str();
}

std::string TrcText(const Motion& motion, const std::string& file_name) {
  CheckMotion(motion);
  const std::string rate = Fixed(motion.fps, 6);
  const size_t n = motion.states.size();
  std::ostringstream out;
  out << "PathFileType\t4\t(X/Y/Z)\t" << file_name << "\n"
      << "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
         "OrigNumFrames\n"
      << rate << "\t" << rate << "\t" << n << "\t" << kNumJoints << "\tmm\t" << rate << "\t"
      << (n > 0 ? motion.frames.front() + 1 : 1) << "\t" << n << "\n";
  out << "Frame#\tTime";
  for (int j = 0; j < kNumJoints; ++j) out << "\t" << JointName(j) << "\t\t";
  out << "\n\t";
  for (int j = 0; j < kNumJoints; ++j) {
    out << "\tX" << j + 1 << "\tY" << j + 1 << "\tZ" << j + 1;
  }
  out << "\n\n";
  for (size_t k = 0; k < n; ++k) {
    out << k + 1 << "\t" << Fixed(TimeOf(motion, k), 6);
    // OpenSim is y up: (X, Y, Z) = world (y, z, x), a rotation (det +1).
    for (const auto& p : VirtualJoints(motion.model->ComputeEndpoints(motion.states[k]))) {
      out << "\t" << Fixed(p.y(), 3) << "\t" << Fixed(p.z(), 3) << "\t" << Fixed(p.x(), 3);
    }
    out << "\n";
  }
  return out.str();
}

C3dData MotionC3d(const Motion& motion) {
  CheckMotion(motion);
  C3dData d;
  for (int j = 0; j < kNumJoints; ++j) d.labels.push_back(JointName(j));
  d.rate_hz = motion.fps;
  d.first_frame = motion.frames.empty() ? 1 : motion.frames.front() + 1;
  for (const State& x : motion.states) {
    Eigen::Matrix3Xd points(3, kNumJoints);
    const auto joints = VirtualJoints(motion.model->ComputeEndpoints(x));
    for (int j = 0; j < kNumJoints; ++j) points.col(j) = joints[j];
    d.frames.push_back(std::move(points));
  }
  return d;
}

cv::Mat DrawModel(const cv::Mat& image, const Camera& camera, const BodyModel& model,
                  const State& state, const std::string& label) {
  cv::Mat img = image.clone();
  Mesh mesh;
  model.PoseMesh(state, &mesh);
  if (!mesh.vertices.empty()) {
    ContourOptions co;
    co.spacing_px = 1.0;
    for (const Fragment& fr : SynthesizeContourFragments(mesh, camera, co)) {
      cv::circle(img, cv::Point(cvRound(fr.x), cvRound(fr.y)), 1, LinkColour(fr.link), cv::FILLED);
    }
  }
  const Endpoints e = model.ComputeEndpoints(state);
  auto project = [&](const Eigen::Vector3d& p, cv::Point* uv) {
    Eigen::Vector2d q;
    if (!p.allFinite() || !camera.Project(p, &q) || !q.allFinite() ||
        q.cwiseAbs().maxCoeff() > 1e6) {
      return false;
    }
    *uv = cv::Point(cvRound(q.x()), cvRound(q.y()));
    return true;
  };
  for (int s = 0; s < kNumEndpoints / 2; ++s) {
    cv::Point a, b;
    if (project(e.col(2 * s), &a) && project(e.col(2 * s + 1), &b)) {
      cv::line(img, a, b, LinkColour(model.EndpointLink(2 * s)), 2, cv::LINE_AA);
    }
  }
  // Outlines first, then the disks: a neighbour's outline never covers a joint's centre.
  std::vector<cv::Point> joints;
  for (const auto& p : VirtualJoints(e)) {
    cv::Point uv;
    if (project(p, &uv)) joints.push_back(uv);
  }
  for (const auto& uv : joints) cv::circle(img, uv, 5, cv::Scalar(0, 0, 0), 1, cv::LINE_8);
  for (const auto& uv : joints) cv::circle(img, uv, 4, kJointMarkerColour, cv::FILLED, cv::LINE_8);
  if (!label.empty()) {
    cv::putText(img, label, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {255, 255, 255}, 2);
  }
  return img;
}

cv::Mat Mosaic(const std::vector<cv::Mat>& tiles) {
  if (tiles.empty()) throw std::invalid_argument("Mosaic: no pictures");
  const int cols = std::min<int>(2, static_cast<int>(tiles.size()));
  const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
  const int w = tiles[0].cols, h = tiles[0].rows;
  cv::Mat canvas(rows * h, cols * w, CV_8UC3, cv::Scalar::all(0));
  for (size_t i = 0; i < tiles.size(); ++i) {
    if (tiles[i].cols != w || tiles[i].rows != h || tiles[i].type() != CV_8UC3) {
      throw std::invalid_argument("Mosaic: picture " + std::to_string(i) +
                                  " differs in size or type from the first");
    }
    tiles[i].copyTo(canvas(cv::Rect((i % cols) * w, (i / cols) * h, w, h)));
  }
  return canvas;
}

bool IsRunFolder(const std::string& dir) { return fs::is_regular_file(fs::path(dir) / "run.json"); }

std::vector<std::string> RunFoldersOf(const std::string& results_dir) {
  std::vector<std::string> runs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(results_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;  // private work folders of a running mocap
    if (entry.is_directory() && IsRunFolder(entry.path().string())) {
      runs.push_back(entry.path().string());
    }
  }
  if (ec) throw std::runtime_error(results_dir + ": cannot list: " + ec.message());
  std::sort(runs.begin(), runs.end());
  return runs;
}

namespace {

// The process's current directory set to `dir` for a scope (nothing when `dir` is empty, gone,
// or already current), and put back at its end.
class ScopedCurrentPath {
 public:
  explicit ScopedCurrentPath(const std::string& dir) {
    std::error_code ec;
    if (dir.empty() || !fs::is_directory(dir, ec)) return;
    const fs::path here = fs::current_path(ec);
    if (ec || fs::equivalent(here, dir, ec)) return;
    fs::current_path(dir, ec);
    if (!ec) previous_ = here;
  }
  ~ScopedCurrentPath() {
    std::error_code ec;
    if (!previous_.empty()) fs::current_path(previous_, ec);
  }
  ScopedCurrentPath(const ScopedCurrentPath&) = delete;
  ScopedCurrentPath& operator=(const ScopedCurrentPath&) = delete;

 private:
  fs::path previous_;
};

}  // namespace

RunResult LoadRunResult(const std::string& dir, const PluginRegistry& registry) {
  RunResult r;
  r.dir = dir;
  const std::string run_path = dir + "/run.json";
  r.run = ParseJson(ReadFile(run_path), run_path);
  if (!r.run.is_object() || !r.run.contains("manifest") || !r.run["manifest"].is_object() ||
      !r.run.contains("sequence") || !r.run["sequence"].is_string()) {
    throw std::runtime_error(run_path +
                             ": not a mocap run record (needs \"manifest\" and \"sequence\")");
  }
  r.name = r.run.value("name", fs::path(dir).filename().string());
  const Json& m = r.run["manifest"];
  if (!m.contains("model") || !m["model"].is_object() || !m["model"].contains("type") ||
      !m["model"]["type"].is_string()) {
    throw std::runtime_error(run_path + ": /manifest/model/type must name a body model");
  }
  // The run's own directory: the sequence by its absolute path there (its images are read
  // later), the dataset and the model built from there.
  const std::string cwd = r.run.contains("cwd") && r.run["cwd"].is_string() ? r.run["cwd"] : "";
  std::string sequence = r.run["sequence"].get<std::string>();
  std::error_code ec;
  if (!cwd.empty() && fs::path(sequence).is_relative() &&
      fs::exists(fs::path(cwd) / sequence, ec)) {
    sequence = (fs::path(cwd) / sequence).lexically_normal().string();
  }
  try {
    const ScopedCurrentPath there(cwd);
    r.sequence = std::make_shared<SequenceReader>(OpenDataset(m, sequence));
    const Json options = SubjectModelOptions(OptionsOf(m["model"]), *r.sequence);
    r.motion.model = registry.CreateModel(m["model"]["type"].get<std::string>(),
                                          ConfigNode(options, "/manifest/model/options"),
                                          "/manifest/model/type");
  } catch (const ConfigError& e) {
    throw std::runtime_error(run_path + ": " + e.what());
  }
  r.motion.fps = r.sequence->header().fps;
  const std::string frames_path = dir + "/frames.jsonl";
  std::istringstream lines(ReadFile(frames_path));
  std::string line;
  int number = 0;
  const int size = r.motion.model->StateSize();
  while (std::getline(lines, line)) {
    ++number;
    if (number == 1 || line.find_first_not_of(" \t\r") == std::string::npos)
      continue;  // provenance
    const std::string where = frames_path + ":" + std::to_string(number);
    const Json record = ParseJson(line, where);
    if (!record.is_object() || !record.contains("frame") || !record["frame"].is_number_integer() ||
        !record.contains("pose") || !record["pose"].is_array()) {
      throw std::runtime_error(where + ": expected a frame record with \"frame\" and \"pose\"");
    }
    const Json& pose = record["pose"];
    if (static_cast<int>(pose.size()) != size) {
      throw std::runtime_error(where + ": frame " + std::to_string(record["frame"].get<int>()) +
                               ": pose has " + std::to_string(pose.size()) +
                               " coordinates, the model " + std::to_string(size));
    }
    State x(size);
    for (int i = 0; i < size; ++i) {
      if (!pose[i].is_number() || !std::isfinite(pose[i].get<double>())) {
        throw std::runtime_error(where + ": pose coordinate " + std::to_string(i) +
                                 " is not a finite number");
      }
      x[i] = pose[i].get<double>();
    }
    const int frame = record["frame"].get<int>();
    if (!r.motion.frames.empty() && frame <= r.motion.frames.back()) {
      throw std::runtime_error(where + ": frame " + std::to_string(frame) +
                               " does not follow frame " + std::to_string(r.motion.frames.back()));
    }
    if (frame < 0 || frame >= r.sequence->header().frame_count) {
      throw std::runtime_error(where + ": frame " + std::to_string(frame) + " is not in " +
                               r.sequence->dir() + " (" +
                               std::to_string(r.sequence->header().frame_count) + " frames)");
    }
    r.motion.frames.push_back(frame);
    r.motion.states.push_back(x);
  }
  if (r.motion.states.empty()) throw std::runtime_error(frames_path + ": no frames");
  return r;
}

void WriteOverlayVideo(const std::string& path, const SequenceReader& sequence,
                       const Motion& motion) {
  CheckMotion(motion);
  if (motion.states.empty()) throw std::runtime_error(path + ": no frames to write");
  WriteFileAtomicWith(path, [&](const std::string& tmp) {
    cv::VideoWriter writer;
    for (size_t k = 0; k < motion.states.size(); ++k) {
      const int f = motion.frames[k];
      std::vector<cv::Mat> tiles;
      for (size_t c = 0; c < sequence.cameras().size(); ++c) {
        const Camera& cam = sequence.cameras()[c];
        tiles.push_back(DrawModel(sequence.Image(f, static_cast<int>(c)), cam, *motion.model,
                                  motion.states[k], cam.name + "  frame " + std::to_string(f)));
      }
      const cv::Mat canvas = Mosaic(tiles);
      if (!writer.isOpened()) {
        writer.open(tmp, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), motion.fps, canvas.size());
        if (!writer.isOpened()) {
          throw std::runtime_error("cv::VideoWriter cannot open an MJPG .avi");
        }
      }
      writer.write(canvas);
    }
    writer.release();
  });
}

}  // namespace mocap

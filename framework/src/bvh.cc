#include "mocap/bvh.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace mocap {
namespace {

constexpr double kDeg = M_PI / 180.0;

std::string Compact(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

// A whitespace-separated word of the HIERARCHY section and the line it came from (1-based), so
// that every parse error can point at the offending line.
struct Token {
  std::string text;
  int line = 0;
};

class BvhParser {
 public:
  BvhParser(const std::string& path, std::istream& in) : path_(path) {
    std::string line;
    int number = 0;
    while (std::getline(in, line)) lines_.push_back({++number, line});
  }

  BvhClip Parse() {
    // The hierarchy is tokenised up to MOTION; the motion is read line by line because one line
    // is one frame and a short line should be reported where it is.
    size_t motion_line = lines_.size();
    for (size_t i = 0; i < lines_.size(); ++i) {
      std::istringstream words(lines_[i].second);
      std::string word;
      bool motion = false;
      while (words >> word) {
        if (word == "MOTION") {
          motion = true;
          break;
        }
        tokens_.push_back({word, lines_[i].first});
      }
      if (motion) {
        motion_line = i;
        break;
      }
    }
    BvhClip clip;
    Expect("HIERARCHY");
    if (!More() || Peek().text != "ROOT") Fail("expected ROOT");
    while (More() && Peek().text == "ROOT") {
      Next();
      ParseJoint(&clip, -1, 1);
    }
    if (More()) Fail(Peek().line, "expected ROOT or MOTION, got '" + Peek().text + "'");
    if (motion_line == lines_.size()) Fail(LastLine(), "expected MOTION");
    ParseMotion(&clip, motion_line);
    return clip;
  }

 private:
  [[noreturn]] void Fail(int line, const std::string& message) const {
    throw std::runtime_error(path_ + ":" + std::to_string(line) + ": " + message);
  }
  [[noreturn]] void Fail(const std::string& message) const {
    Fail(More() ? Peek().line : LastLine(), message);
  }
  int LastLine() const { return lines_.empty() ? 1 : lines_.back().first; }
  bool More() const { return next_ < tokens_.size(); }
  const Token& Peek() const { return tokens_[next_]; }
  const Token& Next() {
    if (!More()) Fail(LastLine(), "unexpected end of the hierarchy");
    return tokens_[next_++];
  }
  void Expect(const std::string& word) {
    if (!More()) Fail(LastLine(), "expected " + word + " before the end of the hierarchy");
    if (Peek().text != word) Fail("expected " + word + ", got '" + Peek().text + "'");
    ++next_;
  }
  double Number(const Token& t) const {
    double v = 0;
    if (!ParseDouble(t.text, &v)) Fail(t.line, "expected a number, got '" + t.text + "'");
    return v;
  }
  static bool ParseDouble(const std::string& text, double* v) {
    char* end = nullptr;
    *v = std::strtod(text.c_str(), &end);
    return !text.empty() && end == text.c_str() + text.size() && std::isfinite(*v);
  }
  Eigen::Vector3d Offset() {
    Expect("OFFSET");
    Eigen::Vector3d o;
    for (int k = 0; k < 3; ++k) o[k] = Number(Next());
    return o;
  }
  // Channel names are matched case-insensitively and stored canonically ("Xrotation"), so that
  // the transform code can decode them from two characters.
  std::string Channel(const Token& t) const {
    std::string lower;
    for (char c : t.text) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower.size() == 9 && (lower[0] == 'x' || lower[0] == 'y' || lower[0] == 'z') &&
        (lower.substr(1) == "position" || lower.substr(1) == "rotation")) {
      lower[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(lower[0])));
      return lower;
    }
    Fail(t.line, "unknown channel '" + t.text + "'");
  }

  // After ROOT/JOINT: name { OFFSET CHANNELS (JOINT | End Site)* }. `depth` counts the joint
  // and its ancestors; the recursion stops at kMaxBvhDepth instead of at the end of the stack.
  void ParseJoint(BvhClip* clip, int parent, int depth) {
    const Token& name = Next();
    if (depth > kMaxBvhDepth) {
      Fail(name.line, "joints nested deeper than " + std::to_string(kMaxBvhDepth) + " levels");
    }
    if (name.text == "{") Fail(name.line, "expected a joint name");
    BvhJoint joint;
    joint.name = name.text;
    joint.parent = parent;
    Expect("{");
    joint.offset = Offset();
    if (More() && Peek().text == "CHANNELS") {
      Next();
      const Token& count_token = Next();
      const double count = Number(count_token);
      if (count < 0 || count > 6 || count != std::floor(count)) {
        Fail(count_token.line, "expected a channel count 0..6, got '" + count_token.text + "'");
      }
      for (int k = 0; k < static_cast<int>(count); ++k) joint.channels.push_back(Channel(Next()));
    } else if (parent < 0) {
      Fail("expected CHANNELS");
    }
    joint.channel_offset = clip->channel_count;
    clip->channel_count += static_cast<int>(joint.channels.size());
    const int index = static_cast<int>(clip->joints.size());
    clip->joints.push_back(joint);
    while (true) {
      if (!More()) Fail(LastLine(), "expected } closing joint " + joint.name);
      const Token& t = Next();
      if (t.text == "}") break;
      if (t.text == "JOINT") {
        ParseJoint(clip, index, depth + 1);
      } else if (t.text == "End") {
        Expect("Site");
        Expect("{");
        BvhJoint end;
        end.name = joint.name + "_End";
        end.parent = index;
        end.offset = Offset();
        end.channel_offset = clip->channel_count;
        Expect("}");
        clip->joints.push_back(end);
      } else {
        Fail(t.line, "expected JOINT, End Site or }, got '" + t.text + "'");
      }
    }
  }

  void ParseMotion(BvhClip* clip, size_t motion_line) {
    // "Frames: N" and "Frame Time: t" follow MOTION, each on its own line.
    size_t i = motion_line + 1;
    auto next_nonempty = [&]() -> bool {
      while (i < lines_.size() &&
             lines_[i].second.find_first_not_of(" \t\r") == std::string::npos) {
        ++i;
      }
      return i < lines_.size();
    };
    if (!next_nonempty()) Fail(LastLine(), "expected Frames:");
    double frames = 0;
    {
      std::istringstream words(lines_[i].second);
      std::string key, value, extra;
      words >> key >> value;
      if (key != "Frames:" || !ParseDouble(value, &frames) || frames < 0 ||
          frames != std::floor(frames) || (words >> extra)) {
        Fail(lines_[i].first, "expected 'Frames: <count>'");
      }
      // One line per frame: a count beyond the lines left (or the cap) would only allocate.
      const size_t lines_left = lines_.size() - i - 1;
      if (frames > kMaxBvhFrames || frames > static_cast<double>(lines_left)) {
        Fail(lines_[i].first, "Frames: " + value + " exceeds " +
                                  (frames > kMaxBvhFrames
                                       ? "the limit of " + std::to_string(kMaxBvhFrames) + " frames"
                                       : "the " + std::to_string(lines_left) +
                                             " lines left in the file (one per frame)"));
      }
      ++i;
    }
    if (!next_nonempty()) Fail(LastLine(), "expected Frame Time:");
    {
      std::istringstream words(lines_[i].second);
      std::string key1, key2, value, extra;
      words >> key1 >> key2 >> value;
      double t = 0;
      if (key1 != "Frame" || key2 != "Time:" || !ParseDouble(value, &t) ||
          !(t >= kMinBvhFrameTime && t <= kMaxBvhFrameTime) || (words >> extra)) {
        Fail(lines_[i].first, "expected 'Frame Time: <seconds>' with seconds in [" +
                                  Compact(kMinBvhFrameTime) + ", " + Compact(kMaxBvhFrameTime) +
                                  "]");
      }
      // Frame times are printed with few digits (CMU ".0083333" = 120.0005 Hz); a rate that is a
      // whole number of Hz up to that rounding is taken as exact, so resampling to a divisor rate
      // lands on whole frames.
      const double rate = 1.0 / t;
      const double whole = std::round(rate);
      clip->frame_time = whole >= 1 && std::abs(rate - whole) < 1e-4 * rate ? 1.0 / whole : t;
      ++i;
    }
    const int count = static_cast<int>(frames);
    clip->frames.reserve(count);
    for (; i < lines_.size(); ++i) {
      const std::string& text = lines_[i].second;
      if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
      // Boxing_Toes.bvh has one well-formed frame line more than its "Frames: 3069". Like
      // assimp, keep the declared count; surplus lines must still be frames (not garbage).
      const bool extra = static_cast<int>(clip->frames.size()) == count;
      std::vector<double> values;
      values.reserve(clip->channel_count);
      std::istringstream words(text);
      std::string word;
      while (words >> word) {
        double v = 0;
        if (!ParseDouble(word, &v)) Fail(lines_[i].first, "expected a number, got '" + word + "'");
        if (!(std::abs(v) <= kMaxBvhValue)) {
          Fail(lines_[i].first, "value " + std::to_string(values.size() + 1) + " is " + word +
                                    ", beyond +-" + Compact(kMaxBvhValue));
        }
        values.push_back(v);
      }
      if (static_cast<int>(values.size()) != clip->channel_count) {
        Fail(lines_[i].first, "expected " + std::to_string(clip->channel_count) +
                                  " values (one frame), got " + std::to_string(values.size()));
      }
      if (!extra) clip->frames.push_back(std::move(values));
    }
    if (static_cast<int>(clip->frames.size()) != count) {
      Fail(LastLine(), "file ends after " + std::to_string(clip->frames.size()) + " of " +
                           std::to_string(count) + " frames");
    }
  }

  std::string path_;
  std::vector<std::pair<int, std::string>> lines_;
  std::vector<Token> tokens_;
  size_t next_ = 0;
};

// One joint's local transform at an integer frame, in file units and axes.
void LocalTransform(const BvhJoint& joint, const std::vector<double>& values,
                    Eigen::Vector3d* translation, Eigen::Quaterniond* rotation) {
  *translation = joint.offset;
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (size_t k = 0; k < joint.channels.size(); ++k) {
    const std::string& c = joint.channels[k];
    const double v = values[joint.channel_offset + k];
    const int axis = c.empty() ? -1 : c[0] - 'X';
    if (c.size() != 9 || axis < 0 || axis > 2) {
      throw std::invalid_argument("BVH joint " + joint.name + ": unknown channel '" + c + "'");
    }
    if (c[1] == 'p') {
      (*translation)[axis] += v;
    } else {
      // Channels compose left to right in file order: "Zrotation Yrotation Xrotation" is
      // Rz * Ry * Rx, i.e. X is applied to the child first.
      r = r * Eigen::AngleAxisd(v * kDeg, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
    }
  }
  *rotation = Eigen::Quaterniond(r);
}

}  // namespace

int BvhClip::JointIndex(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

BvhClip ReadBvh(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  return BvhParser(path, in).Parse();
}

BvhClip ParseBvhText(const std::string& text, const std::string& source_name) {
  std::istringstream in(text);
  return BvhParser(source_name, in).Parse();
}

BvhFrameConvention::BvhFrameConvention() : BvhFrameConvention(1.0) {}

BvhFrameConvention::BvhFrameConvention(double unit) : unit_mm(unit) {
  // Columns are the world images of file x, y, z: x -> -x, y -> z, z -> y (see bvh.h).
  axes << -1, 0, 0,  //
      0, 0, 1,       //
      0, 1, 0;
}

std::vector<Eigen::Isometry3d> BvhGlobalTransforms(const BvhClip& clip, double frame,
                                                   const BvhFrameConvention& convention) {
  const int n = static_cast<int>(clip.frames.size());
  if (!(frame >= 0) || frame > n - 1 + 1e-9) {
    throw std::out_of_range("BvhGlobalTransforms: frame " + std::to_string(frame) +
                            " outside the clip's frames 0.." + std::to_string(n - 1));
  }
  const Eigen::Matrix3d& a = convention.axes;
  // A reflection would swap the subject's left and right, a scale would distort it.
  if (!(a * a.transpose()).isIdentity(1e-9) || std::abs(a.determinant() - 1) > 1e-9) {
    throw std::invalid_argument("BvhFrameConvention: axes must be a rotation (det +1)");
  }
  int f0 = static_cast<int>(std::floor(frame));
  if (f0 > n - 1) f0 = n - 1;
  double t = frame - f0;
  if (f0 == n - 1) t = 0;
  const bool interpolate = t > 1e-12;

  std::vector<Eigen::Isometry3d> global(clip.joints.size());
  for (size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    LocalTransform(joint, clip.frames[f0], &p, &q);
    if (interpolate) {
      Eigen::Vector3d p1;
      Eigen::Quaterniond q1;
      LocalTransform(joint, clip.frames[f0 + 1], &p1, &q1);
      p = (1 - t) * p + t * p1;
      q = q.slerp(t, q1);
    }
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    local.linear() = q.toRotationMatrix();
    local.translation() = p;
    global[j] = joint.parent < 0 ? local : global[joint.parent] * local;
  }
  // Conjugate by the similarity (unit, axes): world frames in world axes and mm.
  for (auto& g : global) {
    Eigen::Isometry3d w = Eigen::Isometry3d::Identity();
    w.linear() = a * g.linear() * a.transpose();
    w.translation() = convention.unit_mm * (a * g.translation());
    g = w;
  }
  return global;
}

std::vector<double> ResampleFrames(const BvhClip& clip, int first, int count, double fps) {
  if (!(fps > 0) || count < 0 || first < 0) {
    throw std::invalid_argument("ResampleFrames: need fps > 0, count >= 0, first >= 0");
  }
  double step = clip.fps() / fps;
  if (std::abs(step - std::round(step)) < 1e-9) step = std::round(step);
  std::vector<double> frames(count);
  for (int k = 0; k < count; ++k) {
    double f = first + k * step;
    if (std::abs(f - std::round(f)) < 1e-9) f = std::round(f);
    frames[k] = f;
  }
  const int last = static_cast<int>(clip.frames.size()) - 1;
  if (count > 0 && frames.back() > last) {
    throw std::out_of_range("ResampleFrames: " + std::to_string(count) + " frames at " +
                            std::to_string(fps) + " Hz from frame " + std::to_string(first) +
                            " need clip frame " + std::to_string(frames.back()) +
                            ", the clip ends at " + std::to_string(last));
  }
  return frames;
}

EndpointJointMap DefaultEndpointMap(const BvhClip& clip) {
  struct Naming {
    const char *pelvis, *thorax, *head_top, *shoulder, *elbow, *wrist, *hip, *knee, *ankle;
  };
  // CMU (cgspeed): "Hips" is the root at the pelvis, "LeftUpLeg" the hip joint, "LeftLeg" the
  // knee, "LeftFoot" the ankle, "LeftArm" the shoulder, "LeftForeArm" the elbow, "LeftHand" the
  // wrist; "Neck" sits at the top of Spine1, between the shoulders (the thorax). The top of the
  // head is Head_End: on 12_03_walk Neck -> Head is 205 mm (the base of the skull, Head
  // is where the cgspeed conversion puts CMU's upperneck/head boundary) and Neck -> Head_End
  // 312 mm, which is what anthropometry gives from the suprasternal notch to the vertex (about
  // 18% of stature). Boxing_Toes: Neck is level with the collars, Head_End 280 mm above it.
  // The pelvis is the midpoint of the two hip joints, not the root: CMU's "Hips" lies 76 mm
  // behind the hip line, where no model with the pelvis on its torso axis can reach it (the IK
  // fit left 44 mm rms there, and the tracker's error would have kept it).
  static const Naming kCmu = {
      "LeftUpLeg+RightUpLeg", "Neck", "Head_End", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot"};
  static const Naming kBoxing = {
      "LeftHip+RightHip", "Neck", "Head_End", "Shoulder", "Elbow", "Wrist", "Hip", "Knee", "Ankle"};
  const Naming* naming = nullptr;
  if (clip.JointIndex("LeftUpLeg") >= 0) {
    naming = &kCmu;
  } else if (clip.JointIndex("LeftHip") >= 0) {
    naming = &kBoxing;
  } else {
    throw std::runtime_error(
        "DefaultEndpointMap: unknown joint naming (neither CMU's LeftUpLeg nor Boxing_Toes' "
        "LeftHip); pass an explicit EndpointJointMap");
  }
  const Naming& m = *naming;
  EndpointJointMap map;
  map[EndpointName(kTorsoProximal)] = m.thorax;
  map[EndpointName(kTorsoDistal)] = m.pelvis;
  map[EndpointName(kHeadProximal)] = m.thorax;
  map[EndpointName(kHeadDistal)] = m.head_top;
  for (int side = 0; side < 2; ++side) {
    const std::string s = side == 0 ? "Left" : "Right";
    const int arm = side == 0 ? kLeftUpperArmProximal : kRightUpperArmProximal;
    const int leg = side == 0 ? kLeftUpperLegProximal : kRightUpperLegProximal;
    // Endpoint order per limb: upper proximal, upper distal, lower proximal, lower distal.
    map[EndpointName(arm)] = s + m.shoulder;
    map[EndpointName(arm + 1)] = s + m.elbow;
    map[EndpointName(arm + 2)] = s + m.elbow;
    map[EndpointName(arm + 3)] = s + m.wrist;
    map[EndpointName(leg)] = s + m.hip;
    map[EndpointName(leg + 1)] = s + m.knee;
    map[EndpointName(leg + 2)] = s + m.knee;
    map[EndpointName(leg + 3)] = s + m.ankle;
  }
  return map;
}

Endpoints BvhEndpoints(const BvhClip& clip, double frame, const BvhFrameConvention& convention,
                       const EndpointJointMap& map) {
  // Each endpoint is the mean of one or more joints ("LeftUpLeg+RightUpLeg").
  std::vector<std::vector<int>> joints(kNumEndpoints);
  for (const auto& [endpoint, names] : map) {
    int e = 0;
    while (e < kNumEndpoints && endpoint != EndpointName(e)) ++e;
    if (e == kNumEndpoints) {
      throw std::runtime_error("BvhEndpoints: '" + endpoint + "' is not a HumanEva endpoint name");
    }
    size_t begin = 0;
    while (begin <= names.size()) {
      const size_t plus = std::min(names.find('+', begin), names.size());
      const std::string name = names.substr(begin, plus - begin);
      const int index = clip.JointIndex(name);
      if (index < 0) {
        throw std::runtime_error("BvhEndpoints: the clip has no joint '" + name + "' (mapped to " +
                                 endpoint + ")");
      }
      joints[e].push_back(index);
      begin = plus + 1;
    }
  }
  const auto global = BvhGlobalTransforms(clip, frame, convention);
  Endpoints e;
  for (int i = 0; i < kNumEndpoints; ++i) {
    if (joints[i].empty()) {
      e.col(i).setConstant(std::nan(""));
      continue;
    }
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int j : joints[i]) sum += global[j].translation();
    e.col(i) = sum / static_cast<double>(joints[i].size());
  }
  return e;
}

}  // namespace mocap

#include "mocap/humaneva.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>

#include "mocap/ik.h"
#include "mocap/io.h"
#include "mocap/skeleton.h"

namespace mocap::humaneva {
namespace {

namespace fs = std::filesystem;

constexpr double kHeadLengthMm = 316.103;  // cur_frame.m: the head is not measured
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

bool Exists(const std::string& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}
bool IsDir(const std::string& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

std::vector<std::string> SplitFields(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t at = s.find(sep, start);
    out.push_back(Trim(s.substr(start, at == std::string::npos ? at : at - start)));
    if (at == std::string::npos) break;
    start = at + 1;
  }
  return out;
}

// strtod over the whole token; false when it is not a number.
bool ParseDouble(const std::string& token, double* value) {
  if (token.empty()) return false;
  char* end = nullptr;
  *value = std::strtod(token.c_str(), &end);
  return end == token.c_str() + token.size();
}

// ---- quaternions (w, x, y, z), as the official @quaternion class --------------------------------

using Quat = Eigen::Vector4d;

Quat Mul(const Quat& a, const Quat& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}
Quat Conj(const Quat& q) { return {q[0], -q[1], -q[2], -q[3]}; }

// from_matrix.m (VXL's conversion): `m` is the matrix whose rows are the segment's axes, i.e.
// the transpose of the rotation R(q); the branch is chosen by the largest of the four diagonal
// combinations, whose component comes out positive.
Quat FromMatrix(const Eigen::Matrix3d& m) {
  const double d0 = m(0, 0), d1 = m(1, 1), d2 = m(2, 2);
  const double xx = 1 + d0 - d1 - d2, yy = 1 - d0 + d1 - d2, zz = 1 - d0 - d1 + d2,
               rr = 1 + d0 + d1 + d2;
  const double max = std::max({rr, xx, yy, zz});
  Quat q;
  if (rr == max) {
    const double r4 = std::sqrt(max) * 2;
    q << r4 / 4, (m(1, 2) - m(2, 1)) / r4, (m(2, 0) - m(0, 2)) / r4, (m(0, 1) - m(1, 0)) / r4;
  } else if (xx == max) {
    const double x4 = std::sqrt(max) * 2;
    q << (m(1, 2) - m(2, 1)) / x4, x4 / 4, (m(0, 1) + m(1, 0)) / x4, (m(0, 2) + m(2, 0)) / x4;
  } else if (yy == max) {
    const double y4 = std::sqrt(max) * 2;
    q << (m(2, 0) - m(0, 2)) / y4, (m(0, 1) + m(1, 0)) / y4, y4 / 4, (m(1, 2) + m(2, 1)) / y4;
  } else {
    const double z4 = std::sqrt(max) * 2;
    q << (m(0, 1) - m(1, 0)) / z4, (m(0, 2) + m(2, 0)) / z4, (m(1, 2) + m(2, 1)) / z4, z4 / 4;
  }
  return q;
}

// R(q) for the normalised q: inverse(to_matrix(q)) of cur_frame, since to_matrix gives the
// transpose (rows = axes) like from_matrix takes it.
Eigen::Matrix3d RotationOf(Quat q) {
  q.normalize();
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
}

// mpower.m in polar form: |q|^a (cos(a theta), n sin(a theta)), theta = acos(w / |q|); when
// |sin theta| <= 1e-6 the vector part is a * v.
Quat Power(const Quat& q, double a) {
  const double n = q.norm();
  const double theta = std::acos(std::clamp(q[0] / n, -1.0, 1.0));
  const double scale = std::pow(n, a);
  const Eigen::Vector3d v = q.tail<3>();
  Quat out;
  out[0] = scale * std::cos(a * theta);
  if (std::abs(std::sin(theta)) <= 1e-6) {
    out.tail<3>() = a * v;
  } else {
    out.tail<3>() = scale * std::sin(a * theta) * v / v.norm();
  }
  return out;
}

Eigen::Matrix3d Ry(double theta) {
  // The official yRotation: [c 0 -s; 0 1 0; s 0 c], the standard Ry(-theta).
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix3d r;
  r << c, 0, -s, 0, 1, 0, s, 0, c;
  return r;
}

bool IsZero(const Eigen::Vector3d& v) { return v[0] == 0 && v[1] == 0 && v[2] == 0; }

std::string RowName(int row) { return "mocap row " + std::to_string(row); }

// ---- image streams ------------------------------------------------------------------------------

// image_stream.m over a folder (the first of *.bmp, *.png, *.tif, *.tiff that matches) or a
// video. Image k (1-based) of a folder is the file whose counter (the digits before the last
// '.') is c_min + k - 1, printed with the zero padding of the alphabetically first file.
class ImageStream {
 public:
  explicit ImageStream(const std::string& folder_or_video, const std::string& video)
      : folder_(folder_or_video) {
    if (IsDir(folder_)) {
      OpenFolder();
    } else if (Exists(video)) {
      video_path_ = video;
      capture_ = std::make_unique<cv::VideoCapture>();
      bool opened = false;
      try {
        opened = capture_->open(video);
      } catch (const cv::Exception& e) {
        Fail(video, std::string("cannot open video: ") + e.err);
      }
      if (!opened) Fail(video, "cannot open video (OpenCV has no decoder for it?)");
      count_ = static_cast<int>(capture_->get(cv::CAP_PROP_FRAME_COUNT));
      if (count_ <= 0) Fail(video, "video reports no frames");
    } else {
      Fail(folder_, "missing: neither this image folder nor the video " + video + " exists");
    }
  }

  int count() const { return count_; }
  const std::string& where() const { return video_path_.empty() ? folder_ : video_path_; }

  cv::Mat Frame(int k) const {
    if (k < 1 || k > count_) {
      Fail(where(), "image " + std::to_string(k) + " out of range 1.." + std::to_string(count_));
    }
    if (!capture_) {
      char counter[32];
      std::snprintf(counter, sizeof(counter), "%0*lld", width_,
                    static_cast<long long>(c_min_ + k - 1));
      const std::string path = folder_ + "/" + prefix_ + counter + "." + ext_;
      if (!Exists(path)) Fail(path, "missing image " + std::to_string(k) + " of " + folder_);
      cv::Mat image;
      try {
        image = cv::imread(path, cv::IMREAD_COLOR);
      } catch (const cv::Exception& e) {
        Fail(path, std::string("cannot read image: ") + e.err);
      }
      if (image.empty()) Fail(path, "cannot read image");
      return image;
    }
    // Sequential reads are the common case; a seek is only needed to jump.
    std::lock_guard<std::mutex> lock(mutex_);
    if (k != next_) capture_->set(cv::CAP_PROP_POS_FRAMES, k - 1);
    cv::Mat frame;
    if (!capture_->read(frame) || frame.empty()) {
      Fail(video_path_, "cannot decode frame " + std::to_string(k));
    }
    next_ = k + 1;
    if (frame.channels() == 1) cv::cvtColor(frame, frame, cv::COLOR_GRAY2BGR);
    return frame.clone();
  }

 private:
  void OpenFolder() {
    std::vector<std::string> names;
    for (const char* ext : {"bmp", "png", "tif", "tiff"}) {
      names.clear();
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(folder_, ec)) {
        if (!e.is_regular_file()) continue;
        const std::string n = e.path().filename().string();
        const size_t dot = n.rfind('.');
        if (dot == std::string::npos || n.substr(dot + 1) != ext) continue;
        size_t d = dot;
        while (d > 0 && std::isdigit(static_cast<unsigned char>(n[d - 1]))) --d;
        if (d == dot || dot - d > 12) continue;  // no counter
        names.push_back(n);
      }
      if (!names.empty()) {
        ext_ = ext;
        break;
      }
    }
    if (names.empty()) Fail(folder_, "no *.bmp, *.png, *.tif or *.tiff images with a counter");
    std::sort(names.begin(), names.end());
    c_min_ = std::numeric_limits<long long>::max();
    for (const std::string& n : names) {
      const size_t dot = n.rfind('.');
      size_t d = dot;
      while (d > 0 && std::isdigit(static_cast<unsigned char>(n[d - 1]))) --d;
      c_min_ = std::min(c_min_, std::stoll(n.substr(d, dot - d)));
    }
    const std::string& first = names.front();
    const size_t dot = first.rfind('.');
    size_t d = dot;
    while (d > 0 && std::isdigit(static_cast<unsigned char>(first[d - 1]))) --d;
    prefix_ = first.substr(0, d);
    width_ = static_cast<int>(dot - d);
    count_ = static_cast<int>(names.size());
  }

  std::string folder_, video_path_, ext_, prefix_;
  long long c_min_ = 1;
  int width_ = 1;
  int count_ = 0;
  std::unique_ptr<cv::VideoCapture> capture_;
  mutable std::mutex mutex_;
  mutable int next_ = 1;
};

// Per pixel median of up to 9 frames spread over the stream, from frame 6 on when there are
// that many (frames 1-5 of an XVID video repeat the first).
cv::Mat MedianBackground(const ImageStream& s) {
  const int first = s.count() >= 6 ? 6 : 1;
  const int n = std::min(9, s.count() - first + 1);
  std::vector<cv::Mat> frames;
  for (int i = 0; i < n; ++i) {
    const int k =
        n == 1
            ? first
            : first + static_cast<int>(static_cast<long long>(i) * (s.count() - first) / (n - 1));
    frames.push_back(s.Frame(k));
    if (frames.back().size() != frames[0].size()) {
      Fail(s.where(), "background images differ in size");
    }
  }
  if (frames.size() == 1) return frames[0];
  cv::Mat out(frames[0].size(), frames[0].type());
  std::vector<unsigned char> v(frames.size());
  const int bytes = frames[0].cols * frames[0].channels();
  for (int y = 0; y < out.rows; ++y) {
    unsigned char* o = out.ptr<unsigned char>(y);
    for (int x = 0; x < bytes; ++x) {
      for (size_t i = 0; i < frames.size(); ++i) v[i] = frames[i].ptr<unsigned char>(y)[x];
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      o[x] = v[v.size() / 2];
    }
  }
  return out;
}

// The SequenceReader's images: stream c's image off_c + i for frame i (0-based).
class Source : public SequenceSource {
 public:
  Source(std::vector<std::shared_ptr<ImageStream>> streams, std::vector<int> offsets,
         std::vector<cv::Mat> backgrounds, int width, int height)
      : streams_(std::move(streams)),
        offsets_(std::move(offsets)),
        backgrounds_(std::move(backgrounds)),
        width_(width),
        height_(height) {}
  cv::Mat Image(int frame, int camera) const override {
    cv::Mat image = streams_[camera]->Frame(offsets_[camera] + frame);
    CheckSize(image,
              "image " + std::to_string(offsets_[camera] + frame) + " (frame " +
                  std::to_string(frame + 1) + ")",
              *streams_[camera]);
    return image;
  }
  cv::Mat Background(int camera) const override { return backgrounds_[camera]; }

 private:
  void CheckSize(const cv::Mat& m, const std::string& what, const ImageStream& s) const {
    if (m.cols != width_ || m.rows != height_) {
      Fail(s.where(), what + " is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                          ", the first image is " + std::to_string(width_) + "x" +
                          std::to_string(height_));
    }
  }
  std::vector<std::shared_ptr<ImageStream>> streams_;
  std::vector<int> offsets_;
  std::vector<cv::Mat> backgrounds_;
  int width_, height_;
};

}  // namespace

// ---- paths --------------------------------------------------------------------------------------

const std::vector<std::string>& StreamCameras(Version version) {
  static const std::vector<std::string> kOne = {"C1", "C2", "C3", "BW1", "BW2", "BW3", "BW4"};
  static const std::vector<std::string> kTwo = {"C1", "C2", "C3", "C4"};
  return version == Version::kOne ? kOne : kTwo;
}

std::string Trial::SubjectDir() const { return (fs::path(root) / subject).string(); }
std::string Trial::Stem() const { return action + "_" + std::to_string(trial); }
std::string Trial::CalPath(const std::string& c) const {
  return SubjectDir() + "/Calibration_Data/" + c + ".cal";
}
std::string Trial::ImageFolder(const std::string& c) const {
  return SubjectDir() + "/Image_Data/" + Stem() + "_(" + c + ")";
}
std::string Trial::VideoPath(const std::string& c) const { return ImageFolder(c) + ".avi"; }
std::string Trial::OfsPath(const std::string& c) const {
  return SubjectDir() + "/Sync_Data/" + Stem() + "_(" + c + ").ofs";
}
std::string Trial::MocapPath() const { return SubjectDir() + "/Mocap_Data/" + Stem() + ".c3d"; }
std::string Trial::StaticPath() const { return SubjectDir() + "/Mocap_Data/Static.c3d"; }
std::string Trial::MpPath() const { return SubjectDir() + "/Mocap_Data/" + subject + ".mp"; }
std::string Trial::BackgroundSource(Version version, const std::string& c, int k) const {
  const std::string name = "Background_" + std::to_string(k) + "_(" + c + ")";
  if (version == Version::kOne) return (fs::path(root) / "Background" / name).string() + ".avi";
  return SubjectDir() + "/Background/" + name;
}

Version DetectVersion(const Trial& t) {
  const std::string folder = t.SubjectDir() + "/Sync_Data";
  if (!IsDir(folder)) Fail(folder, "missing (no sync files for " + t.subject + ")");
  const std::string prefix = t.Stem() + "_(";
  int n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix, 0) == 0 && name.size() > prefix.size() + 5 &&
        name.compare(name.size() - 5, 5, ").ofs") == 0) {
      ++n;
    }
  }
  if (n == 7) return Version::kOne;
  if (n == 4) return Version::kTwo;
  Fail(folder, "holds " + std::to_string(n) + " files " + prefix + "*).ofs; HumanEva-I has 7 " +
                   "(C1-C3, BW1-BW4), HumanEva-II 4 (C1-C4)");
}

// ---- sync ---------------------------------------------------------------------------------------

StreamOffset ReadOfsFile(const std::string& path) {
  const std::vector<double> v = ParseNumbers(path, ReadFile(path));
  for (size_t k = 0; k < v.size(); ++k) {
    if (std::abs(v[k]) > 1e9) {
      Fail(path, "value " + std::to_string(k + 1) + " is out of range: " + std::to_string(v[k]));
    }
  }
  if (v.size() != 3) {
    Fail(path, "expected 3 numbers (IM_ST MC_ST MC_SC), got " + std::to_string(v.size()));
  }
  if (!(v[2] > 0)) Fail(path, "MC_SC must be > 0, got " + std::to_string(v[2]));
  return {v[0], v[1], v[2]};
}

void WriteOfsFile(const std::string& path, const StreamOffset& o) {
  char buffer[128];
  std::snprintf(buffer, sizeof(buffer), "%.17g\n%.17g\n%.17g\n", o.im_st, o.mc_st, o.mc_sc);
  WriteFileAtomic(path, buffer);
}

Sync SyncStreams(const std::vector<std::optional<StreamOffset>>& streams) {
  Sync s;
  const size_t n = streams.size();
  std::vector<double> off(n, 1e6);
  s.enabled.assign(n, false);
  double t = 0, sum = 0;
  int enabled = 0;
  for (size_t c = 0; c < n; ++c) {
    if (!streams[c]) continue;
    const StreamOffset& o = *streams[c];
    s.enabled[c] = true;
    if (enabled == 0) {
      t = o.mc_st;
      off[c] = o.im_st;
    } else {
      off[c] = o.im_st + (t - o.mc_st) / o.mc_sc;  // this stream's own scale
    }
    sum += o.mc_sc;
    ++enabled;
  }
  s.offsets.assign(n, 1000000);
  if (enabled == 0) {
    s.mocap_start = s.mocap_scale = 1;
    for (size_t c = 0; c < n; ++c) s.offsets[c] = 1;
    return s;
  }
  const double scale = sum / enabled;
  double min_off = std::numeric_limits<double>::infinity();
  for (size_t c = 0; c < n; ++c) {
    if (s.enabled[c]) min_off = std::min(min_off, off[c]);
  }
  t -= scale * (min_off - 1);
  for (size_t c = 0; c < n; ++c) {
    if (s.enabled[c]) off[c] = off[c] - min_off + 1;
  }
  if (t < 1) {
    for (size_t c = 0; c < n; ++c) {
      if (s.enabled[c]) off[c] -= (t - 1) / scale;
    }
    t = 1;
  }
  for (size_t c = 0; c < n; ++c) {
    if (s.enabled[c]) s.offsets[c] = static_cast<int>(std::round(off[c]));  // half away from 0
  }
  s.mocap_start = t;
  s.mocap_scale = scale;
  return s;
}

// ---- mocap --------------------------------------------------------------------------------------

int Mocap::Find(const std::string& name) const {
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].find(name) != std::string::npos) return static_cast<int>(i);
  }
  return -1;
}

Mocap MocapFromC3d(const C3dData& c3d) {
  Mocap m;
  m.labels = c3d.labels;
  m.rows = c3d.frames;
  for (Eigen::Matrix3Xd& r : m.rows) {
    for (int p = 0; p < r.cols(); ++p) {
      if (!r.col(p).allFinite()) r.col(p).setZero();  // the .mat's "missing"
    }
  }
  return m;
}

Subject ReadMpFile(const std::string& path) {
  std::vector<std::pair<std::string, double>> entries;
  for (const std::string& line : SplitLines(ReadFile(path))) {
    const std::string l = Trim(line);
    if (l.empty() || l[0] != '$') continue;
    const size_t eq = l.find('=');
    if (eq == std::string::npos) continue;
    double v;
    const std::string value = Trim(l.substr(eq + 1));
    if (!ParseDouble(value, &v) || !std::isfinite(v)) continue;
    entries.emplace_back(Trim(l.substr(1, eq - 1)), v);
  }
  auto get = [&](const std::string& key) {
    for (const auto& e : entries) {
      if (e.first.find(key) != std::string::npos) return e.second;
    }
    return 0.0;
  };
  Subject s;
  s.left_shoulder_offset = get("LShoulderOffset");
  s.right_shoulder_offset = get("RShoulderOffset");
  return s;
}

double TorsoRadius(const Mocap& st) {
  const int l = st.Find("LSHO"), r = st.Find("RSHO");
  if (l < 0 || r < 0 || st.rows.empty()) return 0;
  double sum = 0;
  for (const Eigen::Matrix3Xd& row : st.rows) sum += (row.col(l) - row.col(r)).norm() / 2 - 7;
  return sum / st.rows.size();
}

Endpoints FlaggedPose::ToEndpoints() const {
  Endpoints e = position;
  for (int i = 0; i < kNumEndpoints; ++i) {
    if (!enabled[i]) e.col(i).setConstant(kNan);
  }
  return e;
}

FlaggedPose FlaggedPose::FromEndpoints(const Endpoints& e) {
  FlaggedPose p;
  p.position = e;
  for (int i = 0; i < kNumEndpoints; ++i) p.enabled[i] = e.col(i).allFinite();
  return p;
}

const std::vector<std::string>& ValidityMarkers() {
  static const std::vector<std::string> k = {
      "RASI", "LASI", "LPSI", "RPSI", "RELB", "LELB", "STRN", "T10",       "CLAV",     "C7",
      "RBAK", "LTHI", "RTHI", "LWRA", "LWRB", "RWRA", "RWRB", "RUPA",      "LUPA",     "RKNE",
      "LKNE", "RSHO", "LSHO", "RTIB", "LTIB", "LBHD", "RBHD", "RFHD",      "LFHD",     "LANK",
      "RANK", "LHEE", "RHEE", "LTOE", "RTOE", "LFIN", "RFIN", "RFRM|RFRA", "LFRM|LFRA"};
  return k;
}

Quat SlerpHE(const Quat& qi, Quat qj, double alpha) {
  // slerp.m's sign test looks at the vector parts only (the source of the long-way quirk).
  if (qi.tail<3>().dot(qj.tail<3>()) < 0) qj = -qj;
  return Mul(qi, Power(Mul(Conj(qi), qj), alpha));
}

Eigen::Isometry3d SegmentTransform(const Mocap& m, int a, int o, double t) {
  const int rows = static_cast<int>(m.rows.size());
  const int i = static_cast<int>(std::floor(t));
  // Row i + 1 is always read; at t == rows it does not exist (MATLAB would stop there), and with
  // alpha = 0 it has no weight, so row i stands in.
  const int j = std::min(i + 1, rows);
  const double alpha = t - i;
  if (i < 1 || i > rows) Fail(RowName(i), "outside the trial's " + std::to_string(rows) + " rows");
  if (a < 0 || a + 3 >= static_cast<int>(m.labels.size()) || o < 0) {
    throw std::runtime_error("virtual marker axes out of the label range");
  }
  const Eigen::Matrix3Xd& ri = m.rows[i - 1];
  const Eigen::Matrix3Xd& rj = m.rows[j - 1];
  bool identity = false;
  for (const Eigen::Matrix3Xd* r : {&ri, &rj}) {
    for (int k = 0; k < 4; ++k) identity = identity || IsZero(r->col(a + k));
  }
  Quat q[2] = {Quat(1, 0, 0, 0), Quat(1, 0, 0, 0)};
  if (!identity) {
    for (int k = 0; k < 2; ++k) {
      const Eigen::Matrix3Xd& r = k == 0 ? ri : rj;
      const Eigen::Vector3d origin = r.col(a);
      const Eigen::Vector3d ez = (r.col(a + 1) - origin).normalized();
      const Eigen::Vector3d ex = (r.col(a + 2) - origin).normalized();
      const Eigen::Vector3d ey = (r.col(a + 3) - origin).normalized();
      if (ex.dot(ey) > 1e-4 || ex.dot(ez) > 1e-4 || ey.dot(ez) > 1e-4) {
        Fail(RowName(k == 0 ? i : j), "the axes of " + m.labels[a] + " are not orthogonal");
      }
      Eigen::Matrix3d rows_axes;
      rows_axes.row(0) = ex;
      rows_axes.row(1) = ey;
      rows_axes.row(2) = ez;
      q[k] = FromMatrix(rows_axes);
    }
  }
  Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
  g.linear() = RotationOf(SlerpHE(q[0], q[1], alpha));
  g.translation() = (1 - alpha) * ri.col(o) + alpha * rj.col(o);
  return g;
}

FlaggedPose ComputePose(const Mocap& m, double t, const Subject& subject) {
  FlaggedPose pose;
  pose.position.setConstant(kNan);
  const int rows = static_cast<int>(m.rows.size());
  const int fl = static_cast<int>(std::floor(t)), ce = static_cast<int>(std::ceil(t));
  if (!(t >= 1) || ce > rows) return pose;  // no pose at this time

  auto need = [&](const std::string& name) {
    const int k = m.Find(name);
    if (k < 0) throw std::runtime_error("no marker " + name + " among the mocap labels");
    return k;
  };
  bool valid = true;
  for (const std::string& name : ValidityMarkers()) {
    const size_t bar = name.find('|');
    int k = bar == std::string::npos ? m.Find(name) : m.Find(name.substr(0, bar));
    if (k < 0 && bar != std::string::npos) k = m.Find(name.substr(bar + 1));
    if (k < 0) throw std::runtime_error("no marker " + name + " among the mocap labels");
    for (int r : {fl, ce}) valid = valid && m.rows[r - 1].col(k).sum() != 0;
  }
  const int pelo = need("PELO"), trxo = need("TRXO"), hedo = need("HEDO");
  const int lfeo = need("LFEO"), ltio = need("LTIO"), rfeo = need("RFEO"), rtio = need("RTIO");
  const int lclo = need("LCLO"), rclo = need("RCLO"), lhuo = need("LHUO"), rhuo = need("RHUO");
  const int lrao = need("LRAO"), rrao = need("RRAO"), lfep = need("LFEP"), rfep = need("RFEP");

  const int j = std::min(fl + 1, rows);
  const double alpha = t - fl;
  auto at = [&](int k) -> Eigen::Vector3d {
    return (1 - alpha) * m.rows[fl - 1].col(k) + alpha * m.rows[j - 1].col(k);
  };
  auto length = [&](int a, int b) {
    double sum = 0;
    int n = 0;
    for (int r : {fl, ce}) {
      const Eigen::Vector3d pa = m.rows[r - 1].col(a), pb = m.rows[r - 1].col(b);
      if (IsZero(pa) || IsZero(pb)) continue;
      sum += (pa - pb).norm();
      ++n;
    }
    return n > 0 ? sum / n : kNan;
  };
  auto x = [&](int axes, int origin) { return SegmentTransform(m, axes, origin, t); };
  auto set = [&](int e, const Eigen::Vector3d& p) { pose.position.col(e) = p; };
  const Eigen::Vector3d z(0, 0, 1);

  // Torso.
  const double l1 = length(trxo, pelo);
  {
    Eigen::Isometry3d g = x(pelo, pelo);
    g.translate(Eigen::Vector3d(-50, 0, 0));
    g.linear() = g.linear() * Ry(std::atan2(subject.torso_radius / 2, l1));
    set(kTorsoDistal, g * Eigen::Vector3d::Zero());
    set(kTorsoProximal, g * (l1 * z));
  }
  // Head: the head's axes about the thorax origin.
  set(kHeadProximal, at(trxo));
  set(kHeadDistal, x(hedo, trxo) * (kHeadLengthMm * z));
  // Legs.
  struct Leg {
    int fep, feo, tio, upper_prox, upper_dist, lower_prox, lower_dist;
  };
  for (const Leg& leg : {Leg{lfep, lfeo, ltio, kLeftUpperLegProximal, kLeftUpperLegDistal,
                             kLeftLowerLegProximal, kLeftLowerLegDistal},
                         Leg{rfep, rfeo, rtio, kRightUpperLegProximal, kRightUpperLegDistal,
                             kRightLowerLegProximal, kRightLowerLegDistal}}) {
    const double upper = length(leg.fep, leg.feo), lower = length(leg.feo, leg.tio);
    set(leg.upper_prox, at(leg.fep));
    Eigen::Isometry3d gu = x(leg.feo, leg.fep);
    gu.linear() = gu.linear() * Ry(M_PI);
    set(leg.upper_dist, gu * (upper * z));
    set(leg.lower_prox, at(leg.feo));
    Eigen::Isometry3d gl = x(leg.tio, leg.feo);
    gl.linear() = gl.linear() * Ry(M_PI);
    set(leg.lower_dist, gl * (lower * z));
  }
  // Arms.
  struct Arm {
    int clo, huo, rao;
    double shoulder_offset;
    int upper_prox, upper_dist, lower_prox, lower_dist;
  };
  for (const Arm& arm :
       {Arm{lclo, lhuo, lrao, subject.left_shoulder_offset, kLeftUpperArmProximal,
            kLeftUpperArmDistal, kLeftLowerArmProximal, kLeftLowerArmDistal},
        Arm{rclo, rhuo, rrao, subject.right_shoulder_offset, kRightUpperArmProximal,
            kRightUpperArmDistal, kRightLowerArmProximal, kRightLowerArmDistal}}) {
    const double upper = length(arm.clo, arm.huo), lower = length(arm.huo, arm.rao);
    const Eigen::Isometry3d s0 = x(arm.huo, arm.clo), e0 = x(arm.rao, arm.huo);
    const double theta = std::atan2(arm.shoulder_offset / 2, upper);
    const Eigen::Vector3d d = e0 * Eigen::Vector3d::Zero() - s0 * (-upper * z);
    set(arm.upper_prox, at(arm.clo));
    const Eigen::Vector3d upper_dist = s0.translation() + s0.linear() * Ry(-theta) * (-upper * z);
    set(arm.upper_dist, upper_dist);
    set(arm.lower_prox, upper_dist + d);
    set(arm.lower_dist, upper_dist + d + e0.linear() * Ry(theta) * (-lower * z));
  }
  pose.enabled.fill(valid);
  return pose;
}

// ---- error --------------------------------------------------------------------------------------

namespace {

// error.m's per-joint rule over distances d (NaN: unavailable).
struct JointMean {
  double sum = 0;
  int n = 0;
  void Single(double d) {
    if (std::isnan(d)) return;  // error.m would delete a missing element: skipped
    sum += d;
    ++n;
  }
  void Pair(double a, double b) {
    double s = 0;
    int k = 0;
    bool any_nonzero = false;
    for (double d : {a, b}) {
      if (std::isnan(d)) continue;
      s += d;
      ++k;
      any_nonzero = any_nonzero || d != 0;
    }
    if (k == 0 || !any_nonzero) return;  // MATLAB any(): a pair of exact zeros is dropped
    sum += s / k;
    ++n;
  }
  double Mean() const { return n > 0 ? sum / n : kNan; }
};

template <class Distance>
double AbsoluteRule(const Distance& e) {
  JointMean j;
  j.Pair(e(kTorsoProximal), e(kHeadProximal));
  j.Single(e(kTorsoDistal));
  j.Single(e(kLeftUpperArmProximal));
  j.Pair(e(kLeftUpperArmDistal), e(kLeftLowerArmProximal));
  j.Single(e(kLeftLowerArmDistal));
  j.Single(e(kRightUpperArmProximal));
  j.Pair(e(kRightUpperArmDistal), e(kRightLowerArmProximal));
  j.Single(e(kRightLowerArmDistal));
  j.Single(e(kLeftUpperLegProximal));
  j.Pair(e(kLeftUpperLegDistal), e(kLeftLowerLegProximal));
  j.Single(e(kLeftLowerLegDistal));
  j.Single(e(kRightUpperLegProximal));
  j.Pair(e(kRightUpperLegDistal), e(kRightLowerLegProximal));
  j.Single(e(kRightLowerLegDistal));
  j.Single(e(kHeadDistal));
  return j.Mean();
}

Eigen::Vector2d ProjectRaw(const Camera& c, const Eigen::Vector3d& w) {
  // project_points2 does not refuse points behind the camera; neither does this.
  const Eigen::Vector3d xc = c.R * w + c.T;
  const double a = xc.x() / xc.z(), b = xc.y() / xc.z(), r2 = a * a + b * b;
  const double k = 1 + c.kc[0] * r2 + c.kc[1] * r2 * r2 + c.kc[4] * r2 * r2 * r2;
  const double xd = k * a + 2 * c.kc[2] * a * b + c.kc[3] * (r2 + 2 * a * a);
  const double yd = k * b + c.kc[2] * (r2 + 2 * b * b) + 2 * c.kc[3] * a * b;
  return {c.fc[0] * (xd + c.alpha_c * yd) + c.cc[0], c.fc[1] * yd + c.cc[1]};
}

}  // namespace

double OfficialError(const FlaggedPose& a, const FlaggedPose& b) {
  return AbsoluteRule([&](int e) {
    return a.enabled[e] && b.enabled[e] ? (a.position.col(e) - b.position.col(e)).norm() : kNan;
  });
}

double OfficialRelativeError(const FlaggedPose& a, const FlaggedPose& b) {
  const Endpoints ra = a.position.colwise() - a.position.col(kTorsoDistal);
  const Endpoints rb = b.position.colwise() - b.position.col(kTorsoDistal);
  auto e = [&](int k) {
    return a.enabled[k] && b.enabled[k] ? (ra.col(k) - rb.col(k)).norm() : kNan;
  };
  JointMean j;
  j.Pair(e(kTorsoProximal), e(kHeadDistal));  // error_rel.m's pairing
  j.Single(e(kLeftUpperArmProximal));
  j.Pair(e(kLeftUpperArmDistal), e(kLeftLowerArmProximal));
  j.Single(e(kLeftLowerArmDistal));
  j.Single(e(kRightUpperArmProximal));
  j.Pair(e(kRightUpperArmDistal), e(kRightLowerArmProximal));
  j.Single(e(kRightLowerArmDistal));
  j.Single(e(kLeftUpperLegProximal));
  j.Pair(e(kLeftUpperLegDistal), e(kLeftLowerLegProximal));
  j.Single(e(kLeftLowerLegDistal));
  j.Single(e(kRightUpperLegProximal));
  j.Pair(e(kRightUpperLegDistal), e(kRightLowerLegProximal));
  j.Single(e(kRightLowerLegDistal));
  j.Single(e(kHeadProximal));  // and its "head" term
  return j.Mean();
}

double OfficialError2D(const FlaggedPose& a, const FlaggedPose& b, const Camera& camera) {
  return AbsoluteRule([&](int e) {
    if (!a.enabled[e] || !b.enabled[e]) return kNan;
    return (ProjectRaw(camera, a.position.col(e)) - ProjectRaw(camera, b.position.col(e))).norm();
  });
}

// ---- splits -------------------------------------------------------------------------------------

const std::vector<Split>& Splits() {
  static const std::vector<Split> k = [] {
    std::vector<Split> s;
    // he_dataset.m, HumanEva-I S1-S3: trial 1 Validate and Train, trial 2 Test, trial 3 Train
    // (mocap only); Combo only Test.
    struct Row {
      const char* subject;
      const char* action;
      int v0, v1, t0, t1, test0, test1, m1;
    };
    const Row rows[] = {
        {"S1", "Walking", 6, 590, 591, 1203, 6, 1004, 3238},
        {"S1", "Jog", 6, 367, 368, 740, 6, 874, 3175},
        {"S1", "ThrowCatch", 6, 473, 474, 945, 6, 951, 3453},
        {"S1", "Gestures", 6, 395, 396, 801, 6, 1070, 2127},
        {"S1", "Box", 6, 385, 386, 789, 6, 606, 1653},
        {"S1", "Combo", 0, 0, 0, 0, 6, 2602, 0},
        {"S2", "Walking", 6, 438, 439, 876, 6, 1093, 1523},
        {"S2", "Jog", 6, 398, 399, 795, 6, 727, 1573},
        {"S2", "ThrowCatch", 6, 550, 551, 1128, 6, 1399, 3340},
        {"S2", "Gestures", 6, 500, 501, 901, 6, 1062, 3551},
        {"S2", "Box", 6, 382, 383, 734, 6, 989, 3108},
        {"S2", "Combo", 0, 0, 0, 0, 6, 2054, 0},
        {"S3", "Walking", 6, 448, 449, 939, 6, 805, 2358},
        {"S3", "Jog", 6, 401, 402, 842, 6, 864, 1973},
        {"S3", "ThrowCatch", 6, 493, 494, 1027, 6, 1000, 2074},
        {"S3", "Gestures", 6, 533, 534, 1102, 6, 553, 1789},
        {"S3", "Box", 6, 512, 513, 1021, 6, 753, 1573},
        {"S3", "Combo", 0, 0, 0, 0, 6, 1798, 0},
    };
    for (const Row& r : rows) {
      if (r.v1 > 0) s.push_back({"HumanEvaI", r.subject, r.action, 1, "Validate", r.v0, r.v1});
      if (r.t1 > 0) s.push_back({"HumanEvaI", r.subject, r.action, 1, "Train", r.t0, r.t1});
      s.push_back({"HumanEvaI", r.subject, r.action, 2, "Test", r.test0, r.test1});
      if (r.m1 > 0) s.push_back({"HumanEvaI", r.subject, r.action, 3, "Train", 1, r.m1});
    }
    const std::pair<const char*, int> s4[] = {{"Walking", 667},  {"Jog", 590}, {"ThrowCatch", 773},
                                              {"Gestures", 459}, {"Box", 574}, {"Combo", 1102}};
    for (const auto& a : s4) s.push_back({"HumanEvaI", "S4", a.first, 2, "Test", 6, a.second});
    s.push_back({"HumanEvaII", "S2", "Combo", 1, "Test", 1, 1202});
    s.push_back({"HumanEvaII", "S4", "Combo", 4, "Test", 2, 1258});
    for (int last : {350, 700, 1202})
      s.push_back({"HumanEvaII", "S2", "Combo", 1, "Paper", 1, last});
    for (int last : {350, 700, 1258})
      s.push_back({"HumanEvaII", "S4", "Combo", 4, "Paper", 2, last});
    return s;
  }();
  return k;
}

Split FindSplit(const std::string& subject, const std::string& action, int trial,
                const std::string& partition) {
  std::string available;
  for (const Split& s : Splits()) {
    if (s.subject != subject || s.action != action || s.trial != trial) continue;
    if (s.partition == partition) return s;
    available += (available.empty() ? "" : ", ") + s.partition;
  }
  throw std::invalid_argument(
      "no " + partition + " range for " + subject + " " + action + "_" + std::to_string(trial) +
      (available.empty() ? " (no official range for this trial)" : " (it has: " + available + ")"));
}

// ---- ground truth CSV ---------------------------------------------------------------------------

std::vector<Endpoints> ReadGroundTruthCsv(const std::string& path, int frame_count) {
  Endpoints absent;
  absent.setConstant(kNan);
  std::vector<Endpoints> out(std::max(0, frame_count), absent);
  const std::vector<std::string> lines = SplitLines(ReadFile(path));
  if (lines.empty() || SplitFields(lines[0], ',')[0] != "frame") {
    Fail(path, "line 1: expected a header starting with 'frame'");
  }
  // error.m's joints: the endpoints each one stands for.
  static const std::vector<std::vector<int>> kJoints = {
      {kTorsoProximal, kHeadProximal},
      {kTorsoDistal},
      {kLeftUpperArmProximal},
      {kLeftUpperArmDistal, kLeftLowerArmProximal},
      {kLeftLowerArmDistal},
      {kRightUpperArmProximal},
      {kRightUpperArmDistal, kRightLowerArmProximal},
      {kRightLowerArmDistal},
      {kLeftUpperLegProximal},
      {kLeftUpperLegDistal, kLeftLowerLegProximal},
      {kLeftLowerLegDistal},
      {kRightUpperLegProximal},
      {kRightUpperLegDistal, kRightLowerLegProximal},
      {kRightLowerLegDistal},
      {kHeadDistal}};
  for (size_t l = 1; l < lines.size(); ++l) {
    if (Trim(lines[l]).empty()) continue;
    const std::string where = "line " + std::to_string(l + 1) + ": ";
    const std::vector<std::string> f = SplitFields(lines[l], ',');
    if (f.size() != 61 && f.size() != 46) {
      Fail(path, where + "expected the frame and 60 endpoint or 45 joint values, got " +
                     std::to_string(f.size()) + " fields");
    }
    double frame;
    if (!ParseDouble(f[0], &frame) || frame != std::floor(frame) || frame < 1 || frame > 1e7) {
      Fail(path, where + "frame '" + f[0] + "' is not a dataset frame (1, 2, ...)");
    }
    std::vector<double> v(f.size() - 1);
    for (size_t i = 1; i < f.size(); ++i) {
      if (!ParseDouble(f[i], &v[i - 1]) ||
          !(std::isnan(v[i - 1]) || std::abs(v[i - 1]) <= kMaxGroundTruthMm)) {
        Fail(path, where + "field " + std::to_string(i + 1) + " is '" + f[i] +
                       "', expected a number within 1e6 mm or nan");
      }
    }
    if (frame > frame_count) continue;  // beyond the synchronised frames
    Endpoints& e = out[static_cast<int>(frame) - 1];
    if (v.size() == 60) {
      e = Eigen::Map<const Endpoints>(v.data());
    } else {
      for (size_t j = 0; j < kJoints.size(); ++j) {
        for (int k : kJoints[j]) e.col(k) = Eigen::Vector3d(v[3 * j], v[3 * j + 1], v[3 * j + 2]);
      }
    }
  }
  return out;
}

// ---- XML ----------------------------------------------------------------------------------------

std::string ResultXml(const XmlSequence& s) {
  // exportXML.m's joint order: torso, left arm, right arm, left leg, right leg, head.
  static const int kOrder[kNumEndpoints] = {
      kTorsoProximal,         kTorsoDistal,         kLeftUpperArmProximal,  kLeftUpperArmDistal,
      kLeftLowerArmProximal,  kLeftLowerArmDistal,  kRightUpperArmProximal, kRightUpperArmDistal,
      kRightLowerArmProximal, kRightLowerArmDistal, kLeftUpperLegProximal,  kLeftUpperLegDistal,
      kLeftLowerLegProximal,  kLeftLowerLegDistal,  kRightUpperLegProximal, kRightUpperLegDistal,
      kRightLowerLegProximal, kRightLowerLegDistal, kHeadProximal,          kHeadDistal};
  auto f = [](double v) {
    char b[64];
    std::snprintf(b, sizeof(b), "%f", v);
    return std::string(b);
  };
  if (s.poses.size() != s.frame_numbers.size() ||
      (!s.errors.empty() && s.errors.size() != s.poses.size())) {
    throw std::invalid_argument("ResultXml: frame numbers, poses and errors differ in count");
  }
  std::string x = "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n";
  // Attributes in the order of he_dataset's fields (xmlwrite's own order is not known).
  x += "<SEQUENCE DatasetName=\"" + s.split.dataset + "\" DatasetBasePath=\"" + s.base_path +
       "\" SubjectName=\"" + s.split.subject + "\" ActionType=\"" + s.split.action + "\" Trial=\"" +
       std::to_string(s.split.trial) + "\" FrameStart=\"" + std::to_string(s.split.first) +
       "\" FrameEnd=\"" + std::to_string(s.split.last) + "\" Partition=\"" + s.split.partition +
       "\">\n";
  x += "  <Camera>" + (s.camera.empty() ? std::string("N/A") : s.camera) + "</Camera>\n";
  for (size_t i = 0; i < s.poses.size(); ++i) {
    const FlaggedPose& p = s.poses[i];
    x += "  <Frame>\n    <Number>" + std::to_string(s.frame_numbers[i]) + "</Number>\n    <Pose>\n";
    for (int e : kOrder) {
      x += "      <Joint><Name>" + std::string(EndpointName(e)) + "</Name><Enabled>" +
           (p.enabled[e] ? "1" : "0") + "</Enabled><X>" + f(p.position(0, e)) + "</X><Y>" +
           f(p.position(1, e)) + "</Y>" + (s.three_d ? "<Z>" + f(p.position(2, e)) + "</Z>" : "") +
           "</Joint>\n";
    }
    const double err = s.errors.empty() ? kNan : s.errors[i];
    x += "    </Pose>\n    <Error>" + (std::isfinite(err) ? f(err) : std::string("N/A")) +
         "</Error>\n  </Frame>\n";
  }
  x += "</SEQUENCE>\n";
  return x;
}

void WriteResultXml(const std::string& path, const XmlSequence& s) {
  WriteFileAtomic(path, ResultXml(s));
}

// ---- the sequence -------------------------------------------------------------------------------

XmlSequence RunXml(const SequenceReader& seq, int first, const std::vector<Endpoints>& est) {
  const nlohmann::json& he = seq.header().extra.value("humaneva", nlohmann::json::object());
  XmlSequence x;
  x.split.dataset = he.value("version", "HumanEvaI");
  x.split.subject = he.value("subject", "");
  x.split.action = he.value("action", "");
  x.split.trial = he.value("trial", 1);
  x.split.first = first + 1;
  x.split.last = first + static_cast<int>(est.size());
  x.split.partition = "N/A";
  for (const Split& s : Splits()) {
    if (s.dataset == x.split.dataset && s.subject == x.split.subject &&
        s.action == x.split.action && s.trial == x.split.trial && s.partition != "Paper" &&
        s.first <= x.split.first && x.split.last <= s.last) {
      x.split.partition = s.partition;
      break;
    }
  }
  for (size_t i = 0; i < est.size(); ++i) {
    const int frame = first + static_cast<int>(i);
    const FlaggedPose p = FlaggedPose::FromEndpoints(est[i]);
    x.frame_numbers.push_back(frame + 1);
    x.poses.push_back(p);
    x.errors.push_back(seq.has_ground_truth()
                           ? OfficialError(p, FlaggedPose::FromEndpoints(seq.endpoints().at(frame)))
                           : kNan);
  }
  return x;
}

DatasetBlock ReadDatasetBlock(const ConfigNode& node) {
  ConfigReader r(node);
  DatasetBlock b;
  Trial& t = b.options.trial;
  t.root = r.String("root", "");
  if (t.root.empty()) {
    const char* env = std::getenv(kRootVariable);
    if (env != nullptr) t.root = env;
  }
  t.subject = r.Choice("subject", "S1", {"S1", "S2", "S3", "S4"});
  t.action =
      r.Choice("action", "Walking", {"Walking", "Jog", "Gestures", "ThrowCatch", "Box", "Combo"});
  t.trial = r.Int("trial", 1, 1, 9);
  const ConfigNode cams = r.Child("cameras");
  if (!cams.json().is_null()) {
    if (!cams.json().is_array()) cams.Fail("must be an array of camera names");
    for (size_t i = 0; i < cams.json().size(); ++i) {
      const Json& c = cams.json()[i];
      if (!c.is_string()) {
        throw ConfigError(cams.pointer() + "/" + std::to_string(i), "must be a camera name");
      }
      b.options.cameras.push_back(c.get<std::string>());
    }
  }
  b.options.background = r.Int("background", 1, 1, 99);
  b.options.ground_truth_csv = r.String("ground_truth_csv", "");
  b.options.fit_dimensions = r.Bool("fit_dimensions", true);
  const ConfigNode frames = r.Child("frames");
  b.partition = r.Choice("partition", "", {"", "Train", "Validate", "Test"});
  if (!frames.json().is_null()) {
    const Json& f = frames.json();
    if (!f.is_array() || f.size() != 2 || !f[0].is_number_integer() || !f[1].is_number_integer() ||
        f[0].get<long long>() < 1 || f[1].get<long long>() < f[0].get<long long>() ||
        f[1].get<long long>() > 10000000) {
      frames.Fail("must be [first, last], dataset frames with 1 <= first <= last, got " + f.dump());
    }
    if (!b.partition.empty()) {
      throw ConfigError(node.ChildPointer("partition"), "give frames or partition, not both");
    }
    b.first = f[0].get<int>();
    b.last = f[1].get<int>();
  } else if (!b.partition.empty()) {
    try {
      const Split s = FindSplit(t.subject, t.action, t.trial, b.partition);
      b.first = s.first;
      b.last = s.last;
    } catch (const std::invalid_argument& e) {
      throw ConfigError(node.ChildPointer("partition"), e.what());
    }
  }
  r.Finish();
  return b;
}

std::string SequenceName(const Trial& t) { return t.subject + "_" + t.Stem(); }

SequenceReader OpenSequence(const Options& o) {
  const Trial& t = o.trial;
  if (t.root.empty()) {
    throw std::runtime_error(
        "HumanEva root is not set (/dataset/humaneva/root or MOCAP_HUMANEVA_ROOT)");
  }
  if (!IsDir(t.root)) Fail(t.root, "HumanEva root does not exist (or is not a folder)");
  if (!IsDir(t.SubjectDir())) {
    Fail(t.SubjectDir(), "missing: no subject " + t.subject + " in the HumanEva root");
  }
  const Version version = DetectVersion(t);
  const std::vector<std::string>& streams = StreamCameras(version);
  std::vector<std::optional<StreamOffset>> offsets;
  for (const std::string& c : streams) {
    if (Exists(t.OfsPath(c))) {
      offsets.emplace_back(ReadOfsFile(t.OfsPath(c)));
    } else {
      offsets.emplace_back(std::nullopt);
    }
  }
  const Sync sync = SyncStreams(offsets);

  std::vector<std::string> chosen = o.cameras;
  if (chosen.empty()) {
    for (size_t c = 0; c < streams.size(); ++c) {
      if (sync.enabled[c]) chosen.push_back(streams[c]);
    }
  }
  std::vector<int> stream_of;
  for (const std::string& name : chosen) {
    const auto it = std::find(streams.begin(), streams.end(), name);
    if (it == streams.end()) {
      std::string list;
      for (const std::string& s : streams) list += " " + s;
      Fail(t.SubjectDir(), "no camera " + name + " in " +
                               (version == Version::kOne ? "HumanEva-I" : "HumanEva-II") +
                               " (cameras:" + list + ")");
    }
    if (std::count(chosen.begin(), chosen.end(), name) > 1) {
      Fail(t.SubjectDir(), "camera " + name + " is chosen twice");
    }
    const int c = static_cast<int>(it - streams.begin());
    if (!sync.enabled[c]) Fail(t.OfsPath(name), "missing (camera " + name + " has no sync)");
    stream_of.push_back(c);
  }
  if (chosen.empty()) Fail(t.SubjectDir() + "/Sync_Data", "no camera has a sync file");

  std::vector<std::shared_ptr<ImageStream>> images;
  std::vector<int> image_offsets;
  int frame_count = std::numeric_limits<int>::max();
  for (size_t k = 0; k < chosen.size(); ++k) {
    images.push_back(
        std::make_shared<ImageStream>(t.ImageFolder(chosen[k]), t.VideoPath(chosen[k])));
    // Frame i (0-based) is dataset frame i + 1, image off_c + i.
    const int off = sync.offsets[stream_of[k]];
    image_offsets.push_back(off);
    frame_count = std::min(frame_count, images.back()->count() - off + 1);
  }
  frame_count = std::max(0, frame_count);
  if (frame_count == 0) {
    Fail(images[0]->where(), "no synchronised frames (the sync offsets pass the last image)");
  }
  const cv::Mat first = images[0]->Frame(image_offsets[0]);
  const int width = first.cols, height = first.rows;

  std::vector<Camera> cameras;
  std::vector<cv::Mat> backgrounds;
  for (size_t k = 0; k < chosen.size(); ++k) {
    Camera cam = ReadCalFile(t.CalPath(chosen[k]), width, height);
    cam.name = chosen[k];
    cameras.push_back(std::move(cam));
    const std::string bg = t.BackgroundSource(version, chosen[k], o.background);
    const std::string folder = version == Version::kOne ? bg.substr(0, bg.size() - 4) : bg;
    const ImageStream stream(folder, version == Version::kOne ? bg : folder + ".avi");
    cv::Mat b = MedianBackground(stream);
    if (b.cols != width || b.rows != height) {
      Fail(stream.where(), "background is " + std::to_string(b.cols) + "x" +
                               std::to_string(b.rows) + ", the images are " +
                               std::to_string(width) + "x" + std::to_string(height));
    }
    backgrounds.push_back(b);
  }

  std::vector<Endpoints> endpoints;
  std::string truth = "none";
  if (!o.ground_truth_csv.empty()) {
    endpoints = ReadGroundTruthCsv(o.ground_truth_csv, frame_count);
    truth = o.ground_truth_csv;
  } else if (Exists(t.MocapPath())) {
    const Mocap mocap = MocapFromC3d(ReadC3d(t.MocapPath()));
    Subject subject;
    if (Exists(t.MpPath())) subject = ReadMpFile(t.MpPath());
    // Without the static trial the torso is not tilted (r_t = 0).
    if (Exists(t.StaticPath()))
      subject.torso_radius = TorsoRadius(MocapFromC3d(ReadC3d(t.StaticPath())));
    for (int f = 1; f <= frame_count; ++f) {
      try {
        endpoints.push_back(ComputePose(mocap, sync.MocapRow(f), subject).ToEndpoints());
      } catch (const std::exception& e) {
        Fail(t.MocapPath(), "frame " + std::to_string(f) + ": " + e.what());
      }
    }
    truth = t.MocapPath();
  }

  SequenceHeader h;
  h.name = SequenceName(t);
  h.fps = 60.0;
  h.frame_count = frame_count;
  h.camera_names = chosen;
  h.width = width;
  h.height = height;
  h.model = nullptr;
  h.image_format = "png";
  nlohmann::json offs = nlohmann::json::object();
  for (size_t k = 0; k < chosen.size(); ++k) offs[chosen[k]] = image_offsets[k];
  h.extra = {{"humaneva",
              {{"version", version == Version::kOne ? "HumanEvaI" : "HumanEvaII"},
               {"subject", t.subject},
               {"action", t.action},
               {"trial", t.trial},
               {"mocap_start", sync.mocap_start},
               {"mocap_scale", sync.mocap_scale},
               {"image_offsets", offs},
               {"ground_truth", truth}}}};
  if (o.fit_dimensions) {
    std::vector<Endpoints> complete;
    for (const Endpoints& e : endpoints) {
      if (e.allFinite()) complete.push_back(e);
    }
    if (!complete.empty()) {
      // The median over the trial's complete frames; foot_length and ankles stay the model's.
      const BodyDimensions d = FitDimensions(complete, BodyDimensions());
      h.extra["subject_dimensions"] = d.MeasuredToJson();
    }
  }
  auto source = std::make_shared<Source>(images, image_offsets, backgrounds, width, height);
  // Image offsets are 1-based; Source adds the 0-based frame.
  return SequenceReader(t.SubjectDir() + "/" + SequenceName(t), std::move(h), std::move(cameras),
                        std::move(endpoints), {}, std::move(source));
}

// ---- a HumanEva copy of a sequence --------------------------------------------------------------

namespace {

// An orthonormal right-handed frame with z along `z`, x as close to `x_hint` as allowed.
Eigen::Matrix3d FrameAlong(const Eigen::Vector3d& z, const Eigen::Vector3d& x_hint) {
  const Eigen::Vector3d ez = z.normalized();
  Eigen::Vector3d ex = x_hint - x_hint.dot(ez) * ez;
  if (ex.norm() < 1e-3 * x_hint.norm() || ex.norm() == 0) {
    const Eigen::Vector3d other =
        std::abs(ez.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    ex = other - other.dot(ez) * ez;
  }
  ex.normalize();
  Eigen::Matrix3d f;
  f.col(0) = ex;
  f.col(1) = ez.cross(ex);
  f.col(2) = ez;
  return f;
}

}  // namespace

std::vector<Endpoints> WriteHumanEvaCopy(const SequenceReader& seq, const Trial& t,
                                         const std::vector<int>& leads) {
  const int ncam = static_cast<int>(seq.cameras().size());
  if (ncam != 4 && ncam != 7) {
    Fail(seq.dir(), "a HumanEva copy needs 4 (HumanEva-II) or 7 (HumanEva-I) cameras, got " +
                        std::to_string(ncam));
  }
  if (static_cast<int>(leads.size()) != ncam) Fail(seq.dir(), "one lead count per camera");
  if (!seq.has_ground_truth()) Fail(seq.dir(), "a HumanEva copy needs ground truth");
  const Version version = ncam == 4 ? Version::kTwo : Version::kOne;
  const std::vector<std::string>& names = StreamCameras(version);
  const int frames = seq.header().frame_count;
  for (const char* sub : {"Calibration_Data", "Image_Data", "Sync_Data", "Mocap_Data"}) {
    fs::create_directories(t.SubjectDir() + "/" + sub);
  }
  for (int c = 0; c < ncam; ++c) {
    Camera cam = seq.cameras()[c];
    cam.name = names[c];
    WriteCalFile(t.CalPath(names[c]), cam);
    const std::string folder = t.ImageFolder(names[c]);
    fs::create_directories(folder);
    char file[32];
    for (int k = 0; k < leads[c] + frames; ++k) {
      std::snprintf(file, sizeof(file), "/img_%04d.png", k + 1);
      WriteImageFile(folder + file, seq.Image(std::max(0, k - leads[c]), c));
    }
    WriteOfsFile(t.OfsPath(names[c]), {leads[c] + 1.0, 3.0, 2.0});
    std::string bg = t.BackgroundSource(version, names[c], 1);
    if (version == Version::kOne) bg = bg.substr(0, bg.size() - 4);  // a folder, not the .avi
    fs::create_directories(bg);
    WriteImageFile(bg + "/img_0001.png", seq.Background(c));
  }

  // Markers: each virtual segment marker XXXO followed by its Z, X and Y axis points (100 mm
  // out), then the origins without axes, then the validity markers.
  std::vector<std::string> labels;
  for (const char* seg : {"PEL", "HED", "LFE", "LTI", "RFE", "RTI", "LHU", "LRA", "RHU", "RRA"}) {
    for (const char* suffix : {"O", "Z", "X", "Y"}) labels.push_back(std::string(seg) + suffix);
  }
  for (const char* m : {"TRXO", "LCLO", "RCLO", "LFEP", "RFEP"}) labels.push_back(m);
  for (const std::string& v : ValidityMarkers()) labels.push_back(v.substr(0, v.find('|')));
  auto column = [&](const std::string& l) {
    return static_cast<int>(std::find(labels.begin(), labels.end(), l) - labels.begin());
  };
  std::vector<Endpoints> expected;
  std::vector<Eigen::Matrix3Xd> rows;
  for (int f = 0; f < frames; ++f) {
    const Endpoints& e = seq.endpoints()[f];
    if (!e.allFinite()) Fail(seq.dir(), "frame " + std::to_string(f) + " has absent endpoints");
    Eigen::Matrix3Xd m = Eigen::Matrix3Xd::Zero(3, static_cast<int>(labels.size()));
    auto segment = [&](const std::string& seg, const Eigen::Vector3d& at,
                       const Eigen::Matrix3d& axes) {
      const int k = column(seg + "O");
      m.col(k) = at;
      m.col(k + 1) = at + 100 * axes.col(2);
      m.col(k + 2) = at + 100 * axes.col(0);
      m.col(k + 3) = at + 100 * axes.col(1);
    };
    const Eigen::Vector3d hip_line = e.col(kLeftUpperLegProximal) - e.col(kRightUpperLegProximal);
    const Eigen::Matrix3d torso = FrameAlong(e.col(kTorsoProximal) - e.col(kTorsoDistal), hip_line);
    const Eigen::Vector3d pelo = e.col(kTorsoDistal) + 50 * torso.col(0);
    segment("PEL", pelo, torso);
    m.col(column("TRXO")) = e.col(kHeadProximal);
    const Eigen::Matrix3d head = FrameAlong(e.col(kHeadDistal) - e.col(kHeadProximal), hip_line);
    segment("HED", e.col(kHeadDistal), head);
    Endpoints x = e;
    x.col(kTorsoProximal) =
        e.col(kTorsoDistal) + (e.col(kHeadProximal) - pelo).norm() * torso.col(2);
    x.col(kHeadDistal) = e.col(kHeadProximal) + kHeadLengthMm * head.col(2);
    struct Limb {
      const char* upper;
      const char* lower;
      const char* proximal;  // the origin marker of the upper segment's transform
      int up, ud, lp, ld;
      bool leg;
    };
    for (const Limb& l : {Limb{"LFE", "LTI", "LFEP", kLeftUpperLegProximal, kLeftUpperLegDistal,
                               kLeftLowerLegProximal, kLeftLowerLegDistal, true},
                          Limb{"RFE", "RTI", "RFEP", kRightUpperLegProximal, kRightUpperLegDistal,
                               kRightLowerLegProximal, kRightLowerLegDistal, true},
                          Limb{"LHU", "LRA", "LCLO", kLeftUpperArmProximal, kLeftUpperArmDistal,
                               kLeftLowerArmProximal, kLeftLowerArmDistal, false},
                          Limb{"RHU", "RRA", "RCLO", kRightUpperArmProximal, kRightUpperArmDistal,
                               kRightLowerArmProximal, kRightLowerArmDistal, false}}) {
      // Legs: femur axes at the knee (LFEO), tibia axes at the ankle (LTIO). Arms: humerus axes
      // at the elbow (LHUO), radius axes at the wrist (LRAO). Each z points up the limb.
      const Eigen::Matrix3d upper = FrameAlong(e.col(l.up) - e.col(l.lp), hip_line);
      const Eigen::Matrix3d lower = FrameAlong(e.col(l.lp) - e.col(l.ld), hip_line);
      segment(l.upper, e.col(l.lp), upper);
      segment(l.lower, e.col(l.ld), lower);
      m.col(column(l.proximal)) = e.col(l.up);
      x.col(l.ud) = e.col(l.lp);  // the conversion puts the upper distal end at the joint
    }
    int i = 0;
    for (const std::string& v : ValidityMarkers()) {
      Eigen::Vector3d p = e.col(kTorsoDistal) + Eigen::Vector3d(10.0 + i, 20.0, 30.0 + 2 * i);
      if (p.sum() == 0) p.x() += 1;  // x + y + z == 0 reads as missing
      m.col(column(v.substr(0, v.find('|')))) = p;
      ++i;
    }
    expected.push_back(x);
    // Rows: two lead rows (frame 0), then rows 3 + 2f and 4 + 2f (a copy) per frame.
    if (f == 0) rows.insert(rows.end(), 2, m);
    rows.push_back(m);
    rows.push_back(m);
  }
  C3dData c3d;
  c3d.labels = labels;
  c3d.rate_hz = 120;
  c3d.first_frame = 1;
  c3d.frames = rows;
  WriteC3d(t.MocapPath(), c3d, C3dWriteOptions());
  C3dData st;
  st.labels = {"LSHO", "RSHO"};
  st.rate_hz = 120;
  Eigen::Matrix3Xd s(3, 2);
  s << 0, 14, 0, 0, 1000, 1000;
  st.frames = {s};
  WriteC3d(t.StaticPath(), st, C3dWriteOptions());
  return expected;
}

}  // namespace mocap::humaneva

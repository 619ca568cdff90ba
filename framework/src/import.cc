// `mocap import` (import.h): the spec, frames counted by decoding, backgrounds, check pictures and
// the private folder renamed into place. The calibration readers are calibration_import.cc.
#include "mocap/import.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <set>
#include <stdexcept>

#include "mocap/io.h"
#include "mocap/results_folder.h"
#include "mocap/sequence.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

std::string OneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text;
}

std::string SizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool IsImageFile(const fs::path& p) {
  static const std::set<std::string> kExtensions = {".png", ".jpg", ".jpeg",
                                                    ".bmp", ".tif", ".tiff"};
  return kExtensions.count(Lower(p.extension().string())) > 0;
}

// Names in order with digit runs compared as numbers, so that frame2 comes before frame10.
bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i])) != 0;
    const bool db = std::isdigit(static_cast<unsigned char>(b[j])) != 0;
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      std::string na = a.substr(i, ie - i), nb = b.substr(j, je - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return a.size() - i < b.size() - j;
  return a < b;
}

// 8-bit BGR, whatever the decoder gave (grey, BGRA, 16 bit).
cv::Mat ToBgr8(const cv::Mat& in) {
  cv::Mat m = in;
  if (m.depth() == CV_16U) {
    m.convertTo(m, CV_8U, 1.0 / 256.0);
  } else if (m.depth() != CV_8U) {
    m.convertTo(m, CV_8U);
  }
  if (m.channels() == 1) {
    cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
  } else if (m.channels() == 4) {
    cv::cvtColor(m, m, cv::COLOR_BGRA2BGR);
  }
  return m;
}

// ---- Frame streams: decoded one after the other, ending at the first frame that does not. ----

class FrameStream {
 public:
  virtual ~FrameStream() = default;
  // The next frame as 8-bit BGR, or false at the end (or at the first frame that fails).
  virtual bool Next(cv::Mat* bgr) = 0;
  // What the source claims: a video header's frame count, a folder's image files (-1: unknown).
  virtual int claimed() const = 0;
  virtual double fps() const { return 0.0; }
  // Why the stream ended before its claim, when known.
  const std::string& failure() const { return failure_; }
  // The file that the last Next() read (for errors).
  virtual std::string current() const = 0;

 protected:
  std::string failure_;
};

class VideoStream : public FrameStream {
 public:
  explicit VideoStream(const std::string& path) : path_(path) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) Fail(path, "missing video (or not a file)");
    bool opened = false;
    try {
      opened = capture_.open(path);
    } catch (const cv::Exception& e) {
      Fail(path, "cannot open video: " + OneLine(e.err));
    }
    if (!opened) Fail(path, "cannot open video (OpenCV has no decoder for it?)");
    const double count = capture_.get(cv::CAP_PROP_FRAME_COUNT);
    claimed_ = std::isfinite(count) && count > 0 && count < 1e9 ? static_cast<int>(count) : -1;
    const double fps = capture_.get(cv::CAP_PROP_FPS);
    fps_ = std::isfinite(fps) && fps > 0 && fps < 1e4 ? fps : 0.0;
  }
  bool Next(cv::Mat* bgr) override {
    cv::Mat frame;
    try {
      if (!capture_.read(frame) || frame.empty()) return false;
    } catch (const cv::Exception& e) {
      failure_ = "decoding failed: " + OneLine(e.err);
      return false;
    }
    *bgr = ToBgr8(frame);
    return true;
  }
  int claimed() const override { return claimed_; }
  double fps() const override { return fps_; }
  std::string current() const override { return path_; }

 private:
  std::string path_;
  cv::VideoCapture capture_;
  int claimed_ = -1;
  double fps_ = 0.0;
};

class ImageFilesStream : public FrameStream {
 public:
  explicit ImageFilesStream(std::vector<std::string> files) : files_(std::move(files)) {}
  bool Next(cv::Mat* bgr) override {
    if (next_ >= files_.size()) return false;
    const std::string& path = files_[next_++];
    cv::Mat image;
    try {
      image = cv::imread(path, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      failure_ = path + ": cannot decode: " + OneLine(e.err);
      return false;
    }
    if (image.empty()) {
      failure_ = path + ": cannot decode";
      return false;
    }
    *bgr = ToBgr8(image);
    return true;
  }
  int claimed() const override { return static_cast<int>(files_.size()); }
  std::string current() const override { return next_ == 0 ? std::string() : files_[next_ - 1]; }

 private:
  std::vector<std::string> files_;
  size_t next_ = 0;
};

std::vector<std::string> ImageFiles(const std::string& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) Fail(folder, "missing image folder (or not a folder)");
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (entry.is_regular_file(ec) && IsImageFile(entry.path())) {
      names.push_back(entry.path().filename().string());
    }
  }
  if (ec) Fail(folder, "cannot list: " + ec.message());
  if (names.empty()) Fail(folder, "holds no images (png, jpg, jpeg, bmp, tif, tiff)");
  std::sort(names.begin(), names.end(), NaturalLess);
  for (std::string& n : names) n = (fs::path(folder) / n).string();
  return names;
}

// What a path names: a camera's `video` or `images`, or a `background` (any of the three).
enum class SourceKind { kVideo, kImages, kAny };

// A video, an image folder, or (kAny, for backgrounds) one image.
std::unique_ptr<FrameStream> OpenStream(const std::string& path, SourceKind kind) {
  std::error_code ec;
  if (kind == SourceKind::kImages || (kind == SourceKind::kAny && fs::is_directory(path, ec))) {
    return std::make_unique<ImageFilesStream>(ImageFiles(path));
  }
  if (kind == SourceKind::kAny && IsImageFile(path)) {
    if (!fs::is_regular_file(path, ec)) Fail(path, "missing image");
    return std::make_unique<ImageFilesStream>(std::vector<std::string>{path});
  }
  return std::make_unique<VideoStream>(path);
}

std::string SourceOf(const ImportCameraSpec& c) { return c.video.empty() ? c.images : c.video; }

// A camera's frames or background, its errors prefixed by the spec's JSON pointer
// ("/cameras/1/video: /data/c2.avi: missing video").
std::unique_ptr<FrameStream> OpenCameraStream(const ImportCameraSpec& c, bool background) {
  const std::string key = background ? "background" : c.video.empty() ? "images" : "video";
  try {
    if (background) return OpenStream(c.background, SourceKind::kAny);
    return OpenStream(SourceOf(c), c.video.empty() ? SourceKind::kImages : SourceKind::kVideo);
  } catch (const std::runtime_error& e) {
    throw ConfigError(c.pointer + "/" + key, e.what());
  }
}

// ---- Spec -------------------------------------------------------------------------------------

std::string Resolve(const std::string& base_dir, const std::string& path) {
  const fs::path p(path);
  return (p.is_absolute() ? p : fs::path(base_dir) / p).lexically_normal().string();
}

std::string RequiredString(ConfigReader* r, const std::string& key) {
  const ConfigNode n = r->Require(key);
  if (!n.json().is_string() || n.json().get<std::string>().empty()) {
    n.Fail("must be a non-empty string");
  }
  return n.json().get<std::string>();
}

// ---- Check picture geometry -------------------------------------------------------------------

// The normalised radius up to which the radial distortion is monotonic: beyond it the polynomial
// folds back and far-away points would land inside the image.
double MonotonicRadius(const Camera& c) {
  constexpr double kMax = 20.0, kStep = 0.005;
  for (double r = kStep; r <= kMax; r += kStep) {
    const double r2 = r * r;
    const double slope =
        1.0 + 3.0 * c.kc(0) * r2 + 5.0 * c.kc(1) * r2 * r2 + 7.0 * c.kc(4) * r2 * r2 * r2;
    if (!(slope > 0.0)) return r - kStep;
  }
  return kMax;
}

// Liang-Barsky: clips a-b to the image rectangle [-0.5, w - 0.5] x [-0.5, h - 0.5].
bool ClipSegment(const Camera& c, Eigen::Vector2d* a, Eigen::Vector2d* b) {
  const Eigen::Vector2d d = *b - *a;
  double t0 = 0.0, t1 = 1.0;
  const double lo[2] = {-0.5, -0.5}, hi[2] = {c.width - 0.5, c.height - 0.5};
  for (int axis = 0; axis < 2; ++axis) {
    const double p[2] = {-d(axis), d(axis)};
    const double q[2] = {(*a)(axis)-lo[axis], hi[axis] - (*a)(axis)};
    for (int k = 0; k < 2; ++k) {
      if (p[k] == 0.0) {
        if (q[k] < 0.0) return false;
      } else {
        const double t = q[k] / p[k];
        if (p[k] < 0.0) {
          t0 = std::max(t0, t);
        } else {
          t1 = std::min(t1, t);
        }
      }
    }
  }
  if (t0 > t1) return false;
  const Eigen::Vector2d a0 = *a;
  *a = a0 + t0 * d;
  *b = a0 + t1 * d;
  return true;
}

// The world segment from p to q as image polylines (see CheckPictureGeometry).
std::vector<std::vector<Eigen::Vector2d>> ProjectSegment(const Camera& c, double r_max,
                                                         const Eigen::Vector3d& p,
                                                         const Eigen::Vector3d& q) {
  constexpr double kPieceMm = 20.0;
  const int pieces = std::clamp(static_cast<int>(std::ceil((q - p).norm() / kPieceMm)), 1, 1000);
  // Points in front of the camera (1 mm at least) within the monotonic radius.
  auto project = [&](const Eigen::Vector3d& x, Eigen::Vector2d* uv) {
    const Eigen::Vector3d xc = c.R * x + c.T;
    if (!(xc.z() > 1.0)) return false;
    if (xc.head<2>().squaredNorm() > r_max * r_max * xc.z() * xc.z()) return false;
    return c.Project(x, uv);
  };
  std::vector<std::vector<Eigen::Vector2d>> lines;
  Eigen::Vector2d prev;
  bool prev_ok = project(p, &prev);
  bool open = false;  // whether lines.back() ends at prev
  for (int i = 1; i <= pieces; ++i) {
    Eigen::Vector2d cur;
    const bool ok = project(p + (q - p) * (static_cast<double>(i) / pieces), &cur);
    if (ok && prev_ok) {
      Eigen::Vector2d a = prev, b = cur;
      if (ClipSegment(c, &a, &b)) {
        if (!open || a != prev) lines.push_back({a});
        lines.back().push_back(b);
        open = b == cur;
      } else {
        open = false;
      }
    } else {
      open = false;
    }
    prev = cur;
    prev_ok = ok;
  }
  return lines;
}

std::vector<cv::Point> ToCv(const std::vector<Eigen::Vector2d>& line, int shift) {
  std::vector<cv::Point> out;
  const double scale = 1 << shift;
  for (const Eigen::Vector2d& p : line) {
    out.emplace_back(static_cast<int>(std::lround(p.x() * scale)),
                     static_cast<int>(std::lround(p.y() * scale)));
  }
  return out;
}

// ---- The target folder ------------------------------------------------------------------------

bool MadeByImport(const fs::path& dir) {
  const fs::path header = dir / "sequence.json";
  std::error_code ec;
  if (!fs::is_regular_file(header, ec)) return false;
  try {
    const Json j = ParseJson(ReadFile(header.string()), header.string());
    return j.is_object() && j.contains("extra") && j["extra"].is_object() &&
           j["extra"].contains("import");
  } catch (const std::exception&) {
    return false;
  }
}

// Refuses a target that holds anything but a sequence of an earlier import (with --force).
void CheckTarget(const fs::path& target, const std::string& out_dir, bool force) {
  std::error_code ec;
  if (!fs::exists(target, ec)) return;
  if (!fs::is_directory(target, ec)) Fail(out_dir, "is a file, not a sequence folder");
  if (fs::is_empty(target, ec)) return;
  if (!MadeByImport(target)) {
    Fail(out_dir,
         "exists and holds files that no mocap import made; it is never replaced: "
         "choose another --out");
  }
  if (!force) {
    Fail(out_dir, "holds an earlier import; give --force to replace it, or choose another --out");
  }
  const fs::path cwd = fs::current_path(ec).lexically_normal();
  const auto rel = cwd.lexically_relative(target);
  if (!rel.empty() && *rel.begin() != "..") {
    Fail(out_dir, "is the current folder or holds it, and cannot be replaced");
  }
}

struct CameraFrames {
  int claimed = -1;
  int decoded = 0;
  int written = 0;
  bool reached_end = false;
  std::string failure;
  cv::Mat first;
};

}  // namespace

// ---- Backgrounds ------------------------------------------------------------------------------

cv::Mat MedianImage(const std::vector<cv::Mat>& images) {
  if (images.empty()) throw std::invalid_argument("MedianImage: no images");
  for (const cv::Mat& m : images) {
    if (m.size() != images[0].size() || m.type() != images[0].type() || m.depth() != CV_8U) {
      throw std::invalid_argument(
          "MedianImage: the images differ in size or type, or are not 8-bit");
    }
  }
  if (images.size() == 1) return images[0].clone();
  cv::Mat out(images[0].size(), images[0].type());
  std::vector<unsigned char> v(images.size());
  const int bytes = images[0].cols * images[0].channels();
  const size_t mid = images.size() / 2;
  for (int y = 0; y < out.rows; ++y) {
    unsigned char* o = out.ptr<unsigned char>(y);
    for (int x = 0; x < bytes; ++x) {
      for (size_t i = 0; i < images.size(); ++i) v[i] = images[i].ptr<unsigned char>(y)[x];
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
      o[x] = v[mid];
    }
  }
  return out;
}

std::vector<int> EvenlySpaced(int count, int samples) {
  std::vector<int> out;
  if (count <= 0 || samples <= 0) return out;
  if (count <= samples) {
    for (int i = 0; i < count; ++i) out.push_back(i);
    return out;
  }
  if (samples == 1) return {0};
  for (int i = 0; i < samples; ++i) {
    out.push_back(static_cast<int>(
        std::lround(static_cast<double>(i) * (count - 1) / static_cast<double>(samples - 1))));
  }
  return out;
}

// ---- Check pictures ---------------------------------------------------------------------------

CheckPictureGeometry ComputeCheckPicture(const Camera& camera, const CheckPictureOptions& options) {
  CheckPictureGeometry g;
  Eigen::Vector2d uv;
  if (camera.Project(Eigen::Vector3d::Zero(), &uv)) g.origin = uv;
  const double r_max = MonotonicRadius(camera);
  for (int a = 0; a < 3; ++a) {
    const Eigen::Vector3d tip = options.axis_mm * Eigen::Vector3d::Unit(a);
    if (camera.Project(tip, &uv)) g.axis_tips[a] = uv;
    g.axes[a] = ProjectSegment(camera, r_max, Eigen::Vector3d::Zero(), tip);
  }
  const double e = options.grid_extent_mm, s = options.grid_spacing_mm;
  if (s > 0.0 && e > 0.0) {
    const int n = static_cast<int>(std::floor(e / s + 1e-9));
    for (int i = -n; i <= n; ++i) {
      const double v = i * s;
      for (auto& l : ProjectSegment(camera, r_max, {v, -e, 0}, {v, e, 0})) g.grid.push_back(l);
      for (auto& l : ProjectSegment(camera, r_max, {-e, v, 0}, {e, v, 0})) g.grid.push_back(l);
    }
  }
  return g;
}

cv::Mat DrawCheckPicture(const cv::Mat& frame, const Camera& camera,
                         const CheckPictureOptions& options) {
  const CheckPictureGeometry g = ComputeCheckPicture(camera, options);
  cv::Mat out = frame.clone();
  constexpr int kShift = 4;  // sub-pixel drawing: coordinates in 1/16 px
  for (const auto& line : g.grid) {
    cv::polylines(out, std::vector<std::vector<cv::Point>>{ToCv(line, kShift)}, false,
                  cv::Scalar(0, 220, 255), 1, cv::LINE_AA, kShift);
  }
  const cv::Scalar colours[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 200, 0),
                                 cv::Scalar(255, 0, 0)};  // BGR: x red, y green, z blue
  for (int a = 0; a < 3; ++a) {
    for (const auto& line : g.axes[a]) {
      cv::polylines(out, std::vector<std::vector<cv::Point>>{ToCv(line, kShift)}, false, colours[a],
                    3, cv::LINE_AA, kShift);
    }
  }
  if (g.origin && camera.Inside(*g.origin)) {
    cv::circle(out, ToCv({*g.origin}, kShift)[0], 6 << kShift, cv::Scalar(255, 255, 255), 2,
               cv::LINE_AA, kShift);
  }
  return out;
}

// ---- Spec -------------------------------------------------------------------------------------

ImportSpec ReadImportSpec(const Json& spec, const std::string& base_dir,
                          const std::string& default_name) {
  const ConfigNode root(spec, "");
  if (!spec.is_object()) root.Fail("the import spec must be a JSON object");
  ConfigReader r(root);
  ImportSpec s;
  s.name = r.String("name", default_name);
  if (r.Has("fps")) s.fps = r.Double("fps", 0.0, 1e-3, 1e4);

  {
    const ConfigNode node = r.Require("calibration");
    ConfigReader c(node);
    s.calibration.pointer = node.pointer();
    if (!c.Has("format")) {
      throw ConfigError(node.ChildPointer("format"),
                        "missing key (\"opencv\", \"easymocap\" or \"humaneva\")");
    }
    s.calibration.format = c.Choice("format", "", {"opencv", "easymocap", "humaneva"});
    if (s.calibration.format == "opencv") {
      s.calibration.file = Resolve(base_dir, RequiredString(&c, "file"));
    } else if (s.calibration.format == "easymocap") {
      s.calibration.intri = Resolve(base_dir, RequiredString(&c, "intri"));
      s.calibration.extri = Resolve(base_dir, RequiredString(&c, "extri"));
    } else {
      const ConfigNode files = c.Require("files");
      if (!files.json().is_object() || files.json().empty()) {
        files.Fail("must be an object {\"CAMERA\": \"CAMERA.cal\", ...}");
      }
      for (const auto& [name, path] : files.json().items()) {
        if (!path.is_string()) {
          throw ConfigError(files.ChildPointer(name), "must be a .cal file name (a string)");
        }
        s.calibration.files.emplace_back(name, Resolve(base_dir, path.get<std::string>()));
      }
    }
    c.Finish();
  }

  {
    ConfigReader w(r.Child("world"));
    s.world.units = w.Choice("units", "mm", {"mm", "cm", "m"});
    s.world.up = w.Choice("up", "+z", {"+z", "-z", "+y", "-y", "+x", "-x"});
    if (w.Has("origin_mm")) {
      const std::vector<double> o = w.Doubles("origin_mm", {});
      if (o.size() != 3 || !std::isfinite(o[0]) || !std::isfinite(o[1]) || !std::isfinite(o[2])) {
        throw ConfigError(w.node().ChildPointer("origin_mm"), "must be [x, y, z] in mm");
      }
      s.world.origin_mm = Eigen::Vector3d(o[0], o[1], o[2]);
    }
    w.Finish();
  }

  {
    const ConfigNode cams = r.Require("cameras");
    if (!cams.json().is_array() || cams.json().empty()) {
      cams.Fail("must be a non-empty array of cameras");
    }
    std::set<std::string> names;
    for (size_t i = 0; i < cams.json().size(); ++i) {
      const ConfigNode node(cams.json()[i], cams.pointer() + "/" + std::to_string(i));
      if (!node.json().is_object()) node.Fail("must be an object {\"name\": ..., \"video\": ...}");
      ConfigReader c(node);
      ImportCameraSpec cam;
      cam.pointer = node.pointer();
      cam.name = RequiredString(&c, "name");
      // The name becomes file and folder names of the sequence.
      if (cam.name == "." || cam.name == ".." ||
          cam.name.find_first_of("/\\") != std::string::npos) {
        throw ConfigError(node.ChildPointer("name"),
                          "'" + cam.name + "' cannot name files (no '/', '\\', '.' or '..')");
      }
      if (!names.insert(cam.name).second) {
        throw ConfigError(node.ChildPointer("name"), "camera '" + cam.name + "' is given twice");
      }
      if (c.Has("video") == c.Has("images")) {
        node.Fail("needs exactly one of \"video\" (a video file) and \"images\" (a folder)");
      }
      if (c.Has("video")) cam.video = Resolve(base_dir, RequiredString(&c, "video"));
      if (c.Has("images")) cam.images = Resolve(base_dir, RequiredString(&c, "images"));
      if (c.Has("background")) cam.background = Resolve(base_dir, RequiredString(&c, "background"));
      c.Finish();
      s.cameras.push_back(std::move(cam));
    }
  }

  {
    ConfigReader f(r.Child("frames"));
    s.first = f.Int("first", 0, 0, 100000000);
    s.count = f.Int("count", -1, -1, 100000000);
    if (s.count == 0) {
      throw ConfigError(f.node().ChildPointer("count"), "must be >= 1, or -1 for all frames");
    }
    s.step = f.Int("step", 1, 1, 100000);
    f.Finish();
  }
  {
    ConfigReader b(r.Child("background"));
    s.background_samples = b.Int("samples", 25, 1, 1000);
    b.Finish();
  }
  r.Finish();
  return s;
}

ImportSpec ReadImportSpecFile(const std::string& path) {
  const Json j = ParseJson(ReadFile(path), path);
  const fs::path p = fs::absolute(fs::path(path));
  try {
    return ReadImportSpec(j, p.parent_path().string(), p.stem().string());
  } catch (const ConfigError& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

// ---- The import -------------------------------------------------------------------------------

ImportResult ImportSequence(const ImportSpec& spec, const std::string& out_dir,
                            const ImportOptions& options) {
  auto log = [&](const std::string& line) {
    if (!options.quiet) LogLine(line);
  };
  if (spec.cameras.empty()) Fail(out_dir, "the import spec has no cameras");
  fs::path target = fs::absolute(fs::path(out_dir)).lexically_normal();
  if (!target.has_filename()) target = target.parent_path();
  CheckTarget(target, out_dir, options.force);

  // 1. The image size, from each camera's first frame: every camera of a sequence shares it.
  int width = 0, height = 0;
  std::vector<double> probe_fps;
  for (size_t c = 0; c < spec.cameras.size(); ++c) {
    const ImportCameraSpec& cam = spec.cameras[c];
    if (!cam.background.empty()) OpenCameraStream(cam, true);  // missing: say so before decoding
    auto stream = OpenCameraStream(cam, false);
    probe_fps.push_back(stream->fps());
    cv::Mat frame;
    if (!stream->Next(&frame)) {
      Fail(SourceOf(cam), "camera " + cam.name + ": not even the first frame decodes" +
                              (stream->failure().empty() ? "" : " (" + stream->failure() + ")"));
    }
    if (c == 0) {
      width = frame.cols;
      height = frame.rows;
    } else if (frame.cols != width || frame.rows != height) {
      Fail(SourceOf(cam), "camera " + cam.name + ": frames are " +
                              SizeText(frame.cols, frame.rows) + ", camera " +
                              spec.cameras[0].name + "'s are " + SizeText(width, height) +
                              "; all cameras of a sequence share one image size");
    }
  }

  // fps: the recording's, from the spec or else the videos; every step-th frame is imported.
  double source_fps = spec.fps;
  std::string fps_source = "spec";
  for (size_t c = 0; c < spec.cameras.size(); ++c) {
    if (spec.fps > 0.0 || !(probe_fps[c] > 0.0)) continue;
    if (!(source_fps > 0.0)) {
      source_fps = probe_fps[c];
      fps_source = SourceOf(spec.cameras[c]);
    } else if (std::abs(probe_fps[c] - source_fps) > 1e-3) {
      log("import: camera " + spec.cameras[c].name + "'s video says " +
          std::to_string(probe_fps[c]) + " fps, the sequence takes " + std::to_string(source_fps) +
          " (" + fps_source + ")");
    }
  }
  if (!(source_fps > 0.0)) {
    throw ConfigError("/fps",
                      "missing: no camera's video gives its frame rate (image folders "
                      "have none); give \"fps\" in the spec");
  }

  // 2. The calibration, in the spec's camera order, converted to our world.
  const CalibrationSpec& cal = spec.calibration;
  std::vector<Camera> file_cameras;
  std::string cal_name;
  if (cal.format == "opencv") {
    file_cameras = ReadOpenCvCalibration(cal.file);
    cal_name = cal.file;
  } else if (cal.format == "easymocap") {
    file_cameras = ReadEasyMocapCalibration(cal.intri, cal.extri);
    cal_name = cal.intri;
  } else if (cal.format == "humaneva") {
    file_cameras = ReadHumanEvaCalibration(cal.files, width, height);
    cal_name = cal.pointer + "/files";
  } else {
    throw ConfigError(cal.pointer + "/format", "unknown calibration format '" + cal.format + "'");
  }
  std::vector<Camera> cameras;
  std::vector<std::string> names;
  for (const ImportCameraSpec& cam : spec.cameras) {
    auto it = std::find_if(file_cameras.begin(), file_cameras.end(),
                           [&](const Camera& c) { return c.name == cam.name; });
    if (it == file_cameras.end()) {
      std::string known;
      for (const Camera& c : file_cameras) known += (known.empty() ? "" : ", ") + c.name;
      throw ConfigError(cam.pointer + "/name", "camera '" + cam.name +
                                                   "' is not in the calibration " + cal_name +
                                                   " (it has " + known + ")");
    }
    std::string where = cal_name + ": camera " + cam.name;
    for (const auto& [name, path] : cal.files) {
      if (name == cam.name) where = path + ": camera " + cam.name;  // HumanEva: its own file
    }
    if (it->width > 0 && (it->width != width || it->height != height)) {
      Fail(where, "the calibration is for " + SizeText(it->width, it->height) +
                      " images, the frames (" + SourceOf(cam) + ") are " + SizeText(width, height));
    }
    Camera converted = ConvertWorld(spec.world, *it);
    converted.width = width;
    converted.height = height;
    CheckCalibration(converted, where);
    cameras.push_back(converted);
    names.push_back(cam.name);
  }
  if (file_cameras.size() > cameras.size()) {
    log("import: the calibration has " + std::to_string(file_cameras.size()) +
        " cameras, the spec imports " + std::to_string(cameras.size()));
  }

  RemoveStalePrivateFolders(target.string());
  const fs::path partial = PrivateFolderFor(target.string());
  std::error_code ec;
  fs::remove_all(partial, ec);
  ImportResult result;
  try {
    fs::create_directories(partial);
    const std::string dir = partial.string();

    // 3. Frames, decoded one after the other; the frame count is what decodes.
    std::vector<CameraFrames> frames(spec.cameras.size());
    Json cameras_json = Json::object();
    for (size_t c = 0; c < spec.cameras.size(); ++c) {
      const ImportCameraSpec& cam = spec.cameras[c];
      CameraFrames& f = frames[c];
      auto stream = OpenCameraStream(cam, false);
      f.claimed = stream->claimed();
      fs::create_directories(fs::path(dir) / "images" / cam.name);
      for (int k = 0; spec.count < 0 || f.written < spec.count; ++k) {
        cv::Mat frame;
        if (!stream->Next(&frame)) {
          f.reached_end = true;
          f.failure = stream->failure();
          break;
        }
        ++f.decoded;
        if (frame.cols != width || frame.rows != height) {
          Fail(stream->current(), "camera " + cam.name + ": frame " + std::to_string(k) + " is " +
                                      SizeText(frame.cols, frame.rows) + ", the sequence is " +
                                      SizeText(width, height));
        }
        if (k < spec.first || (k - spec.first) % spec.step != 0) continue;
        WriteImageFile(SequenceWriter::ImagePath(dir, cam.name, f.written, "png"), frame);
        if (f.written == 0) f.first = frame;
        ++f.written;
        if (options.progress) options.progress(cam.name, f.written);
      }
      if (f.reached_end && f.claimed >= 0 && f.decoded != f.claimed) {
        log("import: camera " + cam.name + ": " + SourceOf(cam) + " claims " +
            std::to_string(f.claimed) + " frames, " + std::to_string(f.decoded) + " decode" +
            (f.failure.empty() ? "" : " (" + f.failure + ")") + "; importing what decodes");
      }
      if (f.written == 0) {
        Fail(SourceOf(cam), "camera " + cam.name + ": " + std::to_string(f.decoded) +
                                " frames decode, none at or after frame " +
                                std::to_string(spec.first) + " (/frames/first)");
      }
      cameras_json[cam.name] = {
          {"source", SourceOf(cam)},      {"kind", cam.video.empty() ? "images" : "video"},
          {"frames_claimed", f.claimed},  {"frames_decoded", f.decoded},
          {"read_to_end", f.reached_end}, {"frames_imported", f.written}};
      if (!f.failure.empty()) cameras_json[cam.name]["decode_failure"] = f.failure;
    }
    int n = frames[0].written;
    size_t fewest = 0;
    for (size_t c = 1; c < frames.size(); ++c) {
      if (frames[c].written < n) {
        n = frames[c].written;
        fewest = c;
      }
    }
    for (size_t c = 0; c < frames.size(); ++c) {
      if (frames[c].written != n) {
        log("import: the cameras give different frame counts; the sequence has the fewest, " +
            std::to_string(n) + " (camera " + names[fewest] + ")");
        break;
      }
    }
    for (size_t c = 0; c < frames.size(); ++c) {
      for (int f = n; f < frames[c].written; ++f) {
        fs::remove(SequenceWriter::ImagePath(dir, names[c], f, "png"));
      }
    }

    SequenceHeader header;
    header.name = spec.name;
    header.fps = source_fps / spec.step;
    header.frame_count = n;
    header.camera_names = names;
    header.width = width;
    header.height = height;
    header.model = nullptr;
    header.image_format = "png";

    // 4. Backgrounds.
    Json backgrounds = Json::object();
    std::vector<cv::Mat> background_images;
    for (size_t c = 0; c < spec.cameras.size(); ++c) {
      const ImportCameraSpec& cam = spec.cameras[c];
      std::vector<cv::Mat> samples;
      Json b;
      if (!cam.background.empty()) {
        // Counted by decoding first, then the evenly spaced frames taken on a second pass.
        int decodable = 0;
        {
          auto stream = OpenCameraStream(cam, true);
          for (cv::Mat m; stream->Next(&m);) ++decodable;
        }
        if (decodable == 0)
          Fail(cam.background, "camera " + cam.name + ": no background frame decodes");
        const std::vector<int> pick = EvenlySpaced(decodable, spec.background_samples);
        auto stream = OpenCameraStream(cam, true);
        size_t next = 0;
        cv::Mat m;
        for (int k = 0; next < pick.size() && stream->Next(&m); ++k) {
          if (k != pick[next]) continue;
          ++next;
          if (m.cols != width || m.rows != height) {
            Fail(stream->current(), "camera " + cam.name + ": the background is " +
                                        SizeText(m.cols, m.rows) + ", the sequence is " +
                                        SizeText(width, height));
          }
          samples.push_back(m.clone());
        }
        b = {{"source", cam.background}, {"frames_decoded", decodable}};
      } else {
        for (int f : EvenlySpaced(n, spec.background_samples)) {
          const std::string path = SequenceWriter::ImagePath(dir, cam.name, f, "png");
          cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
          if (m.empty()) Fail(path, "cannot read back the frame just written");
          samples.push_back(m);
        }
        b = {{"source", "recording"}};
        log("import: camera " + cam.name + ": no background given; using the median of " +
            std::to_string(samples.size()) +
            " frames of the recording (a person who stands "
            "still stays in it)");
      }
      b["median_of"] = samples.size();
      background_images.push_back(MedianImage(samples));
      backgrounds[cam.name] = b;
    }

    // 5. Check pictures, drawn with the converted cameras over each first imported frame.
    fs::create_directories(fs::path(dir) / "check");
    for (size_t c = 0; c < cameras.size(); ++c) {
      WriteImageFile((fs::path(dir) / "check" / (names[c] + ".png")).string(),
                     DrawCheckPicture(frames[c].first, cameras[c]));
      result.check_pictures.push_back((target / "check" / (names[c] + ".png")).string());
    }

    Json calibration = {{"format", cal.format}};
    if (cal.format == "opencv") calibration["file"] = cal.file;
    if (cal.format == "easymocap") {
      calibration["intri"] = cal.intri;
      calibration["extri"] = cal.extri;
    }
    if (cal.format == "humaneva") {
      for (const auto& [name, path] : cal.files) calibration["files"][name] = path;
    }
    result.provenance = {
        {"calibration", calibration},
        {"world",
         {{"units", spec.world.units},
          {"up", spec.world.up},
          {"origin_mm",
           {spec.world.origin_mm.x(), spec.world.origin_mm.y(), spec.world.origin_mm.z()}}}},
        {"frames",
         {{"first", spec.first}, {"count", spec.count}, {"step", spec.step}, {"imported", n}}},
        {"fps", {{"recording", source_fps}, {"source", fps_source}}},
        {"cameras", cameras_json},
        {"background", backgrounds}};
    header.extra["import"] = result.provenance;
    result.frame_count = n;
    SequenceWriter writer(dir, header, cameras);
    for (size_t c = 0; c < cameras.size(); ++c) {
      writer.WriteBackground(static_cast<int>(c), background_images[c]);
    }
    writer.Finish();

    // 6. Into place: the earlier import that CheckTarget allowed, or an empty folder, goes first.
    CheckTarget(target, out_dir, options.force);
    if (fs::exists(target, ec)) fs::remove_all(target);
    fs::rename(partial, target);
  } catch (...) {
    fs::remove_all(partial, ec);
    throw;
  }
  result.dir = target.string();
  result.cameras = names;
  return result;
}

}  // namespace mocap

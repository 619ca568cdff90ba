#include "mocap/sequence.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <stdexcept>
#include <utility>

#include "mocap/config.h"
#include "mocap/io.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

constexpr int kEndpointColumns = 3 * kNumEndpoints;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::string Join(const std::string& dir, const std::string& a) {
  return (fs::path(dir) / a).string();
}
std::string Join(const std::string& dir, const std::string& a, const std::string& b) {
  return (fs::path(dir) / a / b).string();
}

std::string HeaderPath(const std::string& dir) { return Join(dir, "sequence.json"); }
std::string CalPath(const std::string& dir, const std::string& camera) {
  return Join(dir, "calibration", camera + ".cal");
}
std::string BackgroundPath(const std::string& dir, const std::string& camera) {
  return Join(dir, "background", camera + ".png");
}
std::string MaskPath(const std::string& dir, const std::string& camera) {
  return Join(dir, "masks", camera + ".png");
}
std::string EndpointsPath(const std::string& dir) {
  return Join(dir, "ground_truth", "endpoints.csv");
}
std::string StatesPath(const std::string& dir) { return Join(dir, "ground_truth", "states.csv"); }

// Camera names become file names, so they must not escape their folder or collide.
void CheckCameraNames(const std::string& where, const std::vector<std::string>& names) {
  if (names.empty()) Fail(where, "no cameras");
  std::set<std::string> seen;
  for (const std::string& n : names) {
    if (n.empty() || n == "." || n == ".." || n.find('/') != std::string::npos ||
        n.find('\\') != std::string::npos) {
      Fail(where, "invalid camera name '" + n + "'");
    }
    if (!seen.insert(n).second) Fail(where, "duplicate camera name '" + n + "'");
  }
}

// The format is the image file extension (and cv::imwrite's codec choice).
void CheckImageFormat(const std::string& where, const std::string& format) {
  bool ok = !format.empty();
  for (char c : format) ok = ok && std::isalnum(static_cast<unsigned char>(c));
  if (!ok) Fail(where, "invalid image_format '" + format + "'");
}

// ---- sequence.json ----------------------------------------------------------------------------

const nlohmann::json& Key(const std::string& path, const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) Fail(path, std::string("missing key '") + key + "'");
  return *it;
}

int IntKey(const std::string& path, const nlohmann::json& j, const char* key, int min_value) {
  const nlohmann::json& v = Key(path, j, key);
  if (!v.is_number_integer()) {
    Fail(path, std::string("key '") + key + "' must be an integer, got " + v.dump());
  }
  // Compare as long long so that huge values are rejected rather than wrapped.
  const long long value =
      v.is_number_unsigned()
          ? static_cast<long long>(std::min<unsigned long long>(
                v.get<unsigned long long>(),
                static_cast<unsigned long long>(std::numeric_limits<long long>::max())))
          : v.get<long long>();
  if (value < min_value || value > std::numeric_limits<int>::max()) {
    Fail(path, std::string("key '") + key + "' must be an integer >= " + std::to_string(min_value) +
                   ", got " + v.dump());
  }
  return static_cast<int>(value);
}

std::string StringKey(const std::string& path, const nlohmann::json& j, const char* key) {
  const nlohmann::json& v = Key(path, j, key);
  if (!v.is_string())
    Fail(path, std::string("key '") + key + "' must be a string, got " + v.dump());
  return v.get<std::string>();
}

SequenceHeader ParseHeader(const std::string& path) {
  const nlohmann::json j = ParseJson(ReadFile(path), path);
  if (!j.is_object()) Fail(path, "must be a JSON object, got " + std::string(j.type_name()));

  SequenceHeader h;
  h.name = StringKey(path, j, "name");
  const nlohmann::json& fps = Key(path, j, "fps");
  if (!fps.is_number() || !(fps.get<double>() > 0.0) || !std::isfinite(fps.get<double>())) {
    Fail(path, "key 'fps' must be a positive number, got " + fps.dump());
  }
  h.fps = fps.get<double>();
  h.frame_count = IntKey(path, j, "frame_count", 0);
  const nlohmann::json& cameras = Key(path, j, "cameras");
  if (!cameras.is_array()) Fail(path, "key 'cameras' must be an array, got " + cameras.dump());
  for (const nlohmann::json& c : cameras) {
    if (!c.is_string()) Fail(path, "key 'cameras' must hold strings, got " + c.dump());
    h.camera_names.push_back(c.get<std::string>());
  }
  CheckCameraNames(path, h.camera_names);
  h.width = IntKey(path, j, "width", 1);
  h.height = IntKey(path, j, "height", 1);
  h.model = Key(path, j, "model");
  h.image_format = StringKey(path, j, "image_format");
  CheckImageFormat(path, h.image_format);
  h.extra = Key(path, j, "extra");
  return h;
}

nlohmann::json HeaderToJson(const SequenceHeader& h) {
  nlohmann::json j = nlohmann::json::object();
  j["name"] = h.name;
  j["fps"] = h.fps;
  j["frame_count"] = h.frame_count;
  j["cameras"] = h.camera_names;
  j["width"] = h.width;
  j["height"] = h.height;
  j["model"] = h.model;
  j["image_format"] = h.image_format;
  j["extra"] = h.extra;
  return j;
}

// ---- CSV ------------------------------------------------------------------------------------
//
// One header line ("frame,..."), then one line per frame: the frame number and the values,
// comma-separated, printed with %.17g so that reading gives back the very same doubles (NaN,
// which models use for missing endpoints, prints as "nan" and reads back as NaN).

void AppendNumber(std::string* out, double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  *out += buffer;
}

std::string Compact(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g", value);
  return buffer;
}

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

std::vector<std::string> SplitCommas(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    fields.push_back(Trim(line.substr(start, comma == std::string::npos ? comma : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

// A parsed CSV: one row of values (without the frame column) per frame.
struct CsvTable {
  std::vector<std::vector<double>> rows;
};

// Which values a CSV may hold: finite with |v| <= max_abs, and NaN where `nan_allowed`.
struct CsvValueRule {
  double max_abs;
  bool nan_allowed;
  std::string unit;  // for the error message
};

// Reads `path` whose header announces the column count; `expected_values`, when >= 0, is the
// number of values (frame column excluded) every row must have.
CsvTable ReadCsv(const std::string& path, int frame_count, int expected_values,
                 const CsvValueRule& rule) {
  std::vector<std::string> lines = SplitLines(ReadFile(path));
  // Trailing blank lines (an editor's final newline) are harmless; blank lines inside are not.
  while (!lines.empty() && Trim(lines.back()).empty()) lines.pop_back();
  if (lines.empty()) Fail(path, "empty file, expected a header line");

  const std::vector<std::string> header = SplitCommas(lines[0]);
  if (header[0] != "frame") Fail(path, "line 1: expected a header starting with 'frame'");
  const int values = static_cast<int>(header.size()) - 1;
  if (expected_values >= 0 && values != expected_values) {
    Fail(path, "line 1: expected " + std::to_string(expected_values + 1) + " columns, got " +
                   std::to_string(values + 1));
  }
  const int rows = static_cast<int>(lines.size()) - 1;
  if (rows != frame_count) {
    Fail(path, "expected " + std::to_string(frame_count) + " frame rows (frame_count), got " +
                   std::to_string(rows));
  }

  CsvTable table;
  table.rows.reserve(rows);
  for (int frame = 0; frame < rows; ++frame) {
    const std::string where =
        "line " + std::to_string(frame + 2) + " (frame " + std::to_string(frame) + "): ";
    const std::vector<std::string> fields = SplitCommas(lines[frame + 1]);
    if (static_cast<int>(fields.size()) != values + 1) {
      Fail(path, where + "expected " + std::to_string(values + 1) + " numbers, got " +
                     std::to_string(fields.size()));
    }
    std::vector<double> row(values);
    for (int i = 0; i <= values; ++i) {
      const std::string& f = fields[i];
      char* end = nullptr;
      const double v = std::strtod(f.c_str(), &end);
      if (f.empty() || end != f.c_str() + f.size()) {
        Fail(path, where + "field " + std::to_string(i + 1) + " is not a number: '" + f + "'");
      }
      if (i == 0) {
        if (v != frame) {
          Fail(path,
               where + "expected frame number " + std::to_string(frame) + ", got '" + f + "'");
        }
      } else {
        // strtod reads "inf", "nan" and "1e999" (as inf) without complaint.
        const bool allowed_nan = std::isnan(v) && rule.nan_allowed;
        if (!allowed_nan && !(std::abs(v) <= rule.max_abs)) {
          Fail(path, where + "column " + std::to_string(i + 1) + " (" + header[i] + ") is '" + f +
                         "', expected a finite number within +-" + Compact(rule.max_abs) +
                         rule.unit + (rule.nan_allowed ? " (or nan for an absent value)" : ""));
        }
        row[i - 1] = v;
      }
    }
    table.rows.push_back(std::move(row));
  }
  return table;
}

std::string EndpointsCsv(const std::vector<Endpoints>& endpoints) {
  // Columns in Endpoint order (body_model.h): x, y, z of endpoint 0, then of endpoint 1, ...
  std::string out = "frame";
  for (int e = 0; e < kNumEndpoints; ++e) {
    for (const char* axis : {"x", "y", "z"}) out += "," + std::string(axis) + std::to_string(e);
  }
  out += '\n';
  for (size_t f = 0; f < endpoints.size(); ++f) {
    out += std::to_string(f);
    for (int e = 0; e < kNumEndpoints; ++e) {
      for (int a = 0; a < 3; ++a) {
        out += ',';
        AppendNumber(&out, endpoints[f](a, e));
      }
    }
    out += '\n';
  }
  return out;
}

std::string StatesCsv(const std::vector<State>& states) {
  std::string out = "frame";
  const Eigen::Index n = states.empty() ? 0 : states[0].size();
  for (Eigen::Index i = 0; i < n; ++i) out += ",s" + std::to_string(i);
  out += '\n';
  for (size_t f = 0; f < states.size(); ++f) {
    out += std::to_string(f);
    for (Eigen::Index i = 0; i < n; ++i) {
      out += ',';
      AppendNumber(&out, states[f](i));
    }
    out += '\n';
  }
  return out;
}

bool Exists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

// Decodes an 8-bit BGR image and checks its size; `what` says which frame/camera it is for.
cv::Mat ReadImage(const std::string& path, int width, int height, const std::string& what) {
  if (!Exists(path)) Fail(path, "missing image (" + what + ")");
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    Fail(path, "cannot read image (" + what + "): " + e.what());
  }
  if (image.empty()) Fail(path, "cannot read image (" + what + ")");
  if (image.cols != width || image.rows != height) {
    Fail(path, "image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                   ", sequence.json says " + std::to_string(width) + "x" + std::to_string(height) +
                   " (" + what + ")");
  }
  return image;
}

void CheckImageToWrite(const std::string& path, const cv::Mat& bgr, int width, int height) {
  if (bgr.type() != CV_8UC3) {
    Fail(path, "expected an 8-bit 3-channel BGR image, got type " + std::to_string(bgr.type()));
  }
  if (bgr.cols != width || bgr.rows != height) {
    Fail(path, "image is " + std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                   ", the sequence is " + std::to_string(width) + "x" + std::to_string(height));
  }
}

}  // namespace

void WriteImageFile(const std::string& path, const cv::Mat& bgr) {
  WriteFileAtomicWith(path, [&bgr](const std::string& tmp) {
    bool written = false;
    try {
      written = cv::imwrite(tmp, bgr);
    } catch (const cv::Exception& e) {
      throw std::runtime_error("cv::imwrite: " + e.err);  // e.what() spans lines
    }
    if (!written) throw std::runtime_error("cv::imwrite returned false");
  });
}

// ---- SequenceReader -------------------------------------------------------------------------

SequenceSource::~SequenceSource() = default;

SequenceReader::SequenceReader(std::string dir, SequenceHeader header, std::vector<Camera> cameras,
                               std::vector<Endpoints> endpoints, std::vector<State> states,
                               std::shared_ptr<const SequenceSource> source)
    : dir_(std::move(dir)),
      header_(std::move(header)),
      cameras_(std::move(cameras)),
      endpoints_(std::move(endpoints)),
      states_(std::move(states)),
      source_(std::move(source)) {
  const auto frames = static_cast<size_t>(header_.frame_count);
  if (cameras_.size() != header_.camera_names.size() || !source_ ||
      (!endpoints_.empty() && endpoints_.size() != frames) ||
      (!states_.empty() && states_.size() != frames)) {
    Fail(dir_, "inconsistent sequence: cameras, ground truth and frame count differ");
  }
}

SequenceReader::SequenceReader(const std::string& dir) : dir_(dir) {
  const std::string header_path = HeaderPath(dir_);
  if (!Exists(header_path)) {
    Fail(header_path, "missing (not a sequence folder, or an unfinished sequence)");
  }
  header_ = ParseHeader(header_path);

  for (const std::string& name : header_.camera_names) {
    Camera camera = ReadCalFile(CalPath(dir_, name), header_.width, header_.height);
    camera.name = name;
    cameras_.push_back(std::move(camera));
  }

  // Images are decoded lazily, but a missing one is cheap to spot now rather than hours into
  // a run.
  for (int c = 0; c < static_cast<int>(cameras_.size()); ++c) {
    for (int f = 0; f < header_.frame_count; ++f) {
      const std::string path =
          SequenceWriter::ImagePath(dir_, header_.camera_names[c], f, header_.image_format);
      if (!Exists(path)) {
        Fail(path, "missing image (frame " + std::to_string(f) + ", camera " +
                       header_.camera_names[c] + ")");
      }
    }
  }

  const std::string endpoints_path = EndpointsPath(dir_);
  if (Exists(endpoints_path)) {
    const CsvTable t = ReadCsv(endpoints_path, header_.frame_count, kEndpointColumns,
                               {kMaxGroundTruthMm, true, " mm"});
    endpoints_.reserve(t.rows.size());
    for (const std::vector<double>& row : t.rows) {
      endpoints_.push_back(Eigen::Map<const Endpoints>(row.data()));
    }
  }
  const std::string states_path = StatesPath(dir_);
  if (Exists(states_path)) {
    const CsvTable t =
        ReadCsv(states_path, header_.frame_count, -1, {kMaxStateMagnitude, false, ""});
    states_.reserve(t.rows.size());
    for (const std::vector<double>& row : t.rows) {
      states_.push_back(Eigen::Map<const State>(row.data(), static_cast<Eigen::Index>(row.size())));
    }
  }
  if (!endpoints_.empty()) CheckSubjectInView();
}

// A calibration can be sane on its own and still look away from the scene (a flipped R, a
// translation in metres): the subject of the first frame must be in front of every camera and
// project near its image.
void SequenceReader::CheckSubjectInView() const {
  const Endpoints& first = endpoints_[0];
  // A nan coordinate marks an absent endpoint (the metric skips it).
  Eigen::Vector3d subject = first.col(kTorsoDistal);
  std::string what = "pelvis";
  if (!subject.allFinite()) {
    // No pelvis: the mean of the endpoints present.
    subject.setZero();
    int present = 0;
    for (int e = 0; e < kNumEndpoints; ++e) {
      if (first.col(e).allFinite()) {
        subject += first.col(e);
        ++present;
      }
    }
    if (present == 0) {
      Fail(EndpointsPath(dir_),
           "line 2 (frame 0): every endpoint is nan; the first frame must "
           "place the subject");
    }
    subject /= present;
    what = "mean endpoint";
  }
  char position[96];
  std::snprintf(position, sizeof(position), "(%.0f, %.0f, %.0f) mm", subject.x(), subject.y(),
                subject.z());
  const std::string subject_text =
      "the ground-truth " + what + " of frame 0 " + position + " (ground_truth/endpoints.csv)";
  for (const Camera& c : cameras_) {
    const std::string where = CalPath(dir_, c.name) + ": camera " + c.name;
    const double depth = (c.R * subject + c.T).z();
    Eigen::Vector2d uv;
    if (!c.Project(subject, &uv)) {
      Fail(where, subject_text + " is behind the camera (depth " + Compact(depth) + " mm)");
    }
    const double w = c.width, h = c.height;
    const double margin = kSubjectViewMargin;
    if (!(uv.x() >= -margin * w && uv.x() <= (1 + margin) * w && uv.y() >= -margin * h &&
          uv.y() <= (1 + margin) * h)) {
      Fail(where, subject_text + " projects to (" + Compact(uv.x()) + ", " + Compact(uv.y()) +
                      ") px, more than " + Compact(margin) + " image sizes outside the " +
                      std::to_string(c.width) + "x" + std::to_string(c.height) + " image");
    }
  }
}

cv::Mat SequenceReader::Image(int frame, int camera) const {
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) {
    Fail(dir_, "camera index " + std::to_string(camera) + " out of range [0, " +
                   std::to_string(cameras_.size()) + ")");
  }
  const std::string& name = header_.camera_names[camera];
  if (frame < 0 || frame >= header_.frame_count) {
    Fail(dir_, "frame " + std::to_string(frame) + " out of range [0, " +
                   std::to_string(header_.frame_count) + ") (camera " + name + ")");
  }
  if (source_) return source_->Image(frame, camera);
  return ReadImage(SequenceWriter::ImagePath(dir_, name, frame, header_.image_format),
                   header_.width, header_.height,
                   "frame " + std::to_string(frame) + ", camera " + name);
}

cv::Mat SequenceReader::Background(int camera) const {
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) {
    Fail(dir_, "camera index " + std::to_string(camera) + " out of range [0, " +
                   std::to_string(cameras_.size()) + ")");
  }
  if (source_) return source_->Background(camera);
  const std::string& name = header_.camera_names[camera];
  return ReadImage(BackgroundPath(dir_, name), header_.width, header_.height,
                   "background, camera " + name);
}

cv::Mat SequenceReader::Mask(int camera) const {
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) {
    Fail(dir_, "camera index " + std::to_string(camera) + " out of range [0, " +
                   std::to_string(cameras_.size()) + ")");
  }
  const std::string& name = header_.camera_names[camera];
  const std::string path = MaskPath(dir_, name);
  if (!Exists(path)) return cv::Mat();
  cv::Mat grey;
  try {
    grey = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    Fail(path, "cannot read mask (camera " + name + "): " + e.what());
  }
  if (grey.empty()) Fail(path, "cannot read mask (camera " + name + ")");
  if (grey.cols != header_.width || grey.rows != header_.height) {
    Fail(path, "mask is " + std::to_string(grey.cols) + "x" + std::to_string(grey.rows) +
                   ", sequence.json says " + std::to_string(header_.width) + "x" +
                   std::to_string(header_.height) + " (camera " + name + ")");
  }
  cv::Mat mask;
  cv::threshold(grey, mask, 127, 255, cv::THRESH_BINARY);
  return mask;
}

std::vector<cv::Mat> SequenceReader::Images(int frame) const {
  std::vector<cv::Mat> images;
  for (size_t c = 0; c < cameras_.size(); ++c) images.push_back(Image(frame, static_cast<int>(c)));
  return images;
}

std::vector<cv::Mat> SequenceReader::Backgrounds() const {
  std::vector<cv::Mat> backgrounds;
  for (size_t c = 0; c < cameras_.size(); ++c)
    backgrounds.push_back(Background(static_cast<int>(c)));
  return backgrounds;
}

std::vector<cv::Mat> SequenceReader::Masks() const {
  std::vector<cv::Mat> masks;
  for (size_t c = 0; c < cameras_.size(); ++c) masks.push_back(Mask(static_cast<int>(c)));
  return masks;
}

// ---- SequenceWriter -------------------------------------------------------------------------

SequenceWriter::SequenceWriter(const std::string& dir, SequenceHeader header,
                               std::vector<Camera> cameras)
    : dir_(dir), header_(std::move(header)), cameras_(std::move(cameras)) {
  const std::string where = HeaderPath(dir_);
  if (header_.camera_names.empty()) {
    for (const Camera& c : cameras_) header_.camera_names.push_back(c.name);
  }
  CheckCameraNames(where, header_.camera_names);
  if (header_.camera_names.size() != cameras_.size()) {
    Fail(where, std::to_string(header_.camera_names.size()) + " camera names for " +
                    std::to_string(cameras_.size()) + " cameras");
  }
  for (size_t i = 0; i < cameras_.size(); ++i) {
    Camera& c = cameras_[i];
    if (c.name.empty()) c.name = header_.camera_names[i];
    if (c.name != header_.camera_names[i]) {
      Fail(where, "camera " + std::to_string(i) + " is named '" + c.name + "', the header says '" +
                      header_.camera_names[i] + "'");
    }
    // The reader refuses a meaningless calibration; so does the writer, before any image.
    CheckCalibration(c, where + ": camera " + c.name);
    // The reader takes the image size from the header, so a differing camera would not
    // round-trip.
    if (c.width != header_.width || c.height != header_.height) {
      Fail(where, "camera " + c.name + " is " + std::to_string(c.width) + "x" +
                      std::to_string(c.height) + ", the header says " +
                      std::to_string(header_.width) + "x" + std::to_string(header_.height));
    }
  }
  if (header_.frame_count < 0) Fail(where, "negative frame_count");
  if (header_.width < 1 || header_.height < 1) Fail(where, "image size must be positive");
  if (!(header_.fps > 0.0) || !std::isfinite(header_.fps)) Fail(where, "fps must be positive");
  CheckImageFormat(where, header_.image_format);
  if (!cv::haveImageWriter("x." + header_.image_format)) {
    Fail(where, "OpenCV cannot write image_format '" + header_.image_format + "'");
  }

  // Rewriting an existing folder: drop its header first, so that until Finish the folder is
  // recognisably incomplete rather than an old header over a mix of old and new files.
  std::error_code remove_error;
  fs::remove(where, remove_error);
  if (Exists(where)) Fail(where, "cannot remove the old header: " + remove_error.message());

  // All folders up front, so concurrent WriteImage calls never race to create them.
  for (const std::string& name : header_.camera_names) {
    const std::string folder = Join(dir_, "images", name);
    std::error_code ec;
    fs::create_directories(folder, ec);
    if (ec && !fs::is_directory(folder)) Fail(folder, "cannot create folder: " + ec.message());
  }
  for (const Camera& c : cameras_) WriteCalFile(CalPath(dir_, c.name), c);
}

void SequenceWriter::WriteBackground(int camera, const cv::Mat& bgr) {
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) {
    Fail(dir_, "camera index " + std::to_string(camera) + " out of range");
  }
  const std::string path = BackgroundPath(dir_, header_.camera_names[camera]);
  CheckImageToWrite(path, bgr, header_.width, header_.height);
  WriteImageFile(path, bgr);
}

void SequenceWriter::WriteImage(int frame, int camera, const cv::Mat& bgr) {
  // Only reads members, so concurrent calls for different (frame, camera) are safe.
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) {
    Fail(dir_, "camera index " + std::to_string(camera) + " out of range");
  }
  if (frame < 0 || frame >= header_.frame_count) {
    Fail(dir_, "frame " + std::to_string(frame) + " out of range [0, " +
                   std::to_string(header_.frame_count) + ")");
  }
  const std::string path =
      ImagePath(dir_, header_.camera_names[camera], frame, header_.image_format);
  CheckImageToWrite(path, bgr, header_.width, header_.height);
  WriteImageFile(path, bgr);
}

void SequenceWriter::SetGroundTruth(std::vector<Endpoints> endpoints, std::vector<State> states) {
  const auto count = static_cast<size_t>(header_.frame_count);
  if (!endpoints.empty() && endpoints.size() != count) {
    Fail(EndpointsPath(dir_), std::to_string(endpoints.size()) + " frames of endpoints for " +
                                  std::to_string(count) + " frames");
  }
  if (!states.empty() && states.size() != count) {
    Fail(StatesPath(dir_), std::to_string(states.size()) + " frames of states for " +
                               std::to_string(count) + " frames");
  }
  for (size_t f = 0; f < states.size(); ++f) {
    if (states[f].size() != states[0].size()) {
      Fail(StatesPath(dir_), "frame " + std::to_string(f) + " has " +
                                 std::to_string(states[f].size()) + " values, frame 0 has " +
                                 std::to_string(states[0].size()));
    }
  }
  endpoints_ = std::move(endpoints);
  states_ = std::move(states);
}

void SequenceWriter::Finish() {
  // A sequence.json promises a complete sequence, so check every image is there first.
  for (size_t c = 0; c < cameras_.size(); ++c) {
    for (int f = 0; f < header_.frame_count; ++f) {
      const std::string path = ImagePath(dir_, header_.camera_names[c], f, header_.image_format);
      if (!Exists(path)) {
        Fail(path, "not written before Finish (frame " + std::to_string(f) + ", camera " +
                       header_.camera_names[c] + ")");
      }
    }
  }
  // Absent ground truth must also be absent on disk: a stale file from an earlier sequence in
  // the same folder would otherwise be read back as this one's.
  auto write_or_remove = [](const std::string& path, bool present, const std::string& text) {
    if (present) {
      WriteFileAtomic(path, text);
    } else {
      std::error_code ec;
      fs::remove(path, ec);
      if (Exists(path)) Fail(path, "cannot remove stale ground truth: " + ec.message());
    }
  };
  write_or_remove(EndpointsPath(dir_), !endpoints_.empty(),
                  endpoints_.empty() ? "" : EndpointsCsv(endpoints_));
  write_or_remove(StatesPath(dir_), !states_.empty(), states_.empty() ? "" : StatesCsv(states_));
  std::string json;
  try {
    json = HeaderToJson(header_).dump(2) + "\n";
  } catch (const nlohmann::json::exception& e) {
    Fail(HeaderPath(dir_), std::string("cannot serialise the header: ") + e.what());
  }
  WriteFileAtomic(HeaderPath(dir_), json);
}

std::string SequenceWriter::ImagePath(const std::string& dir, const std::string& camera, int frame,
                                      const std::string& format) {
  char name[32];
  std::snprintf(name, sizeof(name), "%05d.", frame);
  return Join(dir, "images", camera) + "/" + name + format;
}

}  // namespace mocap

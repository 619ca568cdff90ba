// Calibration files of other tools (OpenCV FileStorage, EasyMocap, HumanEva) and the conversion of
// their world to ours: the first half of import.h.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <set>
#include <stdexcept>

#include "mocap/import.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

std::string Number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.6g", v);
  return buffer;
}

// cv::Exception's what() spans lines; its err is the one-line reason.
std::string OneLine(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text.empty() ? "unknown error" : text;
}

// The largest matrix a calibration key holds (a 3x3, or 14 distortion coefficients) with room.
constexpr int kMaxValues = 64;

void AppendNumbers(const cv::FileNode& node, const std::string& where, std::vector<double>* out,
                   int depth) {
  if (node.isInt() || node.isReal()) {
    out->push_back(static_cast<double>(node));
    return;
  }
  if (!node.isSeq() || depth > 2) Fail(where, "expected numbers");
  for (auto it = node.begin(); it != node.end(); ++it) {
    if (static_cast<int>(out->size()) >= kMaxValues) Fail(where, "too many values");
    AppendNumbers(*it, where, out, depth + 1);
  }
}

// A matrix as row-major numbers: an !!opencv-matrix (rows, cols, data; read here rather than by
// cv::read, which would allocate whatever `rows` x `cols` the file claims), a (nested) list of
// numbers, or one number.
std::vector<double> Numbers(const cv::FileNode& node, const std::string& where) {
  std::vector<double> values;
  if (node.isMap()) {
    const cv::FileNode rows = node["rows"], cols = node["cols"], data = node["data"];
    if (!rows.isInt() || !cols.isInt() || data.isNone()) {
      Fail(where, "expected an opencv-matrix (rows, cols, data) or a list of numbers");
    }
    const int r = static_cast<int>(rows), c = static_cast<int>(cols);
    AppendNumbers(data, where, &values, 0);
    if (r < 0 || c < 0 || static_cast<long long>(r) * c != static_cast<long long>(values.size())) {
      Fail(where, "rows x cols = " + std::to_string(r) + " x " + std::to_string(c) + " but " +
                      std::to_string(values.size()) + " data values");
    }
  } else {
    AppendNumbers(node, where, &values, 0);
  }
  for (double v : values) {
    if (!std::isfinite(v)) Fail(where, "a value is not finite (NaN or infinite)");
  }
  return values;
}

// The first of `keys` that `node` holds (its name in *found), or a none node.
cv::FileNode FindKey(const cv::FileNode& node, const std::vector<std::string>& keys,
                     std::string* found) {
  if (!node.isMap()) return cv::FileNode();
  for (const std::string& k : keys) {
    cv::FileNode n = node[k];
    if (!n.isNone()) {
      *found = k;
      return n;
    }
  }
  return cv::FileNode();
}

std::string KeyList(const std::vector<std::string>& keys) {
  std::string out;
  for (size_t i = 0; i < keys.size(); ++i) {
    out += (i == 0 ? "" : i + 1 == keys.size() ? " or " : ", ") + keys[i];
  }
  return out;
}

const std::vector<std::string> kIntrinsicKeys = {"camera_matrix", "K", "intrinsic", "intrinsics"};
const std::vector<std::string> kDistortionKeys = {"distortion_coefficients", "dist", "D",
                                                  "dist_coeffs"};
const std::vector<std::string> kRvecKeys = {"rvec", "rotation_vector"};
const std::vector<std::string> kRotationKeys = {"R", "rotation"};
const std::vector<std::string> kTranslationKeys = {"tvec", "translation_vector", "T", "t",
                                                   "translation"};

void SetIntrinsics(const std::vector<double>& k, const std::string& where, Camera* camera) {
  if (k.size() != 9)
    Fail(where, "expected a 3x3 matrix, got " + std::to_string(k.size()) + " values");
  if (k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || std::abs(k[8] - 1.0) > 1e-9) {
    Fail(where, "expected [fx s cx; 0 fy cy; 0 0 1], got a bottom-left of " + Number(k[3]) + " " +
                    Number(k[6]) + " " + Number(k[7]) + " and K(2,2) = " + Number(k[8]));
  }
  if (!(k[0] > 0.0) || !(k[4] > 0.0)) {
    Fail(where, "focal lengths fx = " + Number(k[0]) + ", fy = " + Number(k[4]) + " must be > 0");
  }
  camera->fc = Eigen::Vector2d(k[0], k[4]);
  camera->cc = Eigen::Vector2d(k[2], k[5]);
  camera->alpha_c = k[1] / k[0];  // u = fx (xd + alpha_c yd) + cx, so s = fx alpha_c
}

void SetDistortion(const std::vector<double>& d, const std::string& where, Camera* camera) {
  static const char* const kNames[] = {"k1", "k2", "p1", "p2", "k3", "k4", "k5",
                                       "k6", "s1", "s2", "s3", "s4", "tx", "ty"};
  const size_t n = d.size();
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    Fail(where,
         "expected 4, 5, 8, 12 or 14 distortion coefficients (OpenCV's k1 k2 p1 p2 [k3 "
         "[k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]), got " +
             std::to_string(n));
  }
  for (size_t i = 5; i < n; ++i) {
    if (d[i] != 0.0) {
      Fail(where, std::string("coefficient ") + kNames[i] + " = " + Number(d[i]) +
                      " is not zero, but our camera model has only k1 k2 p1 p2 k3 (no rational, "
                      "thin-prism or tilt terms): calibrate without those flags");
    }
  }
  camera->kc.setZero();
  for (size_t i = 0; i < std::min<size_t>(n, 5); ++i) camera->kc(static_cast<int>(i)) = d[i];
}

Eigen::Matrix3d RodriguesMatrix(const std::vector<double>& r, const std::string& where) {
  if (r.size() != 3) {
    Fail(where, "expected a Rodrigues vector of 3 values, got " + std::to_string(r.size()));
  }
  cv::Mat rvec = (cv::Mat_<double>(3, 1) << r[0], r[1], r[2]), m;
  cv::Rodrigues(rvec, m);
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R(i, j) = m.at<double>(i, j);
  }
  return R;
}

Eigen::Matrix3d RotationMatrix(const std::vector<double>& r, const std::string& where) {
  if (r.size() != 9) {
    Fail(where, "expected a 3x3 rotation matrix, got " + std::to_string(r.size()) + " values");
  }
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R(i, j) = r[3 * i + j];
  }
  const double error = (R * R.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (!(error <= kRotationTolerance)) {
    Fail(where, "not a rotation: |R R^T - I| = " + Number(error) + " (at most " +
                    Number(kRotationTolerance) + ")");
  }
  if (!(R.determinant() > 0)) Fail(where, "a reflection (det R = -1), not a rotation");
  return R;
}

Eigen::Vector3d Translation(const std::vector<double>& t, const std::string& where) {
  if (t.size() != 3) Fail(where, "expected 3 values, got " + std::to_string(t.size()));
  return Eigen::Vector3d(t[0], t[1], t[2]);
}

int SizeValue(const cv::FileNode& n, const std::string& where) {
  const std::vector<double> v = Numbers(n, where);
  if (v.size() != 1 || !(v[0] >= 1 && v[0] <= 1e6) || v[0] != std::floor(v[0])) {
    Fail(where, "expected a positive whole number of pixels");
  }
  return static_cast<int>(v[0]);
}

// One camera from the keys of kIntrinsicKeys ... in `node`.
Camera CameraFromNode(const cv::FileNode& node, const std::string& file, const std::string& name) {
  const std::string prefix = file + ": camera " + name;
  auto where = [&](const std::string& key) { return prefix + ": key " + key; };
  Camera camera;
  camera.name = name;
  camera.width = camera.height = 0;
  std::string key;

  cv::FileNode k = FindKey(node, kIntrinsicKeys, &key);
  if (k.isNone()) Fail(prefix, "no " + KeyList(kIntrinsicKeys) + " (the 3x3 camera matrix)");
  SetIntrinsics(Numbers(k, where(key)), where(key), &camera);

  cv::FileNode d = FindKey(node, kDistortionKeys, &key);
  if (!d.isNone()) SetDistortion(Numbers(d, where(key)), where(key), &camera);

  cv::FileNode r = FindKey(node, kRvecKeys, &key);
  if (!r.isNone()) {
    camera.R = RodriguesMatrix(Numbers(r, where(key)), where(key));
  } else {
    r = FindKey(node, kRotationKeys, &key);
    if (r.isNone()) {
      std::vector<std::string> all = kRvecKeys;
      all.insert(all.end(), kRotationKeys.begin(), kRotationKeys.end());
      Fail(prefix, "no " + KeyList(all) + " (the world -> camera rotation)");
    }
    // A 3-value R is a Rodrigues vector in several tools' files.
    const std::vector<double> v = Numbers(r, where(key));
    camera.R = v.size() == 3 ? RodriguesMatrix(v, where(key)) : RotationMatrix(v, where(key));
  }

  cv::FileNode t = FindKey(node, kTranslationKeys, &key);
  if (t.isNone())
    Fail(prefix, "no " + KeyList(kTranslationKeys) + " (the world -> camera translation)");
  camera.T = Translation(Numbers(t, where(key)), where(key));

  const cv::FileNode w = node["image_width"], h = node["image_height"], s = node["image_size"];
  if (!w.isNone() || !h.isNone()) {
    if (w.isNone() || h.isNone()) Fail(prefix, "image_width and image_height go together");
    camera.width = SizeValue(w, where("image_width"));
    camera.height = SizeValue(h, where("image_height"));
  } else if (!s.isNone()) {
    const std::vector<double> v = Numbers(s, where("image_size"));
    if (v.size() != 2 || !(v[0] >= 1 && v[0] <= 1e6 && v[1] >= 1 && v[1] <= 1e6) ||
        v[0] != std::floor(v[0]) || v[1] != std::floor(v[1])) {
      Fail(where("image_size"), "expected [width, height] in whole pixels");
    }
    camera.width = static_cast<int>(v[0]);
    camera.height = static_cast<int>(v[1]);
  }
  return camera;
}

std::string NameOf(const cv::FileNode& n, const std::string& where) {
  if (n.isString()) return static_cast<std::string>(n);
  if (n.isInt()) return std::to_string(static_cast<int>(n));
  Fail(where, "expected a camera name (a string)");
}

void CheckNames(const std::vector<Camera>& cameras, const std::string& file) {
  std::set<std::string> seen;
  for (const Camera& c : cameras) {
    if (c.name.empty()) Fail(file, "a camera has an empty name");
    if (!seen.insert(c.name).second) Fail(file, "camera " + c.name + " is given twice");
  }
}

// Opens a FileStorage, turning its exceptions into ours.
void Open(cv::FileStorage* fs_storage, const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) Fail(path, "missing (or not a file)");
  bool opened = false;
  try {
    opened = fs_storage->open(path, cv::FileStorage::READ);
  } catch (const cv::Exception& e) {
    // The parsers put the reason in `func`, as "PATH(LINE): what", and their own name in `err`.
    const std::string& func = e.func;
    if (func.rfind(path + "(", 0) == 0 && func.find("): ", path.size()) != std::string::npos) {
      const size_t close = func.find("): ", path.size());
      Fail(path, "cannot parse as an OpenCV YAML/XML/JSON file: line " +
                     func.substr(path.size() + 1, close - path.size() - 1) + ": " +
                     OneLine(func.substr(close + 3)));
    }
    Fail(path, "cannot parse as an OpenCV YAML/XML/JSON file: " + OneLine(e.err) +
                   (func.empty() ? "" : " (" + OneLine(func) + ")"));
  }
  if (!opened) Fail(path, "cannot open as an OpenCV YAML/XML/JSON file");
}

std::vector<Camera> ReadOpenCvCameras(const std::string& path) {
  cv::FileStorage storage;
  Open(&storage, path);
  const cv::FileNode root = storage.root();
  std::vector<Camera> cameras;
  std::string key;
  const cv::FileNode list = root.isMap() ? root["cameras"] : cv::FileNode();
  if (!list.isNone()) {
    if (!list.isSeq()) Fail(path, "key cameras: expected a sequence of camera maps");
    int i = 0;
    for (auto it = list.begin(); it != list.end(); ++it, ++i) {
      const std::string where = path + ": cameras[" + std::to_string(i) + "]";
      const cv::FileNode c = *it;
      if (!c.isMap()) Fail(where, "expected a map with name, camera_matrix, ...");
      const cv::FileNode name = c["name"];
      if (name.isNone()) Fail(where, "no name");
      cameras.push_back(CameraFromNode(c, path, NameOf(name, where + ": key name")));
    }
  } else if (!FindKey(root, kIntrinsicKeys, &key).isNone()) {
    cameras.push_back(CameraFromNode(root, path, fs::path(path).stem().string()));
  } else if (root.isMap()) {
    for (auto it = root.begin(); it != root.end(); ++it) {
      const cv::FileNode c = *it;
      if (c.isMap() && !FindKey(c, kIntrinsicKeys, &key).isNone()) {
        cameras.push_back(CameraFromNode(c, path, c.name()));
      }
    }
  }
  if (cameras.empty()) {
    Fail(path, "no cameras: expected a sequence 'cameras', maps named by camera holding " +
                   KeyList(kIntrinsicKeys) + ", or those keys at the top level");
  }
  CheckNames(cameras, path);
  return cameras;
}

std::vector<Camera> ReadEasyMocapCameras(const std::string& intri_path,
                                         const std::string& extri_path) {
  cv::FileStorage intri, extri;
  Open(&intri, intri_path);
  Open(&extri, extri_path);
  const cv::FileNode names = intri["names"];
  if (names.isNone()) Fail(intri_path, "no names (the list of cameras)");
  if (!names.isSeq() || names.size() == 0) {
    Fail(intri_path, "key names: expected a non-empty list of camera names");
  }
  std::vector<Camera> cameras;
  int i = 0;
  for (auto it = names.begin(); it != names.end(); ++it, ++i) {
    const std::string name = NameOf(*it, intri_path + ": key names[" + std::to_string(i) + "]");
    Camera camera;
    camera.name = name;
    camera.width = camera.height = 0;
    auto where = [&](const std::string& file, const std::string& key) {
      return file + ": camera " + name + ": key " + key;
    };
    const std::string k_key = "K_" + name;
    const cv::FileNode k = intri[k_key];
    if (k.isNone()) Fail(intri_path + ": camera " + name, "no " + k_key);
    SetIntrinsics(Numbers(k, where(intri_path, k_key)), where(intri_path, k_key), &camera);
    const std::string d_key = "dist_" + name;
    const cv::FileNode d = intri[d_key];
    if (!d.isNone()) {
      SetDistortion(Numbers(d, where(intri_path, d_key)), where(intri_path, d_key), &camera);
    }
    const cv::FileNode w = intri["W_" + name], h = intri["H_" + name];
    if (!w.isNone() && !h.isNone()) {
      camera.width = SizeValue(w, where(intri_path, "W_" + name));
      camera.height = SizeValue(h, where(intri_path, "H_" + name));
    }

    const std::string rot_key = "Rot_" + name, r_key = "R_" + name, t_key = "T_" + name;
    const cv::FileNode rot = extri[rot_key], r = extri[r_key], t = extri[t_key];
    if (rot.isNone() && r.isNone()) {
      Fail(extri_path + ": camera " + name, "no " + rot_key + " or " + r_key);
    }
    if (!rot.isNone()) {
      camera.R =
          RotationMatrix(Numbers(rot, where(extri_path, rot_key)), where(extri_path, rot_key));
      if (!r.isNone()) {
        const Eigen::Matrix3d from_r =
            RodriguesMatrix(Numbers(r, where(extri_path, r_key)), where(extri_path, r_key));
        const double differ = (from_r - camera.R).norm();
        if (!(differ <= 1e-5)) {
          Fail(where(extri_path, r_key), "disagrees with " + rot_key + " (|difference| = " +
                                             Number(differ) + "); give one or make them agree");
        }
      }
    } else {
      camera.R = RodriguesMatrix(Numbers(r, where(extri_path, r_key)), where(extri_path, r_key));
    }
    if (t.isNone()) Fail(extri_path + ": camera " + name, "no " + t_key);
    camera.T = Translation(Numbers(t, where(extri_path, t_key)), where(extri_path, t_key));
    cameras.push_back(std::move(camera));
  }
  CheckNames(cameras, intri_path);
  return cameras;
}

}  // namespace

std::vector<Camera> ReadOpenCvCalibration(const std::string& path) {
  try {
    return ReadOpenCvCameras(path);
  } catch (const cv::Exception& e) {  // from reading a node: still this file's fault
    Fail(path, "cannot read: " + OneLine(e.err));
  }
}

std::vector<Camera> ReadEasyMocapCalibration(const std::string& intri_path,
                                             const std::string& extri_path) {
  try {
    return ReadEasyMocapCameras(intri_path, extri_path);
  } catch (const cv::Exception& e) {
    Fail(intri_path + " / " + extri_path, "cannot read: " + OneLine(e.err));
  }
}

std::vector<Camera> ReadHumanEvaCalibration(
    const std::vector<std::pair<std::string, std::string>>& camera_files, int width, int height) {
  std::vector<Camera> cameras;
  for (const auto& [name, path] : camera_files) {
    Camera camera = ReadCalFile(path, width, height);
    camera.name = name;
    cameras.push_back(std::move(camera));
  }
  return cameras;
}

double UnitScaleMm(const std::string& units) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  throw std::invalid_argument("unknown world unit '" + units + "' (mm, cm or m)");
}

Eigen::Matrix3d UpAxisRotation(const std::string& up) {
  Eigen::Matrix3d m;
  if (up == "+z") {
    m.setIdentity();
  } else if (up == "-z") {
    m << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // half turn about x
  } else if (up == "+y") {
    m << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // quarter turn about x: y -> z
  } else if (up == "-y") {
    m << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // -y -> z
  } else if (up == "+x") {
    m << 0, 0, -1, 0, 1, 0, 1, 0, 0;  // quarter turn about y: x -> z
  } else if (up == "-x") {
    m << 0, 0, 1, 0, 1, 0, -1, 0, 0;  // -x -> z
  } else {
    throw std::invalid_argument("unknown up axis '" + up + "' (+z, -z, +y, -y, +x or -x)");
  }
  return m;
}

Eigen::Vector3d ConvertPoint(const WorldConversion& conversion, const Eigen::Vector3d& file_point) {
  return UnitScaleMm(conversion.units) * (UpAxisRotation(conversion.up) * file_point) -
         conversion.origin_mm;
}

Camera ConvertWorld(const WorldConversion& conversion, const Camera& file_camera) {
  const double s = UnitScaleMm(conversion.units);
  const Eigen::Matrix3d m = UpAxisRotation(conversion.up);
  Camera c = file_camera;
  // Xc_mm = s (R X + T) with X = M^T (X' + o) / s:  R' = R M^T,  T' = s T + R M^T o.
  c.R = file_camera.R * m.transpose();
  c.T = s * file_camera.T + c.R * conversion.origin_mm;
  return c;
}

}  // namespace mocap

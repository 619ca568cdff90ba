#include "mocap/camera.h"

#include <Eigen/Geometry>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "mocap/io.h"

namespace mocap {
namespace {

constexpr int kCalNumbers = 22;  // fc(2) cc(2) alpha_c(1) kc(5) R(9) T(3)

std::string Format(double value);

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::string Show(const Eigen::Vector2d& v) { return Format(v.x()) + " " + Format(v.y()); }

// What makes a calibration meaningless, or "" when it is sane. The bounds are generous: real
// focal lengths are 100..10^5 px, real principal points lie near the image centre.
std::string CalibrationProblem(const Camera& c) {
  if (c.width < 1 || c.height < 1) {
    return "image size " + std::to_string(c.width) + "x" + std::to_string(c.height) +
           " must be positive";
  }
  const bool finite = c.fc.allFinite() && c.cc.allFinite() && std::isfinite(c.alpha_c) &&
                      c.kc.allFinite() && c.R.allFinite() && c.T.allFinite();
  if (!finite) return "a value is not finite (NaN or infinite)";
  if (!(c.fc.minCoeff() >= kMinFocalPx && c.fc.maxCoeff() <= kMaxFocalPx)) {
    return "focal length fc = " + Show(c.fc) + " px must lie in [" + Format(kMinFocalPx) + ", " +
           Format(kMaxFocalPx) + "]";
  }
  // Within one image size of the image on every side.
  if (!(c.cc.x() >= -c.width && c.cc.x() <= 2.0 * c.width && c.cc.y() >= -c.height &&
        c.cc.y() <= 2.0 * c.height)) {
    return "principal point cc = " + Show(c.cc) + " px lies far outside the " +
           std::to_string(c.width) + "x" + std::to_string(c.height) + " image";
  }
  if (!(std::abs(c.alpha_c) <= 1.0))
    return "skew alpha_c = " + Format(c.alpha_c) + " must be in [-1, 1]";
  if (!(c.kc.cwiseAbs().maxCoeff() <= kMaxDistortion)) {
    return "a distortion coefficient kc exceeds " + Format(kMaxDistortion) + " in magnitude";
  }
  const double orthonormality = (c.R * c.R.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (!(orthonormality <= kRotationTolerance)) {
    return "R is not a rotation: |R R^T - I| = " + Format(orthonormality);
  }
  if (!(c.R.determinant() > 0)) return "R is a reflection (det R = -1), not a rotation";
  if (!(c.T.norm() <= kMaxTranslationMm)) {
    return "translation |T| = " + Format(c.T.norm()) + " mm exceeds " + Format(kMaxTranslationMm);
  }
  return "";
}

}  // namespace

void CheckCalibration(const Camera& camera, const std::string& where) {
  const std::string problem = CalibrationProblem(camera);
  if (!problem.empty()) throw std::runtime_error(where + ": " + problem);
}

namespace {

std::string Format(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

}  // namespace

bool Camera::Project(const Eigen::Vector3d& world, Eigen::Vector2d* uv) const {
  const Eigen::Vector3d xc = R * world + T;
  if (!(xc.z() > 0.0)) return false;  // also rejects NaN
  const double a = xc.x() / xc.z();
  const double b = xc.y() / xc.z();
  const double r2 = a * a + b * b;
  const double rad = 1.0 + kc(0) * r2 + kc(1) * r2 * r2 + kc(4) * r2 * r2 * r2;
  const double xd = a * rad + 2.0 * kc(2) * a * b + kc(3) * (r2 + 2.0 * a * a);
  const double yd = b * rad + kc(2) * (r2 + 2.0 * b * b) + 2.0 * kc(3) * a * b;
  *uv = Eigen::Vector2d(fc(0) * (xd + alpha_c * yd) + cc(0), fc(1) * yd + cc(1));
  return true;
}

Eigen::Vector3d Camera::Center() const { return -R.transpose() * T; }

Camera ReadCalFile(const std::string& path, int width, int height) {
  const std::vector<double> n = ParseNumbers(path, ReadFile(path));
  if (n.size() != static_cast<size_t>(kCalNumbers)) {
    Fail(path, "expected " + std::to_string(kCalNumbers) +
                   " numbers (fc 2, cc 2, alpha_c 1, kc 5, R 9, T 3), got " +
                   std::to_string(n.size()));
  }
  Camera camera;
  camera.width = width;
  camera.height = height;
  camera.fc = Eigen::Vector2d(n[0], n[1]);
  camera.cc = Eigen::Vector2d(n[2], n[3]);
  camera.alpha_c = n[4];
  for (int i = 0; i < 5; ++i) camera.kc(i) = n[5 + i];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) camera.R(r, c) = n[10 + 3 * r + c];
  }
  camera.T = Eigen::Vector3d(n[19], n[20], n[21]);
  // The file is named after its camera (calibration/C1.cal).
  CheckCalibration(camera, path + ": camera " + std::filesystem::path(path).stem().string());
  return camera;
}

void WriteCalFile(const std::string& path, const Camera& camera) {
  // One group per line, as in HumanEva's files; the reader does not care about line breaks.
  std::string out;
  auto line = [&out](std::initializer_list<double> values) {
    bool first = true;
    for (double v : values) {
      if (!first) out += ' ';
      out += Format(v);
      first = false;
    }
    out += '\n';
  };
  line({camera.fc(0), camera.fc(1)});
  line({camera.cc(0), camera.cc(1)});
  line({camera.alpha_c});
  line({camera.kc(0), camera.kc(1), camera.kc(2), camera.kc(3), camera.kc(4)});
  for (int r = 0; r < 3; ++r) line({camera.R(r, 0), camera.R(r, 1), camera.R(r, 2)});
  line({camera.T(0), camera.T(1), camera.T(2)});
  WriteFileAtomic(path, out);
}

Camera MakeLookAtCamera(const std::string& name, const Eigen::Vector3d& eye,
                        const Eigen::Vector3d& target, const Eigen::Vector3d& up, int width,
                        int height, double focal_px) {
  const Eigen::Vector3d view = target - eye;
  if (!(view.norm() > 0.0)) {
    throw std::runtime_error("MakeLookAtCamera(" + name + "): eye and target coincide");
  }
  const Eigen::Vector3d forward = view.normalized();
  // Camera axes: x right, y down, z forward (image rows grow downwards). right = forward x up
  // is the viewer's right for a right-handed world; down = forward x right completes a
  // right-handed frame (right x down = forward), so R has determinant +1.
  const Eigen::Vector3d right_raw = forward.cross(up);
  if (!(right_raw.norm() > 1e-12 * up.norm())) {
    throw std::runtime_error("MakeLookAtCamera(" + name +
                             "): up is zero or parallel to the viewing direction");
  }
  const Eigen::Vector3d right = right_raw.normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Camera camera;
  camera.name = name;
  camera.width = width;
  camera.height = height;
  camera.fc = Eigen::Vector2d(focal_px, focal_px);
  // Pixel (0, 0) is the centre of the top-left pixel, so the image centre is at (w-1)/2.
  camera.cc = Eigen::Vector2d((width - 1) / 2.0, (height - 1) / 2.0);
  camera.alpha_c = 0.0;
  camera.kc.setZero();
  camera.R.row(0) = right.transpose();
  camera.R.row(1) = down.transpose();
  camera.R.row(2) = forward.transpose();
  camera.T = -camera.R * eye;
  return camera;
}

}  // namespace mocap

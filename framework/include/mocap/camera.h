// The HumanEva (Bouguet calibration toolbox) pinhole camera with radial/tangential distortion.
#pragma once

#include <Eigen/Core>
#include <string>

namespace mocap {

// Intrinsics and extrinsics as in HumanEva's .cal files (docs/method.md §2). World units are mm.
//   Xc = R X + T;  (a, b) = Xc.xy / Xc.z;  r2 = a^2 + b^2
//   rad = 1 + kc1 r2 + kc2 r2^2 + kc5 r2^3
//   xd = a rad + 2 kc3 a b + kc4 (r2 + 2 a^2);   yd = b rad + kc3 (r2 + 2 b^2) + 2 kc4 a b
//   u = fc1 (xd + alpha_c yd) + cc1;   v = fc2 yd + cc2
// Pixel (0, 0) is the centre of the top-left pixel.
struct Camera {
  std::string name;              // e.g. "C1"
  int width = 656;               // px (not stored in .cal; kept in the sequence header)
  int height = 490;              // px
  Eigen::Vector2d fc{500, 500};  // focal lengths, px
  Eigen::Vector2d cc{328, 245};  // principal point, px
  double alpha_c = 0.0;          // skew coefficient
  Eigen::Matrix<double, 5, 1> kc = Eigen::Matrix<double, 5, 1>::Zero();  // distortion
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();                       // world -> camera rotation
  Eigen::Vector3d T = Eigen::Vector3d::Zero();  // world -> camera translation, mm

  // Projects a world point (mm). Returns false when the point is at or behind the camera
  // plane (Xc.z <= 0); `uv` is then left untouched.
  bool Project(const Eigen::Vector3d& world, Eigen::Vector2d* uv) const;
  // Camera centre in world coordinates, mm: -R^T T.
  Eigen::Vector3d Center() const;
  // Whether a pixel position lies inside the image.
  bool Inside(const Eigen::Vector2d& uv) const {
    return uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() < width - 0.5 && uv.y() < height - 0.5;
  }
};

// Bounds of a sane calibration (CheckCalibration). HumanEva's cameras have fc ~ 1000 px,
// kc < 1, |T| of a few metres and R orthonormal to 1e-9; the .cal files print 6+ digits.
constexpr double kMinFocalPx = 1.0;
constexpr double kMaxFocalPx = 1e6;
constexpr double kMaxDistortion = 1e3;
constexpr double kRotationTolerance = 1e-4;  // |R R^T - I| (Frobenius)
constexpr double kMaxTranslationMm = 1e8;    // 100 km

// Throws std::runtime_error("WHERE: what") unless every value is finite, fc lies in
// [kMinFocalPx, kMaxFocalPx], the principal point within one image size of the image, |alpha_c|
// <= 1, |kc| <= kMaxDistortion, R a rotation (orthonormal within kRotationTolerance, det > 0)
// and |T| <= kMaxTranslationMm.
void CheckCalibration(const Camera& camera, const std::string& where);

// Reads a HumanEva .cal file: whitespace-separated fc(2) cc(2) alpha_c(1) kc(5) R(9, row-major)
// T(3). Throws std::runtime_error naming the file (and the camera, the file's stem) when it is
// missing, malformed or fails CheckCalibration.
Camera ReadCalFile(const std::string& path, int width, int height);
// Writes the same format with full double precision (atomically: temporary file, then rename).
void WriteCalFile(const std::string& path, const Camera& camera);

// A distortion-free camera at `eye` looking at `target` with world `up`, focal length in px,
// principal point at the image centre.
Camera MakeLookAtCamera(const std::string& name, const Eigen::Vector3d& eye,
                        const Eigen::Vector3d& target, const Eigen::Vector3d& up, int width,
                        int height, double focal_px);

}  // namespace mocap

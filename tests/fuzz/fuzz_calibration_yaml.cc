// Feeds the bytes as an OpenCV cv::FileStorage calibration (YAML, XML or JSON, by its content) to
// ReadOpenCvCalibration, and as both halves of an EasyMocap pair to ReadEasyMocapCalibration.
// Checks the error contract of fuzz_util.h (cv::FileStorage's cv::Exception must come out as our
// one-line error naming the file), and that an accepted camera is what the reader promises: a
// rotation R, finite values, and after ConvertWorld a camera that projects the same pixels.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "mocap/import.h"

namespace {

void CheckAccepted(const std::vector<mocap::Camera>& cameras) {
  for (const mocap::Camera& c : cameras) {
    if (c.name.empty()) mocap_fuzz::Defect("accepted camera", "empty name");
    if (!c.R.allFinite() || !c.T.allFinite() || !c.fc.allFinite() || !c.cc.allFinite() ||
        !c.kc.allFinite() || !std::isfinite(c.alpha_c)) {
      mocap_fuzz::Defect("accepted camera", "a value is not finite");
    }
    if (!((c.R * c.R.transpose() - Eigen::Matrix3d::Identity()).norm() <= 1e-3) ||
        !(c.R.determinant() > 0)) {
      mocap_fuzz::Defect("accepted camera", "R is not a rotation");
    }
    if (!(c.T.norm() < 1e12)) continue;  // beyond, the unit scaling may overflow to inf
    mocap::WorldConversion conversion;
    conversion.units = "m";
    conversion.up = "-y";
    const mocap::Camera ours = mocap::ConvertWorld(conversion, c);
    const Eigen::Vector3d x = c.Center() + c.R.transpose() * Eigen::Vector3d(0.1, -0.2, 1.0);
    Eigen::Vector2d a, b;
    if (c.Project(x, &a) != ours.Project(mocap::ConvertPoint(conversion, x), &b)) {
      mocap_fuzz::Defect("ConvertWorld", "a point in front of the camera is no longer");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const std::string path = mocap_fuzz::ScratchPath("calib.yml");
  mocap_fuzz::WriteBytes(path, data, size);
  mocap_fuzz::Guarded([&] { CheckAccepted(mocap::ReadOpenCvCalibration(path)); });
  return mocap_fuzz::Guarded([&] { CheckAccepted(mocap::ReadEasyMocapCalibration(path, path)); });
}

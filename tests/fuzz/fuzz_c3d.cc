// Feeds the bytes as a C3D file to ParseC3d. Checks the error contract of fuzz_util.h, and that
// an accepted file with float points survives WriteC3d and ReadC3d unchanged (labels, rate, the
// very same floats, NaN where a point is invalid).
#include <cmath>
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "mocap/c3d.h"

namespace {

bool SamePoints(const mocap::C3dData& a, const mocap::C3dData& b) {
  if (a.frames.size() != b.frames.size()) return false;
  for (size_t f = 0; f < a.frames.size(); ++f) {
    if (a.frames[f].cols() != b.frames[f].cols()) return false;
    for (Eigen::Index i = 0; i < a.frames[f].size(); ++i) {
      const double x = a.frames[f](i), y = b.frames[f](i);
      if (!(x == y || (std::isnan(x) && std::isnan(y)))) return false;
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const std::string copy = mocap_fuzz::ScratchPath("copy.c3d");
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  return mocap_fuzz::Guarded([&] {
    const mocap::C3dData c3d = mocap::ParseC3d(bytes, "input.c3d");
    if (static_cast<int>(c3d.labels.size()) != c3d.PointCount()) {
      mocap_fuzz::Defect("labels", "label count differs from the point count");
    }
    if (c3d.scale >= 0) return;  // integer points are not float32 values: no exact round trip
    mocap::WriteC3d(copy, c3d, mocap::C3dWriteOptions());  // may refuse (e.g. > 255 points)
    const mocap::C3dData back = mocap::ReadC3d(copy);
    if (back.labels != c3d.labels || back.rate_hz != c3d.rate_hz || !SamePoints(back, c3d)) {
      mocap_fuzz::Defect("round trip", "WriteC3d then ReadC3d changed the data");
    }
  });
}

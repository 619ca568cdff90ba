// Feeds the bytes as a HumanEva .cal file to ReadCalFile. Checks the error contract of
// fuzz_util.h, and that an accepted calibration survives WriteCalFile and ReadCalFile unchanged
// (the writer prints %.17g, so the very same doubles must come back).
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "mocap/camera.h"

namespace {

bool Same(const mocap::Camera& a, const mocap::Camera& b) {
  return a.fc == b.fc && a.cc == b.cc && a.alpha_c == b.alpha_c && a.kc == b.kc && a.R == b.R &&
         a.T == b.T && a.width == b.width && a.height == b.height;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const std::string path = mocap_fuzz::ScratchPath("camera.cal");
  static const std::string copy = mocap_fuzz::ScratchPath("copy.cal");
  mocap_fuzz::WriteBytes(path, data, size);
  return mocap_fuzz::Guarded([&] {
    const mocap::Camera camera = mocap::ReadCalFile(path, 656, 490);
    mocap::WriteCalFile(copy, camera);
    if (!Same(mocap::ReadCalFile(copy, 656, 490), camera)) {
      mocap_fuzz::Defect("round trip", "WriteCalFile then ReadCalFile changed the camera");
    }
  });
}

// Feeds the bytes as a BVH clip to ReadBvh and, when it parses and has frames, computes the
// world transforms of frame 0 (BvhGlobalTransforms). Checks the error contract of fuzz_util.h,
// and that an accepted clip is consistent: one transform per joint, parents before children,
// every frame channel_count values long.
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "mocap/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const std::string path = mocap_fuzz::ScratchPath("clip.bvh");
  mocap_fuzz::WriteBytes(path, data, size);
  return mocap_fuzz::Guarded([&] {
    const mocap::BvhClip clip = mocap::ReadBvh(path);
    for (size_t j = 0; j < clip.joints.size(); ++j) {
      if (clip.joints[j].parent >= static_cast<int>(j)) {
        mocap_fuzz::Defect("accepted clip", "a joint's parent does not come before it");
      }
    }
    for (const std::vector<double>& frame : clip.frames) {
      if (frame.size() != static_cast<size_t>(clip.channel_count)) {
        mocap_fuzz::Defect("accepted clip", "a frame without channel_count values");
      }
    }
    if (clip.frames.empty()) return;
    const auto transforms = mocap::BvhGlobalTransforms(clip, 0, mocap::BvhFrameConvention());
    if (transforms.size() != clip.joints.size()) {
      mocap_fuzz::Defect("BvhGlobalTransforms", "not one transform per joint");
    }
  });
}

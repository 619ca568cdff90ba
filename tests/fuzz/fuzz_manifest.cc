// Feeds the bytes as a manifest file to LoadManifest (no --set edits) and, when it loads, to
// ExpandRuns; every run's manifest is then serialized as run.json and the provenance records do.
// Checks the error contract of fuzz_util.h: bad manifests end in our one-line errors.
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "mocap/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const std::string path = mocap_fuzz::ScratchPath("manifest.json");
  mocap_fuzz::WriteBytes(path, data, size);
  return mocap_fuzz::Guarded([&] {
    const mocap::Json manifest = mocap::LoadManifest(path, {});
    for (const mocap::RunSpec& run : mocap::ExpandRuns(manifest)) run.manifest.dump();
  });
}

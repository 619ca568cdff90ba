// Feeds each line of the input as one `--set /json/pointer=value` edit (in order, like repeated
// --set options) to ApplyOverride on a fixed valid manifest, then serializes the result as the
// runner records it. Checks the error contract of fuzz_util.h: a bad edit is refused with our
// one-line ConfigError, and an accepted one leaves a document that can be written out.
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "mocap/config.h"

namespace {

// experiments/quickstart.json, with a grid so that edits can reach into arrays of objects.
const char kManifest[] = R"({
  "name": "quickstart",
  "seed": 1,
  "dataset": {"path": "data/quickstart_walk",
              "synthesize": {"motion": "walk", "frames": 60, "cameras": 4, "seed": 1}},
  "model": {"type": "cone_body"},
  "likelihood": {"type": "ocm", "options": {"edges": "SA"}},
  "search": [{"type": "isa", "options": {"layers": 15, "particles": 250}}],
  "prediction": {"type": "constant_velocity"},
  "output": {"dir": "results/quickstart", "overlays": 3},
  "grid": {"axes": [{"name": "p", "pointer": "/search/0/options/particles",
                     "values": [100, 250]}]}
})";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const mocap::Json base = mocap::Json::parse(kManifest);
  const std::string input(reinterpret_cast<const char*>(data), size);
  return mocap_fuzz::Guarded([&] {
    mocap::Json document = base;
    size_t start = 0;
    while (start <= input.size()) {
      size_t end = input.find('\n', start);
      if (end == std::string::npos) end = input.size();
      mocap::ApplyOverride(&document, input.substr(start, end - start));
      start = end + 1;
    }
    document.dump();
  });
}

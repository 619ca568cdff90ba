// `mocap import SPEC.json --out SEQ`: a user's multi-camera recording as a sequence (import.h).
#include "mocap/import.h"

#include <iostream>

#include "commands.h"
#include "mocap/io.h"

namespace po = boost::program_options;

namespace mocap::cli {

int Import(const std::vector<std::string>& args) {
  std::string spec_path, out;
  int first = -1, count = 0, step = 0;
  bool quiet = false, force = false;
  po::options_description desc("options");
  desc.add_options()("spec", po::value(&spec_path)->required(),
                     "the import spec (JSON, docs/import.md)")("out", po::value(&out)->required(),
                                                               "the sequence folder to write")(
      "first", po::value(&first), "first source frame imported (overrides /frames/first)")(
      "count", po::value(&count), "frames imported, -1 for all (overrides /frames/count)")(
      "step", po::value(&step), "import every N-th source frame (overrides /frames/step)")(
      "force", po::bool_switch(&force),
      "replace --out when it holds an earlier import (never anything else)")(
      "quiet", po::bool_switch(&quiet), "no progress or log lines");
  po::positional_options_description pos;
  pos.add("spec", 1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm,
             "usage: mocap import SPEC.json --out SEQ [--first N] [--count N] [--step N] "
             "[--force] [--quiet]\n"
             "Turns a multi-camera recording (a video or an image folder per camera, with an "
             "OpenCV, EasyMocap or HumanEva calibration) into a sequence folder: frames counted "
             "by decoding, backgrounds as medians, the calibration converted to mm with z up, and "
             "SEQ/check/<camera>.png with the world axes and floor grid drawn over the first "
             "frame, to look at before tracking. See docs/import.md."))
    return 0;
  ImportSpec spec = ReadImportSpecFile(spec_path);
  if (vm.count("first")) {
    if (first < 0) throw po::error("--first must be >= 0, got " + std::to_string(first));
    spec.first = first;
  }
  if (vm.count("count")) {
    if (count == 0 || count < -1) {
      throw po::error("--count must be >= 1, or -1 for all, got " + std::to_string(count));
    }
    spec.count = count;
  }
  if (vm.count("step")) {
    if (step < 1) throw po::error("--step must be >= 1, got " + std::to_string(step));
    spec.step = step;
  }
  ImportOptions options;
  options.force = force;
  options.quiet = quiet;
  if (!quiet) {
    options.progress = [](const std::string& camera, int written) {
      if (written % 50 == 0) LogLine("  " + camera + ": " + std::to_string(written) + " frames");
    };
    LogLine("importing " + spec_path + " (" + std::to_string(spec.cameras.size()) +
            " cameras) into " + out);
  }
  ImportResult result;
  try {
    result = ImportSequence(spec, out, options);
  } catch (const ConfigError& e) {  // a camera or key of the spec: say which file
    throw std::runtime_error(spec_path + ": " + e.what());
  }
  if (!quiet) {
    std::cout << "imported " << result.frame_count << " frames of " << result.cameras.size()
              << " cameras into " << result.dir << "\n"
              << "check pictures (the world axes x red, y green, z blue, and the floor grid, "
                 "drawn with the converted calibration; look at them before tracking):\n";
    for (const std::string& p : result.check_pictures) std::cout << "  " << p << "\n";
  }
  return 0;
}

}  // namespace mocap::cli

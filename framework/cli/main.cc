// The `mocap` command: run, check, synth, plugins, report, bench, pose, export, import, version.
#include <tbb/global_control.h>

#include <boost/program_options.hpp>
#include <iostream>
#include <memory>

#include "commands.h"
#include "mocap/config.h"
#include "mocap/experiment.h"
#include "mocap/plugin.h"

namespace po = boost::program_options;

namespace {

const char* kUsage =
    "mocap: model-based multi-view markerless human motion capture\n"
    "\n"
    "usage: mocap <command> [options]   (mocap <command> --help for each)\n"
    "\n"
    "commands:\n"
    "  run MANIFEST      track the manifest's sequence(s), scored against any ground truth\n"
    "  check MANIFEST    validate a manifest and every plugin block; runs nothing\n"
    "  synth [CONFIG]    write a synthetic multi-view sequence (--out DIR)\n"
    "  plugins           list the plugins found, with kind, file and options\n"
    "  report OUT        print the table of an experiment's results\n"
    "  pose RUN|MANIFEST draw a result's frame or a given state over every view (--out DIR)\n"
    "  export RESULT     write runs as BVH, joints CSV, TRC and an overlay video (--out DIR)\n"
    "  import SPEC       turn a multi-camera recording and its calibration into a sequence "
    "(--out DIR)\n"
    "  bench             time pose evaluation and tracking on a synthetic sequence\n"
    "  version           print the version, git commit and plugin ABI version (also --version)\n"
    "\n"
    "common options: --plugin-dir DIR (repeatable), --threads N\n"
    "plugins: the built-in ones (next to the executable), plus the folders of $MOCAP_PLUGIN_PATH\n"
    "(':'-separated), plus every --plugin-dir; a plugin name defined twice is an error\n";

// `mocap version`: what a plugin author needs to know to build against this mocap.
int Version() {
  const mocap::Json build = mocap::BuildInfo();
  std::cout << "mocap " << build["mocap_version"].get<std::string>() << "\n"
            << "git commit: " << build["git_commit"].get<std::string>() << "\n"
            << "plugin ABI: " << MOCAP_PLUGIN_ABI_VERSION << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::cout << kUsage;
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  if (command == "--version" || command == "version") return Version();
  std::vector<std::string> args(argv + 2, argv + argc);
  try {
    if (command == "run") return mocap::cli::Run(args);
    if (command == "check") return mocap::cli::Check(args);
    if (command == "synth") return mocap::cli::Synth(args);
    if (command == "plugins") return mocap::cli::Plugins(args);
    if (command == "report") return mocap::cli::Report(args);
    if (command == "bench") return mocap::cli::Bench(args);
    if (command == "pose") return mocap::cli::Pose(args);
    if (command == "export") return mocap::cli::Export(args);
    if (command == "import") return mocap::cli::Import(args);
    std::cerr << "mocap: unknown command \"" << command << "\"\n\n" << kUsage;
    return 2;
  } catch (const po::error& e) {
    std::cerr << "mocap " << command << ": " << e.what() << " (see mocap " << command
              << " --help)\n";
    return 2;
  } catch (const mocap::ConfigError& e) {
    std::cerr << "mocap " << command << ": error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "mocap " << command << ": error: " << e.what() << "\n";
    return 1;
  }
}

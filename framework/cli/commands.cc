#include "commands.h"

#include <tbb/global_control.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "mocap/experiment.h"
#include "mocap/io.h"
#include "mocap/results_folder.h"
#include "mocap/skeleton.h"
#include "mocap/synth.h"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace mocap::cli {

void CommonOptions::Add(po::options_description* desc) {
  desc->add_options()(
      "plugin-dir", po::value(&plugin_dirs)->composing(),
      "a further directory to load plugins (mocap_*.so) from; repeatable. Added to the built-in "
      "plugins (next to the executable) and $MOCAP_PLUGIN_PATH; a plugin name defined twice is "
      "an error")("threads", po::value(&threads)->default_value(0),
                  "worker threads (0: all cores)");
}

std::unique_ptr<PluginRegistry> CommonOptions::LoadRegistry() const {
  auto registry = std::make_unique<PluginRegistry>();
  // The built-in folder and $MOCAP_PLUGIN_PATH, then --plugin-dir: folders add up.
  std::vector<std::string> dirs = PluginRegistry::DefaultDirectories();
  dirs.insert(dirs.end(), plugin_dirs.begin(), plugin_dirs.end());
  if (dirs.empty()) {
    throw std::runtime_error(
        "no plugin directory found: pass --plugin-dir or set MOCAP_PLUGIN_PATH");
  }
  for (const auto& d : dirs) registry->AddDirectory(d);
  return registry;
}

std::shared_ptr<void> CommonOptions::LimitThreads() const {
  if (threads <= 0) return nullptr;
  return std::make_shared<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                               static_cast<size_t>(threads));
}

bool Parse(const std::vector<std::string>& args, const po::options_description& desc,
           const po::positional_options_description& positional, po::variables_map* vm,
           const std::string& usage) {
  po::options_description all = desc;
  all.add_options()("help,h", "show this help");
  po::store(po::command_line_parser(args).options(all).positional(positional).run(), *vm);
  if (vm->count("help")) {
    std::cout << usage << "\n\n" << all << "\n";
    return false;
  }
  po::notify(*vm);
  // A negative thread count would silently mean "all cores".
  if (vm->count("threads") && (*vm)["threads"].as<int>() < 0) {
    throw po::error("--threads must be >= 0 (0: all cores), got " +
                    std::to_string((*vm)["threads"].as<int>()));
  }
  return true;
}

int Run(const std::vector<std::string>& args) {
  CommonOptions common;
  std::string manifest_path, out;
  std::vector<std::string> sets;
  int max_frames = -1;
  bool quiet = false, wait = false;
  po::options_description desc("options");
  desc.add_options()("manifest", po::value(&manifest_path)->required(),
                     "experiment manifest (JSON)")(
      "out", po::value(&out), "output folder (default: the manifest's /output/dir)")(
      "set", po::value(&sets)->composing(), "edit the manifest: /json/pointer=value (repeatable)")(
      "max-frames", po::value(&max_frames)->default_value(-1), "track at most N frames per run")(
      "quiet,q", po::bool_switch(&quiet), "no progress lines")(
      "wait", po::bool_switch(&wait),
      "when another mocap run writes into the output folder, wait for it (default: refuse)");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("manifest", 1);
  po::variables_map vm;
  if (!Parse(
          args, desc, pos, &vm,
          "usage: mocap run MANIFEST [--out DIR] [--set /json/pointer=value]...\n"
          "Tracks every run of the manifest and writes OUT/summary.json, OUT/<run>/frames.jsonl, "
          "OUT/<run>/run.json and overlay PNGs. Finished runs are not redone."))
    return 0;
  // Zero frames would track nothing and report an error of 0 mm.
  if (!vm["max-frames"].defaulted() && max_frames < 1) {
    throw po::error("--max-frames must be >= 1, got " + std::to_string(max_frames));
  }
  auto limit = common.LimitThreads();
  auto registry = common.LoadRegistry();
  ExperimentOptions options;
  options.out_dir = out;
  options.quiet = quiet;
  options.max_frames = max_frames;
  options.wait = wait;
  Json manifest, summary;
  try {
    manifest = LoadManifest(manifest_path, sets);
    summary = RunExperiment(manifest, *registry, options);
  } catch (const ConfigError& e) {
    // A JSON path means little without the file it is in (`check` prints it the same way).
    throw std::runtime_error(manifest_path + ": " + e.what());
  }
  const std::string dir = OutputDir(manifest, options);
  // A short table of what was run: errors when the sequence has ground truth, and the image
  // fit (silhouette overlap, jitter) always.
  std::cout << std::left << std::setw(28) << "run" << std::right << std::setw(8) << "frames"
            << std::setw(10) << "samples" << std::setw(20) << "abs error (mm)" << std::setw(20)
            << "rel error (mm)" << std::setw(10) << "max" << std::setw(9) << "overlap"
            << std::setw(12) << "jitter (mm)" << std::setw(10) << "s/frame"
            << "\n";
  // "-" where a figure is absent (no truth) or null (no finite value).
  auto number = [](const Json& r, const Json::json_pointer& p, const char* format) {
    if (!r.contains(p) || !r.at(p).is_number()) return std::string("-");
    char buf[64];
    std::snprintf(buf, sizeof(buf), format, r.at(p).get<double>());
    return std::string(buf);
  };
  for (const auto& r : summary["runs"]) {
    std::string abs = number(r, Json::json_pointer("/error_mm/mean"), "%.1f"),
                rel = number(r, Json::json_pointer("/relative_error_mm/mean"), "%.1f");
    if (abs != "-") abs += " ± " + number(r, Json::json_pointer("/error_mm/std"), "%.1f");
    if (rel != "-") rel += " ± " + number(r, Json::json_pointer("/relative_error_mm/std"), "%.1f");
    // "±" is two bytes and one column.
    std::cout << std::left << std::setw(28) << r["name"].get<std::string>() << std::right
              << std::setw(8) << r["frames"].get<int>() << std::setw(10)
              << r["samples_per_frame"].get<long>() << std::setw(abs == "-" ? 20 : 21) << abs
              << std::setw(rel == "-" ? 20 : 21) << rel << std::setw(10)
              << number(r, Json::json_pointer("/error_mm/max"), "%.1f") << std::setw(9)
              << number(r, Json::json_pointer("/image_fit/silhouette_overlap"), "%.2f")
              << std::setw(12) << number(r, Json::json_pointer("/image_fit/jitter_mm"), "%.1f")
              << std::setw(10) << number(r, Json::json_pointer("/seconds_per_frame"), "%.2f")
              << "\n";
  }
  std::cout << "results: " << dir << "/summary.json\n";
  return 0;
}

int Check(const std::vector<std::string>& args) {
  CommonOptions common;
  std::vector<std::string> manifests, sets;
  po::options_description desc("options");
  desc.add_options()("manifest", po::value(&manifests)->required()->composing(),
                     "experiment manifest(s)")("set", po::value(&sets)->composing(),
                                               "edit the manifest: /json/pointer=value");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("manifest", -1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm,
             "usage: mocap check MANIFEST...\nValidates each manifest, every grid point and every "
             "plugin block. Runs nothing."))
    return 0;
  auto registry = common.LoadRegistry();
  int failures = 0;
  for (const auto& path : manifests) {
    try {
      const Json m = LoadManifest(path, sets);
      const auto runs = ExpandRuns(m);
      ValidateRuns(runs, *registry);
      CheckResultsFolder(OutputDir(m, ExperimentOptions{}));
      std::cout << path << ": ok (" << runs.size() << " run" << (runs.size() == 1 ? "" : "s")
                << ")\n";
    } catch (const std::exception& e) {
      std::cerr << path << ": error: " << e.what() << "\n";
      ++failures;
    }
  }
  return failures == 0 ? 0 : 1;
}

int Synth(const std::vector<std::string>& args) {
  CommonOptions common;
  std::string config_path, out, motion;
  int frames = -1, cameras = -1, seed = -1;
  double noise = -1;
  po::options_description desc("options");
  desc.add_options()("config", po::value(&config_path),
                     "synth config (JSON); options below override it")(
      "out", po::value(&out)->required(), "output sequence folder")(
      "frames", po::value(&frames), "number of frames (default 100)")(
      "cameras", po::value(&cameras), "number of cameras (default 4)")("seed", po::value(&seed),
                                                                       "random seed (default 1)")(
      "noise", po::value(&noise), "sensor noise sigma in gray levels (default 4)")(
      "motion", po::value(&motion), "walk | gestures | boxing | stand");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("config", 1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm,
             "usage: mocap synth [CONFIG.json] --out DIR [--frames N] [--cameras N] [--seed S]\n"
             "Writes a synthetic multi-view sequence: calibrated cameras at 656x490, a rendered "
             "moving body over cluttered backgrounds with noise, and its ground truth."))
    return 0;
  auto limit = common.LimitThreads();
  Json config = Json::object();
  if (!config_path.empty()) {
    config = ParseJson(ReadFile(config_path), config_path);
    if (!config.is_object()) throw std::runtime_error(config_path + ": must be a JSON object");
  }
  if (frames >= 0) config["frames"] = frames;
  if (cameras >= 0) config["cameras"] = cameras;
  if (seed >= 0) config["seed"] = seed;
  if (noise >= 0) config["noise_sigma"] = noise;
  if (!motion.empty()) config["motion"] = motion;
  auto registry = common.LoadRegistry();
  Json manifest = {{"name", "synth"},
                   {"dataset", {{"path", out}, {"synthesize", config}}},
                   {"model", {{"type", "cone_body"}}},
                   {"likelihood", {{"type", "ocm"}}},
                   {"search", Json::array({{{"type", "isa"}}})}};
  const auto t0 = std::chrono::steady_clock::now();
  EnsureDataset(manifest, *registry, false);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "wrote " << out << " in " << std::fixed << std::setprecision(1) << s << " s\n";
  return 0;
}

int Plugins(const std::vector<std::string>& args) {
  CommonOptions common;
  po::options_description desc("options");
  common.Add(&desc);
  po::variables_map vm;
  if (!Parse(args, desc, {}, &vm,
             "usage: mocap plugins\nLists every plugin found with its kind, file and options."))
    return 0;
  auto registry = common.LoadRegistry();
  for (const auto& p : registry->plugins()) {
    std::cout << p.kind << " " << p.name << "\n  " << p.summary << "\n  file: " << p.file
              << "\n  options:\n";
    std::string line;
    for (char c : p.options_help + std::string("\n")) {
      if (c == '\n') {
        if (!line.empty()) std::cout << "    " << line << "\n";
        line.clear();
      } else {
        line += c;
      }
    }
  }
  return 0;
}

}  // namespace mocap::cli

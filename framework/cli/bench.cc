// `mocap bench`: microseconds per pose evaluation per camera and seconds per frame, measured on
// a sequence (by default a small synthetic one), where the time of a frame goes (the split, by
// the stage profiler of profile.h), and with --scaling how the cost grows with threads,
// particles, cameras and triangles. Speed lives here, never in unit tests.
#include <filesystem>
#include <iostream>
#include <set>

#include "bench_measure.h"
#include "commands.h"
#include "mocap/experiment.h"
#include "mocap/io.h"
#include "mocap/synth.h"

namespace po = boost::program_options;

namespace mocap::cli {

namespace {

const char* kUsage =
    "usage: mocap bench [MANIFEST] [--frames N] [--poses N] [--cameras K] [--scaling] "
    "[--json FILE]\n"
    "\n"
    "For every grid configuration of the manifest (its first repeat; default: cone_body + ocm\n"
    "+ isa 10x100 on a small synthesized walk) prints:\n"
    "  prepare frame     the first frame's preparation (foreground, edges, distance transform,\n"
    "                    edge prior), ms\n"
    "  pose evaluation   us per pose per camera, in batches of --poses around the prediction\n"
    "  posing the mesh   PoseMesh alone (skinning or cone placement), us per pose, one thread\n"
    "  tracking          s per frame over --frames frames from the true first pose\n"
    "These figures are measured with the stage profiler OFF, so they carry none of its cost.\n"
    "Then the split: the same frames tracked again with the profiler ON (profile.h), each\n"
    "stage's total ms, calls, us per call and % of the profiled tracking time, as a tree\n"
    "(a parent includes its children): prepare (prepare/foreground, edges, distance_transform,\n"
    "edge_prior), search, search/evaluate (the likelihood: evaluate/pose_mesh, evaluate/camera\n"
    "with evaluate/contours = projection, z-buffer and contour fragments, obs_to_model,\n"
    "model_to_obs, decomposition; evaluate/combine = Eq. 7), a stage's own scopes (the flow\n"
    "stage: search/flow with search/flow/dis, the optical flow, and search/flow/fit), and the\n"
    "search's own work (resampling, covariance, diffusion) = search minus its scoped children.\n"
    "With one thread every figure is wall time; with several, the stages inside the parallel\n"
    "loops (prepare/*, evaluate/*) are CPU time summed over the threads, and no remainders are\n"
    "shown under them.\n"
    "\n"
    "--scaling adds, per configuration, the same figures with one setting varied at a time:\n"
    "threads {1, 2}; particles per layer {50, 100, 150, 200, 250} on every sampling stage (apf,\n"
    "isa, hd_apf, hd_isa, partitioned; ceres_refine is left alone); cameras {1, 2, 4, 8} (the\n"
    "first k of the sequence's; the default sequence is then synthesized with 8 cameras and the\n"
    "other sweeps use 4); and for skinned_mesh about {1000, 2000, 4000, 8000} triangles\n"
    "(target_triangles; the generated mesh gets enough segments first), with a line fit of\n"
    "each (intercept, slope, R^2 and the log-log slope: 1 is linear). The sweeps other than\n"
    "threads run on one thread unless --threads says otherwise; their us per pose is the\n"
    "fastest of 3 batches (robust to other load on the machine). Defaults then: --frames 2,\n"
    "--poses 100 (a few minutes for the cone model).\n"
    "--json FILE writes every figure above (written to a temporary name, then renamed).";

}  // namespace

int Bench(const std::vector<std::string>& args) {
  CommonOptions common;
  std::string manifest_path, data_dir, json_path;
  std::vector<std::string> sets;
  int frames = 3, poses = 200, cameras = 0;
  bool scaling = false;
  po::options_description desc("options");
  desc.add_options()(
      "manifest", po::value(&manifest_path),
      "manifest whose model, likelihood and search (every grid "
      "configuration's first repeat) are timed; default: cone_body + ocm + isa 10x100")(
      "set", po::value(&sets)->composing(), "edit the manifest: /json/pointer=value")(
      "frames", po::value(&frames),
      "frames tracked per configuration (default 3; 2 with --scaling)")(
      "poses", po::value(&poses), "poses per likelihood batch (default 200; 100 with --scaling)")(
      "cameras", po::value(&cameras),
      "use only the first K cameras of the sequence (default all; 4 of the default sequence's 8 "
      "with --scaling)")("scaling", po::bool_switch(&scaling),
                         "also vary threads, particles, cameras and triangles, and fit the growth")(
      "json", po::value(&json_path), "write all figures to FILE (atomically)")(
      "data", po::value(&data_dir),
      "where the default sequence is synthesized (default /tmp/mocap_bench_sequence, "
      "/tmp/mocap_bench_sequence_8cameras with --scaling)");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("manifest", 1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm, kUsage)) return 0;
  if (!vm.count("frames")) frames = scaling ? 2 : 3;
  if (!vm.count("poses")) poses = scaling ? 100 : 200;
  if (frames < 1 || poses < 1 || cameras < 0) {
    throw po::error("--frames and --poses must be at least 1, --cameras at least 0");
  }
  // Refused before minutes of timing rather than after: the figures replace a file, never a
  // folder.
  if (!json_path.empty() && std::filesystem::is_directory(json_path)) {
    throw po::error("--json " + json_path + ": is a folder; give a file name");
  }
  auto limit = common.LimitThreads();
  auto registry = common.LoadRegistry();
  Json manifest;
  if (manifest_path.empty()) {
    if (data_dir.empty()) {
      data_dir = scaling ? "/tmp/mocap_bench_sequence_8cameras" : "/tmp/mocap_bench_sequence";
    }
    Json synth = {{"frames", frames + 1}, {"seed", 7}};
    if (scaling) {
      synth["cameras"] = 8;
      if (!vm.count("cameras")) cameras = SynthOptions{}.cameras;
    }
    manifest = {
        {"name", "bench"},
        {"dataset", {{"path", data_dir}, {"synthesize", synth}}},
        {"model", {{"type", "cone_body"}}},
        {"likelihood", {{"type", "ocm"}}},
        {"search",
         Json::array({{{"type", "isa"}, {"options", {{"layers", 10}, {"particles", 100}}}}})}};
    for (const auto& s : sets) ApplyOverride(&manifest, s);
  } else {
    manifest = LoadManifest(manifest_path, sets);
  }
  const Json build = BuildInfo();
  const int threads = bench::ActiveThreads();
  std::cout << "mocap bench  " << build["mocap_version"].get<std::string>() << " ("
            << build["git_commit"].get<std::string>() << ")  host "
            << build["host"].get<std::string>() << "  cpu " << build["cpu"].get<std::string>()
            << "  threads " << threads << (common.threads > 0 ? "" : " (all)") << "\n";
  std::vector<RunSpec> runs = ExpandRuns(manifest);
  ValidateRuns(runs, *registry);  // the same checks as mocap run, before any timing
  Json out = {{"record", "mocap bench"},  {"build", build},
              {"threads", threads},       {"frames", frames},
              {"poses_per_batch", poses}, {"configurations", Json::array()}};
  std::set<std::string> seen;
  for (const RunSpec& run : runs) {
    if (!seen.insert(run.config + "|" + run.manifest["dataset"]["path"].get<std::string>()).second)
      continue;
    const Json& m = run.manifest;
    const bench::Sequence sequence = bench::LoadSequence(m, *registry, frames);
    bench::Setting setting;
    setting.poses = poses;
    setting.cameras = cameras;
    setting.split = true;
    const bench::Figures f = bench::Measure(*registry, m, sequence, run.seed, setting);
    bench::PrintFigures(run.name, f);
    bench::PrintSplit(*f.split);
    Json j = bench::FiguresJson(f);
    j["name"] = run.name;
    j["config"] = run.config;
    j["sequence"] = sequence.dir;
    if (scaling) {
      bench::ScalingSetting s;
      s.poses = poses;
      s.cameras = cameras;
      s.threads = common.threads > 0 ? common.threads : 1;
      limit.reset();  // the threads sweep sets its own limits
      j["scaling"] = bench::Scaling(*registry, m, sequence, run.seed, s);
      limit = common.LimitThreads();
    }
    out["configurations"].push_back(j);
  }
  if (!json_path.empty()) WriteFileAtomic(json_path, out.dump(2) + "\n");
  return 0;
}

}  // namespace mocap::cli

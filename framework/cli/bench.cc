// `mocap bench`: microseconds per pose evaluation per camera and seconds per frame, measured on
// a sequence (by default a small synthetic one). Speed lives here, never in unit tests.
#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <random>

#include "commands.h"
#include "mocap/experiment.h"
#include "mocap/likelihood.h"
#include "mocap/metric.h"
#include "mocap/search.h"
#include "mocap/sequence.h"
#include "mocap/tracker.h"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace mocap::cli {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int Bench(const std::vector<std::string>& args) {
  CommonOptions common;
  std::string manifest_path, data_dir = "/tmp/mocap_bench_sequence";
  std::vector<std::string> sets;
  int frames = 3, poses = 200;
  po::options_description desc("options");
  desc.add_options()(
      "manifest", po::value(&manifest_path),
      "manifest whose model, likelihood and search (every grid "
      "configuration's first repeat) are timed; default: cone_body + ocm + isa 10x100")(
      "set", po::value(&sets)->composing(), "edit the manifest: /json/pointer=value")(
      "frames", po::value(&frames)->default_value(3), "frames tracked per configuration")(
      "poses", po::value(&poses)->default_value(200), "poses per likelihood batch")(
      "data", po::value(&data_dir)->default_value(data_dir),
      "where the default sequence is synthesized");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("manifest", 1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm,
             "usage: mocap bench [MANIFEST] [--frames N] [--poses N]\n"
             "Times pose evaluation (us per pose per camera) and tracking (s per frame)."))
    return 0;
  auto limit = common.LimitThreads();
  auto registry = common.LoadRegistry();
  Json manifest;
  if (manifest_path.empty()) {
    manifest = {
        {"name", "bench"},
        {"dataset", {{"path", data_dir}, {"synthesize", {{"frames", frames + 1}, {"seed", 7}}}}},
        {"model", {{"type", "cone_body"}}},
        {"likelihood", {{"type", "ocm"}}},
        {"search",
         Json::array({{{"type", "isa"}, {"options", {{"layers", 10}, {"particles", 100}}}}})}};
    for (const auto& s : sets) ApplyOverride(&manifest, s);
  } else {
    manifest = LoadManifest(manifest_path, sets);
  }
  const Json build = BuildInfo();
  std::cout << "mocap bench  " << build["mocap_version"].get<std::string>() << " ("
            << build["git_commit"].get<std::string>() << ")  host "
            << build["host"].get<std::string>() << "  cpu " << build["cpu"].get<std::string>()
            << "  threads " << (common.threads > 0 ? std::to_string(common.threads) : "all")
            << "\n";
  std::vector<RunSpec> runs = ExpandRuns(manifest);
  ValidateRuns(runs, *registry);  // the same checks as mocap run, before any timing
  std::set<std::string> seen;
  for (const RunSpec& run : runs) {
    if (!seen.insert(run.config + "|" + run.manifest["dataset"]["path"].get<std::string>()).second)
      continue;
    const Json& m = run.manifest;
    const std::string seq_dir = EnsureDataset(m, *registry, true);
    SequenceReader seq(seq_dir);
    // The one tracking loop (tracker.h), as mocap run builds it.
    Tracker tracker(*registry, m, SubjectModelOptions(OptionsOf(m["model"]), seq), run.seed);
    const BodyModel& model = tracker.model();
    const FrameRange range = ResolveFrames(m, seq, frames);
    RequireGroundTruth(seq);  // bench starts from the true pose of the first frame
    const int nc = static_cast<int>(seq.cameras().size());
    tracker.StartSequence(seq.cameras(), seq.Backgrounds());
    const State truth = seq.states()[range.first];
    tracker.Start(truth, seq_dir + "/ground_truth/states.csv");
    // Frame preparation, then pose evaluation on that frame: batches around the prediction.
    const std::vector<cv::Mat> first_images = seq.Images(range.first);
    auto t0 = std::chrono::steady_clock::now();
    const State predicted = tracker.PrepareFrame(range.first, first_images);
    const double prepare = Seconds(t0);
    std::mt19937_64 rng(1);
    std::normal_distribution<double> g(0.0, 0.05);
    std::vector<State> batch(poses, predicted);
    for (State& s : batch) {
      for (int d = 0; d < s.size(); ++d) s[d] += (d < 3 ? 600 : 1) * g(rng);
      model.ReflectIntoLimits(&s);
    }
    CostBatch costs;
    tracker.likelihood().Evaluate(batch, &costs);  // warm-up (thread-local buffers)
    t0 = std::chrono::steady_clock::now();
    const int reps = 3;
    for (int r = 0; r < reps; ++r) tracker.likelihood().Evaluate(batch, &costs);
    const double per_pose = Seconds(t0) / (reps * poses);
    // Posing the surface alone (skinning or cone placement), the first step of every evaluation.
    Mesh posed;
    t0 = std::chrono::steady_clock::now();
    for (const State& s : batch) model.PoseMesh(s, &posed);
    const double per_mesh = Seconds(t0) / poses;
    // Tracking: the frame range from the ground truth of its first frame (the manifest's
    // prediction); the first frame's preparation is the one timed above.
    double track = prepare;
    std::vector<double> errors;
    const int nf = range.count;
    const EndpointRegistration reg(model, truth, seq.endpoints()[range.first]);
    for (int f = range.first; f < range.first + nf; ++f) {
      State x;
      if (f == range.first) {
        t0 = std::chrono::steady_clock::now();
        x = tracker.Search().estimate;
      } else {
        const std::vector<cv::Mat> images = seq.Images(f);  // reading is not timed
        t0 = std::chrono::steady_clock::now();
        x = tracker.Track(f, images).estimate;
      }
      track += Seconds(t0);
      errors.push_back(AbsoluteError(reg.Apply(x), seq.endpoints()[f]));
    }
    const std::int64_t samples = tracker.samples_per_frame();
    std::cout << std::fixed << std::setprecision(1) << "[" << run.name << "] "
              << m["model"]["type"].get<std::string>() << " + "
              << m["likelihood"]["type"].get<std::string>() << ", " << nc << " cameras "
              << seq.header().width << "x" << seq.header().height << ", "
              << model.RestMesh().triangles.size() << " triangles\n"
              << "  prepare frame        " << std::setprecision(1) << prepare * 1e3 << " ms\n"
              << "  pose evaluation      " << std::setprecision(1) << per_pose * 1e6 / nc
              << " us per pose per camera (" << per_pose * 1e6 << " us per pose, batches of "
              << poses << ")\n"
              << "  posing the mesh      " << std::setprecision(1) << per_mesh * 1e6
              << " us per pose (one thread)\n"
              << "  tracking             " << std::setprecision(2) << track / nf
              << " s per frame at " << samples << " samples per frame (" << nf
              << " frames, mean error " << std::setprecision(1) << Summarize(errors).mean
              << " mm)\n";
  }
  return 0;
}

}  // namespace mocap::cli

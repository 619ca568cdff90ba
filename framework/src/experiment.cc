// The experiment runner: every run of a manifest through the Tracker, resumable, with results
// written to temporary names and renamed when complete.
#include "mocap/experiment.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <sstream>

#include "mocap/dataset.h"
#include "mocap/io.h"
#include "mocap/metric.h"
#include "mocap/overlay.h"
#include "mocap/provenance.h"
#include "mocap/sequence.h"
#include "mocap/tracker.h"

namespace mocap {

namespace fs = std::filesystem;

void ValidateRuns(const std::vector<RunSpec>& runs, const PluginRegistry& registry) {
  for (const RunSpec& run : runs) {
    const Json& m = run.manifest;
    // Building the tracker runs every plugin's option parser and configures every search stage
    // with the model and the likelihood's capabilities; nothing heavy happens here.
    const Tracker tracker(registry, m, OptionsOf(m["model"]), run.seed);
    CheckDataset(m, registry, tracker.model().StateSize());
  }
}

std::string OutputDir(const Json& manifest, const ExperimentOptions& options) {
  if (!options.out_dir.empty()) return options.out_dir;
  if (manifest.contains("output") && manifest["output"].contains("dir")) {
    return manifest["output"]["dir"].get<std::string>();
  }
  return "results/" + SafeName(manifest["name"].get<std::string>());
}

namespace {

Json StateToJson(const State& x) {
  Json a = Json::array();
  for (int i = 0; i < x.size(); ++i) a.push_back(x[i]);
  return a;
}

Json RunOne(const RunSpec& run, const PluginRegistry& registry, const std::string& out_dir,
            const ExperimentOptions& options) {
  const Json& m = run.manifest;
  const std::string seq_dir = EnsureDataset(m, registry, options.quiet);
  SequenceReader seq(seq_dir);
  Tracker tracker(registry, m, SubjectModelOptions(OptionsOf(m["model"]), seq), run.seed);
  const BodyModel& model = tracker.model();
  const FrameRange range = ResolveFrames(m, seq, options.max_frames);
  const int first = range.first, count = range.count;
  RequireGroundTruth(seq);
  const State& init = seq.states()[first];
  tracker.StartSequence(seq.cameras(), seq.Backgrounds());
  tracker.Start(init, seq_dir + "/ground_truth/states.csv");
  const EndpointRegistration registration(model, init, seq.endpoints()[first]);
  const int overlays = m.value("output", Json::object()).value("overlays", 3);

  // Everything goes to a hidden folder first and is renamed into place when the run is complete.
  const std::string final_dir = out_dir + "/" + run.name;
  const std::string run_dir = out_dir + "/." + run.name + ".partial";
  fs::remove_all(run_dir);
  fs::create_directories(run_dir);
  struct Cleanup {
    std::string dir;
    ~Cleanup() {
      std::error_code ec;
      if (!dir.empty()) fs::remove_all(dir, ec);
    }
  } cleanup{run_dir};
  std::ostringstream lines;
  lines << ProvenanceRecord(run, seq_dir, registry).dump() << "\n";

  std::vector<double> errors, rel_errors;
  std::vector<double> layer_sum;
  std::int64_t evaluations = 0;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> overlay_frames;
  for (int k = 0; k < overlays && count > 0; ++k) {
    overlay_frames.push_back(first + (overlays == 1 ? 0 : k * (count - 1) / (overlays - 1)));
  }
  for (int f = first; f < first + count; ++f) {
    const FrameEstimate result = tracker.Track(f, seq.Images(f));
    const State& x = result.estimate;
    const Endpoints est = registration.Apply(x);
    const double err = AbsoluteError(est, seq.endpoints()[f]);
    const double rel = RelativeError(est, seq.endpoints()[f]);
    errors.push_back(err);
    rel_errors.push_back(rel);
    evaluations += result.evaluations;
    if (layer_sum.size() < result.layer_costs.size())
      layer_sum.resize(result.layer_costs.size(), 0.0);
    for (size_t l = 0; l < result.layer_costs.size(); ++l) layer_sum[l] += result.layer_costs[l];
    // Diagnostics: the cost of the estimate and of the true pose (when the sequence's states fit
    // the model). truth < estimate means the search missed; truth > estimate means the
    // likelihood prefers a wrong pose.
    Json record = {{"frame", f},
                   {"error_mm", err},
                   {"relative_error_mm", rel},
                   {"evaluations", result.evaluations},
                   {"layer_costs", result.layer_costs},
                   {"pose", StateToJson(x)}};
    if (seq.states()[f].size() == x.size()) {
      CostBatch diag;
      tracker.likelihood().Evaluate({x, seq.states()[f]}, &diag);
      record["cost_estimate"] = diag.total[0];
      record["cost_truth"] = diag.total[1];
      if (diag.link.cols() > 0) {
        record["link_cost_estimate"] = StateToJson(diag.link.row(0).transpose());
        record["link_cost_truth"] = StateToJson(diag.link.row(1).transpose());
      }
    }
    lines << record.dump() << "\n";
    if (std::find(overlay_frames.begin(), overlay_frames.end(), f) != overlay_frames.end()) {
      char name[64];
      std::snprintf(name, sizeof(name), "/overlay_%05d.png", f);
      WriteOverlay(run_dir + name, seq, f, model, x, &seq.endpoints()[f], tracker.likelihood());
    }
    if (!options.quiet) {
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const int done = f - first + 1;
      if (done == 1 || done % 10 == 0 || done == count) {
        char buf[256];
        std::snprintf(buf, sizeof(buf), "[%s] frame %d/%d  error %.1f mm (mean %.1f)  %.2f s/frame",
                      run.name.c_str(), done, count, err, Summarize(errors).mean, secs / done);
        LogLine(buf);
      }
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  WriteFileAtomic(run_dir + "/frames.jsonl", lines.str());
  const ErrorStats abs = Summarize(errors), rel = Summarize(rel_errors);
  for (double& v : layer_sum) v /= count;
  Json summary = {{"name", run.name},
                  {"config", run.config},
                  {"repeat", run.repeat},
                  {"index", run.index},
                  {"sequence", seq_dir},
                  {"model", m["model"]["type"]},
                  {"likelihood", m["likelihood"]["type"]},
                  {"search", tracker.stage_types()},
                  {"samples_per_frame", tracker.samples_per_frame()},
                  {"seed", run.seed},
                  {"frames", count},
                  {"error_mm", {{"mean", abs.mean}, {"std", abs.std}, {"max", abs.max}}},
                  {"relative_error_mm", {{"mean", rel.mean}, {"std", rel.std}}},
                  {"seconds_per_frame", seconds / count},
                  {"likelihood_evaluations", evaluations},
                  {"mean_layer_cost", layer_sum},
                  {"manifest", m}};
  // run.json last: its presence marks the run complete (a resumed grid skips it).
  WriteFileAtomic(run_dir + "/run.json", summary.dump(2));
  fs::remove_all(final_dir);
  fs::rename(run_dir, final_dir);
  cleanup.dir.clear();
  return summary;
}

}  // namespace

Json RunExperiment(const Json& manifest, const PluginRegistry& registry,
                   const ExperimentOptions& options) {
  const std::vector<RunSpec> runs = ExpandRuns(manifest);
  ValidateRuns(runs, registry);
  const std::string out_dir = OutputDir(manifest, options);
  // Synthesize each distinct dataset once, before runs go in parallel, and check that each
  // opens, so that a broken dataset fails before any output is made.
  for (const RunSpec& run : runs)
    SequenceReader check(EnsureDataset(run.manifest, registry, options.quiet));
  const bool made_out_dir = !fs::exists(out_dir);
  fs::create_directories(out_dir);
  std::vector<Json> results(runs.size());
  std::vector<bool> done(runs.size(), false);
  for (size_t i = 0; i < runs.size(); ++i) {
    const std::string marker = out_dir + "/" + runs[i].name + "/run.json";
    if (!fs::exists(marker)) continue;
    try {
      Json previous = Json::parse(ReadFile(marker));
      if (previous["manifest"] == runs[i].manifest &&
          (options.max_frames < 0 || previous["frames"] == options.max_frames)) {
        results[i] = previous;
        done[i] = true;
        if (!options.quiet)
          LogLine("[" + runs[i].name + "] complete, skipped (delete " + marker + " to redo)");
      }
    } catch (const std::exception&) {
    }
  }
  std::vector<size_t> todo;
  for (size_t i = 0; i < runs.size(); ++i) {
    if (!done[i]) todo.push_back(i);
  }
  if (!options.quiet && runs.size() > 1) {
    LogLine(std::to_string(runs.size()) + " runs, " + std::to_string(todo.size()) + " to do");
  }
  std::exception_ptr failure;
  std::mutex failure_mutex;
  tbb::parallel_for(0, static_cast<int>(todo.size()), 1, [&](int k) {
    try {
      results[todo[k]] = RunOne(runs[todo[k]], registry, out_dir, options);
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
    }
  });
  if (failure) {
    std::error_code ec;
    if (made_out_dir) fs::remove_all(out_dir, ec);  // nothing of a failed first run is left
    std::rethrow_exception(failure);
  }
  Json summary = {
      {"experiment", manifest["name"]}, {"build", BuildInfo()}, {"runs", Json::array()}};
  for (auto& r : results) {
    Json brief = r;
    brief.erase("manifest");
    summary["runs"].push_back(brief);
  }
  summary["manifest"] = manifest;
  WriteFileAtomic(out_dir + "/summary.json", summary.dump(2));
  return summary;
}

}  // namespace mocap

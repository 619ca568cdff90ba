// The experiment runner: every run of a manifest through the Tracker, resumable, with results
// written to temporary names and renamed when complete.
#include "mocap/experiment.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include "mocap/dataset.h"
#include "mocap/humaneva.h"
#include "mocap/image_fit.h"
#include "mocap/initialization.h"
#include "mocap/io.h"
#include "mocap/metric.h"
#include "mocap/overlay.h"
#include "mocap/provenance.h"
#include "mocap/results_folder.h"
#include "mocap/sequence.h"
#include "mocap/skeleton.h"
#include "mocap/smoothing.h"
#include "mocap/tracker.h"

namespace mocap {

namespace fs = std::filesystem;

void ValidateRuns(const std::vector<RunSpec>& runs, const PluginRegistry& registry) {
  for (const RunSpec& run : runs) {
    const Json& m = run.manifest;
    // Building the tracker runs every plugin's option parser and configures every search stage
    // with the model and the likelihood's capabilities; nothing heavy happens here.
    const Tracker tracker(registry, m, OptionsOf(m["model"]), run.seed);
    CheckDataset(m, registry, tracker.model());
    // A starting pose names links of this model, with their value counts.
    if (m.contains("start") && m["start"].contains("pose")) {
      StateFromNamedLinks(m["start"]["pose"], tracker.model(), "/start/pose");
    }
    // The /start block's keys, and a girth fit needs a model that takes a girth.
    const StartOptions start =
        ReadStartOptions(ConfigNode(m.contains("start") ? m["start"] : Json(), "/start"));
    if (start.girth.fit) {  // the model alone, built with a girth, runs its option parser
      GirthModelOptions(OptionsOf(m["model"]), 1.0, [&](const Json& o) {
        registry.CreateModel(m["model"]["type"].get<std::string>(), ConfigNode(o, "/model/options"),
                             "/model/type");
      });
    }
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
            const std::string& seq_dir, const FrameRange& range, const ExperimentOptions& options) {
  const Json& m = run.manifest;
  const SequenceReader seq = OpenDataset(m, seq_dir);
  const int first = range.first, count = range.count;
  const Json absent;
  const StartOptions start =
      ReadStartOptions(ConfigNode(m.contains("start") ? m["start"] : absent, "/start"));
  const StartMethod method = ResolveStartMethod(start, seq);
  const bool has_truth = seq.has_ground_truth();
  // The model's options: the manifest's, the subject's measured dimensions, or (automatic start)
  // the dimensions scaled to the visual hull's height.
  Json model_options = SubjectModelOptions(OptionsOf(m["model"]), seq);
  auto tracker = std::make_unique<Tracker>(registry, m, model_options, run.seed);
  // Read once: the tracker (twice with the automatic start) and the visual hull share them.
  const std::vector<cv::Mat> backgrounds = seq.Backgrounds(), masks = seq.Masks();
  SubjectEstimate subject;
  std::string dimensions_note;
  if (method == StartMethod::kAuto) {
    subject = EstimateSubject(seq, first, backgrounds, masks, start.automatic);
    if (start.automatic.estimate_dimensions) {
      const Json scaled = ScaledDimensionOptions(model_options, tracker->model(), subject.height_mm,
                                                 &dimensions_note);
      if (scaled != model_options) {
        model_options = scaled;
        tracker = std::make_unique<Tracker>(registry, m, model_options, run.seed);
      }
    }
    if (!options.quiet && !dimensions_note.empty())
      LogLine("[" + run.name + "] " + dimensions_note);
  }
  tracker->StartSequence(seq.cameras(), backgrounds, masks);
  std::string init_source;  // the true state, IK of the true endpoints, /start/pose, or auto
  State init;
  if (method == StartMethod::kTruth) {
    init = StartState(seq, tracker->model(), first, &init_source);
  } else if (method == StartMethod::kPose) {
    init = StateFromNamedLinks(start.pose, tracker->model(), "/start/pose");
    init_source = "/start/pose";
  } else {
    init = AutoStartState(tracker.get(), seq, first, subject, start.automatic, &init_source);
    if (!options.quiet) LogLine("[" + run.name + "] " + init_source);
    // Tracking draws the same random numbers as from any other start: a fresh tracker.
    tracker = std::make_unique<Tracker>(registry, m, model_options, run.seed);
    tracker->StartSequence(seq.cameras(), backgrounds, masks);
  }
  // The subject's girth from the start pose on the first frame, then a tracker with it.
  std::string girth_note;
  if (start.girth.fit) {
    model_options =
        FitGirth([&](const Json& o) { return std::make_unique<Tracker>(registry, m, o, run.seed); },
                 model_options, seq, first, backgrounds, masks, init, start.girth, &girth_note);
    if (!options.quiet) LogLine("[" + run.name + "] " + girth_note);
    tracker = std::make_unique<Tracker>(registry, m, model_options, run.seed);
    tracker->StartSequence(seq.cameras(), backgrounds, masks);
  }
  const BodyModel& model = tracker->model();
  tracker->Start(init, init_source);
  // The sequence's true states as states of the model (a model with a chest: a straight spine).
  std::vector<State> truth_states;
  for (const State& s : seq.states()) truth_states.push_back(StateForModel(model, s));
  // Started from the truth, the true endpoints are registered to the model at the first frame
  // (paper §4). Otherwise the joints are the model's own endpoints: a registration to a start
  // that is not the truth would hide the start's error in the offsets.
  std::optional<EndpointRegistration> registration;
  if (method == StartMethod::kTruth) registration.emplace(model, init, seq.endpoints()[first]);
  const int overlays = m.value("output", Json::object()).value("overlays", 3);
  // /output/truth_optimum: the true state refined by ceres_refine on each frame, so that the
  // diagnosis compares the estimate with the model's own best fit near the truth. The true
  // state of a rendered clip is the inverse kinematics of a richer skeleton (a bending spine,
  // collar bones), which the model's rigid torso reproduces only approximately: its raw cost
  // overstates how often the likelihood prefers a wrong pose.
  std::shared_ptr<SearchStage> truth_refiner;
  if (m.value("output", Json::object()).value("truth_optimum", false) &&
      static_cast<int>(truth_states.size()) > first &&
      truth_states[first].size() == model.StateSize()) {
    truth_refiner = registry.CreateSearch(
        "ceres_refine", ConfigNode(Json(), "/output/truth_optimum"), "/output/truth_optimum");
    truth_refiner->Configure(model, tracker->capabilities());
  }

  // Everything goes to a private folder first and is renamed into place when the run is
  // complete; the results folder is locked (ResultsFolderLock), so no other writer shares it.
  const std::string final_dir = out_dir + "/" + run.name;
  const std::string run_dir = PrivateFolderFor(final_dir);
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

  std::vector<double> errors, rel_errors;  // against the truth, when the sequence has it
  std::vector<Endpoints> estimates;        // for HumanEva's XML (humaneva.h)
  std::vector<double> layer_sum;
  std::int64_t evaluations = 0;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> overlay_frames;
  for (int k = 0; k < overlays && count > 0; ++k) {
    overlay_frames.push_back(first + (overlays == 1 ? 0 : k * (count - 1) / (overlays - 1)));
  }
  std::vector<double> overlaps, costs, jitters;  // image fit, with or without truth
  std::optional<Endpoints> previous, previous_raw;
  // /smoothing: what is reported (pose, errors, jitter, HumanEva's XML) is the track smoothed
  // over +-lag frames (smoothing.h), so frame t is scored once frame t + lag is tracked; the
  // image fit and the diagnosis stay with the raw estimate, which is what the images judged.
  const int lag = ReadSmoothingOptions(
                      ConfigNode(m.contains("smoothing") ? m["smoothing"] : Json(), "/smoothing"))
                      .lag;
  auto endpoints_of = [&](const State& x) {  // the joints the metric compares
    return registration ? registration->Apply(x) : model.ComputeEndpoints(x);
  };
  std::vector<State> track;   // the tracker's raw estimates
  std::vector<Json> records;  // one per frame, written when the run is complete
  auto report = [&](int i) {  // the reported estimate of frame first + i, and its errors
    const int f = first + i;
    Json& record = records[i];
    const State x = lag > 0 ? SmoothedState(model, track, i, lag) : track[i];
    const Endpoints est = endpoints_of(x);
    estimates.push_back(est);
    record["pose"] = StateToJson(x);
    if (lag > 0) record["raw_pose"] = StateToJson(track[i]);
    if (has_truth) {
      const double err = AbsoluteError(est, seq.endpoints()[f]);
      const double rel = RelativeError(est, seq.endpoints()[f]);
      errors.push_back(err);
      rel_errors.push_back(rel);
      record["error_mm"] = err;
      record["relative_error_mm"] = rel;
      // Per joint, named, for the report's per-joint means (null where a true endpoint is
      // absent).
      const std::array<double, kNumJoints> joint_errors = JointErrors(est, seq.endpoints()[f]);
      Json joints = Json::object();
      for (int j = 0; j < kNumJoints; ++j) joints[JointName(j)] = joint_errors[j];
      record["joint_error_mm"] = std::move(joints);
    }
    if (previous) {
      const double jitter = AbsoluteError(est, *previous);
      record["jitter_mm"] = jitter;
      jitters.push_back(jitter);
    }
    previous = est;
  };
  for (int f = first; f < first + count; ++f) {
    const FrameEstimate result = tracker->Track(f, seq.Images(f));
    const State& x = result.estimate;
    track.push_back(x);
    evaluations += result.evaluations;
    if (layer_sum.size() < result.layer_costs.size())
      layer_sum.resize(result.layer_costs.size(), 0.0);
    for (size_t l = 0; l < result.layer_costs.size(); ++l) layer_sum[l] += result.layer_costs[l];
    Json record = {{"frame", f}};
    // The raw estimate's error (for the progress line) and, when smoothing, its jitter too.
    const Endpoints raw = endpoints_of(x);
    double err = NAN;
    if (has_truth) {
      err = AbsoluteError(raw, seq.endpoints()[f]);
      if (lag > 0) record["raw_error_mm"] = err;
    }
    if (lag > 0 && previous_raw) record["raw_jitter_mm"] = AbsoluteError(raw, *previous_raw);
    previous_raw = raw;
    record["evaluations"] = result.evaluations;
    record["layer_costs"] = result.layer_costs;
    if (result.residual_evaluations > 0) {
      record["residual_evaluations"] = result.residual_evaluations;
    }
    if (!result.link_support.empty()) {  // which links the flow followed, by name
      Json support = Json::object();
      const std::vector<LinkInfo>& links = tracker->model().links();
      for (size_t l = 0; l < result.link_support.size() && l < links.size(); ++l) {
        const double v = result.link_support[l];
        support[links[l].name] = v < 0 ? Json() : Json(v);
      }
      record["link_support"] = support;
    }
    if (m.contains("recovery")) record["recovered"] = result.recovered;
    // Diagnostics: the cost of the estimate and of the true pose (when the sequence's states fit
    // the model). truth < estimate means the search missed; truth > estimate means the
    // likelihood prefers a wrong pose.
    double cost = NAN;
    if (!truth_states.empty() && truth_states[f].size() == x.size()) {
      CostBatch diag;
      tracker->likelihood().Evaluate({x, truth_states[f]}, &diag);
      cost = diag.total[0];
      record["cost_estimate"] = diag.total[0];
      record["cost_truth"] = diag.total[1];
      if (diag.link.cols() > 0) {
        record["link_cost_estimate"] = StateToJson(diag.link.row(0).transpose());
        record["link_cost_truth"] = StateToJson(diag.link.row(1).transpose());
      }
      if (truth_refiner) {
        // Its own context on the prepared frame: the run's counts and random numbers untouched.
        SearchContext refine_ctx(model, tracker->likelihood(), run.seed);
        refine_ctx.SetCameras(seq.cameras());
        const State optimum = truth_refiner->Run(truth_states[f], refine_ctx);
        CostBatch o;
        tracker->likelihood().Evaluate({optimum}, &o);
        record["cost_truth_optimum"] = o.total[0];
        if (has_truth) {
          record["truth_optimum_error_mm"] =
              AbsoluteError(endpoints_of(optimum), seq.endpoints()[f]);
        }
      }
    } else {
      CostBatch diag;
      tracker->likelihood().Evaluate({x}, &diag);
      cost = diag.total[0];
    }
    // The image fit, which needs no truth: the overall cost, the silhouette overlap per camera
    // (the likelihood's own foreground) and the joints' displacement since the last frame.
    record["cost"] = cost;
    costs.push_back(cost);
    std::vector<cv::Mat> foregrounds;
    for (int c = 0; c < static_cast<int>(seq.cameras().size()); ++c) {
      foregrounds.push_back(tracker->likelihood().Observation(c).foreground);
    }
    if (std::all_of(foregrounds.begin(), foregrounds.end(),
                    [](const cv::Mat& fg) { return !fg.empty(); })) {
      const std::vector<double> overlap = SilhouetteOverlap(model, x, seq.cameras(), foregrounds);
      record["silhouette_overlap"] = overlap;
      for (double o : overlap) overlaps.push_back(o);
    }
    records.push_back(std::move(record));
    if (f - first >= lag) report(f - first - lag);
    if (std::find(overlay_frames.begin(), overlay_frames.end(), f) != overlay_frames.end()) {
      char name[64];
      std::snprintf(name, sizeof(name), "/overlay_%05d.png", f);
      WriteOverlay(run_dir + name, seq, f, model, x, has_truth ? &seq.endpoints()[f] : nullptr,
                   tracker->likelihood());
    }
    if (!options.quiet) {
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const int done = f - first + 1;
      if (done == 1 || done % 10 == 0 || done == count) {
        char buf[256];
        if (has_truth) {
          std::snprintf(buf, sizeof(buf),
                        "[%s] frame %d/%d  error %.1f mm (mean %.1f)  %.2f s/frame",
                        run.name.c_str(), done, count, err, Summarize(errors).mean, secs / done);
        } else {
          std::snprintf(buf, sizeof(buf),
                        "[%s] frame %d/%d  cost %.3f  overlap %.2f  jitter %.1f mm  %.2f s/frame",
                        run.name.c_str(), done, count, cost, Summarize(overlaps).mean,
                        Summarize(jitters).mean, secs / done);
        }
        LogLine(buf);
      }
    }
  }
  for (int i = std::max(0, count - lag); i < count; ++i) report(i);  // the last lag frames
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const Json& record : records) lines << record.dump() << "\n";
  WriteFileAtomic(run_dir + "/frames.jsonl", lines.str());
  // A HumanEva trial also gets the official XML, whose <Error> is error.m's (humaneva.h).
  if (seq.header().extra.contains("humaneva") && has_truth) {
    humaneva::WriteResultXml(run_dir + "/humaneva.xml", humaneva::RunXml(seq, first, estimates));
  }
  const ErrorStats abs = Summarize(errors), rel = Summarize(rel_errors);
  for (double& v : layer_sum) v /= count;
  Json summary = {{"name", run.name},
                  {"config", run.config},
                  {"repeat", run.repeat},
                  {"index", run.index},
                  {"sequence", seq_dir},
                  {"cwd", fs::current_path().string()},  // what relative paths are relative to
                  {"model", m["model"]["type"]},
                  {"likelihood", m["likelihood"]["type"]},
                  {"search", tracker->stage_types()},
                  {"samples_per_frame", tracker->samples_per_frame()},
                  {"seed", run.seed},
                  {"first_frame", first},
                  {"frames", count},
                  {"seconds_per_frame", seconds / count},
                  {"likelihood_evaluations", evaluations},
                  {"mean_layer_cost", layer_sum},
                  {"manifest", m}};
  if (has_truth) {
    summary["error_mm"] = {
        {"mean", abs.mean}, {"std", abs.std}, {"max", abs.max}, {"frames", abs.count}};
    summary["relative_error_mm"] = {{"mean", rel.mean}, {"std", rel.std}, {"frames", rel.count}};
  }
  // The image fit (no truth needed): means over frames (and cameras).
  const ErrorStats jitter = Summarize(jitters);
  summary["image_fit"] = {{"cost", Summarize(costs).mean},
                          {"silhouette_overlap", Summarize(overlaps).mean},
                          {"jitter_mm", jitter.count > 0 ? Json(jitter.mean) : Json()}};
  summary["start"] = {{"method", method == StartMethod::kTruth  ? "truth"
                                 : method == StartMethod::kPose ? "pose"
                                                                : "auto"},
                      {"source", init_source}};
  if (!dimensions_note.empty()) summary["start"]["dimensions"] = dimensions_note;
  if (!girth_note.empty()) {
    summary["start"]["girth"] = model_options["girth"];
    summary["start"]["girth_fit"] = girth_note;
  }
  if (!dimensions_note.empty() || !girth_note.empty()) {
    summary["start"]["model_options"] = model_options;
  }
  // run.json last: with a whole frames.jsonl beside it, it marks the run complete (a resumed
  // grid skips it, see InspectPrevious).
  WriteFileAtomic(run_dir + "/run.json", summary.dump(2));
  fs::remove_all(final_dir);  // an earlier result of this run that this one supersedes
  fs::rename(run_dir, final_dir);
  cleanup.dir.clear();
  return summary;
}

// What an earlier `mocap run` left in OUT/<run>, against what this one asks for.
struct PreviousRun {
  enum State { kNone, kComplete, kRedo, kLonger } state = kNone;
  Json summary;     // run.json, when kComplete
  std::string why;  // for the log: why it is redone / refused
};

int CountLines(const std::string& path) {
  std::ifstream in(path);
  int n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

// A run is complete for this request when its run.json records the same manifest and frame
// range and its frames.jsonl holds every frame (the provenance line and one line per frame).
// A shorter earlier result is superseded; a longer one is never replaced by a shorter request.
PreviousRun InspectPrevious(const std::string& dir, const RunSpec& run, const FrameRange& range) {
  PreviousRun p;
  if (!fs::exists(dir)) return p;
  p.state = PreviousRun::kRedo;
  if (!fs::exists(dir + "/run.json")) {
    p.why = "no run.json";
    return p;
  }
  Json previous;
  try {
    previous = Json::parse(ReadFile(dir + "/run.json"));
  } catch (const std::exception&) {
    p.why = "run.json is unreadable";
    return p;
  }
  if (!previous.is_object() || previous.value("manifest", Json()) != run.manifest) {
    p.why = "its manifest differs";
    return p;
  }
  const int first = previous.value("first_frame", 0);
  const int frames = previous.value("frames", -1);
  if (first != range.first || frames < range.count) {
    p.why = "it covers frames " + std::to_string(first) + ".." + std::to_string(first + frames - 1);
    return p;
  }
  if (frames > range.count) {
    p.state = PreviousRun::kLonger;
    p.why = "it holds " + std::to_string(frames) + " frames and this request covers " +
            std::to_string(range.count);
    return p;
  }
  if (!fs::exists(dir + "/frames.jsonl") || CountLines(dir + "/frames.jsonl") != frames + 1) {
    p.why = "its frames.jsonl is missing or incomplete";
    return p;
  }
  p.state = PreviousRun::kComplete;
  p.summary = std::move(previous);
  return p;
}

}  // namespace

Json RunExperiment(const Json& manifest, const PluginRegistry& registry,
                   const ExperimentOptions& options) {
  const std::vector<RunSpec> runs = ExpandRuns(manifest);
  ValidateRuns(runs, registry);
  const std::string out_dir = OutputDir(manifest, options);
  CheckResultsFolder(out_dir);  // before anything is written, the datasets included
  // Synthesize each distinct dataset once, before runs go in parallel, and open each, so that a
  // broken dataset fails before any output is made; each run's frame range comes from it.
  std::vector<std::string> sequences(runs.size());
  std::vector<FrameRange> ranges(runs.size());
  for (size_t i = 0; i < runs.size(); ++i) {
    sequences[i] = EnsureDataset(runs[i].manifest, registry, options.quiet);
    ranges[i] = ResolveFrames(runs[i].manifest, OpenDataset(runs[i].manifest, sequences[i]),
                              options.max_frames);
  }
  // One writer per results folder from here on (refused, or waited for with options.wait).
  const ResultsFolderLock lock(out_dir, options.wait, options.quiet);
  std::vector<Json> results(runs.size());
  std::vector<size_t> todo;
  std::vector<std::string> longer;
  for (size_t i = 0; i < runs.size(); ++i) {
    const std::string dir = out_dir + "/" + runs[i].name;
    PreviousRun p = InspectPrevious(dir, runs[i], ranges[i]);
    if (p.state == PreviousRun::kComplete) {
      results[i] = std::move(p.summary);
      if (!options.quiet)
        LogLine("[" + runs[i].name + "] complete, skipped (delete " + dir + " to redo)");
      continue;
    }
    if (p.state == PreviousRun::kLonger) longer.push_back(dir + " (" + p.why + ")");
    if (p.state == PreviousRun::kRedo && !options.quiet)
      LogLine("[" + runs[i].name + "] redone: " + p.why);
    todo.push_back(i);
  }
  if (!longer.empty()) {
    std::string list;
    for (const auto& l : longer) list += "\n  " + l;
    throw std::runtime_error(out_dir +
                             ": a shorter run would replace longer results, which are kept; "
                             "choose another --out or delete them:" +
                             list);
  }
  if (!options.quiet && runs.size() > 1) {
    LogLine(std::to_string(runs.size()) + " runs, " + std::to_string(todo.size()) + " to do");
  }
  // The summary describes one complete set of runs: an older one goes before runs change.
  std::error_code ec;
  if (!todo.empty()) fs::remove(out_dir + "/summary.json", ec);
  std::exception_ptr failure;
  std::mutex failure_mutex;
  std::atomic<int> finished{static_cast<int>(runs.size() - todo.size())};
  tbb::parallel_for(0, static_cast<int>(todo.size()), 1, [&](int k) {
    const size_t i = todo[k];
    try {
      results[i] = RunOne(runs[i], registry, out_dir, sequences[i], ranges[i], options);
      ++finished;
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
    }
  });
  if (failure) {
    // Finished runs stay (the next `mocap run` resumes from them); a results folder this call
    // made and that holds no finished run goes, so a failed first attempt leaves nothing.
    if (finished == 0 && lock.created()) {
      fs::remove_all(out_dir, ec);
    } else if (!options.quiet) {
      LogLine(std::to_string(finished.load()) + " of " + std::to_string(runs.size()) +
              " runs are complete in " + out_dir + " and kept; run again to resume");
    }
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

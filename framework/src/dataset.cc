#include "mocap/dataset.h"

#include <filesystem>

#include "mocap/body_model.h"
#include "mocap/humaneva.h"
#include "mocap/ik.h"
#include "mocap/initialization.h"
#include "mocap/io.h"
#include "mocap/skeleton.h"
#include "mocap/synth.h"

namespace mocap {

namespace fs = std::filesystem;

namespace {

// The request and the generator's version: a folder made by an older synth is made again.
Json SynthRequest(const Json& synthesize) {
  return {{"synthesize", synthesize}, {"synth_version", kSynthVersion}};
}

bool MadeByRequest(const std::string& dir, const Json& request) {
  if (!fs::exists(dir + "/sequence.json") || !fs::exists(dir + "/synth_request.json")) return false;
  try {
    return Json::parse(ReadFile(dir + "/synth_request.json")) == request;
  } catch (const std::exception&) {
    return false;
  }
}

// A dataset folder is replaced only when its own synthesis record says we made it: a folder
// holding anything else (a user's files, a recorded sequence) is refused, never deleted.
void RefuseForeignFolder(const std::string& path) {
  if (fs::exists(path) && !fs::is_directory(path)) {
    throw ConfigError("/dataset/path",
                      path + " is a file, not a sequence folder; choose another path");
  }
  if (!fs::is_directory(path) || fs::is_empty(path) || fs::exists(path + "/synth_request.json"))
    return;
  if (fs::exists(path + "/sequence.json")) {
    throw ConfigError("/dataset/path",
                      path +
                          " holds a sequence that no mocap synthesis made (no "
                          "synth_request.json); it is never replaced: remove "
                          "/dataset/synthesize to track it, or choose another path");
  }
  throw ConfigError("/dataset/path", path +
                                         " exists and holds no sequence; nothing in it is "
                                         "touched: choose another path");
}

// Reads /dataset/synthesize into `so` and creates the body model that generates the motion.
std::shared_ptr<BodyModel> SynthModel(const Json& synth, const PluginRegistry& registry,
                                      SynthOptions* so) {
  ConfigReader r(ConfigNode(synth, "/dataset/synthesize"));
  ReadSynthOptions(&r, so);
  ConfigReader model_reader(r.Child("model"));
  r.Finish();
  // Through a ConfigReader, so that a model block of the wrong type is our error, not nlohmann's.
  const std::string type = model_reader.String("type", "cone_body");
  const ConfigNode options_node = model_reader.Child("options");
  model_reader.Finish();
  const Json model_options = options_node.json().is_null() ? Json::object() : options_node.json();
  auto model =
      registry.CreateModel(type, ConfigNode(model_options, "/dataset/synthesize/model/options"),
                           "/dataset/synthesize/model/type");
  so->model_config = Json{{"type", type}, {"options", model_options}};
  return model;
}

void CheckStateSize(int states, const BodyModel& model, const std::string& where) {
  if (!StateFitsModel(model, states)) {
    throw ConfigError("/model", where + " has states of size " + std::to_string(states) +
                                    ", the model's state has size " +
                                    std::to_string(model.StateSize()) +
                                    " (e.g. cone_body/skinned_mesh option \"ankles\")");
  }
}

void CheckSequence(const Json& manifest, const SequenceReader& seq, const BodyModel& model) {
  const FrameRange range = ResolveFrames(manifest, seq, -1);
  const Json absent;
  const StartOptions start = ReadStartOptions(
      ConfigNode(manifest.contains("start") ? manifest["start"] : absent, "/start"));
  // Names the missing piece when the sequence has no truth and no start is given.
  if (ResolveStartMethod(start, seq) != StartMethod::kTruth) return;
  // Without states a run starts from the inverse kinematics of the first frame's endpoints.
  if (seq.states().empty()) {
    if (!seq.endpoints()[range.first].allFinite()) {
      const bool humaneva = seq.header().extra.contains("humaneva");
      throw std::runtime_error(
          seq.dir() + ": frame " + std::to_string(range.first) +
          (humaneva ? " (HumanEva frame " + std::to_string(range.first + 1) + ")" : "") +
          " (the first tracked) has no complete ground truth to start from (an invalid mocap "
          "frame: a marker is missing); start at another frame");
    }
    return;
  }
  CheckStateSize(static_cast<int>(seq.states()[range.first].size()), model,
                 seq.dir() + "/ground_truth/states.csv");
}

// /dataset/humaneva, read with its root resolved; a root that is not set is refused here.
humaneva::DatasetBlock HumanEvaBlock(const Json& ds) {
  humaneva::DatasetBlock b =
      humaneva::ReadDatasetBlock(ConfigNode(ds["humaneva"], "/dataset/humaneva"));
  if (b.options.trial.root.empty()) {
    throw ConfigError("/dataset/humaneva/root",
                      std::string("not set: point it at your HumanEva copy with --set "
                                  "/dataset/humaneva/root=DIR or the environment variable ") +
                          humaneva::kRootVariable);
  }
  return b;
}

}  // namespace

Json SubjectModelOptions(const Json& options, const SequenceReader& seq) {
  Json out = options;
  const Json& extra = seq.header().extra;
  if (extra.is_object() && extra.contains("subject_dimensions")) {
    for (auto it = extra["subject_dimensions"].begin(); it != extra["subject_dimensions"].end();
         ++it) {
      if (!out.contains(it.key())) out[it.key()] = it.value();
    }
  }
  return out;
}

void RequireGroundTruth(const SequenceReader& seq, bool states_needed) {
  if (seq.header().extra.contains("humaneva") && !seq.has_ground_truth()) {
    throw std::runtime_error(
        seq.dir() + ": no ground truth (" +
        humaneva::Trial{"", "", seq.header().extra["humaneva"].value("action", ""),
                        seq.header().extra["humaneva"].value("trial", 1)}
            .Stem() +
        ".c3d is absent from Mocap_Data, as for HumanEva's test data, and "
        "/dataset/humaneva/ground_truth_csv is not given): it starts the first frame and "
        "scores every frame");
  }
  if (!seq.has_ground_truth() || (states_needed && seq.states().empty())) {
    throw std::runtime_error(seq.dir() +
                             ": ground truth (endpoints.csv and states.csv) is needed to "
                             "initialise the first frame and to evaluate");
  }
}

SequenceReader OpenDataset(const Json& manifest, const std::string& path) {
  const Json& ds = manifest["dataset"];
  if (!ds.contains("humaneva")) return SequenceReader(path);
  return humaneva::OpenSequence(HumanEvaBlock(ds).options);
}

State StartState(const SequenceReader& seq, const BodyModel& model, int first,
                 std::string* source) {
  if (!seq.states().empty()) {
    if (source != nullptr) *source = seq.dir() + "/ground_truth/states.csv";
    return StateForModel(model, seq.states()[first]);
  }
  RequireGroundTruth(seq, false);
  const Endpoints& target = seq.endpoints()[first];
  if (!target.allFinite()) {
    throw std::runtime_error(seq.dir() + ": frame " + std::to_string(first) +
                             " has absent ground-truth endpoints; a run without states starts "
                             "from their inverse kinematics, so choose a frame where all are "
                             "present");
  }
  if (source != nullptr) {
    *source = seq.dir() + ": inverse kinematics of frame " + std::to_string(first) + "'s endpoints";
  }
  return FitSequence(model, {target}, model.DefaultPose())[0].state;
}

FrameRange ResolveFrames(const Json& manifest, const SequenceReader& seq, int max_frames) {
  const Json& ds = manifest["dataset"];
  FrameRange r;
  r.first = ds.value("first_frame", 0);
  r.count = ds.value("frames", -1);
  if (ds.contains("humaneva")) {
    // HumanEva's 1-based dataset frames [first, last]; frame i of the reader is frame i + 1.
    const humaneva::DatasetBlock b =
        humaneva::ReadDatasetBlock(ConfigNode(ds["humaneva"], "/dataset/humaneva"));
    if (b.first > 0) {
      if (b.last > seq.header().frame_count) {
        throw ConfigError(
            b.partition.empty() ? "/dataset/humaneva/frames" : "/dataset/humaneva/partition",
            "frames " + std::to_string(b.first) + ".." + std::to_string(b.last) + " pass the " +
                std::to_string(seq.header().frame_count) + " synchronised frames of " + seq.dir());
      }
      r.first = b.first - 1 + r.first;
      if (r.count < 0) r.count = b.last - b.first + 1 - (r.first - (b.first - 1));
    }
  }
  // A run of zero frames scores nothing and would report an error of 0 mm.
  if (ds.contains("frames") && r.count < 1) {
    throw ConfigError("/dataset/frames", "must be >= 1, got " + ds["frames"].dump());
  }
  if (max_frames == 0 || max_frames < -1) {
    throw std::invalid_argument("max_frames must be >= 1 (or -1: all frames), got " +
                                std::to_string(max_frames));
  }
  const int available = seq.header().frame_count - r.first;
  if (available <= 0) {
    throw ConfigError("/dataset/first_frame", "sequence " + seq.dir() + " has only " +
                                                  std::to_string(seq.header().frame_count) +
                                                  " frames");
  }
  if (r.count < 0 || r.count > available) r.count = available;
  if (max_frames >= 0) r.count = std::min(r.count, max_frames);
  return r;
}

void CheckDataset(const Json& manifest, const PluginRegistry& registry, const BodyModel& model) {
  const Json& ds = manifest["dataset"];
  if (ds.contains("humaneva")) {
    CheckSequence(manifest, humaneva::OpenSequence(HumanEvaBlock(ds).options), model);
    return;
  }
  const std::string path = ds["path"].get<std::string>();
  if (!ds.contains("synthesize")) {
    if (!fs::exists(path + "/sequence.json")) {
      throw ConfigError("/dataset/path", path +
                                             " holds no sequence (no sequence.json) and "
                                             "/dataset/synthesize is not given");
    }
    CheckSequence(manifest, SequenceReader(path), model);
    return;
  }
  const Json& synth = ds["synthesize"];
  SynthOptions so;
  const auto synth_model = SynthModel(synth, registry, &so);
  if (MadeByRequest(path, SynthRequest(synth))) {
    CheckSequence(manifest, SequenceReader(path), model);
    return;
  }
  RefuseForeignFolder(path);
  CheckSynthSources(so, "/dataset/synthesize");
  // Motion capture is fitted with the shared skeleton (ankles unless the request says not);
  // procedural motion is the synth model's own state.
  int states = synth_model->StateSize();
  if (!so.mocap.is_null()) {
    BodyDimensions dims;
    dims.ankles = so.mocap.value("ankles", true);
    states = KinematicSkeleton(dims).StateSize();
  }
  CheckStateSize(states, model, "the synthesized sequence (/dataset/synthesize)");
  const int first = ds.value("first_frame", 0);
  if (first >= so.frames) {
    throw ConfigError("/dataset/first_frame",
                      "the synthesized sequence has only " + std::to_string(so.frames) + " frames");
  }
}

std::string EnsureDataset(const Json& manifest, const PluginRegistry& registry, bool quiet) {
  const Json& ds = manifest["dataset"];
  if (ds.contains("humaneva")) {
    // Not a folder: the trial's name under its subject, for results (OpenDataset reads it).
    // The frame range is part of the name, so that `mocap report` keeps the ranges of one
    // trial apart (the HumanEva-II table scores three prefixes of each sequence).
    const humaneva::DatasetBlock b = HumanEvaBlock(ds);
    const humaneva::Trial& t = b.options.trial;
    return t.SubjectDir() + "/" + humaneva::SequenceName(t) +
           (b.first > 0 ? "_f" + std::to_string(b.first) + "-" + std::to_string(b.last) : "");
  }
  const std::string path = ds["path"].get<std::string>();
  if (!ds.contains("synthesize")) return path;
  const Json& synth = ds["synthesize"];
  // The request and the generator's version: a folder made by an older synth is made again.
  const Json request = SynthRequest(synth);
  auto made_by_request = [&request](const std::string& dir) { return MadeByRequest(dir, request); };
  if (made_by_request(path)) return path;
  RefuseForeignFolder(path);
  SynthOptions so;
  auto model = SynthModel(synth, registry, &so);
  CheckSynthSources(so, "/dataset/synthesize");
  if (!quiet)
    LogLine("synthesizing " + path + " (" + std::to_string(so.frames) + " frames, " +
            std::to_string(so.cameras) + " cameras)");
  SynthesizeInPlace(
      *model, so, path,
      [&](int done, int total) {
        if (!quiet && (done % 20 == 0 || done == total)) {
          LogLine("  synth " + std::to_string(done) + "/" + std::to_string(total) + " frames");
        }
      },
      [&](const std::string& folder) {
        WriteFileAtomic(folder + "/synth_request.json", request.dump(2));
      },
      [&] { return made_by_request(path); });
  return path;
}

}  // namespace mocap

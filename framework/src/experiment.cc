#include "mocap/experiment.h"

#include <tbb/parallel_for.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "mocap/body_model.h"
#include "mocap/io.h"
#include "mocap/likelihood.h"
#include "mocap/metric.h"
#include "mocap/render.h"
#include "mocap/search.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"

#include "mocap_git_commit.h"  // generated at build time: MOCAP_GIT_COMMIT

namespace mocap {

namespace fs = std::filesystem;

namespace {

std::mutex log_mutex;

void Log(const std::string& line) {
  std::lock_guard<std::mutex> lock(log_mutex);
  std::cerr << line << std::endl;
}

std::string SafeName(std::string s) {
  for (char& c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
  }
  return s;
}

std::string ValueLabel(const Json& v) {
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Validates the top level of a grid-free manifest (plugin blocks are checked by the plugins).
struct TopLevel {
  std::string name;
  std::uint64_t seed = 1;
  int repeats = 1;
};

TopLevel ReadTopLevel(const Json& m, bool allow_grid) {
  ConfigReader r(ConfigNode(m, ""));
  TopLevel t;
  t.name = r.String("name", "");
  if (t.name.empty()) throw ConfigError("/name", "missing key (a non-empty experiment name)");
  r.String("description", "");
  t.seed = static_cast<std::uint64_t>(r.Int("seed", 1, 0, 2147483647));
  t.repeats = r.Int("repeats", 1, 1, 1000);
  {
    ConfigReader d(r.Require("dataset"));
    if (d.String("path", "").empty()) throw ConfigError("/dataset/path", "missing key");
    d.Int("first_frame", 0, 0, 10000000);
    d.Int("frames", -1, -1, 10000000);
    d.Child("synthesize");
    d.Finish();
  }
  for (const char* block : {"model", "likelihood"}) {
    ConfigReader b(r.Require(block));
    b.Require("type");
    if (!b.node().json()["type"].is_string()) {
      throw ConfigError(std::string("/") + block + "/type", "must be a string");
    }
    b.Child("options");
    b.Finish();
  }
  const ConfigNode search = r.Require("search");
  if (!search.json().is_array() || search.json().empty()) {
    search.Fail("must be a non-empty array of search stages");
  }
  for (size_t i = 0; i < search.json().size(); ++i) {
    ConfigReader s(ConfigNode(search.json()[i], "/search/" + std::to_string(i)));
    s.Require("type");
    if (!s.node().json()["type"].is_string()) {
      throw ConfigError("/search/" + std::to_string(i) + "/type", "must be a string");
    }
    s.Child("options");
    s.Finish();
  }
  {
    ConfigReader p(r.Child("prediction"));
    p.Choice("type", "constant_position", {"constant_position", "constant_velocity"});
    p.Finish();
  }
  {
    ConfigReader o(r.Child("output"));
    o.String("dir", "");
    o.Int("overlays", 3, 0, 1000);
    o.Finish();
  }
  if (allow_grid) r.Child("grid");
  r.Finish();
  return t;
}

std::string ManifestType(const Json& m, const std::string& block) {
  return m.at(block).at("type").get<std::string>();
}

const Json& OptionsOf(const Json& block) {
  static const Json* empty = new Json(Json::object());
  auto it = block.find("options");
  return it == block.end() ? *empty : *it;
}

}  // namespace

// A sequence made from motion capture carries the subject's measurements (limb lengths fitted
// once per sequence, as HumanEva gives subject measurements): they become the body model's
// dimensions unless the manifest sets them itself.
Json SubjectModelOptions(const Json& options, const SequenceReader& seq) {
  Json out = options;
  const Json& extra = seq.header().extra;
  if (extra.is_object() && extra.contains("subject_dimensions")) {
    for (auto it = extra["subject_dimensions"].begin(); it != extra["subject_dimensions"].end(); ++it) {
      if (!out.contains(it.key())) out[it.key()] = it.value();
    }
  }
  return out;
}

Json BuildInfo() {
  char host[256] = "unknown";
  gethostname(host, sizeof(host) - 1);
  std::string cpu = "unknown";
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  }
  return Json{{"mocap_version", MOCAP_VERSION}, {"git_commit", MOCAP_GIT_COMMIT},
              {"host", host}, {"cpu", cpu}};
}

Json LoadManifest(const std::string& path, const std::vector<std::string>& overrides) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const std::exception&) {
    throw std::runtime_error(path + ": cannot read manifest");
  }
  Json m;
  try {
    m = Json::parse(text);
  } catch (const Json::parse_error& e) {
    throw std::runtime_error(path + ": invalid JSON: " + e.what());
  }
  if (!m.is_object()) throw std::runtime_error(path + ": a manifest must be a JSON object");
  for (const auto& o : overrides) ApplyOverride(&m, o);
  if (!overrides.empty()) m["overrides"] = overrides;
  ReadTopLevel(m.contains("overrides") ? [&] { Json c = m; c.erase("overrides"); return c; }() : m,
               true);
  return m;
}

std::vector<RunSpec> ExpandRuns(const Json& manifest) {
  Json base = manifest;
  base.erase("grid");
  base.erase("overrides");
  // Each axis is a list of (label, edits).
  struct Point {
    std::string label;
    std::vector<std::pair<std::string, Json>> edits;
  };
  std::vector<std::vector<Point>> axes;
  if (manifest.contains("grid")) {
    ConfigReader g(ConfigNode(manifest["grid"], "/grid"));
    const ConfigNode axes_node = g.Require("axes");
    g.Finish();
    if (!axes_node.json().is_array()) axes_node.Fail("must be an array of axes");
    for (size_t a = 0; a < axes_node.json().size(); ++a) {
      const std::string ap = "/grid/axes/" + std::to_string(a);
      ConfigReader ar(ConfigNode(axes_node.json()[a], ap));
      const std::string name = ar.String("name", "");
      std::vector<Point> points;
      if (ar.Has("pointer")) {
        const std::string pointer = ar.String("pointer", "");
        const ConfigNode values = ar.Require("values");
        if (!values.json().is_array() || values.json().empty()) values.Fail("must be a non-empty array");
        for (const auto& v : values.json()) {
          points.push_back({name + ValueLabel(v), {{pointer, v}}});
        }
      } else {
        const ConfigNode variants = ar.Require("variants");
        if (!variants.json().is_array() || variants.json().empty()) variants.Fail("must be a non-empty array");
        for (size_t k = 0; k < variants.json().size(); ++k) {
          ConfigReader vr(ConfigNode(variants.json()[k], variants.pointer() + "/" + std::to_string(k)));
          Point p;
          p.label = vr.String("label", "");
          if (p.label.empty()) throw ConfigError(vr.node().ChildPointer("label"), "missing key");
          const ConfigNode set = vr.Require("set");
          if (!set.json().is_object()) set.Fail("must be an object {\"/json/pointer\": value}");
          for (auto it = set.json().begin(); it != set.json().end(); ++it) {
            p.edits.emplace_back(it.key(), it.value());
          }
          vr.Finish();
          points.push_back(p);
        }
      }
      ar.Finish();
      axes.push_back(points);
    }
  }
  const TopLevel top = ReadTopLevel(base, false);
  std::vector<RunSpec> runs;
  std::vector<size_t> idx(axes.size(), 0);
  while (true) {
    Json m = base;
    std::string config, label;
    for (size_t a = 0; a < axes.size(); ++a) {
      const Point& p = axes[a][idx[a]];
      label += (label.empty() ? "" : "_") + p.label;
      // An axis that edits the dataset picks the sequence; it is not part of the configuration
      // (the report lines configurations up across sequences).
      const bool dataset_axis = !p.edits.empty() && p.edits[0].first.rfind("/dataset", 0) == 0;
      if (!dataset_axis) config += (config.empty() ? "" : "_") + p.label;
      for (const auto& [pointer, value] : p.edits) {
        Json::json_pointer ptr;
        try {
          ptr = Json::json_pointer(pointer);
        } catch (const std::exception&) {
          throw ConfigError("/grid/axes/" + std::to_string(a), "invalid JSON pointer " + pointer);
        }
        if (!m.contains(ptr.parent_pointer())) {
          throw ConfigError("/grid/axes/" + std::to_string(a),
                            "edit " + pointer + ": parent does not exist in the manifest");
        }
        m[ptr] = value;
      }
    }
    ReadTopLevel(m, false);
    for (int r = 0; r < top.repeats; ++r) {
      RunSpec s;
      s.config = config;
      s.repeat = r;
      s.seed = top.seed + static_cast<std::uint64_t>(r);
      s.name = SafeName((label.empty() ? top.name : label) +
                        (top.repeats > 1 ? "_r" + std::to_string(r) : ""));
      s.manifest = m;
      s.manifest["seed"] = s.seed;
      s.index = static_cast<int>(runs.size());
      runs.push_back(s);
    }
    // Next grid point (odometer order: the last axis moves fastest).
    int a = static_cast<int>(axes.size()) - 1;
    while (a >= 0 && ++idx[a] == axes[a].size()) idx[a--] = 0;
    if (a < 0) break;
  }
  return runs;
}

void ValidateRuns(const std::vector<RunSpec>& runs, const PluginRegistry& registry) {
  for (const RunSpec& run : runs) {
    const Json& m = run.manifest;
    // Constructing the objects runs each plugin's own option parser; nothing heavy happens here.
    registry.CreateModel(ManifestType(m, "model"),
                         ConfigNode(OptionsOf(m["model"]), "/model/options"), "/model/type");
    registry.CreateLikelihood(ManifestType(m, "likelihood"),
                              ConfigNode(OptionsOf(m["likelihood"]), "/likelihood/options"),
                              "/likelihood/type");
    for (size_t i = 0; i < m["search"].size(); ++i) {
      const std::string p = "/search/" + std::to_string(i);
      registry.CreateSearch(m["search"][i]["type"].get<std::string>(),
                            ConfigNode(OptionsOf(m["search"][i]), p + "/options"), p + "/type");
    }
    if (m["dataset"].contains("synthesize")) {
      ConfigReader r(ConfigNode(m["dataset"]["synthesize"], "/dataset/synthesize"));
      SynthOptions so;
      ReadSynthOptions(&r, &so);
      r.Child("model");
      r.Finish();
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

std::string EnsureDataset(const Json& manifest, const PluginRegistry& registry, bool quiet) {
  const Json& ds = manifest["dataset"];
  const std::string path = ds["path"].get<std::string>();
  if (!ds.contains("synthesize")) return path;
  const Json& synth = ds["synthesize"];
  // The request and the generator's version: a folder made by an older synth is made again.
  const Json request = {{"synthesize", synth}, {"synth_version", kSynthVersion}};
  auto made_by_request = [&request](const std::string& dir) {
    if (!fs::exists(dir + "/sequence.json") || !fs::exists(dir + "/synth_request.json")) return false;
    try {
      return Json::parse(ReadFile(dir + "/synth_request.json")) == request;
    } catch (const std::exception&) {
      return false;
    }
  };
  if (made_by_request(path)) return path;
  // A folder that holds something other than a sequence is not ours to replace.
  if (fs::is_directory(path) && !fs::is_empty(path) && !fs::exists(path + "/sequence.json") &&
      !fs::exists(path + "/synth_request.json")) {
    throw ConfigError("/dataset/path", path + " exists and holds no sequence; remove it or choose another path");
  }
  ConfigReader r(ConfigNode(synth, "/dataset/synthesize"));
  SynthOptions so;
  ReadSynthOptions(&r, &so);
  const ConfigNode model_node = r.Child("model");
  r.Finish();
  Json model_config = model_node.json().is_null() ? Json{{"type", "cone_body"}} : model_node.json();
  const std::string type = model_config.value("type", "cone_body");
  const Json model_options = model_config.value("options", Json::object());
  auto model = registry.CreateModel(type, ConfigNode(model_options, "/dataset/synthesize/model/options"),
                                    "/dataset/synthesize/model/type");
  so.model_config = Json{{"type", type}, {"options", model_options}};
  if (!quiet) Log("synthesizing " + path + " (" + std::to_string(so.frames) + " frames, " + std::to_string(so.cameras) + " cameras)");
  SynthesizeInPlace(
      *model, so, path,
      [&](int done, int total) {
        if (!quiet && (done % 20 == 0 || done == total)) {
          Log("  synth " + std::to_string(done) + "/" + std::to_string(total) + " frames");
        }
      },
      [&](const std::string& folder) { WriteFileAtomic(folder + "/synth_request.json", request.dump(2)); },
      [&] { return made_by_request(path); });
  return path;
}

namespace {

cv::Scalar LinkColour(int link) {
  static const cv::Scalar kColours[] = {
      {60, 60, 230},  {230, 230, 60}, {60, 200, 60},   {40, 130, 40},  {230, 120, 60},
      {160, 80, 40},  {200, 60, 200}, {120, 40, 120},  {60, 200, 230}, {40, 120, 160},
      {200, 200, 200}, {120, 120, 120}};
  return kColours[link % 12];
}

// The estimated model's contour fragments (coloured by link) and the true joints (white) drawn
// over every camera, tiled two across.
void WriteOverlay(const std::string& path, const SequenceReader& seq, int frame,
                  const BodyModel& model, const State& estimate, const Endpoints* truth,
                  const Likelihood& likelihood) {
  Mesh mesh;
  model.PoseMesh(estimate, &mesh);
  std::vector<cv::Mat> tiles;
  for (size_t c = 0; c < seq.cameras().size(); ++c) {
    cv::Mat img = seq.Image(frame, static_cast<int>(c)).clone();
    const Camera& cam = seq.cameras()[c];
    // The observation: background darkened, observed edge fragments in black.
    const ObservationView obs = likelihood.Observation(static_cast<int>(c));
    if (!obs.foreground.empty()) {
      cv::Mat dim = img * 0.45;
      dim.copyTo(img, obs.foreground == 0);  // the background darkened: the foreground stands out
    }
    for (const Fragment& f : obs.fragments) img.at<cv::Vec3b>(cvRound(f.y), cvRound(f.x)) = cv::Vec3b(0, 0, 0);
    ContourOptions co;
    co.spacing_px = 1.0;
    for (const Fragment& f : SynthesizeContourFragments(mesh, cam, co)) {
      cv::circle(img, cv::Point(cvRound(f.x), cvRound(f.y)), 1, LinkColour(f.link), cv::FILLED);
    }
    if (truth != nullptr) {
      for (int e = 0; e < kNumEndpoints; ++e) {
        Eigen::Vector2d uv;
        if (cam.Project(truth->col(e), &uv)) {
          cv::circle(img, cv::Point(cvRound(uv.x()), cvRound(uv.y())), 3, {255, 255, 255}, 1);
        }
      }
    }
    cv::putText(img, cam.name + "  frame " + std::to_string(frame), {8, 20},
                cv::FONT_HERSHEY_SIMPLEX, 0.6, {255, 255, 255}, 2);
    tiles.push_back(img);
  }
  const int cols = std::min<int>(2, static_cast<int>(tiles.size()));
  const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
  cv::Mat canvas(rows * tiles[0].rows, cols * tiles[0].cols, CV_8UC3, cv::Scalar::all(0));
  for (size_t i = 0; i < tiles.size(); ++i) {
    tiles[i].copyTo(canvas(cv::Rect((i % cols) * tiles[0].cols, (i / cols) * tiles[0].rows,
                                    tiles[0].cols, tiles[0].rows)));
  }
  WriteFileAtomicWith(path, [&](const std::string& tmp) {
    if (!cv::imwrite(tmp, canvas)) throw std::runtime_error(path + ": cannot write image");
  });
}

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
  const Json model_options = SubjectModelOptions(OptionsOf(m["model"]), seq);
  auto model = registry.CreateModel(ManifestType(m, "model"), ConfigNode(model_options, "/model/options"),
                                    "/model/type");
  auto likelihood = registry.CreateLikelihood(
      ManifestType(m, "likelihood"), ConfigNode(OptionsOf(m["likelihood"]), "/likelihood/options"),
      "/likelihood/type");
  std::vector<std::shared_ptr<SearchStage>> stages;
  std::vector<std::string> stage_types;
  std::int64_t samples_per_frame = 0;
  for (size_t i = 0; i < m["search"].size(); ++i) {
    const std::string p = "/search/" + std::to_string(i);
    stage_types.push_back(m["search"][i]["type"].get<std::string>());
    stages.push_back(registry.CreateSearch(stage_types.back(),
                                           ConfigNode(OptionsOf(m["search"][i]), p + "/options"),
                                           p + "/type"));
    samples_per_frame += stages.back()->SamplesPerFrame();
  }
  const int first = m["dataset"].value("first_frame", 0);
  int count = m["dataset"].value("frames", -1);
  const int available = seq.header().frame_count - first;
  if (available <= 0) {
    throw ConfigError("/dataset/first_frame", "sequence " + seq_dir + " has only " +
                                                  std::to_string(seq.header().frame_count) + " frames");
  }
  if (count < 0 || count > available) count = available;
  if (options.max_frames >= 0) count = std::min(count, options.max_frames);
  if (!seq.has_ground_truth() || seq.states().empty()) {
    throw std::runtime_error(seq_dir + ": ground truth (endpoints.csv and states.csv) is needed to "
                             "initialise the first frame and to evaluate");
  }
  State init = seq.states()[first];
  if (init.size() != model->StateSize()) {
    throw std::runtime_error(seq_dir + "/ground_truth/states.csv: state size " +
                             std::to_string(init.size()) + " does not match the model's " +
                             std::to_string(model->StateSize()));
  }
  const EndpointRegistration registration(*model, init, seq.endpoints()[first]);
  const bool constant_velocity =
      m.value("prediction", Json::object()).value("type", "constant_position") == "constant_velocity";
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
  Json provenance = BuildInfo();
  provenance["record"] = "provenance";
  provenance["run"] = run.name;
  provenance["seed"] = run.seed;
  provenance["manifest"] = m;
  provenance["sequence"] = seq_dir;
  Json plugins = Json::array();
  for (const auto& [kind, name] : std::vector<std::pair<std::string, std::string>>{
           {"model", ManifestType(m, "model")}, {"likelihood", ManifestType(m, "likelihood")}}) {
    const PluginRecord* r = registry.Find(kind, name);
    plugins.push_back({{"kind", kind}, {"name", name}, {"file", r->file}, {"fingerprint", r->fingerprint}});
  }
  for (const auto& t : stage_types) {
    const PluginRecord* r = registry.Find("search", t);
    plugins.push_back({{"kind", "search"}, {"name", t}, {"file", r->file}, {"fingerprint", r->fingerprint}});
  }
  provenance["plugins"] = plugins;
  std::ostringstream lines;
  lines << provenance.dump() << "\n";

  SearchContext ctx(*model, *likelihood, run.seed);
  std::vector<double> errors, rel_errors;
  std::vector<double> layer_sum;
  std::int64_t evaluations = 0;
  State prev = init, prev2 = init;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> overlay_frames;
  for (int k = 0; k < overlays && count > 0; ++k) {
    overlay_frames.push_back(first + (overlays == 1 ? 0 : k * (count - 1) / (overlays - 1)));
  }
  FrameInput input;
  input.cameras = seq.cameras();
  for (size_t c = 0; c < seq.cameras().size(); ++c) input.backgrounds.push_back(seq.Background(static_cast<int>(c)));
  for (int f = first; f < first + count; ++f) {
    input.frame = f;
    input.images.clear();
    for (size_t c = 0; c < seq.cameras().size(); ++c) input.images.push_back(seq.Image(f, static_cast<int>(c)));
    State predicted = constant_velocity ? State(2 * prev - prev2) : prev;
    model->ReflectIntoLimits(&predicted);
    ctx.ResetFrameStats();
    likelihood->PrepareFrame(input, *model, predicted);
    State x = predicted;
    for (auto& stage : stages) x = stage->Run(x, ctx);
    prev2 = prev;
    prev = x;
    const Endpoints est = registration.Apply(x);
    const double err = AbsoluteError(est, seq.endpoints()[f]);
    const double rel = RelativeError(est, seq.endpoints()[f]);
    errors.push_back(err);
    rel_errors.push_back(rel);
    evaluations += ctx.evaluations();
    if (layer_sum.size() < ctx.layer_costs().size()) layer_sum.resize(ctx.layer_costs().size(), 0.0);
    for (size_t l = 0; l < ctx.layer_costs().size(); ++l) layer_sum[l] += ctx.layer_costs()[l];
    // Diagnostics: the cost of the estimate and of the true pose (when the sequence's states fit
    // the model). truth < estimate means the search missed; truth > estimate means the
    // likelihood prefers a wrong pose.
    Json record = {{"frame", f}, {"error_mm", err}, {"relative_error_mm", rel},
                   {"evaluations", ctx.evaluations()}, {"layer_costs", ctx.layer_costs()},
                   {"pose", StateToJson(x)}};
    if (seq.states()[f].size() == x.size()) {
      CostBatch diag;
      likelihood->Evaluate({x, seq.states()[f]}, &diag);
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
      WriteOverlay(run_dir + name, seq, f, *model, x, &seq.endpoints()[f], *likelihood);
    }
    if (!options.quiet) {
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const int done = f - first + 1;
      if (done == 1 || done % 10 == 0 || done == count) {
        char buf[256];
        std::snprintf(buf, sizeof(buf), "[%s] frame %d/%d  error %.1f mm (mean %.1f)  %.2f s/frame",
                      run.name.c_str(), done, count, err, Summarize(errors).mean, secs / done);
        Log(buf);
      }
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  WriteFileAtomic(run_dir + "/frames.jsonl", lines.str());
  const ErrorStats abs = Summarize(errors), rel = Summarize(rel_errors);
  for (double& v : layer_sum) v /= count;
  Json summary = {{"name", run.name},
                  {"config", run.config},
                  {"repeat", run.repeat},
                  {"index", run.index},
                  {"sequence", seq_dir},
                  {"model", ManifestType(m, "model")},
                  {"likelihood", ManifestType(m, "likelihood")},
                  {"search", stage_types},
                  {"samples_per_frame", samples_per_frame},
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
  for (const RunSpec& run : runs) SequenceReader check(EnsureDataset(run.manifest, registry, options.quiet));
  const bool made_out_dir = !fs::exists(out_dir);
  fs::create_directories(out_dir);
  std::vector<Json> results(runs.size());
  std::vector<bool> done(runs.size(), false);
  for (size_t i = 0; i < runs.size(); ++i) {
    const std::string marker = out_dir + "/" + runs[i].name + "/run.json";
    if (!fs::exists(marker)) continue;
    try {
      Json previous = Json::parse(ReadFile(marker));
      if (previous["manifest"] == runs[i].manifest && (options.max_frames < 0 || previous["frames"] == options.max_frames)) {
        results[i] = previous;
        done[i] = true;
        if (!options.quiet) Log("[" + runs[i].name + "] complete, skipped (delete " + marker + " to redo)");
      }
    } catch (const std::exception&) {
    }
  }
  std::vector<size_t> todo;
  for (size_t i = 0; i < runs.size(); ++i) {
    if (!done[i]) todo.push_back(i);
  }
  if (!options.quiet && runs.size() > 1) {
    Log(std::to_string(runs.size()) + " runs, " + std::to_string(todo.size()) + " to do");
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
  Json summary = {{"experiment", manifest["name"]}, {"build", BuildInfo()}, {"runs", Json::array()}};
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

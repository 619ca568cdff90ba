#include "bench_measure.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <map>
#include <random>
#include <set>

#include "mocap/metric.h"
#include "mocap/skeleton.h"
#include "mocap/tracker.h"

namespace mocap::cli::bench {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

template <typename T>
std::vector<T> First(const std::vector<T>& v, int k) {
  return std::vector<T>(v.begin(), v.begin() + k);
}

// The profiler's cost of one enabled scope on this thread (two clock reads and the table
// update), so that the split can say how much of it is the profiler's. Records under its own
// name: call before profile::Reset.
double ScopeNanoseconds() {
  constexpr int kScopes = 20000;
  const bool was = profile::Enabled();
  profile::Enable(true);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kScopes; ++i) profile::Scope scope("bench/calibration");
  const double s = Seconds(t0);
  profile::Enable(was);
  return s * 1e9 / kScopes;
}

// ---- The split as a tree: the scopes of the framework and the built-in likelihoods. --------
// A stage's parent by the scopes' nesting (profile.h: inclusive), "" at the top.
std::string DirectParent(const std::string& s) {
  // A stage's own sub-stages are named below it ("search/flow/dis" under "search/flow").
  const size_t last = s.rfind('/');
  if (last != std::string::npos && s.find('/') != last) return s.substr(0, last);
  auto starts = [&s](const char* p) { return s.rfind(p, 0) == 0; };
  if (starts("prepare/")) return "prepare";
  if (starts("search/")) return "search";
  if (s == "evaluate/pose_mesh" || s == "evaluate/camera" || s == "evaluate/combine") {
    return "search/evaluate";
  }
  if (starts("evaluate/")) return "evaluate/camera";
  return "";
}

// The nearest ancestor that was recorded (a likelihood without the per-camera scaffolding has
// no "evaluate/camera": its stages hang under "search/evaluate").
std::string ParentOf(const std::string& s, const std::set<std::string>& recorded) {
  std::string p = DirectParent(s);
  while (!p.empty() && !recorded.count(p)) p = DirectParent(p);
  return p;
}

// Display order of the known stages (execution order); others follow by name.
int Rank(const std::string& s) {
  static const std::vector<std::string> order = {"prepare",
                                                 "prepare/foreground",
                                                 "prepare/edges",
                                                 "prepare/downsample",
                                                 "prepare/distance_transform",
                                                 "prepare/edge_prior",
                                                 "search",
                                                 "search/evaluate",
                                                 "evaluate/pose_mesh",
                                                 "evaluate/camera",
                                                 "evaluate/raster",
                                                 "evaluate/overlap",
                                                 "evaluate/contours",
                                                 "evaluate/obs_to_model",
                                                 "evaluate/model_to_obs",
                                                 "evaluate/decomposition",
                                                 "evaluate/combine"};
  const auto it = std::find(order.begin(), order.end(), s);
  return it == order.end() ? static_cast<int>(order.size()) : static_cast<int>(it - order.begin());
}

// What the unscoped remainder of a parent is.
std::string RestLabel(const std::string& parent) {
  if (parent == "search") return "search's own work";
  if (parent == "prepare") return "(rest: prior mesh, P(c|l))";
  if (parent == "search/evaluate") return "(rest: batch dispatch, Eq. 3)";
  if (parent == "evaluate/camera") return "(rest of the camera cost)";
  return "(rest of " + parent + ")";
}

struct Node {
  const profile::StageTime* time = nullptr;
  std::vector<std::string> children;
};

struct Tree {
  std::map<std::string, Node> nodes;
  std::vector<std::string> roots;
  std::map<std::string, std::string> parent;
};

Tree BuildTree(const std::vector<profile::StageTime>& stages) {
  Tree t;
  std::set<std::string> recorded;
  for (const auto& s : stages) recorded.insert(s.stage);
  for (const auto& s : stages) t.nodes[s.stage].time = &s;
  auto by_rank = [](const std::string& a, const std::string& b) {
    return std::make_pair(Rank(a), a) < std::make_pair(Rank(b), b);
  };
  for (const auto& s : stages) {
    const std::string p = ParentOf(s.stage, recorded);
    t.parent[s.stage] = p;
    (p.empty() ? t.roots : t.nodes[p].children).push_back(s.stage);
  }
  std::sort(t.roots.begin(), t.roots.end(), by_rank);
  for (auto& [name, node] : t.nodes) std::sort(node.children.begin(), node.children.end(), by_rank);
  return t;
}

// A parent's time minus its children's; only meaningful when both are on the same thread(s):
// one thread, or the stages that run on the calling thread (search and search/evaluate, and a
// search stage's own sub-stages such as search/flow/*).
bool RestIsMeaningful(const std::string& parent, int threads) {
  return threads == 1 || parent == "search" ||
         (parent.rfind("search/", 0) == 0 && parent != "search/evaluate");
}

double ChildrenSeconds(const Tree& t, const std::string& name) {
  double sum = 0;
  for (const auto& c : t.nodes.at(name).children) sum += t.nodes.at(c).time->seconds;
  return sum;
}

void Row(const std::string& label, int depth, double seconds, std::int64_t calls, double of) {
  char line[200];
  const std::string indented = std::string(4 + 2 * depth, ' ') + label;
  if (calls > 0) {
    const double us = seconds * 1e6 / calls;
    std::snprintf(line, sizeof line, "%-42s %10.1f %10lld %10.*f %7.1f", indented.c_str(),
                  seconds * 1e3, static_cast<long long>(calls), us < 100 ? 2 : 0, us,
                  100 * seconds / of);
  } else {
    std::snprintf(line, sizeof line, "%-42s %10.1f %10s %10s %7.1f", indented.c_str(),
                  seconds * 1e3, "-", "-", 100 * seconds / of);
  }
  std::cout << line << "\n";
}

void PrintNode(const Tree& t, const std::string& name, int depth, const Split& split) {
  const Node& n = t.nodes.at(name);
  Row(name, depth, n.time->seconds, n.time->calls, split.tracked_seconds);
  for (const auto& c : n.children) PrintNode(t, c, depth + 1, split);
  if (!n.children.empty() && RestIsMeaningful(name, split.threads)) {
    Row(RestLabel(name), depth + 1, n.time->seconds - ChildrenSeconds(t, name), 0,
        split.tracked_seconds);
  }
}

double SecondsOf(const Split& split, const std::string& stage) {
  for (const auto& s : split.stages) {
    if (s.stage == stage) return s.seconds;
  }
  return 0;
}

std::int64_t TotalCalls(const Split& split) {
  std::int64_t n = 0;
  for (const auto& s : split.stages) n += s.calls;
  return n;
}

}  // namespace

int ActiveThreads() {
  return static_cast<int>(
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
}

Sequence LoadSequence(const Json& run, const PluginRegistry& registry, int frames) {
  Sequence s;
  s.dir = EnsureDataset(run, registry, true);
  s.reader = std::make_unique<SequenceReader>(s.dir);
  s.range = ResolveFrames(run, *s.reader, frames);
  RequireGroundTruth(*s.reader);  // bench starts from the true pose of the first frame
  s.backgrounds = s.reader->Backgrounds();
  s.masks = s.reader->Masks();
  for (int f = s.range.first; f < s.range.first + s.range.count; ++f) {
    s.images.push_back(s.reader->Images(f));
  }
  return s;
}

Figures Measure(const PluginRegistry& registry, const Json& run, const Sequence& sequence,
                std::uint64_t seed, const Setting& setting) {
  const SequenceReader& seq = *sequence.reader;
  const int all = static_cast<int>(seq.cameras().size());
  const int nc = setting.cameras > 0 ? std::min(setting.cameras, all) : all;
  // The one tracking loop (tracker.h), as mocap run builds it, on the first nc cameras.
  Tracker tracker(registry, run, SubjectModelOptions(OptionsOf(run["model"]), seq), seed);
  const BodyModel& model = tracker.model();
  const FrameRange& range = sequence.range;
  auto images = [&](int i) { return First(sequence.images[i], nc); };
  tracker.StartSequence(First(seq.cameras(), nc), First(sequence.backgrounds, nc),
                        First(sequence.masks, nc));
  const State truth = StateForModel(model, seq.states()[range.first]);
  const std::string truth_name = sequence.dir + "/ground_truth/states.csv";
  tracker.Start(truth, truth_name);

  Figures f;
  f.model = run["model"]["type"].get<std::string>();
  f.likelihood = run["likelihood"]["type"].get<std::string>();
  f.cameras = nc;
  f.width = seq.header().width;
  f.height = seq.header().height;
  f.triangles = static_cast<std::int64_t>(model.RestMesh().triangles.size());
  f.vertices = static_cast<std::int64_t>(model.RestMesh().vertices.size());
  f.threads = ActiveThreads();
  f.poses = setting.poses;
  f.frames = range.count;
  // Frame preparation, then pose evaluation on that frame: batches around the prediction.
  const std::vector<cv::Mat> first_images = images(0);
  auto t0 = std::chrono::steady_clock::now();
  const State predicted = tracker.PrepareFrame(range.first, first_images);
  f.prepare_seconds = Seconds(t0);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 0.05);
  std::vector<State> batch(setting.poses, predicted);
  for (State& s : batch) {
    for (int d = 0; d < s.size(); ++d) s[d] += (d < 3 ? 600 : 1) * g(rng);
    model.ReflectIntoLimits(&s);
  }
  CostBatch costs;
  tracker.likelihood().Evaluate(batch, &costs);  // warm-up (thread-local buffers)
  double all_reps = 0, best = 0;
  for (int r = 0; r < setting.reps; ++r) {
    t0 = std::chrono::steady_clock::now();
    tracker.likelihood().Evaluate(batch, &costs);
    const double s = Seconds(t0);
    all_reps += s;
    best = r == 0 ? s : std::min(best, s);
  }
  f.pose_seconds = all_reps / (setting.reps * setting.poses);
  f.pose_best_seconds = best / setting.poses;
  // Posing the surface alone (skinning or cone placement), the first step of every evaluation.
  if (setting.posing) {
    Mesh posed;
    t0 = std::chrono::steady_clock::now();
    for (const State& s : batch) model.PoseMesh(s, &posed);
    f.posing_seconds = Seconds(t0) / setting.poses;
  }
  // Tracking: the frame range from the ground truth of its first frame (the manifest's
  // prediction); the first frame's preparation is the one timed above.
  double track = f.prepare_seconds;
  std::vector<double> errors;
  const EndpointRegistration reg(model, truth, seq.endpoints()[range.first]);
  for (int i = 0; i < range.count; ++i) {
    const int frame = range.first + i;
    State x;
    if (i == 0) {
      t0 = std::chrono::steady_clock::now();
      x = tracker.Search().estimate;
    } else {
      const std::vector<cv::Mat> im = images(i);
      t0 = std::chrono::steady_clock::now();
      x = tracker.Track(frame, im).estimate;
    }
    track += Seconds(t0);
    errors.push_back(AbsoluteError(reg.Apply(x), seq.endpoints()[frame]));
  }
  f.frame_seconds = track / range.count;
  f.samples_per_frame = tracker.samples_per_frame();
  f.mean_error_mm = Summarize(errors).mean;

  if (setting.split) {
    // The same frames again from the same start, every stage timed.
    Split split;
    split.frames = range.count;
    split.threads = f.threads;
    split.scope_ns = ScopeNanoseconds();
    tracker.Start(truth, truth_name);
    profile::Reset();
    profile::Enable(true);
    for (int i = 0; i < range.count; ++i) {
      const std::vector<cv::Mat> im = images(i);
      t0 = std::chrono::steady_clock::now();
      tracker.Track(range.first + i, im);
      split.tracked_seconds += Seconds(t0);
    }
    profile::Enable(false);
    split.stages = profile::Collect();
    profile::Reset();
    f.split = std::move(split);
  }
  return f;
}

void PrintFigures(const std::string& name, const Figures& f) {
  std::cout << std::fixed << std::setprecision(1) << "[" << name << "] " << f.model << " + "
            << f.likelihood << ", " << f.cameras << " cameras " << f.width << "x" << f.height
            << ", " << f.triangles << " triangles\n"
            << "  prepare frame        " << std::setprecision(1) << f.prepare_seconds * 1e3
            << " ms\n"
            << "  pose evaluation      " << std::setprecision(1) << f.PoseCameraMicroseconds()
            << " us per pose per camera (" << f.pose_seconds * 1e6 << " us per pose, batches of "
            << f.poses << ")\n";
  if (f.posing_seconds > 0) {
    std::cout << "  posing the mesh      " << std::setprecision(1) << f.posing_seconds * 1e6
              << " us per pose (one thread)\n";
  }
  std::cout << "  tracking             " << std::setprecision(2) << f.frame_seconds
            << " s per frame at " << f.samples_per_frame << " samples per frame (" << f.frames
            << " frames, mean error " << std::setprecision(1) << f.mean_error_mm << " mm)\n";
}

void PrintSplit(const Split& split) {
  const Tree t = BuildTree(split.stages);
  const double per_frame = split.tracked_seconds / std::max(1, split.frames);
  const double profiler = 1e-9 * split.scope_ns * static_cast<double>(TotalCalls(split));
  std::cout << std::fixed << std::setprecision(2) << "  split                " << split.frames
            << " frames tracked again with the profiler on: " << per_frame
            << " s per frame; profiler ~" << std::setprecision(0) << split.scope_ns
            << " ns per scope, ~" << std::setprecision(1)
            << 100 * profiler / std::max(1e-12, split.tracked_seconds) << "% of it\n";
  if (split.threads > 1) {
    std::cout << "    " << split.threads
              << " threads: prepare/* and evaluate/* are CPU time summed over the threads "
                 "(their % can pass 100); prepare, search, search/evaluate and the search's own "
                 "work are wall time\n";
  }
  char header[200];
  std::snprintf(header, sizeof header, "%-42s %10s %10s %10s %7s", "    stage", "total ms", "calls",
                "us/call", "%");
  std::cout << header << "\n";
  for (const auto& root : t.roots) PrintNode(t, root, 0, split);
  double top = 0;
  for (const auto& root : t.roots) top += t.nodes.at(root).time->seconds;
  Row("(rest of tracking: prediction)", 0, split.tracked_seconds - top, 0, split.tracked_seconds);
}

Json FiguresJson(const Figures& f) {
  Json j = {{"model", f.model},
            {"likelihood", f.likelihood},
            {"cameras", f.cameras},
            {"width", f.width},
            {"height", f.height},
            {"triangles", f.triangles},
            {"vertices", f.vertices},
            {"threads", f.threads},
            {"poses_per_batch", f.poses},
            {"prepare_ms", f.prepare_seconds * 1e3},
            {"us_per_pose", f.pose_seconds * 1e6},
            {"us_per_pose_per_camera", f.PoseCameraMicroseconds()},
            {"us_per_pose_per_camera_fastest_batch", f.pose_best_seconds * 1e6 / f.cameras},
            {"s_per_frame", f.frame_seconds},
            {"samples_per_frame", f.samples_per_frame},
            {"frames", f.frames},
            {"mean_error_mm", f.mean_error_mm}};
  if (f.posing_seconds > 0) j["posing_us_per_pose"] = f.posing_seconds * 1e6;
  if (f.split) {
    const Split& s = *f.split;
    const Tree t = BuildTree(s.stages);
    Json stages = Json::array();
    for (const auto& st : s.stages) {
      stages.push_back({{"stage", st.stage},
                        {"parent", t.parent.at(st.stage)},
                        {"ms", st.seconds * 1e3},
                        {"calls", st.calls},
                        {"us_per_call", st.seconds * 1e6 / st.calls}});
    }
    j["split"] = {
        {"frames", s.frames},
        {"threads", s.threads},
        {"cpu_time_summed_over_threads", s.threads > 1},
        {"tracked_ms", s.tracked_seconds * 1e3},
        {"s_per_frame", s.tracked_seconds / std::max(1, s.frames)},
        {"profiler_ns_per_scope", s.scope_ns},
        {"search_own_work_ms", (SecondsOf(s, "search") - SecondsOf(s, "search/evaluate")) * 1e3},
        {"stages", stages}};
  }
  return j;
}

}  // namespace mocap::cli::bench

// The measurements of `mocap bench` (bench.cc): one configuration tracked with one tracker, its
// figures and its profiled split; the scaling sweeps (bench_scaling.cc) repeat them with one
// setting changed.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mocap/config.h"
#include "mocap/dataset.h"
#include "mocap/profile.h"
#include "mocap/registry.h"
#include "mocap/sequence.h"

namespace mocap::cli::bench {

// A configuration's sequence, read once: the tracked frames' images stay in memory, so that no
// measurement reads files and the sweeps do not read them again.
struct Sequence {
  std::string dir;
  std::unique_ptr<SequenceReader> reader;
  FrameRange range;
  std::vector<cv::Mat> backgrounds;
  std::vector<cv::Mat> masks;                // per camera, empty where the sequence has none
  std::vector<std::vector<cv::Mat>> images;  // range.count frames, every camera
};
// Makes the run's dataset if it is synthesized (as mocap run does) and reads at most `frames`
// frames of it. Throws when the sequence has no ground truth (bench starts from it).
Sequence LoadSequence(const Json& run, const PluginRegistry& registry, int frames);

struct Setting {
  int cameras = 0;     // the first k of the sequence's cameras; 0: all
  int poses = 200;     // poses per likelihood batch
  int reps = 3;        // batches timed (after one warm-up batch)
  bool split = false;  // also track the frames again with the profiler on
  bool posing = true;  // time PoseMesh alone
};

// Where the time of the profiled frames went: the profiler's stages (profile.h) as collected.
struct Split {
  std::vector<profile::StageTime> stages;
  double tracked_seconds = 0;  // wall time of the profiled frames (Track: prepare + search)
  int frames = 0;
  int threads = 1;
  double scope_ns = 0;  // the profiler's own cost per enabled scope, measured on this thread
};

struct Figures {
  std::string model, likelihood;
  int cameras = 0, width = 0, height = 0;
  std::int64_t triangles = 0, vertices = 0;
  int threads = 1;
  int poses = 0;
  double prepare_seconds = 0;    // the first frame's preparation
  double pose_seconds = 0;       // one pose, all cameras: the mean over the timed batches
  double pose_best_seconds = 0;  // the same in the fastest batch (robust to other load)
  double posing_seconds = 0;     // PoseMesh alone, one pose, this thread (0 when not timed)
  double frame_seconds = 0;      // tracking, per frame
  std::int64_t samples_per_frame = 0;
  int frames = 0;
  double mean_error_mm = 0;
  std::optional<Split> split;

  double PoseCameraMicroseconds() const { return pose_seconds * 1e6 / cameras; }
  double BestPoseCameraMicroseconds() const { return pose_best_seconds * 1e6 / cameras; }
};

// Tracks the sequence's frames with a tracker built from `run` (a resolved run manifest), the
// profiler off: the preparation of the first frame, batches of poses around its prediction,
// the posing of the mesh, then tracking from the true first pose. With `setting.split`, then
// the same frames once more from the same start with the profiler on.
Figures Measure(const PluginRegistry& registry, const Json& run, const Sequence& sequence,
                std::uint64_t seed, const Setting& setting);

// The lines of the figures (the bench's first lines per configuration) and of the split.
void PrintFigures(const std::string& name, const Figures& f);
void PrintSplit(const Split& split);
Json FiguresJson(const Figures& f);

// The number of threads TBB may use now (tbb::global_control's active limit).
int ActiveThreads();

// The scaling sweeps on one configuration (bench_scaling.cc): prints the tables and the fits
// and returns them as JSON. `threads`: the thread count of every sweep but the threads sweep.
struct ScalingSetting {
  int poses = 100;
  int cameras = 0;  // the cameras of every sweep but the cameras sweep; 0: all
  int threads = 1;
};
Json Scaling(const PluginRegistry& registry, const Json& run, const Sequence& sequence,
             std::uint64_t seed, const ScalingSetting& setting);

}  // namespace mocap::cli::bench

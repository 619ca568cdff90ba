// Experiment manifests: parsing and validation, grid expansion, and running a manifest's runs.
//
// A manifest (JSON) says what to track with what:
//   name, seed, repeats, dataset {path, synthesize?, first_frame?, frames?},
//   model {type, options}, likelihood {type, options}, search [{type, options}, ...],
//   prediction {type: constant_position | constant_velocity}, output {dir, overlays},
//   grid? {axes: [{name, pointer, values} | {name, variants: [{label, set: {pointer: value}}]}]}
// The grid is the Cartesian product of its axes; each point is a full manifest (the base with the
// point's edits applied), run `repeats` times with seeds seed, seed+1, ...
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "mocap/config.h"
#include "mocap/registry.h"

namespace mocap {

// One resolved run: a manifest without grid, a seed and a name.
struct RunSpec {
  std::string name;    // unique within the experiment, filesystem-safe
  std::string config;  // grid labels without the repeat, e.g. "HD_p50" ("" without grid)
  int repeat = 0;
  int index = 0;       // position in the expanded grid (the order of summary.json's runs)
  std::uint64_t seed = 1;
  Json manifest;       // resolved: grid removed, edits applied
};

struct ExperimentOptions {
  std::string out_dir;            // overrides /output/dir when not empty
  bool quiet = false;             // no progress lines
  int max_frames = -1;            // cap the frames of every run (smoke tests), -1: all
};

// Reads a manifest file, applies `--set` edits, and validates the whole document: the top level,
// every grid point and every plugin block (through the plugins' own parsers). Throws ConfigError
// (message starts with the JSON path) or std::runtime_error naming the file.
Json LoadManifest(const std::string& path, const std::vector<std::string>& overrides);
std::vector<RunSpec> ExpandRuns(const Json& manifest);
void ValidateRuns(const std::vector<RunSpec>& runs, const PluginRegistry& registry);

// Runs every run of the manifest (skipping runs whose results are complete, so an interrupted
// grid resumes) and writes OUT/summary.json, OUT/<run>/frames.jsonl, OUT/<run>/run.json and
// overlay pictures. Returns the summary document.
Json RunExperiment(const Json& manifest, const PluginRegistry& registry,
                   const ExperimentOptions& options);

// The output folder of a manifest (its /output/dir, or results/<name>).
std::string OutputDir(const Json& manifest, const ExperimentOptions& options);

// Makes the dataset of a manifest exist: synthesizes it when /dataset/synthesize is given and the
// folder holds no sequence made with the same synth options. Returns the sequence folder.
std::string EnsureDataset(const Json& manifest, const PluginRegistry& registry, bool quiet);

// The body model's options for a sequence: the manifest's, plus the subject's measurements that a
// motion-capture sequence carries (extra.subject_dimensions) for keys the manifest does not set.
Json SubjectModelOptions(const Json& options, const class SequenceReader& sequence);

// The provenance block of result files: version, git commit, host, cpu.
Json BuildInfo();

}  // namespace mocap

// Running a manifest's runs: validation of everything a run would refuse, the runs in parallel,
// resume, and the results (summary.json, frames.jsonl, run.json, overlays).
#pragma once

#include <string>
#include <vector>

#include "mocap/config.h"
#include "mocap/dataset.h"
#include "mocap/manifest.h"
#include "mocap/provenance.h"
#include "mocap/registry.h"

namespace mocap {

struct ExperimentOptions {
  std::string out_dir;  // overrides /output/dir when not empty
  bool quiet = false;   // no progress lines
  int max_frames = -1;  // cap the frames of every run (smoke tests), -1: all
  bool wait = false;    // another `mocap run` writes into the folder: wait for it, not refuse
};

// Everything `mocap run` would refuse, for every run, without tracking: each plugin's options,
// the search stages against the model and the likelihood's capabilities (Tracker), and the
// dataset (CheckDataset). Throws ConfigError naming the JSON path, or std::runtime_error naming
// the file.
void ValidateRuns(const std::vector<RunSpec>& runs, const PluginRegistry& registry);

// Runs every run of the manifest (skipping runs whose results are complete for the same
// manifest and frame range, so an interrupted grid resumes) and writes OUT/summary.json,
// OUT/<run>/frames.jsonl, OUT/<run>/run.json and overlay pictures. OUT is checked before anything
// is written (a file or a folder of the user's is refused), locked against other writers
// (ResultsFolderLock), and never loses a finished run: a failing run leaves the others in place,
// a shorter request (--max-frames) is refused rather than replacing a longer result. Returns the
// summary document.
Json RunExperiment(const Json& manifest, const PluginRegistry& registry,
                   const ExperimentOptions& options);

// The output folder of a manifest (its /output/dir, or results/<name>).
std::string OutputDir(const Json& manifest, const ExperimentOptions& options);

}  // namespace mocap

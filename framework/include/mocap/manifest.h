// Experiment manifests: reading, `--set` edits, the top-level schema and grid expansion.
//
// A manifest (JSON) says what to track with what:
//   name, seed, repeats, dataset {path, synthesize?, first_frame?, frames?},
//   model {type, options}, likelihood {type, options}, search [{type, options}, ...],
//   prediction {type: constant_position | constant_velocity}, output {dir, overlays},
//   grid? {axes: [{name, pointer, values} | {name, variants: [{label, set: {pointer: value}}]}]}
// The grid is the Cartesian product of its axes; each point is a full manifest (the base with the
// point's edits applied), run `repeats` times with seeds seed, seed+1, ...
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "mocap/config.h"

namespace mocap {

// One resolved run: a manifest without grid, a seed and a name.
struct RunSpec {
  std::string name;    // unique within the experiment, filesystem-safe
  std::string config;  // grid labels without the repeat, e.g. "HD_p50" ("" without grid)
  int repeat = 0;
  int index = 0;  // position in the expanded grid (the order of summary.json's runs)
  std::uint64_t seed = 1;
  Json manifest;  // resolved: grid removed, edits applied
};

// Reads a manifest file, applies `--set` edits (recorded under "overrides"), and checks the top
// level. Throws ConfigError (message starts with the JSON path) or std::runtime_error naming
// the file. Plugin blocks are checked by ValidateRuns (experiment.h).
Json LoadManifest(const std::string& path, const std::vector<std::string>& overrides);
// The same from manifest text; `source_name` stands for the file in errors. JSON is parsed by
// ParseJson (config.h): nesting deeper than kMaxJsonDepth, duplicate keys and overflowing numbers
// are refused. For callers without a file (fuzz targets, tests).
Json ParseManifestText(const std::string& text, const std::string& source_name,
                       const std::vector<std::string>& overrides);
// The runs of a manifest, in grid order (the last axis moves fastest), each top level checked.
std::vector<RunSpec> ExpandRuns(const Json& manifest);

// A name with every character outside [A-Za-z0-9._-] replaced by '_', and a leading '_' added
// when it is empty or starts with a dot (never hidden, never "." or "..").
std::string SafeName(std::string s);

}  // namespace mocap

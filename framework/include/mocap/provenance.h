// What produced a result: the first record of every result file (framework version, git commit,
// host, CPU, the resolved manifest, each plugin's name, file and fingerprint, the seed).
#pragma once

#include <string>

#include "mocap/config.h"
#include "mocap/manifest.h"
#include "mocap/registry.h"

namespace mocap {

// Version, git commit (read at build time), host, cpu.
Json BuildInfo();

// The provenance record of one run: BuildInfo() plus "record": "provenance", run, seed,
// manifest, sequence and plugins [{kind, name, file, fingerprint}] (model, likelihood, stages).
Json ProvenanceRecord(const RunSpec& run, const std::string& sequence_dir,
                      const PluginRegistry& registry);

}  // namespace mocap

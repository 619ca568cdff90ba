// Helpers shared by the integration tests.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "../framework/src/test_errors.h"  // ErrorOf, shared with the framework tests
#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/registry.h"
#include "mocap/sequence.h"
#include "mocap/synth.h"

namespace mocap::testing {

// The registry over the build tree's plugins.
inline std::unique_ptr<PluginRegistry> BuildTreeRegistry() {
  auto r = std::make_unique<PluginRegistry>();
  r->AddDirectory(MOCAP_PLUGIN_DIR);
  return r;
}

// A fresh empty folder under the build tree.
inline std::string FreshDir(const std::string& name) {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Runs a shell command, returns its exit status; output goes to `log`.
inline int Shell(const std::string& command, const std::string& log) {
  const int rc = std::system((command + " > " + log + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// A 2-frame synthetic walk (4 cameras, 656x490) under the build tree, made once and reused.
inline std::string SyntheticWalk(const std::string& name, const BodyModel& model, int seed = 3) {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/" + name;
  if (!std::filesystem::exists(dir + "/sequence.json")) {
    // ctest runs tests in parallel processes: the sequence appears only when complete.
    SynthOptions o;
    o.frames = 2;
    o.seed = seed;
    SynthesizeInPlace(model, o, dir, nullptr, {},
                      [&dir] { return std::filesystem::exists(dir + "/sequence.json"); });
  }
  return dir;
}

// Prepares `likelihood` for frame `f` of `seq` as the tracker does: the sequence's cameras and
// backgrounds, then the frame's images with `prior` as X-bar.
inline void Prepare(Likelihood& likelihood, const SequenceReader& seq, int f,
                    const BodyModel& model, const State& prior) {
  SequenceInput sequence;
  sequence.cameras = seq.cameras();
  sequence.backgrounds = seq.Backgrounds();
  FrameInput frame;
  frame.frame = f;
  frame.images = seq.Images(f);
  likelihood.PrepareSequence(sequence, model);
  likelihood.PrepareFrame(frame, prior);
}

}  // namespace mocap::testing

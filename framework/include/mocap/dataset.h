// The dataset of a run: where it is, making it when it can be synthesized, and what of it a run
// uses (frame range, ground truth, the subject's dimensions).
#pragma once

#include <string>

#include "mocap/config.h"
#include "mocap/registry.h"
#include "mocap/sequence.h"

namespace mocap {

// Makes the dataset of a run manifest exist: synthesizes it when /dataset/synthesize is given and
// the folder holds no sequence made from the same request (and synth version). The sequence is
// made in a private sibling folder and renamed into place. Returns the sequence folder.
std::string EnsureDataset(const Json& manifest, const PluginRegistry& registry, bool quiet);

// Everything about a run's dataset that `mocap run` would refuse, checked without making it:
// the synth request (options, its body model), a folder that holds something else, the frame
// range, ground truth to start and evaluate from, and that the sequence's states are states of
// `model` (StateFitsModel: its size, or without its chest). Opens an existing sequence (header,
// calibration, ground truth; no images). Throws ConfigError naming the JSON path, or
// std::runtime_error naming the file.
void CheckDataset(const Json& manifest, const PluginRegistry& registry, const BodyModel& model);

// The frames a run tracks: [first, first + count). /dataset/first_frame and /dataset/frames of
// the manifest, capped by `max_frames` (-1: no cap). Throws ConfigError when the sequence does
// not reach first_frame or /dataset/frames is < 1, std::invalid_argument for max_frames 0 or
// < -1: a run always tracks at least one frame.
struct FrameRange {
  int first = 0;
  int count = 0;
};
FrameRange ResolveFrames(const Json& manifest, const SequenceReader& sequence, int max_frames);

// Throws std::runtime_error naming the sequence when it has no ground truth (endpoints.csv and
// states.csv), which starts the first frame and scores every frame. With `states_needed` false,
// endpoints alone suffice (a run then starts from their inverse kinematics, StartState).
void RequireGroundTruth(const SequenceReader& sequence, bool states_needed = true);

// The sequence of a run: the HumanEva trial of /dataset/humaneva (humaneva.h), otherwise the
// sequence folder `path` (EnsureDataset's answer). Throws like the readers it opens; a HumanEva
// root that is not set is a ConfigError at /dataset/humaneva/root.
SequenceReader OpenDataset(const Json& manifest, const std::string& path);

// The state a run starts from at frame `first`: the sequence's true state when it has states,
// otherwise the inverse kinematics (ik.h, FitSequence from the model's default pose) of the
// frame's ground-truth endpoints, which must all be present. `source` (may be null) says which,
// for error messages. Throws std::runtime_error naming the sequence and frame.
State StartState(const SequenceReader& sequence, const BodyModel& model, int first,
                 std::string* source);

// The body model's options for a sequence: the manifest's, plus the subject's measurements that a
// motion-capture sequence carries (extra.subject_dimensions) for keys the manifest does not set.
Json SubjectModelOptions(const Json& options, const SequenceReader& sequence);

}  // namespace mocap

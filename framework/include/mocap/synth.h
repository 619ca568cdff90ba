// The synthetic sequence generator behind `mocap synth` (the embedded default data): a body
// model moving procedurally ("walk", "gestures", "boxing", "stand") in a procedurally cluttered
// room, seen by a ring of cameras, rendered with shading, cloth texture, soft floor shadows and
// sensor noise, written as a sequence (sequence.h) with its ground truth.
//
// Everything is a deterministic function of the options (the seed in particular): the result
// does not depend on the number of threads.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/camera.h"
#include "mocap/config.h"
#include "mocap/skeleton.h"

namespace mocap {

// Bump whenever the pictures or ground truth that the same options produce change: a sequence
// folder made by another version is then synthesized again instead of being reused.
constexpr int kSynthVersion = 5;  // 5: mocap clothing and labels by BoneLinks (skinned_mesh.h)

struct SynthOptions {
  int frames = 100;
  int cameras = 4;
  int width = 656;  // px
  int height = 490;
  double fps = 60.0;
  int seed = 1;                 // room layout, clothing colours, noise
  double noise_sigma = 4.0;     // gray levels of Gaussian sensor noise (frames and backgrounds)
  std::string motion = "walk";  // "walk", "gestures", "boxing" or "stand" (standing still)
  // Cameras on a circle around the origin, looking at a point 1000 mm above it, at evenly
  // spaced azimuths starting at 30 degrees (so no camera looks exactly along a world axis).
  double camera_distance_mm = 4500;
  double camera_height_mm = 1600;
  double focal_px = 0;  // 0: 620 px scaled with the width (620 at 656 px)
  bool texture = true;  // procedural cloth texture (false: flat clothing colours)
  bool shadows = true;  // soft shadow of the body on the floor
  // Lighting (key "light": {"direction": [x, y, z], "ambient": a, "diffuse": d, "shadow": s}):
  // one directional light, shade = ambient + diffuse * max(0, n . light) on the body and the
  // room; the body's shadow is cast along it onto the floor and darkens it by `shadow` (0..1).
  struct Light {
    Eigen::Vector3d direction{0.35, -0.5,
                              1.0};  // towards the light, world; normalised on use; z > 0
    double ambient = 0.55;
    double diffuse = 0.5;
    double shadow = 0.3;
  } light;
  // The generating model, stored as the sequence header's "model" (read from key "model").
  nlohmann::json model_config = {{"type", "cone_body"}, {"options", nlohmann::json::object()}};
  // Real motion capture instead of a procedural motion (key "mocap"; null: procedural):
  //   {"file": "clip.bvh", "unit_mm": 56.444, "first_frame": 0, "speed": 1, "ankles": true,
  //    "head_top": "mesh", "joint_map": {"<mesh bone>": "<clip joint>"}, "endpoint_map":
  //    {"<endpoint>": "<joint>" or "<joint>+<joint>" (their mean)}}
  // The clip is resampled to `fps` at playback `speed` (output frame k shows the clip at frame
  // first_frame + k * speed * clip_fps / fps; fractional frames slerp each joint's rotation,
  // BvhGlobalTransforms), drives every bone of the rendered skinned mesh, and gives the
  // ground-truth endpoints; the ground-truth states are fitted to them by inverse kinematics
  // (ik.h) with limb lengths fitted once per sequence (stored as extra.subject_dimensions).
  // head_top "mesh": the top of the head is the rendered head's top (the clip's Head_End end
  // site lies inside it); "clip": Head_End.
  nlohmann::json mocap;
  // The rendered surface for mocap sequences (key "mesh"): {"file": "mesh.obj", "unit_mm": 1000,
  // "girth": 1} (skinned_mesh.h formats); null or no file: a generated skinned body. `girth`
  // scales the surface's distance from its bones' axes (1.2: a body 20% broader and thicker at
  // the same joints), so the rendered subject differs from a tracking model built from the same
  // mesh and the sequence's fitted limb lengths, which the girth does not change.
  nlohmann::json mesh;
};

// Reads the keys of SynthOptions (same names; "model" for model_config, which must be an object
// with a string "type") with range checks. The caller calls Finish().
void ReadSynthOptions(ConfigReader* reader, SynthOptions* options);
// The options as a JSON object with the same keys, so that ReadSynthOptions reads it back.
nlohmann::json SynthOptionsToJson(const SynthOptions& options);

// What a motion-capture synthesis reads, checked without rendering (for `mocap check`, and before
// `mocap run` synthesizes): the clip (options.mocap.file) parses and holds `frames` at `fps` and
// `speed` from `first_frame`, and the mesh file, when one is named, exists. Procedural requests
// pass. Throws ConfigError at `pointer` + "/mocap/file", "/mocap/first_frame" or "/mesh/file".
void CheckSynthSources(const SynthOptions& options, const std::string& pointer);

// The cameras of the synthetic setup (names "C1", "C2", ...), distortion-free.
std::vector<Camera> SynthCameras(const SynthOptions& options);

// The motion's pose at time t (seconds): within the model's joint limits, the lowest ankle
// endpoint a constant ~ankle radius above the floor (z = 0). Throws std::invalid_argument for
// an unknown motion.
State SynthMotionState(const SkeletonBodyModel& model, const std::string& motion, double t_seconds);

// Renders and writes the whole sequence to `out_dir` (SequenceWriter; header.model =
// options.model_config, header.extra = SynthOptionsToJson(options)). `model` must have the
// skeleton's links (skeleton.h, by name); std::invalid_argument otherwise. `progress` (may be
// empty) is called with the number of finished frames after each frame, from worker threads
// but never concurrently, with increasing `done`.
void Synthesize(const BodyModel& model, const SynthOptions& options, const std::string& out_dir,
                const std::function<void(int done, int total)>& progress);

// Synthesize into a private sibling folder of `out_dir` (".NAME.partial<PID>"; those of dead
// processes are removed first) and rename it into place when complete, replacing the sequence
// there only when it is one of ours (empty, or with synth_request.json; std::runtime_error for a
// file, a user's folder, or the current folder): no reader (another process needing the same
// dataset, parallel tests) ever sees a half-written sequence, and an interrupted synthesis leaves
// nothing. `finish(folder)` (may be empty) adds files to the private folder before the rename. When
// `made_meanwhile()` (may be empty) says another process completed `out_dir` in the meantime, the
// private copy is discarded. Throws std::runtime_error naming `out_dir` if the rename fails.
void SynthesizeInPlace(const BodyModel& model, const SynthOptions& options,
                       const std::string& out_dir,
                       const std::function<void(int done, int total)>& progress,
                       const std::function<void(const std::string& folder)>& finish = {},
                       const std::function<bool()>& made_meanwhile = {});

}  // namespace mocap

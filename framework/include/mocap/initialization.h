// How a run finds its first pose without ground truth: a pose given in the manifest (named links
// in degrees, the torso's position in mm), or automatic initialisation from the silhouettes of the
// first frames (docs/method.md §5f):
//   1. the visual hull of each of the first frames (voxels whose projection is foreground in every
//      camera that sees them), carved coarse to fine, its largest connected blob kept;
//   2. the person's floor position (the blob's centroid), height (its top) and heading candidates
//      (perpendicular to the shoulders' principal axis, both ways, the two axes along it, and the
//      direction the blob moves over the first frames when it moves, which then also rules out
//      the headings facing away from it: silhouettes hardly tell front from back);
//   3. body dimensions: the model's lengths scaled by height / the model's standing height, unless
//      the model's options already give any length;
//   4. every posture template (standing, walking, arms out, seated), feet on the floor, at the
//      position and each heading is scored by the likelihood; the best few are searched with the
//      run's own search stages on the first frame, the cheapest result (psi) is searched again a
//      few times from its own estimate, and the cheapest of all starts the run.
// The floor is the world's z = 0 plane (what `mocap import` makes of a recording's world).
#pragma once

#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/camera.h"
#include "mocap/config.h"
#include "mocap/sequence.h"

namespace mocap {

class Tracker;

struct AutoStartOptions {
  int frames = 5;  // first frames whose visual hulls give position, height and heading
  std::vector<std::string> templates = {"standing", "walking", "arms_out", "seated"};
  int searched = 4;             // best-scoring candidates searched with the run's stages
  int passes = 3;               // further searches of the first frame from the winner's estimate
  double voxel_mm = 25;         // the fine hull's voxel edge
  double area_mm = 4000;        // half side of the floor square searched, around the rig
  double max_height_mm = 2500;  // top of the carved volume
  bool estimate_dimensions = true;  // scale the model to the hull's height (step 3)
};

enum class StartMethod {
  kTruth,  // the sequence's true state, or the inverse kinematics of its true endpoints
  kPose,   // /start/pose
  kAuto,   // automatic initialisation
};

// The manifest's /start block:
//   {"method": "truth" | "pose" | "auto",      default: "pose" when /start/pose is given, else
//                                               "truth"
//    "pose": {"<link>": [values...], ...},    over the model's default pose: per named link its
//                                               coordinates, angles in degrees, positions in mm
//                                               (torso: x, y, z, then the ZXY Euler angles)
//    "auto": {AutoStartOptions' keys},
//    "girth": {"fit": false, "min": 0.8, "max": 1.4, "step": 0.05}}
// The subject's girth (the skinned_mesh model's option "girth", ApplyGirth): with `fit`, the start
// pose's cost psi on the first frame is scored for girths from `min` to `max` in steps of
// `step`, and a parabola through the cheapest and its neighbours gives the girth the run tracks
// with. A body broader than the model otherwise pulls the model's contours off its own limbs.
struct GirthFitOptions {
  bool fit = false;
  double min = 0.8, max = 1.4, step = 0.05;
};

struct StartOptions {
  StartMethod method = StartMethod::kTruth;
  bool method_given = false;  // /start/method was set (a sequence without truth needs one)
  Json pose;                  // /start/pose, checked against the model by StateFromNamedLinks
  AutoStartOptions automatic;
  GirthFitOptions girth;  // /start/girth: {"fit": true, "min", "max", "step"}
};
// Throws ConfigError naming the JSON path (a null node is the defaults).
StartOptions ReadStartOptions(const ConfigNode& block);

// A state from named links over the model's default pose (`where` names the block in errors):
// each value is degrees for rotations and hinges, mm for positions. Throws ConfigError naming
// the link that the model lacks or the value count that differs from the link's.
State StateFromNamedLinks(const Json& links, const BodyModel& model, const std::string& where);

// The method a run uses on `sequence`: /start/method when given; else "pose" when /start/pose is
// given; else "truth". Throws std::runtime_error naming the missing piece when it is "truth" and
// the sequence has no ground truth to start from.
StartMethod ResolveStartMethod(const StartOptions& start, const SequenceReader& sequence);

// A posture template by name, over the model's default pose: the surface's lowest point on the
// floor (z = 0) below the origin, facing +y. Throws std::invalid_argument for an unknown name
// (kPostureTemplates lists them).
extern const std::vector<std::string> kPostureTemplates;
State PostureTemplate(const BodyModel& model, const std::string& name);

// The visual hull of one frame: occupied voxel centres (world mm) of its largest blob (cells less
// than 100 mm apart connected, so that a hole across the waist does not cut off the legs), carved
// on a grid of `voxel_mm` inside [centre +- area_mm]^2 x [0, max_height_mm] (first at 4 x voxel_mm
// against foregrounds dilated by the coarse voxel's image size). A voxel is occupied when at least
// two cameras see it and it is foreground in every camera that sees it but at most one (only when
// three or more see it: one view's foreground hole does not carve it away). `foregrounds`: CV_8U,
// nonzero on the person, one per camera, the camera's size.
struct VisualHull {
  std::vector<Eigen::Vector3d> voxels;
  std::vector<bool> unanimous;  // per voxel: foreground in every view that sees it
  double voxel_mm = 0;
  // The blob's highest and lowest occupied points (mm), found to ~0.03 voxel along the vertical
  // lines of its top and bottom cells.
  double top_mm = 0, bottom_mm = 0;
};
VisualHull CarveVisualHull(const std::vector<Camera>& cameras,
                           const std::vector<cv::Mat>& foregrounds,
                           const AutoStartOptions& options);

// The floor point the cameras look at: the least-squares nearest point of their optical axes,
// dropped to z = 0.
Eigen::Vector3d RigCentre(const std::vector<Camera>& cameras);

// What the hulls of the first frames say about the person.
struct SubjectEstimate {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // mm on the floor: first frame's centroid
  double height_mm = 0;          // median over frames of the hull's extent in z
  double floor_mm = 0;           // median over frames of the hull's lowest z (the soles)
  std::vector<double> headings;  // candidate torso rotations about z (rad), most likely first
  // The direction the hull's centroid moved over the frames, when it moved more than 50 mm: a
  // walking person faces it, and candidates facing away (> 100 degrees) are not tried.
  std::optional<double> motion_heading;
  int voxels = 0;  // in the first frame's hull
};
// Throws std::runtime_error (naming `where`, e.g. the sequence and frame) when a hull is empty.
SubjectEstimate EstimateSubject(const std::vector<VisualHull>& hulls, const std::string& where);

// The model's standing height (mm): the extent in z of its surface in the default pose.
double StandingHeight(const BodyModel& model);

// `options` with the model's ten measured lengths (BodyDimensions::MeasuredToJson) scaled by
// height_mm / StandingHeight(model), for a model built on the shared skeleton; `options` unchanged
// (and *why set) when the model is not one or `options` already gives a length.
Json ScaledDimensionOptions(const Json& options, const BodyModel& model, double height_mm,
                            std::string* why);

// The foregrounds of one frame's images (one per camera) for the hull: background subtraction
// with the default ForegroundOptions and the ignore masks (empty, or one per camera).
std::vector<cv::Mat> HullForegrounds(const std::vector<cv::Mat>& images,
                                     const std::vector<cv::Mat>& backgrounds,
                                     const std::vector<cv::Mat>& masks);

// Steps 1-2 over the first `options.frames` frames from `first`, with the sequence's
// backgrounds and masks (SequenceReader::Backgrounds, Masks: read once by the caller).
SubjectEstimate EstimateSubject(const SequenceReader& sequence, int first,
                                const std::vector<cv::Mat>& backgrounds,
                                const std::vector<cv::Mat>& masks, const AutoStartOptions& options);

// Step 4: the tracker (StartSequence done) searches the candidates on frame `first`; returns the
// start state and describes the choice in *description (template, heading, cost).
State AutoStartState(Tracker* tracker, const SequenceReader& sequence, int first,
                     const SubjectEstimate& subject, const AutoStartOptions& options,
                     std::string* description);

// The model options `model_options` with "girth" set to `girth`, after `build` (which makes
// what the caller needs from them: a model, a tracker) accepted them. Throws ConfigError at
// /start/girth/fit when the options already give a girth, or when `build` throws ConfigError
// (a model without the option "girth").
Json GirthModelOptions(const Json& model_options, double girth,
                       const std::function<void(const Json&)>& build);

// The girth fit: `make_tracker` builds a tracker for model options (the caller's manifest and
// seed); `model_options` are the run's. Each girth's tracker scores `start` on frame `first`.
// Returns the model options with "girth" set and describes the scores in *description. Throws
// ConfigError at /start/girth when the model has no option "girth", or when the options already
// give one.
Json FitGirth(const std::function<std::unique_ptr<Tracker>(const Json&)>& make_tracker,
              const Json& model_options, const SequenceReader& sequence, int first,
              const std::vector<cv::Mat>& backgrounds, const std::vector<cv::Mat>& masks,
              const State& start, const GirthFitOptions& options, std::string* description);

}  // namespace mocap

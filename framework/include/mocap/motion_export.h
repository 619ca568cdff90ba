// Tracked motion out: a result's run folder read back (its body model, sequence and per-frame
// states), and written as BVH, CSV of joints and endpoints, TRC (OpenSim markers), pictures and
// an overlay video of the model drawn over every view (`mocap export`, `mocap pose`).
#pragma once

#include <array>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/bvh.h"
#include "mocap/c3d.h"
#include "mocap/camera.h"
#include "mocap/config.h"
#include "mocap/metric.h"
#include "mocap/registry.h"
#include "mocap/sequence.h"

namespace mocap {

// The 15 virtual joints of the metric (metric.h, JointName order) as positions, from the 20
// endpoints the same way JointErrors pairs them: thorax = mean(torsoProximal, headProximal),
// elbow = mean(upperArmDistal, lowerArmProximal), knee likewise, the others one endpoint each.
// A pair with one NaN endpoint takes the other; NaN where all are absent.
std::array<Eigen::Vector3d, kNumJoints> VirtualJoints(const Endpoints& endpoints);

// A motion to export: the body model, one state per frame, the frame numbers of the sequence and
// its frame rate.
struct Motion {
  std::shared_ptr<const BodyModel> model;
  std::vector<int> frames;    // sequence frame numbers, one per state
  std::vector<State> states;  // model states (mm, rad)
  double fps = 60;
};

// BVH (Biovision hierarchy) of a motion. The hierarchy is the model's link tree at its rest pose
// (the zero state): one joint per link, named as the link, at the link's origin, with OFFSET the
// link origin in its parent's frame; leaf links end in an End Site at their distal endpoint (for
// a link without one, the skeleton's link length along its axis). Units mm; axes as BVH files
// and Blender have them and as ReadBvh's default BvhFrameConvention maps back: file (x, y, z) =
// world (-x, z, y), y up, the subject facing file +z. The root carries "Xposition Yposition
// Zposition Zrotation Xrotation Yrotation", every other joint "Zrotation Xrotation Yrotation"
// (degrees, R = Rz Rx Ry, ReadBvh's composition), hinges included. One MOTION line per state;
// Frame Time 1 / fps. Throws std::runtime_error when the model's joints do not rotate about their
// origins (a link whose origin moves in its parent's frame cannot be written as BVH offsets).
std::string BvhText(const Motion& motion);
// The map from each endpoint (EndpointName) to the joint (or End Site, "<link>_End") of BvhText's
// hierarchy that stands at it, for BvhEndpoints: reading the file back gives the model's own
// endpoints.
EndpointJointMap BvhTextEndpointMap(const BodyModel& model);

// CSV, one line per frame: frame, time_s, then x,y,z (mm, world) of the 15 joints
// (<joint>_x_mm, ...) and of the 20 endpoints (<endpointName>_x_mm, ...), the model's own
// endpoints (ComputeEndpoints), printed with 3 decimals. time_s = (frame - first frame) / fps.
std::string JointsCsvText(const Motion& motion);

// TRC (OpenSim's marker file, tab-separated): the header lines PathFileType, DataRate,
// CameraRate, NumFrames, NumMarkers, Units (mm), OrigDataRate, OrigDataStartFrame,
// OrigNumFrames; then "Frame#  Time  <joint>..." and X1 Y1 Z1 ...; one row per frame numbered
// from 1, the 15 virtual joints as markers in world mm (3 decimals). `file_name` is the name
// written on the first line.
std::string TrcText(const Motion& motion, const std::string& file_name);

// C3D (the motion-capture labs' binary format; c3d.h writes it): the 15 virtual joints as points
// labelled by JointName, in world mm with z up (Vicon's convention, so no axis change), float32,
// POINT:RATE the sequence's fps, the first frame the sequence's first frame + 1 (C3D counts from
// 1). Write it with WriteC3d.
C3dData MotionC3d(const Motion& motion);

// The model drawn over a camera's image: its contour fragments coloured by link (as overlay.h
// draws them), the segments between the endpoints in link colours and the 15 virtual joints as
// filled disks of kJointMarkerColour (radius 4 px), and a label at the top left.
inline const cv::Scalar kJointMarkerColour(0, 255, 255);  // BGR yellow
cv::Mat DrawModel(const cv::Mat& image, const Camera& camera, const BodyModel& model,
                  const State& state, const std::string& label);
// Every camera's picture tiled two across (overlay.h's layout); pictures of one size.
cv::Mat Mosaic(const std::vector<cv::Mat>& tiles);

// A result's run folder (`mocap run`'s OUT/<run>): run.json (the resolved manifest and the
// sequence), frames.jsonl (the pose of every frame). The model is made by the registry from the
// manifest's model with the subject's dimensions added (SubjectModelOptions), as the run
// tracked it. Errors name the file and its line. The run's relative paths (the sequence, a
// mesh file in the model's options, ...) are as `mocap run` saw them from the directory it ran
// in, which run.json records ("cwd"): the sequence is opened there, and the dataset and the
// model are built with the process's current directory set there for the while (not safe
// against other threads that use relative paths meanwhile), so that a result exports from
// anywhere. A record without "cwd", or whose directory is gone, resolves from the current one.
struct RunResult {
  std::string dir, name;
  Json run;  // run.json
  std::shared_ptr<SequenceReader> sequence;
  Motion motion;
};
RunResult LoadRunResult(const std::string& dir, const PluginRegistry& registry);
// True when `dir` holds run.json (a run folder); a results folder holds run folders.
bool IsRunFolder(const std::string& dir);
// The run folders of a results folder (sub-folders with run.json), sorted by name.
std::vector<std::string> RunFoldersOf(const std::string& results_dir);

// Writes an MJPG .avi (path through a temporary name and a rename, like WriteFileAtomic) with
// the model drawn over every view of every frame of the motion (Mosaic). Throws naming the file,
// or the frame whose images cannot be read.
void WriteOverlayVideo(const std::string& path, const SequenceReader& sequence,
                       const Motion& motion);

}  // namespace mocap

// HumanEva-I and HumanEva-II (Sigal, Balan & Black, IJCV 2010) read in their own layout, with
// the synchronisation, the conversion of Vicon virtual markers to the 20 segment endpoints and
// the error of the official MATLAB support code (v1.1 beta), quirks included. docs/humaneva.md
// says what is read from where and every choice made where the official code is ambiguous.
//
// Layout under the data root R (the official code's DatasetBasePath):
//   R/<S>/Calibration_Data/<CAM>.cal              one per subject and camera (camera.h)
//   R/<S>/Image_Data/<Act>_<T>_(<CAM>)/           image folder (used when it exists), or
//   R/<S>/Image_Data/<Act>_<T>_(<CAM>).avi        video (HumanEva-I, read with cv::VideoCapture)
//   R/<S>/Sync_Data/<Act>_<T>_(<CAM>).ofs         sync: IM_ST MC_ST MC_SC
//   R/<S>/Mocap_Data/<Act>_<T>.c3d                Vicon markers (c3d.h); absent for test data
//   R/<S>/Mocap_Data/Static.c3d, R/<S>/Mocap_Data/<S>.mp   static trial, subject measurements
//   R/Background/Background_<k>_(<CAM>).avi       HumanEva-I backgrounds (shared by subjects)
//   R/<S>/Background/Background_<k>_(<CAM>)/      HumanEva-II backgrounds (image folders)
// Frames: HumanEva's dataset frames are 1-based; SequenceReader frame i is dataset frame i + 1.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/c3d.h"
#include "mocap/camera.h"
#include "mocap/config.h"
#include "mocap/sequence.h"

namespace mocap::humaneva {

enum class Version { kOne, kTwo };  // HumanEva-I (7 streams), HumanEva-II (4 streams)

// Cameras in stream order: C1 C2 C3 BW1 BW2 BW3 BW4 (HumanEva-I), C1 C2 C3 C4 (HumanEva-II).
const std::vector<std::string>& StreamCameras(Version version);

// ---- Paths --------------------------------------------------------------------------------------

struct Trial {
  std::string root;     // the data root R
  std::string subject;  // "S1" .. "S4"
  std::string action;   // "Walking", "Jog", "Gestures", "ThrowCatch", "Box", "Combo"
  int trial = 1;

  std::string SubjectDir() const;
  std::string Stem() const;  // "<Act>_<T>"
  std::string CalPath(const std::string& camera) const;
  std::string ImageFolder(const std::string& camera) const;
  std::string VideoPath(const std::string& camera) const;
  std::string OfsPath(const std::string& camera) const;
  std::string MocapPath() const;
  std::string StaticPath() const;
  std::string MpPath() const;
  std::string BackgroundSource(Version version, const std::string& camera, int k) const;
};

// sync_stream's test: the number of files Sync_Data/<Act>_<T>_(*).ofs, 7 -> HumanEva-I, 4 ->
// HumanEva-II. Throws std::runtime_error naming the folder (missing, or another count).
Version DetectVersion(const Trial& trial);

// ---- Synchronisation ---------------------------------------------------------------------------

// An .ofs file: mocap row = mc_st + (image frame - im_st) * mc_sc (fractional; video 60 Hz,
// mocap 120 Hz, so mc_sc ~ 2).
struct StreamOffset {
  double im_st = 1, mc_st = 1, mc_sc = 1;
};
// Three whitespace-separated finite numbers, mc_sc > 0. Throws naming the file.
StreamOffset ReadOfsFile(const std::string& path);
void WriteOfsFile(const std::string& path, const StreamOffset& offset);

// The common time base of sync_stream.m over the streams in stream order (nullopt: no .ofs, the
// stream is disabled):
//   first enabled stream: T = mc_st, off = im_st; later ones: off_c = im_st + (T - mc_st) / mc_sc
//   S = mean of the enabled mc_sc; T -= S (min off - 1); off -= min off - 1;
//   if T < 1: off -= (T - 1) / S, T = 1; off = round(off) (half away from zero). T stays
//   fractional. With no stream enabled, S = T = off = 1.
// Dataset frame f (1-based) is image (off_c + f - 1) of stream c and mocap row T + (f - 1) S.
struct Sync {
  double mocap_start = 1;    // T (1-based mocap row of dataset frame 1)
  double mocap_scale = 1;    // S (mocap rows per frame)
  std::vector<int> offsets;  // off_c (1-based image of dataset frame 1); 1e6 when disabled
  std::vector<bool> enabled;
  double MocapRow(int frame) const { return mocap_start + (frame - 1) * mocap_scale; }
};
Sync SyncStreams(const std::vector<std::optional<StreamOffset>>& streams);

// ---- Mocap and the virtual markers -------------------------------------------------------------

// Marker rows as the official .mat holds them: mm, a missing marker is (0, 0, 0) (NaN from the
// C3D reader becomes 0). rows[r] is 1-based row r + 1.
struct Mocap {
  std::vector<std::string> labels;
  std::vector<Eigen::Matrix3Xd> rows;
  // The lowest column whose label contains `name` (MarkerName2MarkerId's substring match: Vicon
  // labels may carry a subject prefix, "S2:PELO"), -1 if none.
  int Find(const std::string& name) const;
};
Mocap MocapFromC3d(const C3dData& c3d);

// What the conversion takes from the subject: LShoulderOffset/RShoulderOffset (mm, the .mp file)
// and the torso radius r_t = mean over all static-trial rows of |LSHO - RSHO| / 2 - 7 (mm).
struct Subject {
  double left_shoulder_offset = 0;
  double right_shoulder_offset = 0;
  double torso_radius = 0;
};
// Lines "$Name = value"; the first name containing the key (substring, as readmp) wins. Missing
// keys read 0. Throws naming the file when it is unreadable.
Subject ReadMpFile(const std::string& path);
double TorsoRadius(const Mocap& static_trial);

// A pose as the official body_pose holds it: 20 positions (mm) and one Enabled flag each.
struct FlaggedPose {
  Endpoints position = Endpoints::Zero();
  std::array<bool, kNumEndpoints> enabled{};
  // Positions where enabled, NaN elsewhere (the project's Endpoints convention).
  Endpoints ToEndpoints() const;
  static FlaggedPose FromEndpoints(const Endpoints& e);  // enabled = finite
};

// The 39 validity markers (and RFRM|RFRA, LFRM|LFRA) of mocap_stream/cur_frame.
const std::vector<std::string>& ValidityMarkers();

// cur_frame.m at fractional 1-based mocap row t: every segment transform X(A, O, t) interpolates
// rows floor(t) and floor(t) + 1 (slerp of the axes as quaternions with slerpHE's sign test on
// the vector parts, lerp of the origin), lengths are means over rows floor(t), ceil(t), the head
// is 316.103 mm long. Enabled is all-false when ceil(t) > rows or any validity marker sums to
// exactly 0 at floor(t) or ceil(t) (positions are still filled when the rows exist). Throws
// std::runtime_error when a needed virtual marker is absent from the labels, or when a segment's
// axes are not orthogonal (a dot product > 1e-4), naming the marker and row.
FlaggedPose ComputePose(const Mocap& mocap, double t, const Subject& subject);

// The segment transform of MarkerCoord2Xform + cur_frame: rotation with columns ~ (ex, ey, ez)
// of marker `axes` (its label + 2, + 3, + 1 are the X, Y, Z points) and origin marker `origin`.
// Exposed for the tests of the slerp quirk.
Eigen::Isometry3d SegmentTransform(const Mocap& mocap, int axes, int origin, double t);
// slerpHE(q_i, q_j, alpha) on (w, x, y, z) quaternions.
Eigen::Vector4d SlerpHE(const Eigen::Vector4d& qi, Eigen::Vector4d qj, double alpha);

// ---- Error (error.m, error_rel.m) ---------------------------------------------------------------

// error.m: d_e = |A_e - B_e| when both flags are set. Joints (15): thorax = pair (torsoProximal,
// headProximal), pelvis = torsoDistal, shoulder, elbow = pair (upperArmDistal, lowerArmProximal),
// wrist, hip, knee = pair (upperLegDistal, lowerLegProximal), ankle, head = headDistal. A pair is
// the mean of its available d and counts only when some available d is non-zero (MATLAB any: a
// pair whose errors are exactly 0 is dropped); a single counts when available. The mean over
// the joints that count, NaN if none (mm).
// This differs from AbsoluteError (metric.h), the project's metric, only in that rule: there a
// pair of exact zeros counts as a 0 mm joint. For estimates, which never hit a pair exactly,
// the two agree.
double OfficialError(const FlaggedPose& estimate, const FlaggedPose& truth);
// error_rel.m: each pose relative to its own torsoDistal (whose flag is not checked), 14 joints:
// thorax = pair (torsoProximal, headDistal), ..., "head" = headProximal (the reference's quirk).
double OfficialRelativeError(const FlaggedPose& estimate, const FlaggedPose& truth);
// The same rule on the 2D projections of both poses in `camera` (project2d.m, flags copied), px.
double OfficialError2D(const FlaggedPose& estimate, const FlaggedPose& truth, const Camera& camera);

// ---- Splits (he_dataset.m) ---------------------------------------------------------------------

struct Split {
  std::string dataset;  // "HumanEvaI" or "HumanEvaII"
  std::string subject, action;
  int trial = 1;
  std::string partition;    // "Train", "Validate", "Test"
  int first = 1, last = 1;  // dataset frames, inclusive
};
// Every official range of he_dataset.m, then the paper's HumanEva-II ranges (partition
// "Paper": S2 Combo_1 1-350, 1-700, 1-1202; S4 Combo_4 2-350, 2-700, 2-1258).
const std::vector<Split>& Splits();
// The range of (subject, action, trial, partition); throws std::invalid_argument listing the
// partitions that exist for the trial when there is none.
Split FindSplit(const std::string& subject, const std::string& action, int trial,
                const std::string& partition);

// ---- Ground truth from a CSV -------------------------------------------------------------------

// Header "frame,...", then per row the dataset frame (1-based) and either 60 values (the 20
// endpoints x, y, z in Endpoint order) or 45 (the 15 joints of error.m in its order: a pair
// joint is put at both endpoints of the pair), mm, "nan" for an absent one. Frames not listed
// are absent. Returns `frame_count` entries for dataset frames 1..frame_count.
std::vector<Endpoints> ReadGroundTruthCsv(const std::string& path, int frame_count);

// ---- XML results (exportXML.m) -----------------------------------------------------------------

struct XmlSequence {
  Split split;                     // the root element's attributes
  std::string base_path = "../";   // DatasetBasePath
  std::string camera;              // "" -> "N/A" (3D)
  bool three_d = true;             // Z elements
  std::vector<int> frame_numbers;  // dataset frames
  std::vector<FlaggedPose> poses;  // one per frame
  std::vector<double> errors;      // NaN -> "N/A"
};
std::string ResultXml(const XmlSequence& sequence);
void WriteResultXml(const std::string& path, const XmlSequence& sequence);  // atomic
// The XML of a run over a trial that OpenSequence opened: the estimates of reader frames
// [first, first + estimates.size()) as dataset frames first + 1, ..., every endpoint enabled,
// each with OfficialError against the ground truth (N/A where the truth is absent). The root's
// Partition is the official partition whose range holds the frames, else N/A.
XmlSequence RunXml(const SequenceReader& sequence, int first,
                   const std::vector<Endpoints>& estimates);

// ---- The sequence ------------------------------------------------------------------------------

struct Options {
  Trial trial;
  std::vector<std::string> cameras;  // empty: every enabled stream
  int background = 1;                // k of Background_<k>_(<CAM>)
  std::string ground_truth_csv;      // instead of the C3D (ReadGroundTruthCsv)
  // The subject's limb lengths, measured from the ground truth of every complete frame
  // (FitDimensions, ik.h), go to header.extra.subject_dimensions, which a run passes to the
  // body model for the keys its manifest does not set (SubjectModelOptions, dataset.h).
  bool fit_dimensions = true;
};

// A HumanEva trial as a SequenceReader: cameras from the .cal files, frames synchronised across
// the streams (frame i = dataset frame i + 1; frame_count = the frames every chosen camera has),
// backgrounds (per pixel median of up to 9 frames past the first 5, the XVID repeats), ground-truth
// endpoints from ComputePose at MocapRow (NaN where a frame is invalid) or from the CSV, no
// states; extra.humaneva records the version, trial and sync, extra.subject_dimensions the
// measured lengths (Options::fit_dimensions). Throws std::runtime_error naming the first missing or
// malformed path.
SequenceReader OpenSequence(const Options& options);

// Writes `seq` (this project's layout, 4 or 7 cameras, finite ground truth) as HumanEva trial
// `trial`: cameras renamed to the streams of HumanEva-II (4) or HumanEva-I (7) as .cal files,
// frames as PNG folders img_0001.png, ... with `leads[c]` copies of frame 0 before them (what
// the sync skips), .ofs files (IM_ST = leads[c] + 1, MC_ST = 3, MC_SC = 2), one background image
// per camera (HumanEva-II folders; HumanEva-I: an image folder Background_1_(CAM) beside where
// the .avi would be), and the ground truth as a float C3D of virtual markers at 120 Hz (two rows
// per frame, two lead rows) plus Static.c3d with |LSHO - RSHO| = 14 mm (r_t = 0). The markers
// are built so that ComputePose gives back every endpoint except two that the official
// conversion fixes: torsoProximal = torsoDistal + |headProximal - PELO| along the torso (PELO
// sits 50 mm in front of the pelvis) and headDistal = headProximal + 316.103 mm along the head.
// Returns those expected endpoints, one per frame.
std::vector<Endpoints> WriteHumanEvaCopy(const SequenceReader& seq, const Trial& trial,
                                         const std::vector<int>& leads);

// The /dataset/humaneva block of a run manifest:
//   {"root": DIR, "subject": "S2", "action": "Combo", "trial": 1, "cameras": ["C1", ...],
//    "frames": [first, last] | "partition": "Validate" | "Train" | "Test",
//    "background": 1, "ground_truth_csv": FILE, "fit_dimensions": true}
// root "" (or absent) falls back to the environment variable MOCAP_HUMANEVA_ROOT. frames are
// dataset frames (1-based, inclusive); partition picks the official range (Splits). Neither:
// every synchronised frame. Throws ConfigError naming the key; an unset root is left "" for
// the caller to refuse with its own message.
struct DatasetBlock {
  Options options;
  int first = 0, last = 0;  // dataset frames; 0: not given
  std::string partition;
};
DatasetBlock ReadDatasetBlock(const ConfigNode& node);
constexpr const char* kRootVariable = "MOCAP_HUMANEVA_ROOT";

// A readable name for results: "<S>_<Act>_<T>".
std::string SequenceName(const Trial& trial);

}  // namespace mocap::humaneva

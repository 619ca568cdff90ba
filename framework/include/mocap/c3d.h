// C3D motion-capture files (the Vicon format HumanEva's ground truth comes in): a reader and a
// small writer.
//
// A C3D file is a sequence of 512-byte blocks:
//   block 1          header: parameter block, point count (word 2), analog values per frame (3),
//                    first and last frame (4, 5), scale (7-8, float), DATA_START (9), rate (11-12)
//   block P..        parameter section: 4-byte header (byte 3: processor 84 Intel, 85 DEC,
//                    86 MIPS), then groups and parameters, each {int8 name length (< 0: locked),
//                    int8 group id (< 0: a group, > 0: a parameter of group |id|), name,
//                    int16 offset to the next entry, [parameter: int8 type (-1 char, 1 byte,
//                    2 int16, 4 float), int8 dims, dims x uint8, data], uint8 description
//                    length, description}
//   block DATA_START frames: per frame, per point X Y Z and a residual word, int16 (times
//                    POINT:SCALE) when the scale is > 0, float32 (in the file's units) when it is
//                    < 0; then the frame's analog values, which are skipped
// Byte orders: Intel (little-endian, IEEE floats), DEC (little-endian integers, VAX F floats)
// and MIPS/SGI (big-endian, IEEE floats) are all read; the writer writes any of them.
//
// A point is invalid when its residual word is negative; it is then NaN (all three coordinates).
// Every error names the file and what is wrong (truncated, a bad parameter block, sizes past the
// end of the file); hostile input is refused before anything is allocated from its sizes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace mocap {

// One parameter of the parameter section, its data as read (converted to the host's byte order).
struct C3dParameter {
  int type = 0;                      // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dims;             // empty: a scalar
  std::vector<double> values;        // numbers (type 1, 2, 4), in storage order (first dim fastest)
  std::vector<std::string> strings;  // type -1: one per column of the first dimension, trimmed
  std::string description;
};

enum class C3dProcessor { kIntel = 84, kDec = 85, kMips = 86 };

struct C3dData {
  std::vector<std::string> labels;  // POINT:LABELS (+ LABELS2, ...), trimmed; one per point
  double rate_hz = 0;               // POINT:RATE, else the header's rate
  double scale = -1;                // POINT:SCALE, else the header's; < 0: float32 points
  int first_frame = 1;              // header word 4 (the camera frame of row 0)
  C3dProcessor processor = C3dProcessor::kIntel;
  // frames[f].col(p): point p at row f in the file's units (Vicon: mm); NaN when invalid.
  std::vector<Eigen::Matrix3Xd> frames;
  // Every parameter by "GROUP:NAME" (upper case, as stored).
  std::map<std::string, C3dParameter> parameters;

  int PointCount() const { return static_cast<int>(labels.size()); }
  // The column of the first label equal to `label` (after trimming), -1 if none.
  int LabelIndex(const std::string& label) const;
};

// Reads a C3D file. Throws std::runtime_error("PATH: what") for a missing, truncated or
// malformed file (a parameter block that runs past its section, a point or frame count that the
// file cannot hold, a label count that differs from POINT:USED, non-finite scale or rate).
C3dData ReadC3d(const std::string& path);
// The same from bytes in memory; `name` stands for the file in errors (fuzz targets, tests).
C3dData ParseC3d(const std::string& bytes, const std::string& name);

struct C3dWriteOptions {
  bool float_points = true;  // float32 points (scale stored as -|scale|), else int16 x scale
  double scale = 0.1;        // mm per integer unit for int16 points (> 0)
  C3dProcessor processor = C3dProcessor::kIntel;
};

// Writes labels, rate, first_frame and frames as a C3D file (header, POINT group with USED,
// SCALE, RATE, DATA_START, FRAMES, LABELS; no analog data), atomically. NaN points are written
// invalid (residual -1, coordinates 0). Integer points are round(value / scale); a value that
// does not fit int16 throws std::runtime_error naming the path, frame and label. Float points
// are rounded to float32. So a reader gets back exactly what is representable.
void WriteC3d(const std::string& path, const C3dData& data, const C3dWriteOptions& options);

}  // namespace mocap

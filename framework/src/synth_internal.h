// Private to the synthesizer (synth*.cc): the pieces the files of `mocap synth` share.
//   synth_motion.cc   procedural motions (walk, gestures, boxing, stand)
//   synth_room.cc     the room, its textures, the backgrounds ray-cast per camera
//   synth_body.cc     the body's look, shading, floor shadow, drawing
//   synth_sensor.cc   optics and sensor: blur, vignette, noise
//   synth_options.cc  SynthOptions from/to JSON, the cameras
//   synth_mocap.cc    a BVH clip driving a skinned mesh
//   synth.cc          the orchestration: Synthesize, RenderSequence, SynthesizeInPlace
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "mocap/body_model.h"
#include "mocap/bvh.h"
#include "mocap/camera.h"
#include "mocap/skinned_mesh.h"
#include "mocap/synth.h"
#include "mocap/types.h"
#include "synth_random.h"

namespace mocap::synth_internal {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2 * kPi;

// ---- Colours (cv::Vec3f BGR, 0..255) -----------------------------------------------------------

inline cv::Vec3f Rgb(double r, double g, double b) {
  return cv::Vec3f(static_cast<float>(b), static_cast<float>(g), static_cast<float>(r));
}

// h, s, v in [0, 1].
inline cv::Vec3f Hsv(double h, double s, double v) {
  h = (h - std::floor(h)) * 6.0;
  const int i = std::min(5, static_cast<int>(h));
  const double f = h - i;
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = 0, g = 0, b = 0;
  switch (i) {
    case 0:
      r = v, g = t, b = p;
      break;
    case 1:
      r = q, g = v, b = p;
      break;
    case 2:
      r = p, g = v, b = t;
      break;
    case 3:
      r = p, g = q, b = v;
      break;
    case 4:
      r = t, g = p, b = v;
      break;
    default:
      r = v, g = p, b = q;
      break;
  }
  return Rgb(255 * r, 255 * g, 255 * b);
}

inline cv::Vec3f RandomColor(Random* rng, double s_lo, double s_hi, double v_lo, double v_hi) {
  const double h = rng->Uniform();
  const double s = rng->Uniform(s_lo, s_hi);
  const double v = rng->Uniform(v_lo, v_hi);
  return Hsv(h, s, v);
}

inline cv::Vec3f Mixed(const cv::Vec3f& a, const cv::Vec3f& b, double t) {
  return a * static_cast<float>(1 - t) + b * static_cast<float>(t);
}

// ---- Motions (synth_motion.cc) -----------------------------------------------------------------

// The skeleton links by name (skeleton.h), [0] left, [1] right; feet are optional.
struct SkeletonLinks {
  int torso = -1, head = -1;
  int upper_arm[2] = {-1, -1}, lower_arm[2] = {-1, -1};
  int upper_leg[2] = {-1, -1}, lower_leg[2] = {-1, -1};
  int foot[2] = {-1, -1};
};

// Throws std::invalid_argument for a missing link or a wrong DOF count.
SkeletonLinks FindSkeletonLinks(const BodyModel& model);
const std::vector<std::string>& MotionNames();
// The motion's state at time t (s); std::invalid_argument for an unknown motion.
State MotionState(const BodyModel& model, const SkeletonLinks& links, const std::string& motion,
                  double t);

// ---- The room (synth_room.cc) ------------------------------------------------------------------
//
// A box-shaped room, its floor and walls textured, with furniture (axis-aligned boxes) and the
// other cameras' tripods, ray-cast once per camera. Everything stands outside the camera ring,
// so nothing comes between a camera and the subject (a depth test keeps the body behind
// anything that would anyway).

struct WallDecor {
  enum Kind { kPoster, kWindow, kDoor, kBlob, kBoard } kind;
  int wall;               // 0: x = x0, 1: x = x1, 2: y = y0, 3: y = y1
  double u0, u1, z0, z1;  // extent along the wall (u = y for walls 0, 1; x for 2, 3) and height
  cv::Vec3f color, color2;
  double period;  // stripe period (posters), mm
};

struct Furniture {
  Eigen::Vector3d lo, hi;
  cv::Vec3f color, color2;
  enum Kind { kPlain, kShelf, kStriped } kind;
  int camera;  // the tripod of this camera (not drawn in its own view), -1 for furniture
};

struct FloorStripe {
  Eigen::Vector2d a, b;
  double half_width;
  cv::Vec3f color;
};

struct Room {
  uint64_t seed = 0;
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0, ceiling = 0;
  double tile = 500, grout_half = 6;
  cv::Vec3f tile_a, tile_b, grout;
  cv::Vec3f wall[4], skirting, rail, ceiling_color, lamp;
  Eigen::Vector2d rug_center = Eigen::Vector2d::Zero();
  double rug_cos = 1, rug_sin = 0, rug_half_u = 0, rug_half_v = 0;
  cv::Vec3f rug_a, rug_b;
  std::vector<WallDecor> decor;
  std::vector<Furniture> furniture;
  std::vector<FloorStripe> stripes;
};

// The shade of a surface lit by the options' directional light (the direction is the unit
// vector towards it; also the direction the floor shadow is cast along, so the body's shadow
// falls a metre or so from its feet by default).
struct Lighting {
  explicit Lighting(const SynthOptions::Light& l)
      : direction(l.direction.normalized()),
        ambient(static_cast<float>(l.ambient)),
        diffuse(static_cast<float>(l.diffuse)),
        shadow(static_cast<float>(l.shadow)) {}
  float Lambert(const Eigen::Vector3d& normal) const {
    return ambient + diffuse * static_cast<float>(std::max(0.0, normal.dot(direction)));
  }
  Eigen::Vector3d direction;
  float ambient, diffuse, shadow;
};

Room MakeRoom(const SynthOptions& o, const std::vector<Camera>& cameras);

// The background as one camera sees it, noise-free: colour, camera depth of the surface, and
// where the floor is (only the floor receives the body's shadow).
struct BackgroundLayer {
  cv::Mat color;  // CV_32FC3 BGR
  cv::Mat depth;  // CV_32F, camera z in mm
  cv::Mat floor;  // CV_8U, 1 on the floor
};

// Ray-casts every pixel. The cameras are distortion-free (SynthCameras), so a pixel's ray is
// R^T ((u - cc) / fc, 1); with that (unnormalised) direction the ray parameter is the depth.
BackgroundLayer RenderBackground(const Room& room, const Lighting& lighting, const Camera& cam,
                                 int camera_index);

// ---- The body (synth_body.cc) ------------------------------------------------------------------

enum class Material { kTorso, kSleeve, kSkin, kHead, kUpperLeg, kLowerLeg, kShoe };

// How the body looks: per-vertex link-local coordinates (the texture space, so the cloth
// pattern moves with the limb), per-link material and axial extent, and the clothing colours.
struct BodyLook {
  std::vector<Eigen::Vector3f> local;
  std::vector<Material> material;  // per link
  std::vector<float> z_lo, z_hi;   // per link, extent of the local z coordinate
  cv::Vec3f shirt, stripe, trousers, belt, skin, hair, shoe;
  bool texture = true;
};

// `rest` carries link labels in vertex_link; `frames` are the links' frames in the rest pose
// (texture coordinates are link-local: cloth patterns move with the limb).
BodyLook MakeBodyLook(const Mesh& rest, const std::vector<std::string>& link_names,
                      const std::vector<Eigen::Isometry3d>& frames, const SynthOptions& o);

// Smooth vertex normals (area-weighted face normals), world frame.
void VertexNormals(const Mesh& mesh, std::vector<Eigen::Vector3f>* normals);

// Everything the frames share: cameras, their backgrounds, the body's look.
struct Scene {
  explicit Scene(const SynthOptions& options) : lighting(options.light) {}
  Lighting lighting;
  std::vector<Camera> cameras;
  std::vector<BackgroundLayer> backgrounds;
  cv::Mat vignette;  // CV_32FC3, multiplies the linear image
  BodyLook look;
};

// Darkens the floor where the body's shadow falls: body vertices cast along the light onto
// z = 0, the triangles filled, the mask blurred into a soft shadow.
void ApplyShadow(const Scene& scene, int camera, const Mesh& posed,
                 const std::vector<Eigen::Vector3f>& shadow_points, cv::Mat* image);

// Z-buffered, shaded, textured body over the background (only where it is nearer than the
// background surface).
void DrawBody(const Scene& scene, int camera, const Mesh& posed,
              const std::vector<Eigen::Vector3f>& normals, cv::Mat* image);

// ---- Optics and sensor (synth_sensor.cc) -------------------------------------------------------

// Optics and sensor: a slight blur (no real lens is pixel-sharp), vignetting, Gaussian noise,
// 8-bit rounding.
cv::Mat FinishImage(const cv::Mat& linear, const cv::Mat& vignette, double sigma,
                    uint64_t noise_seed);
// 1 at the centre, 0.82 in the corners (CV_32FC3).
cv::Mat MakeVignette(int width, int height);

// ---- Options (synth_options.cc) ----------------------------------------------------------------

// std::invalid_argument naming the first bad option.
void CheckOptions(const SynthOptions& o);

// ---- Orchestration (synth.cc) and real motion capture (synth_mocap.cc) -------------------------

// Renders every frame of a performance (the posed body per frame) over the scene and writes the
// sequence with its ground truth.
void RenderSequence(Scene& scene, const SynthOptions& options, const std::string& out_dir,
                    const std::function<void(int done, int total)>& progress,
                    const std::function<void(int frame, Mesh* posed)>& pose,
                    std::vector<Endpoints> endpoints, std::vector<State> states,
                    const std::string& name, const nlohmann::json& extra);

// The rest surface of `mesh` labelled as the synthesizer renders it: each vertex's link is that
// of its dominant bone (BoneLinks, skinned_mesh.h, the skinned_mesh plugin's rule).
Mesh MocapRestMesh(const SkinnedMesh& mesh, const std::vector<std::string>& link_names);

// The (fractional) clip frames that the sequence's frames show: options.mocap's first_frame,
// speed, and options.frames at options.fps. std::runtime_error naming the file when the clip is
// too short, std::invalid_argument for a speed that is not positive.
std::vector<double> ClipFrames(const BvhClip& clip, const SynthOptions& options);

// A BVH clip (options.mocap) driving a skinned mesh, rendered by RenderSequence.
void SynthesizeMocap(const BodyModel& model, const SynthOptions& options,
                     const std::string& out_dir,
                     const std::function<void(int done, int total)>& progress, Scene& scene,
                     const std::vector<std::string>& link_names);

}  // namespace mocap::synth_internal

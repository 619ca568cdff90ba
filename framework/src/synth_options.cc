#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "mocap/config.h"
#include "synth_internal.h"

namespace mocap::synth_internal {

void CheckOptions(const SynthOptions& o) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("synth: " + what); };
  if (o.frames < 1) fail("frames must be >= 1");
  if (o.cameras < 1) fail("cameras must be >= 1");
  if (o.width < 16 || o.height < 16) fail("width and height must be >= 16");
  if (!(o.fps > 0) || !std::isfinite(o.fps)) fail("fps must be positive");
  if (!(o.noise_sigma >= 0)) fail("noise_sigma must be >= 0");
  if (!(o.camera_distance_mm >= 2500)) fail("camera_distance_mm must be >= 2500");
  if (!(o.camera_height_mm > 0)) fail("camera_height_mm must be positive");
  if (!(o.focal_px >= 0)) fail("focal_px must be >= 0");
  if (std::find(MotionNames().begin(), MotionNames().end(), o.motion) == MotionNames().end()) {
    fail("unknown motion '" + o.motion + "' (expected walk, gestures, boxing or stand)");
  }
}
}  // namespace mocap::synth_internal

namespace mocap {

using namespace synth_internal;

void ReadSynthOptions(ConfigReader* r, SynthOptions* o) {
  o->frames = r->Int("frames", o->frames, 1, 1000000);
  o->cameras = r->Int("cameras", o->cameras, 1, 64);
  o->width = r->Int("width", o->width, 16, 8192);
  o->height = r->Int("height", o->height, 16, 8192);
  o->fps = r->Double("fps", o->fps, 1, 10000);
  o->seed = r->Int("seed", o->seed, 0, std::numeric_limits<int>::max());
  o->noise_sigma = r->Double("noise_sigma", o->noise_sigma, 0, 128);
  o->motion = r->Choice("motion", o->motion, MotionNames());
  // The walk circle (1400 mm) plus the body must stay well inside the camera ring.
  o->camera_distance_mm = r->Double("camera_distance_mm", o->camera_distance_mm, 2500, 50000);
  o->camera_height_mm = r->Double("camera_height_mm", o->camera_height_mm, 100, 20000);
  o->focal_px = r->Double("focal_px", o->focal_px, 0, 1e6);
  o->texture = r->Bool("texture", o->texture);
  o->shadows = r->Bool("shadows", o->shadows);
  const ConfigNode light = r->Child("light");
  if (!light.json().is_null()) {
    ConfigReader l(light);
    const SynthOptions::Light& d = o->light;
    const std::vector<double> dir =
        l.Doubles("direction", {d.direction.x(), d.direction.y(), d.direction.z()});
    if (dir.size() != 3)
      throw ConfigError(light.ChildPointer("direction"), "must be 3 numbers [x, y, z]");
    const Eigen::Vector3d v(dir[0], dir[1], dir[2]);
    // The shadow is cast along the light onto the floor: the light must come from above.
    if (!(v.norm() > 0) || v.z() < 0.1 * v.norm()) {
      throw ConfigError(light.ChildPointer("direction"),
                        "must point upwards (z > 0.1 |direction|), towards the light");
    }
    o->light.direction = v;
    o->light.ambient = l.Double("ambient", d.ambient, 0, 2);
    o->light.diffuse = l.Double("diffuse", d.diffuse, 0, 2);
    o->light.shadow = l.Double("shadow", d.shadow, 0, 1);
    l.Finish();
  }
  const ConfigNode model = r->Child("model");
  if (!model.json().is_null()) {
    if (!model.json().is_object()) {
      model.Fail("must be an object {\"type\": ..., \"options\": {...}}, got " +
                 model.json().dump());
    }
    const auto type = model.json().find("type");
    if (type == model.json().end() || !type->is_string()) {
      throw ConfigError(model.ChildPointer("type"), "must be a string naming a body model");
    }
    o->model_config = model.json();
  }
  const ConfigNode mocap = r->Child("mocap");
  if (!mocap.json().is_null()) {
    ConfigReader m(mocap);
    if (m.String("file", "").empty())
      throw ConfigError(mocap.ChildPointer("file"), "missing key (a BVH file)");
    m.Double("unit_mm", 1.0, 1e-6, 1e6);
    m.Int("first_frame", 0, 0, 100000000);
    // Playback speed: output frame k shows clip time first_frame + k * speed / fps (slerp
    // between the clip's frames), so 2 is the same motion with twice the displacement per frame.
    m.Double("speed", 1.0, 0.05, 20.0);
    m.Bool("ankles", true);
    m.Choice("head_top", "mesh", {"mesh", "clip"});
    for (const char* map : {"joint_map", "endpoint_map"}) {
      const ConfigNode n = m.Child(map);
      if (n.json().is_null()) continue;
      if (!n.json().is_object()) n.Fail("must be an object of names");
      for (auto it = n.json().begin(); it != n.json().end(); ++it) {
        if (!it->is_string()) throw ConfigError(n.ChildPointer(it.key()), "must be a joint name");
      }
    }
    m.Finish();
    o->mocap = mocap.json();
  }
  const ConfigNode mesh = r->Child("mesh");
  if (!mesh.json().is_null()) {
    ConfigReader m(mesh);
    m.String("file", "");
    m.Double("unit_mm", 1000.0, 1e-6, 1e6);
    // The rendered body's girth relative to the mesh file's (ApplyGirth, skinned_mesh.h): a
    // subject broader or slimmer than the tracking model, over the same skeleton.
    m.Double("girth", 1.0, 0.5, 2.0);
    m.Finish();
    o->mesh = mesh.json();
  }
}

nlohmann::json SynthOptionsToJson(const SynthOptions& o) {
  return {{"frames", o.frames},
          {"cameras", o.cameras},
          {"width", o.width},
          {"height", o.height},
          {"fps", o.fps},
          {"seed", o.seed},
          {"noise_sigma", o.noise_sigma},
          {"motion", o.motion},
          {"camera_distance_mm", o.camera_distance_mm},
          {"camera_height_mm", o.camera_height_mm},
          {"focal_px", o.focal_px},
          {"texture", o.texture},
          {"shadows", o.shadows},
          {"light",
           {{"direction", {o.light.direction.x(), o.light.direction.y(), o.light.direction.z()}},
            {"ambient", o.light.ambient},
            {"diffuse", o.light.diffuse},
            {"shadow", o.light.shadow}}},
          {"model", o.model_config},
          {"mocap", o.mocap},
          {"mesh", o.mesh}};
}

std::vector<Camera> SynthCameras(const SynthOptions& o) {
  if (o.cameras < 1) throw std::invalid_argument("synth: cameras must be >= 1");
  const double focal = o.focal_px > 0 ? o.focal_px : 620.0 * o.width / 656.0;
  const Eigen::Vector3d target(0, 0, 1000);
  std::vector<Camera> cameras;
  for (int i = 0; i < o.cameras; ++i) {
    const double azimuth = (30.0 + 360.0 * i / o.cameras) * kPi / 180.0;
    const Eigen::Vector3d eye(o.camera_distance_mm * std::cos(azimuth),
                              o.camera_distance_mm * std::sin(azimuth), o.camera_height_mm);
    cameras.push_back(MakeLookAtCamera("C" + std::to_string(i + 1), eye, target,
                                       Eigen::Vector3d::UnitZ(), o.width, o.height, focal));
  }
  return cameras;
}

}  // namespace mocap

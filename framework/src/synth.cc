#include "mocap/synth.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "mocap/results_folder.h"
#include "mocap/sequence.h"
#include "synth_internal.h"

namespace mocap {
namespace synth_internal {

// Renders every frame of a performance (the posed body per frame) over the scene and writes the
// sequence with its ground truth.
void RenderSequence(Scene& scene, const SynthOptions& options, const std::string& out_dir,
                    const std::function<void(int done, int total)>& progress,
                    const std::function<void(int frame, Mesh* posed)>& pose,
                    std::vector<Endpoints> endpoints, std::vector<State> states,
                    const std::string& name, const nlohmann::json& extra) {
  SequenceHeader header;
  header.name = name;
  header.fps = options.fps;
  header.frame_count = options.frames;
  for (const Camera& c : scene.cameras) header.camera_names.push_back(c.name);
  header.width = options.width;
  header.height = options.height;
  header.model = options.model_config;
  header.image_format = "png";
  header.extra = extra;
  SequenceWriter writer(out_dir, header, scene.cameras);

  const Room room = MakeRoom(options, scene.cameras);
  const int num_cameras = static_cast<int>(scene.cameras.size());
  scene.backgrounds.resize(num_cameras);
  std::vector<cv::Mat> background_images(num_cameras);
  tbb::parallel_for(0, num_cameras, [&](int c) {
    scene.backgrounds[c] = RenderBackground(room, scene.lighting, scene.cameras[c], c);
    // The empty scene gets its own noise, as a real background shot would.
    background_images[c] = FinishImage(
        scene.backgrounds[c].color, scene.vignette, options.noise_sigma,
        Hash(static_cast<uint64_t>(options.seed), kSaltBackgroundNoise, static_cast<uint64_t>(c)));
  });
  for (int c = 0; c < num_cameras; ++c) writer.WriteBackground(c, background_images[c]);

  std::mutex progress_mutex;
  int done = 0;
  const Eigen::Vector3f light = scene.lighting.direction.cast<float>();
  tbb::parallel_for(
      tbb::blocked_range<int>(0, options.frames, 1), [&](const tbb::blocked_range<int>& range) {
        Mesh posed;
        std::vector<Eigen::Vector3f> normals, shadow_points;
        for (int f = range.begin(); f != range.end(); ++f) {
          pose(f, &posed);
          VertexNormals(posed, &normals);
          shadow_points.resize(posed.vertices.size());
          for (size_t v = 0; v < posed.vertices.size(); ++v) {
            const Eigen::Vector3f& p = posed.vertices[v];
            // Along the light onto the floor; points below it (none should be) stay put.
            shadow_points[v] = p - light * (std::max(0.0f, p.z()) / light.z());
          }
          for (int c = 0; c < num_cameras; ++c) {
            cv::Mat image = scene.backgrounds[c].color.clone();
            if (options.shadows) ApplyShadow(scene, c, posed, shadow_points, &image);
            DrawBody(scene, c, posed, normals, &image);
            writer.WriteImage(
                f, c,
                FinishImage(image, scene.vignette, options.noise_sigma,
                            Hash(static_cast<uint64_t>(options.seed), kSaltFrameNoise,
                                 static_cast<uint64_t>(f), static_cast<uint64_t>(c))));
          }
          if (progress) {
            std::lock_guard<std::mutex> lock(progress_mutex);
            progress(++done, options.frames);
          }
        }
      });

  writer.SetGroundTruth(std::move(endpoints), std::move(states));
  writer.Finish();
}

}  // namespace synth_internal

using namespace synth_internal;

void Synthesize(const BodyModel& model, const SynthOptions& options, const std::string& out_dir,
                const std::function<void(int done, int total)>& progress) {
  CheckOptions(options);
  const SkeletonLinks links = FindSkeletonLinks(model);

  Scene scene(options);
  scene.cameras = SynthCameras(options);
  std::vector<std::string> link_names;
  for (const LinkInfo& l : model.links()) link_names.push_back(l.name);
  if (!options.mocap.is_null()) {
    SynthesizeMocap(model, options, out_dir, progress, scene, link_names);
    return;
  }
  scene.look = MakeBodyLook(model.RestMesh(), link_names,
                            model.ForwardKinematics(model.DefaultPose()), options);
  scene.vignette = MakeVignette(options.width, options.height);

  std::vector<State> states(options.frames);
  std::vector<Endpoints> endpoints(options.frames);
  for (int f = 0; f < options.frames; ++f) {
    states[f] = MotionState(model, links, options.motion, f / options.fps);
    endpoints[f] = model.ComputeEndpoints(states[f]);
  }

  RenderSequence(
      scene, options, out_dir, progress,
      [&model, &states](int f, Mesh* posed) { model.PoseMesh(states[f], posed); }, endpoints,
      states, "synth_" + options.motion, SynthOptionsToJson(options));
}

void SynthesizeInPlace(const BodyModel& model, const SynthOptions& options,
                       const std::string& out_dir,
                       const std::function<void(int done, int total)>& progress,
                       const std::function<void(const std::string& folder)>& finish,
                       const std::function<bool()>& made_meanwhile) {
  namespace fs = std::filesystem;
  if (made_meanwhile && made_meanwhile()) return;
  fs::path target = fs::absolute(fs::path(out_dir)).lexically_normal();
  if (!target.has_filename()) target = target.parent_path();  // "dir/" names dir
  // Nothing of the user's is replaced: only an empty folder or one that our own synthesis
  // record says we made. Never the working folder or one that holds it (`--out .`).
  std::error_code ec;
  if (fs::exists(target, ec)) {
    if (!fs::is_directory(target, ec))
      throw std::runtime_error(out_dir + ": is a file, not a sequence folder; choose another path");
    if (!fs::is_empty(target, ec) && !fs::exists(target / "synth_request.json", ec)) {
      throw std::runtime_error(out_dir +
                               ": exists and holds files that no mocap synthesis made (no "
                               "synth_request.json); it is never replaced: choose another path");
    }
    const fs::path cwd = fs::current_path(ec).lexically_normal();
    const auto rel = cwd.lexically_relative(target);
    if (!rel.empty() && *rel.begin() != "..") {
      throw std::runtime_error(out_dir +
                               ": is the current folder or holds it, and cannot be replaced; "
                               "choose another path");
    }
  }
  // A killed synthesis leaves its private folder behind: those of dead processes go now.
  RemoveStalePrivateFolders(target.string());
  const fs::path partial = PrivateFolderFor(target.string());
  fs::remove_all(partial);
  try {
    Synthesize(model, options, partial.string(), progress);
    if (finish) finish(partial.string());
  } catch (...) {
    fs::remove_all(partial, ec);
    throw;
  }
  if (made_meanwhile && made_meanwhile()) {
    fs::remove_all(partial);
    return;
  }
  fs::remove_all(target);  // the stale sequence of ours this one replaces (checked above)
  std::error_code error;
  fs::rename(partial, target, error);
  if (error) {
    fs::remove_all(partial, ec);
    if (made_meanwhile && made_meanwhile()) return;
    throw std::runtime_error(
        out_dir + ": cannot move the synthesized sequence into place: " + error.message());
  }
}

}  // namespace mocap

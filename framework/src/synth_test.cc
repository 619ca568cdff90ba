#include "mocap/synth.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "mocap/bvh.h"
#include "mocap/sequence.h"
#include "mocap/skeleton.h"
#include "mocap/skinned_mesh.h"
#include "synth_internal.h"
#include "test_data.h"

// The cone body plugin is compiled into this test; this is its exported factory (plugin.h).
extern "C" mocap::BodyModel* mocap_create_BodyModel(const mocap::ConfigNode& options);

namespace mocap {
namespace {

namespace fs = std::filesystem;

std::unique_ptr<BodyModel> MakeConeBody() {
  static const Json kEmpty = Json::object();
  return std::unique_ptr<BodyModel>(mocap_create_BodyModel(ConfigNode(kEmpty, "/model/options")));
}

// A fresh folder under the system temp folder, removed with the object.
class TempDir {
 public:
  explicit TempDir(const std::string& tag)
      : path_(fs::temp_directory_path() /
              ("mocap_synth_test_" + std::to_string(::getpid()) + "_" + tag)) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string Sub(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

// Half resolution; focal_px 0 scales the focal length with the width (310 px here).
SynthOptions SmallOptions(const std::string& motion) {
  SynthOptions o;
  o.frames = 6;
  o.cameras = 4;
  o.width = 328;
  o.height = 245;
  o.motion = motion;
  return o;
}

// Pixels that really differ from the background (summed absolute difference over the channels
// of lightly smoothed images, well above the noise).
cv::Mat ForegroundMask(const cv::Mat& image, const cv::Mat& background) {
  cv::Mat a, b, diff, diff32, sum;
  cv::blur(image, a, cv::Size(3, 3));
  cv::blur(background, b, cv::Size(3, 3));
  cv::absdiff(a, b, diff);
  diff.convertTo(diff32, CV_32FC3);
  cv::transform(diff32, sum, cv::Matx13f(1, 1, 1));
  return sum > 25;
}

bool SameImages(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

class SynthMotionTest : public ::testing::TestWithParam<std::string> {};

TEST_P(SynthMotionTest, EveryJointProjectsInsideTheRenderedSilhouette) {
  const auto model = MakeConeBody();
  TempDir dir("joints_" + GetParam());
  SynthOptions o = SmallOptions(GetParam());
  // Without the shadow the foreground is the person alone, so the check is strict.
  o.shadows = false;
  int calls = 0, last = 0;
  Synthesize(*model, o, dir.Sub("seq"), [&](int done, int total) {
    ++calls;
    EXPECT_EQ(total, 6);
    EXPECT_GT(done, last);
    last = done;
  });
  EXPECT_EQ(calls, 6);
  EXPECT_EQ(last, 6);

  SequenceReader reader(dir.Sub("seq"));
  ASSERT_EQ(reader.header().frame_count, 6);
  ASSERT_EQ(reader.cameras().size(), 4u);
  ASSERT_TRUE(reader.has_ground_truth());
  ASSERT_EQ(reader.states().size(), 6u);
  EXPECT_EQ(reader.header().model, o.model_config);
  EXPECT_EQ(reader.header().extra, SynthOptionsToJson(o));

  const cv::Mat tolerance = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));  // 3 px
  for (int c = 0; c < 4; ++c) {
    const Camera& cam = reader.cameras()[c];
    const cv::Mat background = reader.Background(c);
    for (int f = 0; f < 6; ++f) {
      SCOPED_TRACE("camera " + cam.name + ", frame " + std::to_string(f));
      const Endpoints& truth = reader.endpoints()[f];
      EXPECT_LT((truth - model->ComputeEndpoints(reader.states()[f])).cwiseAbs().maxCoeff(), 1e-6);
      const cv::Mat mask = ForegroundMask(reader.Image(f, c), background);
      cv::Mat dilated;
      cv::dilate(mask, dilated, tolerance);
      cv::Rect joints;
      for (int e = 0; e < kNumEndpoints; ++e) {
        Eigen::Vector2d uv;
        ASSERT_TRUE(cam.Project(truth.col(e), &uv)) << EndpointName(e);
        ASSERT_TRUE(cam.Inside(uv)) << EndpointName(e) << " at " << uv.transpose();
        const int x = static_cast<int>(std::lround(uv.x()));
        const int y = static_cast<int>(std::lround(uv.y()));
        EXPECT_NE(dilated.at<uint8_t>(y, x), 0) << EndpointName(e) << " at " << uv.transpose();
        joints |= cv::Rect(x, y, 1, 1);
      }
      // The person is there, and nothing but the person differs from the background.
      const int area = cv::countNonZero(mask);
      EXPECT_GT(area, 800);
      constexpr int kMargin = 20;  // px: the body's radius around its joints, generously
      cv::Mat outside = mask.clone();
      outside(cv::Rect(joints.x - kMargin, joints.y - kMargin, joints.width + 2 * kMargin,
                       joints.height + 2 * kMargin) &
              cv::Rect(0, 0, mask.cols, mask.rows))
          .setTo(0);
      EXPECT_LT(cv::countNonZero(outside), 0.002 * mask.total());
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Motions, SynthMotionTest,
                         ::testing::Values("walk", "gestures", "boxing", "stand"));

TEST(SynthTest, DeterministicPerSeedAndIndependentOfTheThreadCount) {
  const auto model = MakeConeBody();
  TempDir dir("determinism");
  SynthOptions o = SmallOptions("boxing");
  o.frames = 3;
  o.cameras = 2;
  o.width = 160;
  o.height = 120;
  {
    tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
    Synthesize(*model, o, dir.Sub("a"), {});
  }
  Synthesize(*model, o, dir.Sub("b"), {});
  o.seed = 2;
  Synthesize(*model, o, dir.Sub("c"), {});
  SequenceReader a(dir.Sub("a")), b(dir.Sub("b")), c(dir.Sub("c"));
  for (int cam = 0; cam < 2; ++cam) {
    EXPECT_TRUE(SameImages(a.Background(cam), b.Background(cam)));
    EXPECT_FALSE(SameImages(a.Background(cam), c.Background(cam)));
    for (int f = 0; f < 3; ++f) {
      EXPECT_TRUE(SameImages(a.Image(f, cam), b.Image(f, cam))) << "frame " << f;
      EXPECT_FALSE(SameImages(a.Image(f, cam), c.Image(f, cam))) << "frame " << f;
    }
  }
  // The motion does not depend on the seed.
  for (int f = 0; f < 3; ++f) EXPECT_EQ(a.states()[f], c.states()[f]);
}

double WrapAngle(double a) { return std::remainder(a, 2 * M_PI); }

TEST(SynthTest, MotionStatesStayWithinLimitsAndOnTheFloor) {
  const auto model = MakeConeBody();
  const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(model.get());
  ASSERT_NE(skeleton, nullptr);
  const Eigen::VectorXd& lo = model->lower_limits();
  const Eigen::VectorXd& hi = model->upper_limits();
  for (const std::string motion : {"walk", "gestures", "boxing", "stand"}) {
    SCOPED_TRACE(motion);
    State previous;
    double turned = 0;
    for (int i = 0; i <= 1200; ++i) {  // 20 s at 60 fps
      const State x = SynthMotionState(*skeleton, motion, i / 60.0);
      ASSERT_EQ(x.size(), model->StateSize());
      for (int k = 0; k < x.size(); ++k) {
        ASSERT_TRUE(std::isfinite(x[k])) << "coordinate " << k << " at frame " << i;
        ASSERT_GE(x[k], lo[k]) << "coordinate " << k << " at frame " << i;
        ASSERT_LE(x[k], hi[k]) << "coordinate " << k << " at frame " << i;
      }
      // Feet on the floor: the lowest ankle at the ankle's radius, nothing lower.
      const Endpoints e = model->ComputeEndpoints(x);
      EXPECT_NEAR(std::min(e(2, kLeftLowerLegDistal), e(2, kRightLowerLegDistal)), 40.0, 1e-6);
      EXPECT_GT(e.row(2).minCoeff(), 39.0) << "frame " << i;
      EXPECT_GT(x[2], 700.0);
      EXPECT_LT(x[2], 1000.0);
      const double radius = std::hypot(x[0], x[1]);
      if (motion == "walk") {
        EXPECT_NEAR(radius, 1400.0, 100.0);
      } else {
        EXPECT_LT(radius, 500.0);
      }
      if (i > 0) {
        // Smooth: no jumps (a reflection at a limit or a phase wrap would show here).
        EXPECT_LT(std::hypot(x[0] - previous[0], x[1] - previous[1]), 40.0) << "frame " << i;
        EXPECT_LT(std::abs(x[2] - previous[2]), 20.0) << "frame " << i;
        for (int k = 3; k < x.size(); ++k) {
          EXPECT_LT(std::abs(WrapAngle(x[k] - previous[k])), 0.4)
              << "coordinate " << k << " at frame " << i;
        }
        turned += WrapAngle(x[3] - previous[3]);
      }
      previous = x;
    }
    // Walking the circle turns the subject continuously (about three laps in 20 s).
    if (motion == "walk") {
      EXPECT_GT(turned, 4 * M_PI);
    }
  }
}

TEST(SynthTest, DrivesTheAnkleModelToo) {
  static const Json kAnkles = {{"ankles", true}};
  const std::unique_ptr<BodyModel> model(
      mocap_create_BodyModel(ConfigNode(kAnkles, "/model/options")));
  ASSERT_EQ(model->StateSize(), 27);
  TempDir dir("ankles");
  SynthOptions o = SmallOptions("gestures");
  o.frames = 2;
  o.model_config = {{"type", "cone_body"}, {"options", kAnkles}};
  Synthesize(*model, o, dir.Sub("seq"), {});
  SequenceReader reader(dir.Sub("seq"));
  ASSERT_EQ(reader.states().size(), 2u);
  EXPECT_EQ(reader.states()[0].size(), 27);
  EXPECT_EQ(reader.header().model["options"]["ankles"], true);
  for (const State& x : reader.states()) {
    EXPECT_TRUE((x.array() >= model->lower_limits().array()).all());
    EXPECT_TRUE((x.array() <= model->upper_limits().array()).all());
  }
}

TEST(SynthTest, ReadsOptionsAndRoundTripsThroughJson) {
  const Json j = {{"frames", 10},
                  {"motion", "boxing"},
                  {"seed", 7},
                  {"texture", false},
                  {"light", {{"direction", {0, -1, 1}}, {"ambient", 0.3}}},
                  {"model", {{"type", "cone_body"}, {"options", {{"ankles", true}}}}}};
  ConfigReader r(ConfigNode(j, "/synth"));
  SynthOptions o;
  ReadSynthOptions(&r, &o);
  r.Finish();
  EXPECT_EQ(o.frames, 10);
  EXPECT_EQ(o.motion, "boxing");
  EXPECT_EQ(o.seed, 7);
  EXPECT_FALSE(o.texture);
  EXPECT_TRUE(o.shadows);
  EXPECT_EQ(o.width, 656);
  EXPECT_EQ(o.model_config["options"]["ankles"], true);
  EXPECT_EQ(o.light.direction, Eigen::Vector3d(0, -1, 1));
  EXPECT_EQ(o.light.ambient, 0.3);
  EXPECT_EQ(o.light.diffuse, SynthOptions().light.diffuse);

  const Json back = SynthOptionsToJson(o);
  ConfigReader r2(ConfigNode(back, "/synth"));
  SynthOptions o2;
  ReadSynthOptions(&r2, &o2);
  r2.Finish();
  EXPECT_EQ(SynthOptionsToJson(o2), back);

  auto error_pointer = [](const Json& bad) -> std::string {
    try {
      ConfigReader reader(ConfigNode(bad, "/synth"));
      SynthOptions ignored;
      ReadSynthOptions(&reader, &ignored);
      reader.Finish();
    } catch (const ConfigError& e) {
      return e.pointer();
    }
    return "no error";
  };
  EXPECT_EQ(error_pointer({{"motion", "dance"}}), "/synth/motion");
  EXPECT_EQ(error_pointer({{"frames", 0}}), "/synth/frames");
  EXPECT_EQ(error_pointer({{"noise_sigma", -1}}), "/synth/noise_sigma");
  EXPECT_EQ(error_pointer({{"model", 3}}), "/synth/model");
  EXPECT_EQ(error_pointer({{"model", {{"options", Json::object()}}}}), "/synth/model/type");
  EXPECT_EQ(error_pointer({{"colour", "red"}}), "/synth/colour");
  EXPECT_EQ(error_pointer({{"light", {{"direction", {1, 0, 0}}}}}), "/synth/light/direction");
  EXPECT_EQ(error_pointer({{"light", {{"direction", {1, 0}}}}}), "/synth/light/direction");
  EXPECT_EQ(error_pointer({{"light", {{"shadow", 2}}}}), "/synth/light/shadow");
  EXPECT_EQ(error_pointer({{"light", {{"colour", 1}}}}), "/synth/light/colour");
  auto clip = [](const char* key, const Json& value) {
    return Json{{"file", "clip.bvh"}, {key, value}};
  };
  EXPECT_EQ(error_pointer({{"mocap", clip("speed", 0)}}), "/synth/mocap/speed");
  EXPECT_EQ(error_pointer({{"mocap", clip("speed", "fast")}}), "/synth/mocap/speed");
  EXPECT_EQ(error_pointer({{"mesh", {{"girth", 3}}}}), "/synth/mesh/girth");
  EXPECT_EQ(error_pointer({{"mesh", {{"girth", 0.2}}}}), "/synth/mesh/girth");
  EXPECT_EQ(
      error_pointer({{"mocap", clip("speed", 2)}, {"mesh", {{"girth", 1.2}}}, {"motion", "stand"}}),
      "no error");
}

// Standing still: the joints move far less per frame than a tracker's jitter bound (3 mm), but
// they do move (postural sway), so a frozen estimate is not exactly right either.
TEST(SynthTest, StandingStillBarelyMoves) {
  const auto model = MakeConeBody();
  const auto* skeleton = dynamic_cast<const SkeletonBodyModel*>(model.get());
  ASSERT_NE(skeleton, nullptr);
  Endpoints previous = model->ComputeEndpoints(SynthMotionState(*skeleton, "stand", 0));
  const Endpoints first = previous;
  double mean_step = 0, max_step = 0, max_from_start = 0;
  constexpr int kFrames = 600;  // 10 s at 60 Hz
  for (int i = 1; i <= kFrames; ++i) {
    const Endpoints e = model->ComputeEndpoints(SynthMotionState(*skeleton, "stand", i / 60.0));
    for (int j = 0; j < kNumEndpoints; ++j) {
      const double step = (e.col(j) - previous.col(j)).norm();
      mean_step += step / (kFrames * kNumEndpoints);
      max_step = std::max(max_step, step);
      max_from_start = std::max(max_from_start, (e.col(j) - first.col(j)).norm());
    }
    previous = e;
  }
  EXPECT_LT(mean_step, 0.5);  // mm per frame
  EXPECT_LT(max_step, 1.0);
  EXPECT_GT(mean_step, 0.01);
  EXPECT_LT(max_from_start, 30.0);  // mm: it stays where it stands
}

TEST(SynthTest, GirthScalesTheDistanceFromTheBonesOnly) {
  BodyDimensions dims;
  dims.ankles = true;
  const KinematicSkeleton skeleton(dims);
  const SkinnedMesh mesh = GenerateSkinnedMesh(skeleton);
  SkinnedMesh broad = mesh;
  std::vector<std::string> link_names;
  for (const LinkInfo& l : skeleton.links()) link_names.push_back(l.name);
  ApplyGirth(1.25, link_names, &broad);
  int checked = 0;
  for (size_t v = 0; v < mesh.mesh.vertices.size(); ++v) {
    // Vertices that follow one bone only: their offset from its axis grows by exactly 1.25,
    // except on the head, which keeps its size.
    if (mesh.weights[v].size() != 1) continue;
    const SkinBone& b = mesh.bones[mesh.weights[v][0].first];
    if (b.name == "head") {
      EXPECT_EQ(broad.mesh.vertices[v], mesh.mesh.vertices[v]);
      continue;
    }
    const Eigen::Vector3d u = (b.tail - b.head).normalized();
    const Eigen::Vector3d r0 = mesh.mesh.vertices[v].cast<double>() - b.head;
    const Eigen::Vector3d r1 = broad.mesh.vertices[v].cast<double>() - b.head;
    EXPECT_NEAR(r1.dot(u), r0.dot(u), 1e-3);
    EXPECT_NEAR((r1 - r1.dot(u) * u).norm(), 1.25 * (r0 - r0.dot(u) * u).norm(), 1e-3);
    ++checked;
  }
  EXPECT_GT(checked, 100);
  for (size_t b = 0; b < mesh.bones.size(); ++b) {
    EXPECT_EQ(broad.bones[b].head, mesh.bones[b].head);
    EXPECT_EQ(broad.bones[b].tail, mesh.bones[b].tail);
  }
}

TEST(SynthTest, CamerasRingTheCaptureVolume) {
  SynthOptions o;
  const std::vector<Camera> cameras = SynthCameras(o);
  ASSERT_EQ(cameras.size(), 4u);
  for (size_t i = 0; i < cameras.size(); ++i) {
    const Camera& cam = cameras[i];
    SCOPED_TRACE(cam.name);
    EXPECT_EQ(cam.name, "C" + std::to_string(i + 1));
    EXPECT_EQ(cam.width, 656);
    EXPECT_DOUBLE_EQ(cam.fc.x(), 620.0);
    const Eigen::Vector3d center = cam.Center();
    EXPECT_NEAR(std::hypot(center.x(), center.y()), 4500.0, 1e-6);
    EXPECT_NEAR(center.z(), 1600.0, 1e-6);
    // No camera looks along a world axis.
    const double azimuth = std::atan2(center.y(), center.x()) * 180 / M_PI;
    EXPECT_GT(std::abs(std::remainder(azimuth, 90.0)), 10.0);
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.Project(Eigen::Vector3d(0, 0, 1000), &uv));
    EXPECT_LT((uv - cam.cc).norm(), 1e-6);
    // The whole walk circle, from the floor to above the head, is in view.
    for (int k = 0; k < 36; ++k) {
      const double a = 2 * M_PI * k / 36;
      for (double z : {0.0, 1750.0}) {
        ASSERT_TRUE(cam.Project(Eigen::Vector3d(1400 * std::cos(a), 1400 * std::sin(a), z), &uv));
        EXPECT_TRUE(cam.Inside(uv)) << "azimuth " << k * 10 << ", z " << z;
      }
    }
  }
  o.width = 328;
  o.height = 245;
  EXPECT_DOUBLE_EQ(SynthCameras(o)[0].fc.x(), 310.0);
}

TEST(SynthTest, ShadowsOnlyDarkenTheFloorAroundThePerson) {
  const auto model = MakeConeBody();
  TempDir dir("shadows");
  SynthOptions o = SmallOptions("walk");
  o.frames = 1;
  o.noise_sigma = 0;  // so that the two renderings differ by the shadow alone
  Synthesize(*model, o, dir.Sub("with"), {});
  o.shadows = false;
  Synthesize(*model, o, dir.Sub("without"), {});
  SequenceReader with(dir.Sub("with")), without(dir.Sub("without"));
  int darker_total = 0;
  for (int c = 0; c < 4; ++c) {
    EXPECT_TRUE(SameImages(with.Background(c), without.Background(c)));
    cv::Mat a, b;
    with.Image(0, c).convertTo(a, CV_32FC3);
    without.Image(0, c).convertTo(b, CV_32FC3);
    cv::Mat darker, brighter;
    cv::transform(b - a, darker, cv::Matx13f(1, 1, 1));
    cv::transform(a - b, brighter, cv::Matx13f(1, 1, 1));
    darker_total += cv::countNonZero(darker > 24);
    EXPECT_EQ(cv::countNonZero(brighter > 0), 0);
  }
  EXPECT_GT(darker_total, 400);
}

// The light options reach the rendering: more ambient light brightens the empty room, a
// stronger shadow darkens the floor more, and another direction casts the shadow elsewhere.
TEST(SynthTest, LightingOptionsChangeTheShading) {
  const auto model = MakeConeBody();
  TempDir dir("light");
  SynthOptions o = SmallOptions("walk");
  o.frames = 1;
  o.cameras = 2;
  o.noise_sigma = 0;
  auto render = [&](const std::string& name, const SynthOptions& options) {
    Synthesize(*model, options, dir.Sub(name), {});
    return SequenceReader(dir.Sub(name));
  };
  SynthOptions bright = o, strong = o, turned = o, flat = o;
  bright.light.ambient = 0.8;
  strong.light.shadow = 0.6;
  turned.light.direction = Eigen::Vector3d(-0.5, 0.35, 1.0);
  flat.shadows = false;
  const SequenceReader base = render("base", o), b = render("bright", bright),
                       s = render("strong", strong), t = render("turned", turned),
                       none = render("flat", flat);
  auto shadow = [&](const SequenceReader& r, int c) {  // pixels darkened by the shadow
    cv::Mat a, d, sum;
    r.Image(0, c).convertTo(a, CV_32FC3);
    none.Image(0, c).convertTo(d, CV_32FC3);
    cv::transform(d - a, sum, cv::Matx13f(1, 1, 1));
    return cv::Mat(sum > 24);
  };
  for (int c = 0; c < 2; ++c) {
    EXPECT_GT(cv::mean(b.Background(c))[1], cv::mean(base.Background(c))[1] + 10) << c;
    EXPECT_GT(cv::countNonZero(shadow(s, c)), cv::countNonZero(shadow(base, c))) << c;
    cv::Mat moved;
    cv::bitwise_xor(shadow(t, c), shadow(base, c), moved);
    EXPECT_GT(cv::countNonZero(moved), 100) << c;
  }
}

}  // namespace
}  // namespace mocap

namespace mocap {
namespace {

// Real motion capture drives the rendered skinned body: every clip endpoint (the ground truth)
// projects inside the rendered person, the top of the head on the rendered head's top, and the
// fitted ground-truth states reproduce the clip's joints up to the model mismatch (rigid torso vs a
// bending spine).
void CheckMocapSequence(const std::string& bvh, double unit_mm, const std::string& mesh_file) {
  const auto model = MakeConeBody();
  TempDir dir("mocap");
  SynthOptions o = SmallOptions("walk");
  o.frames = 4;
  o.shadows = false;
  o.mocap = {{"file", bvh}, {"unit_mm", unit_mm}, {"first_frame", 300}, {"ankles", true}};
  if (!mesh_file.empty()) o.mesh = {{"file", mesh_file}};
  Synthesize(*model, o, dir.Sub("seq"), nullptr);
  SequenceReader reader(dir.Sub("seq"));
  ASSERT_EQ(reader.states().size(), 4u);
  EXPECT_EQ(reader.states()[0].size(), 27);
  const nlohmann::json& extra = reader.header().extra;
  ASSERT_TRUE(extra.contains("subject_dimensions"));
  EXPECT_LT(extra["ik"]["rms_mm_mean"].get<double>(), 40.0);
  const cv::Mat tolerance = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));
  for (int c = 0; c < 4; ++c) {
    const cv::Mat background = reader.Background(c);
    for (int f = 0; f < 4; ++f) {
      SCOPED_TRACE("camera " + std::to_string(c) + ", frame " + std::to_string(f));
      cv::Mat dilated, loose;
      const cv::Mat mask = ForegroundMask(reader.Image(f, c), background);
      cv::dilate(mask, dilated, tolerance);
      // The head top: 5 px of slack (about 50 mm here): dark hair before a dark background is
      // partly lost to the background subtraction, and the top lies between the coarse mesh's
      // vertices.
      cv::dilate(mask, loose, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(11, 11)));
      EXPECT_GT(cv::countNonZero(dilated), 500);
      auto inside = [](const cv::Mat& m, const Eigen::Vector2d& uv) {
        const int x = static_cast<int>(std::lround(uv.x())),
                  y = static_cast<int>(std::lround(uv.y()));
        return x >= 0 && y >= 0 && x < m.cols && y < m.rows && m.at<uint8_t>(y, x) != 0;
      };
      Eigen::Vector2d neck;
      ASSERT_TRUE(reader.cameras()[c].Project(reader.endpoints()[f].col(kHeadProximal), &neck));
      for (int e = 0; e < kNumEndpoints; ++e) {
        Eigen::Vector2d uv;
        ASSERT_TRUE(reader.cameras()[c].Project(reader.endpoints()[f].col(e), &uv));
        ASSERT_TRUE(reader.cameras()[c].Inside(uv)) << EndpointName(e);
        EXPECT_TRUE(inside(e == kHeadDistal ? loose : dilated, uv)) << EndpointName(e);
        if (e == kHeadDistal) {
          // And on the rendered head's top, not inside the head: 3 px further out is background
          // (the clip's Head_End lies 6-7 px inside the head on the CMU walk).
          EXPECT_FALSE(inside(mask, uv + 3.0 * (uv - neck).normalized()))
              << "head top below the rendered head's";
        }
      }
    }
  }
}

const char* kBoxing = "/usr/share/assimp/models/BVH/Boxing_Toes.bvh";

TEST(SynthMocap, BoxingClipDrivesAGeneratedSkinnedBody) {
  if (!fs::exists(kBoxing))
    GTEST_SKIP() << kBoxing << " not found (Debian package assimp-testmodels)";
  CheckMocapSequence(kBoxing, 10.0, "");
}

TEST(SynthMocap, BoxingClipDrivesTheMakeHumanMesh) {
  const std::string mesh = testing::SharedFile("makehuman-male/mesh.obj");
  if (!fs::exists(kBoxing))
    GTEST_SKIP() << kBoxing << " not found (Debian package assimp-testmodels)";
  if (mesh.empty()) GTEST_SKIP() << "makehuman-male/mesh.obj not found (shared test data absent)";
  CheckMocapSequence(kBoxing, 10.0, mesh);
}

TEST(SynthMocap, CmuWalkDrivesTheMakeHumanMesh) {
  const std::string mesh = testing::SharedFile("makehuman-male/mesh.obj");
  const std::string walk = testing::SharedFile("cmu-walk/12_03_walk.bvh");
  if (mesh.empty() || walk.empty()) GTEST_SKIP() << "shared test data absent";
  CheckMocapSequence(walk, kCmuUnitMm, mesh);
}

TEST(SynthMocap, ClipTooShortIsAClearError) {
  if (!fs::exists(kBoxing)) GTEST_SKIP() << kBoxing << " not found";
  const auto model = MakeConeBody();
  TempDir dir("mocap_short");
  SynthOptions o = SmallOptions("walk");
  o.frames = 4;
  o.mocap = {{"file", kBoxing}, {"unit_mm", 10.0}, {"first_frame", 3066}};
  try {
    Synthesize(*model, o, dir.Sub("seq"), nullptr);
    FAIL() << "expected an error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("Boxing_Toes.bvh"), std::string::npos) << e.what();
  }
}

// A tiny clean rendering of a clip for the ground-truth comparisons: one camera, no noise.
SynthOptions ClipOptions(const std::string& bvh, double unit_mm, int first, int frames) {
  SynthOptions o = SmallOptions("walk");
  o.frames = frames;
  o.cameras = 1;
  o.width = 160;
  o.height = 120;
  o.shadows = false;
  o.noise_sigma = 0;
  o.mocap = {{"file", bvh}, {"unit_mm", unit_mm}, {"first_frame", first}, {"ankles", true}};
  return o;
}

// Played at twice the speed, a clip's frame k is the normal clip's frame 2k: Boxing_Toes is
// 100 Hz, so at 60 Hz the frames lie between the clip's (slerped) at both speeds. The sequences
// are centred separately, so the endpoints are compared relative to each one's first frame.
TEST(SynthMocap, TwiceTheSpeedShowsEveryOtherFrame) {
  if (!fs::exists(kBoxing)) GTEST_SKIP() << kBoxing << " not found";
  const auto model = MakeConeBody();
  TempDir dir("mocap_speed");
  const SynthOptions normal = ClipOptions(kBoxing, 10.0, 526, 9);
  SynthOptions fast = ClipOptions(kBoxing, 10.0, 526, 5);
  fast.mocap["speed"] = 2.0;
  Synthesize(*model, normal, dir.Sub("normal"), nullptr);
  Synthesize(*model, fast, dir.Sub("fast"), nullptr);
  SequenceReader a(dir.Sub("normal")), b(dir.Sub("fast"));
  ASSERT_EQ(b.endpoints().size(), 5u);
  EXPECT_EQ(b.header().extra["mocap"]["speed"], 2.0);  // the provenance says how it was played
  double moved_fast = 0, moved_normal = 0;
  for (int k = 0; k < 5; ++k) {
    SCOPED_TRACE("frame " + std::to_string(k));
    const Endpoints ea = a.endpoints()[2 * k].colwise() - a.endpoints()[0].col(kTorsoDistal);
    const Endpoints eb = b.endpoints()[k].colwise() - b.endpoints()[0].col(kTorsoDistal);
    EXPECT_LT((ea - eb).cwiseAbs().maxCoeff(), 1e-3);  // mm
    if (k > 0) {
      moved_fast += (b.endpoints()[k] - b.endpoints()[k - 1]).colwise().norm().mean();
      moved_normal += (a.endpoints()[k] - a.endpoints()[k - 1]).colwise().norm().mean();
    }
  }
  // The punches: about twice the displacement per frame (not exactly: the motion is not uniform).
  EXPECT_GT(moved_fast, 1.5 * moved_normal);
  // Fractional speeds interpolate: frame 1 at speed 1.5 lies between the normal frames 1 and 2.
  SynthOptions between = ClipOptions(kBoxing, 10.0, 526, 2);
  between.mocap["speed"] = 1.5;
  Synthesize(*model, between, dir.Sub("between"), nullptr);
  SequenceReader c(dir.Sub("between"));
  const Eigen::Vector3d w1 = a.endpoints()[1].col(kLeftLowerArmDistal),
                        w2 = a.endpoints()[2].col(kLeftLowerArmDistal),
                        w = c.endpoints()[1].col(kLeftLowerArmDistal) -
                            c.endpoints()[0].col(kTorsoDistal) + a.endpoints()[0].col(kTorsoDistal);
  EXPECT_GT((w - w1).norm(), 0.1);
  EXPECT_GT((w - w2).norm(), 0.1);
  EXPECT_LT((w - w1).norm() + (w - w2).norm(), 1.5 * (w2 - w1).norm());  // the arc of a slerp
}

TEST(SynthMocap, SpeedBeyondTheClipIsAClearError) {
  if (!fs::exists(kBoxing)) GTEST_SKIP() << kBoxing << " not found";
  const auto model = MakeConeBody();
  TempDir dir("mocap_speed_short");
  // 3069 frames at 100 Hz from frame 3000: 40 frames at 60 Hz fit, at speed 2 they do not.
  SynthOptions o = ClipOptions(kBoxing, 10.0, 3000, 30);
  o.mocap["speed"] = 2.0;
  try {
    Synthesize(*model, o, dir.Sub("seq"), nullptr);
    FAIL() << "expected an error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("at speed 2"), std::string::npos) << e.what();
  }
}

// A broader rendered subject over the same skeleton: the ground truth and the fitted limb lengths
// (which the tracking model is built from, SubjectModelOptions) stay, the rendered person grows.
void CheckGirth(const std::string& mesh_file) {
  const auto model = MakeConeBody();
  TempDir dir("mocap_girth");
  SynthOptions o = ClipOptions(kBoxing, 10.0, 300, 2);
  o.width = 328;
  o.height = 245;
  if (!mesh_file.empty()) o.mesh = {{"file", mesh_file}};
  Synthesize(*model, o, dir.Sub("normal"), nullptr);
  o.mesh["girth"] = 1.25;
  Synthesize(*model, o, dir.Sub("broad"), nullptr);
  SequenceReader a(dir.Sub("normal")), b(dir.Sub("broad"));
  EXPECT_EQ(b.header().extra["mesh"]["girth"], 1.25);
  for (int f = 0; f < 2; ++f) {
    for (int e = 0; e < kNumEndpoints; ++e) {
      EXPECT_LT((a.endpoints()[f].col(e) - b.endpoints()[f].col(e)).norm(), 1e-6)
          << EndpointName(e);
    }
  }
  const Json& da = a.header().extra["subject_dimensions"];
  const Json& db = b.header().extra["subject_dimensions"];
  for (auto it = da.begin(); it != da.end(); ++it) {
    if (it.value().is_number()) {
      EXPECT_NEAR(it.value().get<double>(), db[it.key()].get<double>(), 1e-6) << it.key();
    }
  }
  // The silhouette: the limbs and the trunk wider by the girth, as long as before. The head keeps
  // its size and the limbs overlap, so the area grows by less than 1.25 (1.13 in one 328 px view
  // of the generated body and of the MakeHuman mesh when this was written); 1.0 without girth.
  for (int f = 0; f < 2; ++f) {
    const double area_a = cv::countNonZero(ForegroundMask(a.Image(f, 0), a.Background(0)));
    const double area_b = cv::countNonZero(ForegroundMask(b.Image(f, 0), b.Background(0)));
    EXPECT_GT(area_a, 500);
    EXPECT_GT(area_b / area_a, 1.06) << "frame " << f;
    EXPECT_LT(area_b / area_a, 1.3) << "frame " << f;
  }
}

TEST(SynthMocap, GirthBroadensAGeneratedBodyNotItsSkeleton) {
  if (!fs::exists(kBoxing)) GTEST_SKIP() << kBoxing << " not found";
  CheckGirth("");
}

TEST(SynthMocap, GirthBroadensTheMakeHumanMeshNotItsSkeleton) {
  const std::string mesh = testing::SharedFile("makehuman-male/mesh.obj");
  if (!fs::exists(kBoxing)) GTEST_SKIP() << kBoxing << " not found";
  if (mesh.empty()) GTEST_SKIP() << "makehuman-male/mesh.obj not found (shared test data absent)";
  CheckGirth(mesh);
}

}  // namespace
}  // namespace mocap

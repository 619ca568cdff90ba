#include "mocap/initialization.h"

#include <gtest/gtest.h>

#include <cmath>

#include "mocap/image_fit.h"
#include "mocap/render.h"
#include "mocap/skeleton.h"
#include "test_errors.h"

// The cone body plugin is compiled into this test; this is its exported factory (plugin.h).
extern "C" mocap::BodyModel* mocap_create_BodyModel(const mocap::ConfigNode& options);

namespace mocap {
namespace {

std::unique_ptr<BodyModel> MakeConeBody(const Json& options = Json::object()) {
  return std::unique_ptr<BodyModel>(mocap_create_BodyModel(ConfigNode(options, "/model/options")));
}

using testing::ErrorOf;

// Four cameras on a 4 m circle round (1000, -500), 1.6 m up, looking at the rig's centre.
std::vector<Camera> Rig() {
  std::vector<Camera> cams;
  const Eigen::Vector3d centre(1000, -500, 0);
  for (int k = 0; k < 4; ++k) {
    const double a = 0.3 + k * M_PI / 2;
    cams.push_back(
        MakeLookAtCamera("C" + std::to_string(k + 1),
                         centre + Eigen::Vector3d(4000 * std::cos(a), 4000 * std::sin(a), 1600),
                         centre + Eigen::Vector3d(0, 0, 900), {0, 0, 1}, 656, 490, 550));
  }
  return cams;
}

// The model's silhouettes: 255 where its posed surface is drawn.
std::vector<cv::Mat> Silhouettes(const BodyModel& model, const State& x,
                                 const std::vector<Camera>& cams) {
  Mesh mesh;
  model.PoseMesh(x, &mesh);
  std::vector<cv::Mat> out;
  for (const Camera& c : cams) {
    const RenderBuffers r = RasterizeMesh(mesh, c, RasterOptions{});
    cv::Mat m = r.depth < INFINITY;
    out.push_back(m);
  }
  return out;
}

TEST(StartOptions, ReadsTheBlockAndNamesTheBadValue) {
  const Json none;
  EXPECT_EQ(ReadStartOptions(ConfigNode(none, "/start")).method, StartMethod::kTruth);
  const Json pose = {{"pose", {{"torso", {0, 0, 900, 0, 0, 0}}}}};
  EXPECT_EQ(ReadStartOptions(ConfigNode(pose, "/start")).method, StartMethod::kPose);
  const Json automatic = {{"method", "auto"}, {"auto", {{"templates", {"seated"}}, {"frames", 2}}}};
  const StartOptions a = ReadStartOptions(ConfigNode(automatic, "/start"));
  EXPECT_EQ(a.method, StartMethod::kAuto);
  EXPECT_TRUE(a.method_given);
  EXPECT_EQ(a.automatic.templates, std::vector<std::string>{"seated"});
  EXPECT_EQ(a.automatic.frames, 2);

  const Json bad_method = {{"method", "guess"}};
  EXPECT_NE(
      ErrorOf([&] { ReadStartOptions(ConfigNode(bad_method, "/start")); }).find("/start/method"),
      std::string::npos);
  const Json no_pose = {{"method", "pose"}};
  EXPECT_NE(ErrorOf([&] { ReadStartOptions(ConfigNode(no_pose, "/start")); }).find("/start/pose"),
            std::string::npos);
  const Json bad_template = {{"method", "auto"}, {"auto", {{"templates", {"standing", "lying"}}}}};
  const std::string e = ErrorOf([&] { ReadStartOptions(ConfigNode(bad_template, "/start")); });
  EXPECT_NE(e.find("/start/auto/templates/1"), std::string::npos) << e;
  EXPECT_NE(e.find("seated"), std::string::npos) << e;
  const Json typo = {{"auto", {{"voxel", 10}}}};
  EXPECT_NE(ErrorOf([&] {
              ReadStartOptions(ConfigNode(typo, "/start"));
            }).find("/start/auto/voxel: unknown key"),
            std::string::npos);
}

TEST(StateFromNamedLinks, TakesDegreesAndMillimetresOverTheDefaultPose) {
  const auto model = MakeConeBody();
  const Json links = {{"torso", {100, -200, 950, 90, 0, 0}}, {"left_lower_leg", {45}}};
  const State x = StateFromNamedLinks(links, *model, "/start/pose");
  const State d = model->DefaultPose();
  EXPECT_DOUBLE_EQ(x[0], 100);
  EXPECT_DOUBLE_EQ(x[2], 950);
  EXPECT_NEAR(x[3], M_PI / 2, 1e-12);
  const LinkInfo& knee = model->links()[model->LinkIndex("left_lower_leg")];
  EXPECT_NEAR(x[knee.dof_offset], M_PI / 4, 1e-12);
  const LinkInfo& head = model->links()[model->LinkIndex("head")];
  EXPECT_EQ(x[head.dof_offset + 1], d[head.dof_offset + 1]);  // unnamed links keep the default

  const Json unknown = {{"tail", {1}}};
  std::string e = ErrorOf([&] { StateFromNamedLinks(unknown, *model, "/start/pose"); });
  EXPECT_NE(e.find("/start/pose/tail"), std::string::npos) << e;
  EXPECT_NE(e.find("left_upper_arm"), std::string::npos) << e;  // the links are listed
  const Json count = {{"head", {1, 2}}};
  e = ErrorOf([&] { StateFromNamedLinks(count, *model, "/start/pose"); });
  EXPECT_NE(e.find("/start/pose/head: expected 3 numbers"), std::string::npos) << e;
}

TEST(PostureTemplate, EveryTemplateStandsOnTheFloor) {
  const auto model = MakeConeBody();
  double standing_z = 0, seated_z = 0;
  for (const std::string& name : kPostureTemplates) {
    const State x = PostureTemplate(*model, name);
    Mesh mesh;
    model->PoseMesh(x, &mesh);
    double lowest = INFINITY;
    for (const auto& v : mesh.vertices) lowest = std::min(lowest, static_cast<double>(v.z()));
    EXPECT_NEAR(lowest, 0.0, 1e-3) << name;
    if (name == "standing") standing_z = x[2];
    if (name == "seated") seated_z = x[2];
  }
  EXPECT_LT(seated_z, standing_z - 300);  // thighs horizontal: the pelvis at knee height
  EXPECT_THROW(PostureTemplate(*model, "lying"), std::invalid_argument);
}

TEST(VisualHull, FindsThePersonsPositionHeightAndHeading) {
  const std::vector<Camera> cams = Rig();
  // A body 8 % taller than the model's default, standing at (1300, -300) facing 40 degrees.
  Json big = BodyDimensions{}.MeasuredToJson();
  for (auto& v : big) v = v.get<double>() * 1.08;
  const auto subject = MakeConeBody(big);
  State x = PostureTemplate(*subject, "standing");
  x[0] = 1300;
  x[1] = -300;
  const double heading = 40 * M_PI / 180;
  x[3] = heading;
  AutoStartOptions o;
  const VisualHull hull = CarveVisualHull(cams, Silhouettes(*subject, x, cams), o);
  ASSERT_GT(hull.voxels.size(), 500u);
  const SubjectEstimate e = EstimateSubject(std::vector<VisualHull>{hull}, "test");
  EXPECT_NEAR(e.position.x(), 1300, 40);
  EXPECT_NEAR(e.position.y(), -300, 40);
  EXPECT_NEAR(e.height_mm, StandingHeight(*subject), 0.01 * StandingHeight(*subject));
  EXPECT_NEAR(e.floor_mm, 0, 15);
  ASSERT_GE(e.headings.size(), 2u);
  // The person faces one of the normals of the shoulders' axis: one of the first two candidates.
  // Four views carve a cross-section whose sides follow the viewing directions, which pulls the
  // axis towards them (17 degrees here); the likelihood's search takes it from there.
  const auto off = [&](double a) { return std::abs(std::remainder(a - heading, 2 * M_PI)); };
  EXPECT_LT(std::min(off(e.headings[0]), off(e.headings[1])), 25 * M_PI / 180)
      << e.headings[0] << " " << e.headings[1];

  // The default model scaled to the hull's height has the subject's lengths.
  const auto model = MakeConeBody();
  std::string why;
  const Json scaled = ScaledDimensionOptions(Json::object(), *model, e.height_mm, &why);
  EXPECT_NEAR(scaled["torso_length"].get<double>(), big["torso_length"].get<double>(),
              0.015 * big["torso_length"].get<double>())
      << why;
  // Lengths given in the options are kept.
  const Json given = {{"upper_leg_length", 400}};
  EXPECT_EQ(ScaledDimensionOptions(given, *model, e.height_mm, &why), given);
  EXPECT_NE(why.find("upper_leg_length"), std::string::npos);
}

TEST(VisualHull, AnEmptyViewIsAClearError) {
  const std::vector<Camera> cams = Rig();
  std::vector<cv::Mat> empty;
  for (const Camera& c : cams) empty.push_back(cv::Mat::zeros(c.height, c.width, CV_8U));
  const VisualHull hull = CarveVisualHull(cams, empty, AutoStartOptions{});
  EXPECT_TRUE(hull.voxels.empty());
  const std::string e =
      ErrorOf([&] { EstimateSubject(std::vector<VisualHull>{hull}, "SEQ (from frame 7)"); });
  EXPECT_NE(e.find("SEQ (from frame 7)"), std::string::npos) << e;
  EXPECT_NE(e.find("floor"), std::string::npos) << e;
}

TEST(SilhouetteOverlap, IsHighForTheTruePoseAndFallsWhenItMoves) {
  const std::vector<Camera> cams = Rig();
  const auto model = MakeConeBody();
  State x = PostureTemplate(*model, "walking");
  x[0] = 1000;
  x[1] = -500;
  const std::vector<cv::Mat> fg = Silhouettes(*model, x, cams);
  const std::vector<double> same = SilhouetteOverlap(*model, x, cams, fg);
  ASSERT_EQ(same.size(), cams.size());
  for (double o : same) EXPECT_GT(o, 0.9);
  State moved = x;
  moved[0] += 150;
  for (double o : SilhouetteOverlap(*model, moved, cams, fg)) EXPECT_LT(o, 0.8);
}

}  // namespace
}  // namespace mocap

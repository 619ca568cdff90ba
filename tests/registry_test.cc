#include <gtest/gtest.h>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/search.h"
#include "test_util.h"

namespace mocap {
namespace {

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(PluginRegistry, FindsEveryPluginOfTheBuild) {
  auto registry = testing::BuildTreeRegistry();
  for (const auto& [kind, name] : std::vector<std::pair<std::string, std::string>>{
           {"model", "cone_body"}, {"likelihood", "ocm"}, {"search", "isa"}, {"search", "apf"},
           {"search", "hd_isa"}, {"search", "hd_apf"}, {"search", "partitioned"},
           {"search", "ceres_refine"}}) {
    const PluginRecord* r = registry->Find(kind, name);
    ASSERT_NE(r, nullptr) << kind << " " << name;
    EXPECT_NE(r->file.find(".so"), std::string::npos);
  }
}

TEST(PluginRegistry, EveryPluginConstructsWithDefaults) {
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  for (const auto& p : registry->plugins()) {
    const ConfigNode node(empty, "/options");
    if (p.kind == "model") {
      auto m = registry->CreateModel(p.name, node, "/type");
      EXPECT_GT(m->StateSize(), 0);
      EXPECT_FALSE(m->RestMesh().triangles.empty());
    } else if (p.kind == "likelihood") {
      EXPECT_NE(registry->CreateLikelihood(p.name, node, "/type"), nullptr);
    } else {
      auto stage = registry->CreateSearch(p.name, node, "/type");
      auto model = registry->CreateModel("cone_body", node, "/type");
      stage->Configure(*model, {true, static_cast<int>(model->links().size())});
      EXPECT_GT(stage->SamplesPerFrame(), 0);
    }
  }
}

TEST(PluginRegistry, RefusesAPluginOfAnotherAbiVersion) {
  PluginRegistry registry;
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_fixtures/broken_abi";
  const std::string msg = ErrorOf([&] { registry.AddDirectory(dir); });
  EXPECT_NE(msg.find("mocap_model_broken_abi.so"), std::string::npos) << msg;
  EXPECT_NE(msg.find("plugin ABI version " + std::to_string(MOCAP_PLUGIN_ABI_VERSION + 1)),
            std::string::npos) << msg;
  EXPECT_NE(msg.find("expects " + std::to_string(MOCAP_PLUGIN_ABI_VERSION)), std::string::npos) << msg;
  EXPECT_EQ(registry.Find("model", "broken_abi"), nullptr);
}

TEST(PluginRegistry, RefusesTwoPluginsOfOneName) {
  PluginRegistry registry;
  registry.AddDirectory(MOCAP_PLUGIN_DIR);
  const std::string msg = ErrorOf(
      [&] { registry.AddDirectory(std::string(MOCAP_BINARY_DIR) + "/test_fixtures/duplicate"); });
  EXPECT_NE(msg.find("defined twice"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mocap_model_cone_body.so"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mocap_model_duplicate.so"), std::string::npos) << msg;
}

TEST(PluginRegistry, UnknownPluginNamesThePathAndTheChoices) {
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  const std::string msg =
      ErrorOf([&] { registry->CreateSearch("annealing", ConfigNode(empty, "/search/0/options"), "/search/0/type"); });
  EXPECT_EQ(msg.rfind("/search/0/type: unknown search plugin \"annealing\"", 0), 0u) << msg;
  EXPECT_NE(msg.find("hd_isa"), std::string::npos) << msg;
}

TEST(PluginRegistry, PluginOptionErrorsNameTheirPath) {
  auto registry = testing::BuildTreeRegistry();
  const Json bad = Json::parse(R"({"layers": 0})");
  const std::string msg =
      ErrorOf([&] { registry->CreateSearch("isa", ConfigNode(bad, "/search/0/options"), "/search/0/type"); });
  EXPECT_EQ(msg, "/search/0/options/layers: must be >= 1, got 0");
}

TEST(PluginRegistry, ObjectsOutliveTheirRegistry) {
  std::shared_ptr<BodyModel> model;
  {
    auto registry = testing::BuildTreeRegistry();
    const Json empty = Json::object();
    model = registry->CreateModel("cone_body", ConfigNode(empty, "/model/options"), "/model/type");
  }  // the registry, and its handles on the libraries, are gone
  // Calling virtual functions whose code lives in the plugin still works.
  const State x = model->DefaultPose();
  const Endpoints e = model->ComputeEndpoints(x);
  EXPECT_GT(e(2, kHeadDistal), e(2, kTorsoDistal));
  Mesh mesh;
  model->PoseMesh(x, &mesh);
  EXPECT_EQ(mesh.vertices.size(), model->RestMesh().vertices.size());
  model.reset();  // unloads the library last
}

}  // namespace
}  // namespace mocap

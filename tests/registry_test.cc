#include <dlfcn.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/search.h"
#include "test_util.h"

namespace mocap {
namespace {

using testing::ErrorOf;

// The library file that defines the dynamic type of a polymorphic object: dladdr on its vtable
// (Itanium ABI: the vptr is the object's first word for single inheritance). "" if unknown.
std::string DefiningLibrary(const void* object) {
  Dl_info info{};
  const void* vtable = *static_cast<const void* const*>(object);
  if (dladdr(vtable, &info) == 0 || info.dli_fname == nullptr) return "";
  std::error_code ec;
  const auto p = std::filesystem::weakly_canonical(info.dli_fname, ec);
  return ec ? std::string(info.dli_fname) : p.string();
}

// Whether `file` is mapped into the process (RTLD_NOLOAD opens nothing new).
bool IsMapped(const std::string& file) {
  void* handle = dlopen(file.c_str(), RTLD_LAZY | RTLD_NOLOAD);
  if (handle != nullptr) dlclose(handle);  // drop the reference RTLD_NOLOAD took
  return handle != nullptr;
}

std::string FixtureDir(const std::string& fixture) {
  return std::string(MOCAP_BINARY_DIR) + "/test_fixtures/" + fixture;
}

// Loads the fixture folder into a fresh registry, expects a refusal, and checks that the
// registry is left usable and without the refused plugin: the real plugins load afterwards.
// Returns the message.
std::string RefusalOf(const std::string& fixture) {
  PluginRegistry registry;
  const std::string msg = ErrorOf([&] { registry.AddDirectory(FixtureDir(fixture)); });
  EXPECT_TRUE(registry.plugins().empty()) << fixture << ": a refused library was recorded";
  registry.AddDirectory(MOCAP_PLUGIN_DIR);
  EXPECT_NE(registry.Find("model", "cone_body"), nullptr);
  return msg;
}

TEST(PluginRegistry, FindsEveryPluginOfTheBuild) {
  auto registry = testing::BuildTreeRegistry();
  for (const auto& [kind, name] :
       std::vector<std::pair<std::string, std::string>>{{"model", "cone_body"},
                                                        {"likelihood", "ocm"},
                                                        {"search", "isa"},
                                                        {"search", "apf"},
                                                        {"search", "hd_isa"},
                                                        {"search", "hd_apf"},
                                                        {"search", "partitioned"},
                                                        {"search", "ceres_refine"},
                                                        {"model", "skinned_mesh"},
                                                        {"likelihood", "silhouette"}}) {
    const PluginRecord* r = registry->Find(kind, name);
    ASSERT_NE(r, nullptr) << kind << " " << name;
    EXPECT_EQ(std::filesystem::path(r->file).filename(), "mocap_" + kind + "_" + name + ".so");
    EXPECT_EQ(r->kind, kind);
    EXPECT_FALSE(r->summary.empty()) << name;
  }
}

TEST(PluginRegistry, EveryPluginConstructsWithDefaults) {
  auto registry = testing::BuildTreeRegistry();
  const Json empty = Json::object();
  const Json no_decomposition = {{"decompose", false}};
  for (const auto& p : registry->plugins()) {
    const ConfigNode node(empty, "/options");
    // Every object is of a type its own library defines (not another plugin's, not the host's).
    if (p.kind == "model") {
      auto m = registry->CreateModel(p.name, node, "/type");
      EXPECT_EQ(DefiningLibrary(m.get()), p.file);
      EXPECT_GT(m->StateSize(), 0);
      EXPECT_FALSE(m->RestMesh().triangles.empty());
    } else if (p.kind == "likelihood") {
      // The factory never returns null (the registry throws instead): check what the defaults
      // mean. Every likelihood decomposes by default; those of the edge prior (Eqs. 4-9) not
      // when told so, the appearance term always (its points are each one link's).
      auto l = registry->CreateLikelihood(p.name, node, "/type");
      EXPECT_EQ(DefiningLibrary(l.get()), p.file);
      EXPECT_TRUE(l->decomposable()) << p.name;
      if (p.name == "appearance") continue;
      EXPECT_FALSE(
          registry->CreateLikelihood(p.name, ConfigNode(no_decomposition, "/options"), "/type")
              ->decomposable())
          << p.name;
    } else {
      auto s = registry->CreateSearch(p.name, node, "/type");
      EXPECT_EQ(DefiningLibrary(s.get()), p.file);
      auto model = registry->CreateModel("cone_body", node, "/type");
      s->Configure(*model, {true, static_cast<int>(model->links().size())});
      // limb_scan and flow score no poses by the likelihood: one leaves proposals for a later
      // stage, the other follows the images' motion.
      if (p.name == "limb_scan" || p.name == "flow") {
        EXPECT_EQ(s->SamplesPerFrame(), 0);
      } else {
        EXPECT_GT(s->SamplesPerFrame(), 0) << p.name;
      }
    }
  }
}

TEST(PluginRegistry, RefusesAPluginOfAnotherAbiVersion) {
  PluginRegistry registry;
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_fixtures/broken_abi";
  const std::string msg = ErrorOf([&] { registry.AddDirectory(dir); });
  EXPECT_NE(msg.find("mocap_model_broken_abi.so"), std::string::npos) << msg;
  EXPECT_NE(msg.find("plugin ABI version " + std::to_string(MOCAP_PLUGIN_ABI_VERSION + 1)),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find("expects " + std::to_string(MOCAP_PLUGIN_ABI_VERSION)), std::string::npos)
      << msg;
  EXPECT_EQ(registry.Find("model", "broken_abi"), nullptr);
}

TEST(PluginRegistry, RefusesAPluginInfoOfAnotherSize) {
  const std::string msg = RefusalOf("wrong_size");
  EXPECT_NE(msg.find("mocap_model_wrong_size.so: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("PluginInfo size " + std::to_string(sizeof(PluginInfo) + sizeof(void*))),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find("expects " + std::to_string(sizeof(PluginInfo))), std::string::npos) << msg;
}

TEST(PluginRegistry, RefusesALibraryWithoutTheInfoSymbol) {
  const std::string msg = RefusalOf("no_info");
  EXPECT_NE(msg.find("mocap_model_no_info.so: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("not a mocap plugin (no mocap_plugin_info symbol)"), std::string::npos) << msg;
}

TEST(PluginRegistry, RefusesAPluginWithoutTheFactoryOfItsKind) {
  // It exports mocap_create_BodyModel, the factory of another kind.
  const std::string msg = RefusalOf("no_factory");
  EXPECT_NE(msg.find("mocap_search_no_factory.so: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("search plugin lacks mocap_create_SearchStage"), std::string::npos) << msg;
}

TEST(PluginRegistry, RefusesAnUnknownKind) {
  const std::string msg = RefusalOf("unknown_kind");
  EXPECT_NE(msg.find("mocap_renderer_unknown_kind.so: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown plugin kind \"renderer\""), std::string::npos) << msg;
}

TEST(PluginRegistry, RefusesANullInfo) {
  const std::string msg = RefusalOf("null_info");
  EXPECT_NE(msg.find("mocap_model_null_info.so: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("mocap_plugin_info returned no PluginInfo"), std::string::npos) << msg;
}

TEST(PluginRegistry, RefusesAnInfoWithoutAName) {
  const std::string msg = RefusalOf("null_name");
  EXPECT_NE(msg.find("mocap_model_null_name.so: "), std::string::npos) << msg;
  EXPECT_NE(msg.find("PluginInfo without a name"), std::string::npos) << msg;
}

TEST(PluginRegistry, AFactoryThatReturnsNothingIsAnErrorNotANullObject) {
  PluginRegistry registry;
  registry.AddDirectory(FixtureDir("null_factory"));  // it passes every load-time check
  const PluginRecord* r = registry.Find("model", "null_factory");
  ASSERT_NE(r, nullptr);
  const Json empty = Json::object();
  const std::string msg = ErrorOf([&] {
    registry.CreateModel("null_factory", ConfigNode(empty, "/model/options"), "/model/type");
  });
  EXPECT_EQ(msg, r->file + ": mocap_create_BodyModel returned no object");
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
  const std::string msg = ErrorOf([&] {
    registry->CreateSearch("annealing", ConfigNode(empty, "/search/0/options"), "/search/0/type");
  });
  EXPECT_EQ(msg.rfind("/search/0/type: unknown search plugin \"annealing\"", 0), 0u) << msg;
  EXPECT_NE(msg.find("hd_isa"), std::string::npos) << msg;
}

TEST(PluginRegistry, PluginOptionErrorsNameTheirPath) {
  auto registry = testing::BuildTreeRegistry();
  const Json bad = Json::parse(R"({"layers": 0})");
  const std::string msg = ErrorOf([&] {
    registry->CreateSearch("isa", ConfigNode(bad, "/search/0/options"), "/search/0/type");
  });
  EXPECT_EQ(msg, "/search/0/options/layers: must be >= 1, got 0");
}

TEST(PluginRegistry, ObjectsOutliveTheirRegistry) {
  std::shared_ptr<BodyModel> model;
  std::string file;
  {
    auto registry = testing::BuildTreeRegistry();
    const Json empty = Json::object();
    model = registry->CreateModel("cone_body", ConfigNode(empty, "/model/options"), "/model/type");
    file = registry->Find("model", "cone_body")->file;
  }  // the registry, and its handles on the libraries, are gone
  // The library is still mapped (the object's deleter holds it, and accepted libraries are
  // never unmapped), and the object's code is the plugin's: ConeBodyModel is defined in it and
  // overrides PoseMesh and RestMesh (DefaultPose and ComputeEndpoints are the framework's
  // SkeletonBodyModel, so calling only those would prove nothing).
  ASSERT_TRUE(IsMapped(file)) << file << " was unmapped with its registry";
  ASSERT_EQ(DefiningLibrary(model.get()), file);
  const State x = model->DefaultPose();
  Mesh mesh;
  model->PoseMesh(x, &mesh);  // executes code inside mocap_model_cone_body.so
  ASSERT_EQ(mesh.vertices.size(), model->RestMesh().vertices.size());
  // The posed surface encloses the model's own endpoints: the head's top is at the mesh's top.
  const Endpoints e = model->ComputeEndpoints(x);
  float top = -1e9f;
  for (const auto& v : mesh.vertices) top = std::max(top, v.z());
  EXPECT_NEAR(top, e(2, kHeadDistal), 1.0);
  EXPECT_GT(e(2, kHeadDistal), e(2, kTorsoDistal));
  model.reset();
  // Accepted libraries stay mapped until the process ends (a TBB worker may still be leaving
  // a plugin's loop code when its last object goes; registry.cc).
  EXPECT_TRUE(IsMapped(file)) << file << " was unmapped with its last object";
}

}  // namespace
}  // namespace mocap

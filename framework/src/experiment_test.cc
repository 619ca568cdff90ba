#include "mocap/experiment.h"

#include <gtest/gtest.h>

namespace mocap {
namespace {

Json Manifest() {
  return Json::parse(R"({
    "name": "g", "seed": 10, "repeats": 2,
    "dataset": {"path": "a"},
    "model": {"type": "cone_body"}, "likelihood": {"type": "ocm"},
    "search": [{"type": "isa", "options": {"particles": 100}}],
    "grid": {"axes": [
      {"name": "seq", "variants": [{"label": "walk", "set": {"/dataset/path": "w"}},
                                   {"label": "box", "set": {"/dataset/path": "b"}}]},
      {"name": "", "variants": [{"label": "B", "set": {"/search/0/type": "isa"}},
                                {"label": "HD", "set": {"/search/0/type": "hd_isa"}}]},
      {"name": "p", "pointer": "/search/0/options/particles", "values": [200, 50]}]}
  })");
}

TEST(ExpandRuns, CartesianProductTimesRepeats) {
  const auto runs = ExpandRuns(Manifest());
  ASSERT_EQ(runs.size(), 2u * 2 * 2 * 2);
  EXPECT_EQ(runs[0].name, "walk_B_p200_r0");
  EXPECT_EQ(runs[1].name, "walk_B_p200_r1");
  EXPECT_EQ(runs[0].seed, 10u);
  EXPECT_EQ(runs[1].seed, 11u);
  // The dataset axis names the run but is not part of the configuration.
  EXPECT_EQ(runs[0].config, "B_p200");
  const RunSpec& last = runs.back();
  EXPECT_EQ(last.name, "box_HD_p50_r1");
  EXPECT_EQ(last.manifest["dataset"]["path"], "b");
  EXPECT_EQ(last.manifest["search"][0]["type"], "hd_isa");
  EXPECT_EQ(last.manifest["search"][0]["options"]["particles"], 50);
  EXPECT_FALSE(last.manifest.contains("grid"));
  for (size_t i = 0; i < runs.size(); ++i) EXPECT_EQ(runs[i].index, static_cast<int>(i));
}

TEST(ExpandRuns, ErrorsNameTheGridPath) {
  Json m = Manifest();
  m["grid"]["axes"][1]["variants"][0]["set"] = Json::object({{"/nothing/here", 1}});
  try {
    ExpandRuns(m);
    FAIL() << "expected an error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("/grid/axes/1: edit /nothing/here", 0), 0u) << e.what();
  }
  Json bad = Manifest();
  bad["repeats"] = 0;
  EXPECT_THROW(ExpandRuns(bad), ConfigError);
  Json unknown = Manifest();
  unknown["seeds"] = 3;
  try {
    ExpandRuns(unknown);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "/seeds: unknown key");
  }
}

}  // namespace
}  // namespace mocap

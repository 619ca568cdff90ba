#include "mocap/config.h"

#include <gtest/gtest.h>

namespace mocap {
namespace {

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigReader, RangeErrorNamesThePath) {
  const Json doc = Json::parse(R"({"search": [{"options": {"layers": 0}}]})");
  ConfigNode node(doc["search"][0]["options"], "/search/0/options");
  EXPECT_EQ(ErrorOf([&] {
              ConfigReader r(node);
              r.Int("layers", 10, 1, 100);
            }),
            "/search/0/options/layers: must be >= 1, got 0");
}

TEST(ConfigReader, UnknownKeyIsAnError) {
  const Json doc = Json::parse(R"({"sigma_px": 3, "sigam": 4})");
  ConfigNode node(doc, "/likelihood/options");
  EXPECT_EQ(ErrorOf([&] {
              ConfigReader r(node);
              r.Double("sigma_px", 1, 0, 10);
              r.Finish();
            }),
            "/likelihood/options/sigam: unknown key");
}

TEST(ConfigReader, WrongTypeAndChoice) {
  const Json doc = Json::parse(R"({"n": "ten", "mode": "fast", "flag": 1})");
  ConfigNode node(doc, "/x");
  EXPECT_EQ(ErrorOf([&] { ConfigReader(node).Int("n", 1, 0, 5); }),
            "/x/n: must be an integer, got \"ten\"");
  EXPECT_EQ(ErrorOf([&] {
              ConfigReader(node).Choice("mode", "a", {"a", "b"});
            }),
            "/x/mode: must be one of \"a\", \"b\", got \"fast\"");
  EXPECT_EQ(ErrorOf([&] { ConfigReader(node).Bool("flag", false); }),
            "/x/flag: must be true or false, got 1");
}

TEST(ConfigReader, DefaultsWhenAbsentAndNullBlock) {
  const Json null_doc;
  ConfigReader r(ConfigNode(null_doc, "/model/options"));
  EXPECT_EQ(r.Int("segments", 12, 4, 64), 12);
  EXPECT_DOUBLE_EQ(r.Double("x", 2.5, 0, 10), 2.5);
  EXPECT_NO_THROW(r.Finish());
}

TEST(ApplyOverride, EditsAndRejectsMissingParent) {
  Json doc = Json::parse(R"({"search": [{"options": {"particles": 100}}]})");
  ApplyOverride(&doc, "/search/0/options/particles=50");
  EXPECT_EQ(doc["search"][0]["options"]["particles"], 50);
  ApplyOverride(&doc, "/search/0/type=isa");  // not JSON: taken as a string
  EXPECT_EQ(doc["search"][0]["type"], "isa");
  EXPECT_NE(ErrorOf([&] { ApplyOverride(&doc, "/nothing/here=1"); }).find("/nothing/here"),
            std::string::npos);
}

}  // namespace
}  // namespace mocap

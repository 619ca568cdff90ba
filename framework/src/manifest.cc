// Manifests: reading, `--set` edits, the top-level schema and grid expansion.
#include "mocap/manifest.h"

#include <map>

#include "mocap/initialization.h"
#include "mocap/io.h"
#include "mocap/likelihood_sum.h"
#include "mocap/prediction.h"
#include "mocap/smoothing.h"
#include "mocap/tracker.h"

namespace mocap {

namespace {

std::string ValueLabel(const Json& v) {
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

// Validates the top level of a grid-free manifest (plugin blocks are checked by the plugins).
struct TopLevel {
  std::string name;
  std::uint64_t seed = 1;
  int repeats = 1;
};

TopLevel ReadTopLevel(const Json& m, bool allow_grid) {
  ConfigReader r(ConfigNode(m, ""));
  TopLevel t;
  t.name = r.String("name", "");
  if (t.name.empty()) throw ConfigError("/name", "missing key (a non-empty experiment name)");
  r.String("description", "");
  t.seed = static_cast<std::uint64_t>(r.Int("seed", 1, 0, 2147483647));
  t.repeats = r.Int("repeats", 1, 1, 1000);
  {
    ConfigReader d(r.Require("dataset"));
    // A HumanEva trial (humaneva.h) needs no sequence folder.
    const bool humaneva = d.Has("humaneva");
    if (d.String("path", "").empty() && !humaneva) {
      throw ConfigError("/dataset/path", "missing key");
    }
    d.Child("humaneva");
    d.Int("first_frame", 0, 0, 10000000);
    // Absent means every frame; zero frames would be a run with nothing scored (error 0 mm).
    d.Int("frames", 1, 1, 10000000);
    d.Child("synthesize");
    d.Finish();
  }
  for (const char* block : {"model", "likelihood"}) {
    ConfigReader b(r.Require(block));
    b.Require("type");
    if (!b.node().json()["type"].is_string()) {
      throw ConfigError(std::string("/") + block + "/type", "must be a string");
    }
    b.Child("options");
    if (std::string(block) == "likelihood" && b.Has("add")) ReadLikelihoodTerms(b.Child("add"));
    b.Finish();
  }
  const ConfigNode search = r.Require("search");
  if (!search.json().is_array() || search.json().empty()) {
    search.Fail("must be a non-empty array of search stages");
  }
  for (size_t i = 0; i < search.json().size(); ++i) {
    ConfigReader s(ConfigNode(search.json()[i], "/search/" + std::to_string(i)));
    s.Require("type");
    if (!s.node().json()["type"].is_string()) {
      throw ConfigError("/search/" + std::to_string(i) + "/type", "must be a string");
    }
    s.Child("options");
    s.Finish();
  }
  CreatePrediction(r.Child("prediction"));  // its own validation: type and options
  ReadRecoveryOptions(r.Child("recovery"));
  ReadStartOptions(r.Child("start"));  // the pose's links are checked against the model later
  ReadSmoothingOptions(r.Child("smoothing"));
  {
    ConfigReader o(r.Child("output"));
    o.String("dir", "");
    o.Int("overlays", 3, 0, 1000);
    o.Bool("truth_optimum", false);
    o.Finish();
  }
  if (allow_grid) r.Child("grid");
  r.Finish();
  return t;
}

}  // namespace

std::string SafeName(std::string s) {
  for (char& c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
  }
  // Never hidden (".", "..", and our private ".NAME.partial<PID>" folders start with a dot),
  // never empty.
  if (s.empty() || s[0] == '.') s = "_" + s;
  return s;
}

Json ParseManifestText(const std::string& text, const std::string& source_name,
                       const std::vector<std::string>& overrides) {
  Json m = ParseJson(text, source_name);
  if (!m.is_object()) throw std::runtime_error(source_name + ": a manifest must be a JSON object");
  for (const auto& o : overrides) ApplyOverride(&m, o);
  if (!overrides.empty()) m["overrides"] = overrides;
  // "overrides" records the edits (a resolved manifest read back has it); it is no setting.
  if (m.contains("overrides")) {
    Json settings = m;
    settings.erase("overrides");
    ReadTopLevel(settings, true);
  } else {
    ReadTopLevel(m, true);
  }
  return m;
}

Json LoadManifest(const std::string& path, const std::vector<std::string>& overrides) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const std::exception&) {
    throw std::runtime_error(path + ": cannot read manifest");
  }
  return ParseManifestText(text, path, overrides);
}

std::vector<RunSpec> ExpandRuns(const Json& manifest) {
  Json base = manifest;
  base.erase("grid");
  base.erase("overrides");
  // Each axis is a list of (label, edits).
  struct Point {
    std::string label;
    std::vector<std::pair<std::string, Json>> edits;
  };
  std::vector<std::vector<Point>> axes;
  if (manifest.contains("grid")) {
    ConfigReader g(ConfigNode(manifest["grid"], "/grid"));
    const ConfigNode axes_node = g.Require("axes");
    g.Finish();
    if (!axes_node.json().is_array()) axes_node.Fail("must be an array of axes");
    for (size_t a = 0; a < axes_node.json().size(); ++a) {
      const std::string ap = "/grid/axes/" + std::to_string(a);
      ConfigReader ar(ConfigNode(axes_node.json()[a], ap));
      const std::string name = ar.String("name", "");
      std::vector<Point> points;
      if (ar.Has("pointer")) {
        const std::string pointer = ar.String("pointer", "");
        const ConfigNode values = ar.Require("values");
        if (!values.json().is_array() || values.json().empty())
          values.Fail("must be a non-empty array");
        for (const auto& v : values.json()) {
          points.push_back({name + ValueLabel(v), {{pointer, v}}});
        }
      } else {
        const ConfigNode variants = ar.Require("variants");
        if (!variants.json().is_array() || variants.json().empty())
          variants.Fail("must be a non-empty array");
        for (size_t k = 0; k < variants.json().size(); ++k) {
          ConfigReader vr(
              ConfigNode(variants.json()[k], variants.pointer() + "/" + std::to_string(k)));
          Point p;
          p.label = vr.String("label", "");
          if (p.label.empty()) throw ConfigError(vr.node().ChildPointer("label"), "missing key");
          const ConfigNode set = vr.Require("set");
          if (!set.json().is_object()) set.Fail("must be an object {\"/json/pointer\": value}");
          for (auto it = set.json().begin(); it != set.json().end(); ++it) {
            p.edits.emplace_back(it.key(), it.value());
          }
          vr.Finish();
          points.push_back(p);
        }
      }
      ar.Finish();
      axes.push_back(points);
    }
  }
  const TopLevel top = ReadTopLevel(base, false);
  std::vector<RunSpec> runs;
  std::map<std::string, std::string> label_of_name;  // run folder name -> the labels behind it
  std::vector<size_t> idx(axes.size(), 0);
  while (true) {
    Json m = base;
    std::string config, label;
    for (size_t a = 0; a < axes.size(); ++a) {
      const Point& p = axes[a][idx[a]];
      label += (label.empty() ? "" : "_") + p.label;
      // An axis that edits the dataset picks the sequence; it is not part of the configuration
      // (the report lines configurations up across sequences).
      const bool dataset_axis = !p.edits.empty() && p.edits[0].first.rfind("/dataset", 0) == 0;
      if (!dataset_axis) config += (config.empty() ? "" : "_") + p.label;
      for (const auto& [pointer, value] : p.edits) {
        try {
          SetAtPointer(&m, pointer, value, "");
        } catch (const ConfigError& e) {
          // Blame the axis (where the user wrote the edit), then say what the edit met.
          throw ConfigError("/grid/axes/" + std::to_string(a), std::string("edit ") + e.what());
        }
      }
    }
    ReadTopLevel(m, false);
    for (int r = 0; r < top.repeats; ++r) {
      RunSpec s;
      s.config = config;
      s.repeat = r;
      s.seed = top.seed + static_cast<std::uint64_t>(r);
      s.name = SafeName((label.empty() ? top.name : label) +
                        (top.repeats > 1 ? "_r" + std::to_string(r) : ""));
      // Run names are folder names: two grid points that map to one folder would overwrite
      // each other's results, so they are refused here, which `check` runs too.
      const std::string labels = label.empty() ? top.name : label;
      const auto [it, fresh] = label_of_name.emplace(s.name, labels);
      if (!fresh) {
        throw ConfigError(axes.empty() ? "/name" : "/grid/axes",
                          "the runs \"" + it->second + "\" and \"" + labels +
                              "\" both get the run folder name " + s.name +
                              " (labels keep only [A-Za-z0-9._-]); make the labels differ");
      }
      s.manifest = m;
      s.manifest["seed"] = s.seed;
      s.index = static_cast<int>(runs.size());
      runs.push_back(s);
    }
    // Next grid point (odometer order: the last axis moves fastest).
    int a = static_cast<int>(axes.size()) - 1;
    while (a >= 0 && ++idx[a] == axes[a].size()) idx[a--] = 0;
    if (a < 0) break;
  }
  return runs;
}

}  // namespace mocap

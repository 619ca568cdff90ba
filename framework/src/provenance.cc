#include "mocap/provenance.h"

#include <unistd.h>

#include <fstream>
#include <utility>
#include <vector>

#include "mocap_git_commit.h"  // generated at build time: MOCAP_GIT_COMMIT

namespace mocap {

Json BuildInfo() {
  char host[256] = "unknown";
  gethostname(host, sizeof(host) - 1);
  std::string cpu = "unknown";
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  }
  return Json{{"mocap_version", MOCAP_VERSION},
              {"git_commit", MOCAP_GIT_COMMIT},
              {"host", host},
              {"cpu", cpu}};
}

Json ProvenanceRecord(const RunSpec& run, const std::string& sequence_dir,
                      const PluginRegistry& registry) {
  const Json& m = run.manifest;
  Json provenance = BuildInfo();
  provenance["record"] = "provenance";
  provenance["run"] = run.name;
  provenance["seed"] = run.seed;
  provenance["manifest"] = m;
  provenance["sequence"] = sequence_dir;
  std::vector<std::pair<std::string, std::string>> used{
      {"model", m["model"]["type"].get<std::string>()},
      {"likelihood", m["likelihood"]["type"].get<std::string>()}};
  for (const auto& stage : m["search"])
    used.emplace_back("search", stage["type"].get<std::string>());
  Json plugins = Json::array();
  for (const auto& [kind, name] : used) {
    const PluginRecord* r = registry.Find(kind, name);
    plugins.push_back({{"kind", kind},
                       {"name", name},
                       {"file", r ? r->file : ""},
                       {"fingerprint", r ? r->fingerprint : ""}});
  }
  provenance["plugins"] = plugins;
  return provenance;
}

}  // namespace mocap

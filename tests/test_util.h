// Helpers shared by the integration tests.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "mocap/registry.h"

namespace mocap::testing {

// The registry over the build tree's plugins.
inline std::unique_ptr<PluginRegistry> BuildTreeRegistry() {
  auto r = std::make_unique<PluginRegistry>();
  r->AddDirectory(MOCAP_PLUGIN_DIR);
  return r;
}

// A fresh empty folder under the build tree.
inline std::string FreshDir(const std::string& name) {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Runs a shell command, returns its exit status; output goes to `log`.
inline int Shell(const std::string& command, const std::string& log) {
  const int rc = std::system((command + " > " + log + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace mocap::testing

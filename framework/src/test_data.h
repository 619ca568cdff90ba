// For tests: the shared test data (../shared/data beside the project, never part of it).
#pragma once

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace mocap::testing {

// `relative` under $MOCAP_SHARED_DATA or <project>/../shared/data; "" when absent (tests skip).
inline std::string SharedFile(const std::string& relative) {
  std::vector<std::string> roots;
  if (const char* env = std::getenv("MOCAP_SHARED_DATA")) roots.push_back(env);
  roots.push_back(std::string(MOCAP_SOURCE_DIR) + "/../shared/data");
  for (const std::string& root : roots) {
    const std::string path = root + "/" + relative;
    if (std::ifstream(path).good()) return path;
  }
  return "";
}

}  // namespace mocap::testing

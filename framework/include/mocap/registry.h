// Finds, checks and loads plugin libraries at run time (Boost.DLL).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "mocap/config.h"
#include "mocap/plugin.h"

namespace mocap {

class BodyModel;
class Likelihood;
class SearchStage;

struct PluginRecord {
  std::string kind, name, summary, options_help, fingerprint;
  std::string file;  // absolute path of the library
};

// Every object created through the registry holds a reference to its library, so it may outlive
// the registry. Accepted plugin libraries are never unmapped before the process ends (worker
// threads may still be leaving a plugin's parallel-loop code when its last object is destroyed).
class PluginRegistry {
 public:
  PluginRegistry();
  ~PluginRegistry();
  PluginRegistry(const PluginRegistry&) = delete;
  PluginRegistry& operator=(const PluginRegistry&) = delete;

  // Scans a directory (recursively) for files named `mocap_*.so`. Throws std::runtime_error,
  // starting with the file, for a library that cannot be loaded, has no mocap_plugin_info, a
  // mismatching ABI ("FILE: plugin ABI version 2, this mocap expects 1") or PluginInfo size, a
  // null info, kind or name, an unknown kind, no factory for its kind; and for a duplicate name
  // ("plugin "ocm" (likelihood) is defined twice: FILE_A and FILE_B").
  void AddDirectory(const std::string& dir);
  // Loads one library file (same checks).
  void AddLibrary(const std::string& file);
  // The built-in plugins' folder next to the executable: <build>/plugins in the build tree,
  // <prefix>/lib/mocap/plugins installed; "" when neither holds plugins.
  static std::string BuiltinDirectory();
  // The default search path: the built-in folder, then the folders of $MOCAP_PLUGIN_PATH
  // (':'-separated). `mocap --plugin-dir` adds folders after these.
  static std::vector<std::string> DefaultDirectories();

  const std::vector<PluginRecord>& plugins() const { return records_; }
  const PluginRecord* Find(const std::string& kind, const std::string& name) const;

  // Create objects; `options` is the plugin's options block. Unknown names throw ConfigError at
  // `type_pointer` listing the plugins of that kind; a factory that returns no object throws
  // std::runtime_error naming the library. The result is never null.
  std::shared_ptr<BodyModel> CreateModel(const std::string& name, const ConfigNode& options,
                                         const std::string& type_pointer) const;
  std::shared_ptr<Likelihood> CreateLikelihood(const std::string& name, const ConfigNode& options,
                                               const std::string& type_pointer) const;
  std::shared_ptr<SearchStage> CreateSearch(const std::string& name, const ConfigNode& options,
                                            const std::string& type_pointer) const;

 private:
  struct Loaded;
  const Loaded& Get(const std::string& kind, const std::string& name,
                    const std::string& type_pointer) const;
  std::vector<PluginRecord> records_;
  std::map<std::string, std::shared_ptr<Loaded>> by_key_;  // "kind/name"
};

}  // namespace mocap

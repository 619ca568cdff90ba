#include "mocap/registry.h"

#include <dlfcn.h>

#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "mocap/body_model.h"
#include "mocap/likelihood.h"
#include "mocap/search.h"

namespace mocap {

namespace fs = std::filesystem;

namespace {

bool IsPluginFile(const fs::path& p) {
  return p.filename().string().rfind("mocap_", 0) == 0 && p.extension() == ".so";
}

bool HasPluginFiles(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (IsPluginFile(e.path())) return true;
  }
  return false;
}

}  // namespace

struct PluginRegistry::Loaded {
  std::shared_ptr<boost::dll::shared_library> library;
  PluginRecord record;
};

PluginRegistry::PluginRegistry() = default;
PluginRegistry::~PluginRegistry() = default;

#ifndef MOCAP_PLUGIN_DIR_FROM_BIN
#define MOCAP_PLUGIN_DIR_FROM_BIN "../lib/mocap/plugins"
#endif

std::string PluginRegistry::BuiltinDirectory() {
  // The executable lives in <build>/bin or <prefix>/bin; plugins in <build>/plugins or
  // <prefix>/lib/mocap/plugins (MOCAP_PLUGIN_DIR_FROM_BIN: the install layout, from CMake).
  const fs::path exe = boost::dll::program_location().parent_path().string();
  for (const fs::path& candidate : {exe / ".." / "plugins", exe / MOCAP_PLUGIN_DIR_FROM_BIN}) {
    std::error_code ec;
    if (fs::is_directory(candidate, ec) && HasPluginFiles(candidate)) {
      return fs::weakly_canonical(candidate).string();
    }
  }
  return "";
}

std::vector<std::string> PluginRegistry::DefaultDirectories() {
  std::vector<std::string> dirs;
  if (std::string builtin = BuiltinDirectory(); !builtin.empty()) dirs.push_back(builtin);
  if (const char* env = std::getenv("MOCAP_PLUGIN_PATH")) {
    std::stringstream ss(env);
    std::string item;
    while (std::getline(ss, item, ':')) {
      if (!item.empty()) dirs.push_back(item);
    }
  }
  return dirs;
}

void PluginRegistry::AddDirectory(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error(dir + ": plugin directory does not exist");
  std::vector<std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file() && IsPluginFile(entry.path())) {
      files.push_back(fs::canonical(entry.path()).string());
    }
  }
  std::sort(files.begin(), files.end());  // deterministic order, deterministic messages
  for (const auto& f : files) AddLibrary(f);
}

void PluginRegistry::AddLibrary(const std::string& file) {
  const std::string path = fs::weakly_canonical(file).string();
  for (const auto& r : records_) {
    if (r.file == path) return;  // already loaded from another search path entry
  }
  auto lib = std::make_shared<boost::dll::shared_library>();
  try {
    lib->load(path, boost::dll::load_mode::rtld_lazy | boost::dll::load_mode::rtld_local);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot load plugin library: " + e.what());
  }
  if (!lib->has("mocap_plugin_info")) {
    throw std::runtime_error(path + ": not a mocap plugin (no mocap_plugin_info symbol)");
  }
  const PluginInfo* info = lib->get<const PluginInfo*()>("mocap_plugin_info")();
  if (info == nullptr)
    throw std::runtime_error(path + ": mocap_plugin_info returned no PluginInfo");
  if (info->abi_version != MOCAP_PLUGIN_ABI_VERSION) {
    throw std::runtime_error(path + ": plugin ABI version " + std::to_string(info->abi_version) +
                             ", this mocap expects " + std::to_string(MOCAP_PLUGIN_ABI_VERSION) +
                             "; rebuild the plugin against this mocap");
  }
  if (info->struct_size != sizeof(PluginInfo)) {
    throw std::runtime_error(path + ": PluginInfo size " + std::to_string(info->struct_size) +
                             ", this mocap expects " + std::to_string(sizeof(PluginInfo)) +
                             "; rebuild the plugin against this mocap");
  }
  if (info->kind == nullptr || info->name == nullptr) {
    throw std::runtime_error(path + ": PluginInfo without a " + (info->kind ? "name" : "kind"));
  }
  const std::string kind = info->kind;
  if (kind != "model" && kind != "likelihood" && kind != "search") {
    throw std::runtime_error(path + ": unknown plugin kind \"" + kind +
                             "\" (expected model, likelihood or search)");
  }
  const std::string factory = kind == "model"        ? "mocap_create_BodyModel"
                              : kind == "likelihood" ? "mocap_create_Likelihood"
                                                     : "mocap_create_SearchStage";
  if (!lib->has(factory)) throw std::runtime_error(path + ": " + kind + " plugin lacks " + factory);
  const std::string key = kind + "/" + info->name;
  if (auto it = by_key_.find(key); it != by_key_.end()) {
    throw std::runtime_error("plugin \"" + std::string(info->name) + "\" (" + kind +
                             ") is defined twice: " + it->second->record.file + " and " + path);
  }
  // Accepted plugins are never unmapped (RTLD_NODELETE on the handle Boost.DLL opened): a TBB
  // worker can still be returning through a plugin's task code (parallel-loop templates are
  // instantiated in the plugin) just after the loop has completed, and a registry destroyed at
  // that moment, at the end of a test or a run, would unmap the code under it. Seen as rare
  // segfaults at exit when both cores were busy. Each library stays until the process ends.
  dlopen(path.c_str(), RTLD_LAZY | RTLD_LOCAL | RTLD_NOLOAD | RTLD_NODELETE);
  auto loaded = std::make_shared<Loaded>();
  loaded->library = lib;
  auto text = [](const char* s) { return std::string(s ? s : ""); };  // optional fields
  loaded->record = PluginRecord{
      kind, info->name, text(info->summary), text(info->options_help), text(info->fingerprint),
      path};
  records_.push_back(loaded->record);
  by_key_[key] = loaded;
}

const PluginRecord* PluginRegistry::Find(const std::string& kind, const std::string& name) const {
  auto it = by_key_.find(kind + "/" + name);
  return it == by_key_.end() ? nullptr : &it->second->record;
}

const PluginRegistry::Loaded& PluginRegistry::Get(const std::string& kind, const std::string& name,
                                                  const std::string& type_pointer) const {
  auto it = by_key_.find(kind + "/" + name);
  if (it == by_key_.end()) {
    std::string known;
    for (const auto& r : records_) {
      if (r.kind == kind) known += (known.empty() ? "" : ", ") + r.name;
    }
    throw ConfigError(type_pointer, "unknown " + kind + " plugin \"" + name + "\" (available: " +
                                        (known.empty() ? "none found; check --plugin-dir" : known) +
                                        ")");
  }
  return *it->second;
}

namespace {

// The deleter keeps the library alive until the object made by it is destroyed. A factory that
// returns no object is an error naming the file (callers never see a null pointer).
template <class Interface>
std::shared_ptr<Interface> Create(const std::shared_ptr<boost::dll::shared_library>& lib,
                                  const std::string& file, const std::string& symbol,
                                  const ConfigNode& options) {
  auto factory = lib->get<Interface*(const ConfigNode&)>(symbol);
  Interface* raw = factory(options);
  if (raw == nullptr) throw std::runtime_error(file + ": " + symbol + " returned no object");
  return std::shared_ptr<Interface>(raw, [lib](Interface* p) { delete p; });
}

}  // namespace

std::shared_ptr<BodyModel> PluginRegistry::CreateModel(const std::string& name,
                                                       const ConfigNode& options,
                                                       const std::string& type_pointer) const {
  const Loaded& l = Get("model", name, type_pointer);
  return Create<BodyModel>(l.library, l.record.file, "mocap_create_BodyModel", options);
}

std::shared_ptr<Likelihood> PluginRegistry::CreateLikelihood(
    const std::string& name, const ConfigNode& options, const std::string& type_pointer) const {
  const Loaded& l = Get("likelihood", name, type_pointer);
  return Create<Likelihood>(l.library, l.record.file, "mocap_create_Likelihood", options);
}

std::shared_ptr<SearchStage> PluginRegistry::CreateSearch(const std::string& name,
                                                          const ConfigNode& options,
                                                          const std::string& type_pointer) const {
  const Loaded& l = Get("search", name, type_pointer);
  return Create<SearchStage>(l.library, l.record.file, "mocap_create_SearchStage", options);
}

}  // namespace mocap

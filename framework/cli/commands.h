// The subcommands of `mocap`; each parses its own arguments and returns the exit code.
#pragma once

#include <boost/program_options.hpp>
#include <memory>
#include <string>
#include <vector>

#include "mocap/registry.h"

namespace mocap::cli {

int Run(const std::vector<std::string>& args);
int Check(const std::vector<std::string>& args);
int Synth(const std::vector<std::string>& args);
int Plugins(const std::vector<std::string>& args);
int Report(const std::vector<std::string>& args);
int Bench(const std::vector<std::string>& args);
int Pose(const std::vector<std::string>& args);    // motion_out.cc
int Export(const std::vector<std::string>& args);  // motion_out.cc
int Import(const std::vector<std::string>& args);  // import.cc

// --plugin-dir and --threads, shared by the commands.
struct CommonOptions {
  std::vector<std::string> plugin_dirs;
  int threads = 0;  // 0: all cores
  void Add(boost::program_options::options_description* desc);
  // Loads the plugins and applies the thread limit (kept alive by the returned handle).
  std::unique_ptr<PluginRegistry> LoadRegistry() const;
  std::shared_ptr<void> LimitThreads() const;
};

// Parses `args` with `desc` and positional names; prints help and returns false on --help.
bool Parse(const std::vector<std::string>& args,
           const boost::program_options::options_description& desc,
           const boost::program_options::positional_options_description& positional,
           boost::program_options::variables_map* vm, const std::string& usage);

}  // namespace mocap::cli

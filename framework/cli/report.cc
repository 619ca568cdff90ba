// `mocap report OUT`: the paper-style table of an experiment (Fig. 5/6, Table 1 shape).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>

#include "commands.h"
#include "mocap/io.h"
#include "mocap/metric.h"

namespace po = boost::program_options;

namespace mocap::cli {
namespace {

std::string PlusMinus(const ErrorStats& s) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.1f ± %.1f", s.mean, s.std);
  return buf;
}

std::string SequenceName(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// A run's results and where they were read from: results files are edited, truncated and
// merged by hand, so every value is checked and a bad one is named by file and JSON path.
struct RunRecord {
  Json run;
  std::string file;
  std::string pointer;  // of the run in `file`: "/runs/3", or "" for a run.json

  [[noreturn]] void Fail(const std::string& key_path, const std::string& what) const {
    throw std::runtime_error(file + ": " + pointer + key_path + ": " + what);
  }
  // The value at "/a/b" inside the run; fails when it is absent.
  const Json& At(const std::string& key_path) const {
    const Json* at = &run;
    size_t begin = 1;
    while (begin <= key_path.size()) {
      const size_t end = std::min(key_path.find('/', begin), key_path.size());
      const std::string key = key_path.substr(begin, end - begin);
      if (!at->is_object() || !at->contains(key)) Fail(key_path, "missing");
      at = &(*at)[key];
      begin = end + 1;
    }
    return *at;
  }
  double Number(const std::string& key_path) const {
    const Json& v = At(key_path);
    if (!v.is_number()) Fail(key_path, "must be a number, got " + v.dump());
    return v.get<double>();
  }
  std::string String(const std::string& key_path) const {
    const Json& v = At(key_path);
    if (!v.is_string()) Fail(key_path, "must be a string, got " + v.dump());
    return v.get<std::string>();
  }
  bool Has(const std::string& key) const { return run.contains(key); }
  std::vector<double> Numbers(const std::string& key_path) const {
    const Json& v = At(key_path);
    if (!v.is_array()) Fail(key_path, "must be an array of numbers, got " + v.dump());
    std::vector<double> out;
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_number()) {
        Fail(key_path + "/" + std::to_string(i), "must be a number, got " + v[i].dump());
      }
      out.push_back(v[i].get<double>());
    }
    return out;
  }
};

}  // namespace

int Report(const std::vector<std::string>& args) {
  std::string out;
  po::options_description desc("options");
  desc.add_options()("out", po::value(&out)->required(), "an experiment's output folder");
  po::positional_options_description pos;
  pos.add("out", 1);
  po::variables_map vm;
  if (!Parse(
          args, desc, pos, &vm,
          "usage: mocap report OUT\nPrints, per sequence and configuration, mean ± std over runs "
          "of the time-averaged error, the overall mean per configuration, and the mean "
          "negative log likelihood (overall cost) per annealing layer; then the paper's Table 1 "
          "shape (sequences x configurations, absolute and relative error, mean ± std over "
          "frames). Writes the grouped table to OUT/report.csv."))
    return 0;
  const std::string path = out + "/summary.json";
  std::string experiment;
  std::vector<RunRecord> runs;
  if (std::filesystem::exists(path)) {
    const Json summary = ParseJson(ReadFile(path), path);
    if (!summary.is_object() || !summary.contains("runs") || !summary["runs"].is_array()) {
      throw std::runtime_error(path + ": no \"runs\" array");
    }
    experiment = summary.contains("experiment") && summary["experiment"].is_string()
                     ? summary["experiment"].get<std::string>()
                     : "?";
    for (size_t i = 0; i < summary["runs"].size(); ++i) {
      runs.push_back({summary["runs"][i], path, "/runs/" + std::to_string(i)});
    }
  } else {
    // An experiment still running (or interrupted): report the runs finished so far.
    if (!std::filesystem::is_directory(out)) throw std::runtime_error(out + ": no such folder");
    experiment = std::filesystem::path(out).filename().string() + " (partial)";
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(out)) {
      if (std::filesystem::exists(e.path() / "run.json"))
        files.push_back((e.path() / "run.json").string());
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) runs.push_back({ParseJson(ReadFile(f), f), f, ""});
    // In grid order, as summary.json has them (runs written before "index" existed go last).
    auto index = [](const RunRecord& r) {
      return r.Has("index") ? r.Number("/index") : static_cast<double>(1 << 30);
    };
    std::stable_sort(runs.begin(), runs.end(), [&index](const RunRecord& a, const RunRecord& b) {
      return index(a) < index(b);
    });
    if (runs.empty())
      throw std::runtime_error(out + ": no finished runs (no summary.json, no */run.json)");
  }
  // The configuration without the sequence axis: runs are grouped by (sequence, config).
  struct Group {
    std::vector<double> abs, rel, abs_std, rel_std, secs;
    std::vector<std::vector<double>> layers;
    long samples = 0;
  };
  std::map<std::string, std::map<std::string, Group>> table;  // sequence -> config -> group
  std::map<std::string, Group> overall;
  std::vector<std::string> config_order;
  for (const RunRecord& r : runs) {
    const std::string seq = SequenceName(r.String("/sequence"));
    // Grid labels without the sequence.
    std::string config = r.Has("config") ? r.String("/config") : std::string();
    if (config.empty()) config = r.At("/search").dump();
    if (std::find(config_order.begin(), config_order.end(), config) == config_order.end()) {
      config_order.push_back(config);
    }
    const double samples = r.Number("/samples_per_frame");
    const std::vector<double> layers =
        r.Has("mean_layer_cost") ? r.Numbers("/mean_layer_cost") : std::vector<double>{};
    for (Group* g : {&table[seq][config], &overall[config]}) {
      g->abs.push_back(r.Number("/error_mm/mean"));
      g->abs_std.push_back(r.Number("/error_mm/std"));
      g->rel.push_back(r.Number("/relative_error_mm/mean"));
      g->rel_std.push_back(r.Number("/relative_error_mm/std"));
      g->secs.push_back(r.Number("/seconds_per_frame"));
      g->samples = static_cast<long>(samples);
      g->layers.push_back(layers);
    }
  }
  std::cout << "experiment " << experiment << ": " << runs.size() << " runs\n\n";
  std::cout << "Error per sequence: mean ± std over runs of each run's time-averaged error (mm);\n"
               "'frame std' is the mean over runs of the std over frames.\n\n";
  std::cout << std::left << std::setw(22) << "sequence" << std::setw(22) << "config" << std::right
            << std::setw(5) << "runs" << std::setw(9) << "samples" << std::setw(16) << "abs (mm)"
            << std::setw(11) << "frame std" << std::setw(16) << "rel (mm)" << std::setw(11)
            << "frame std" << std::setw(9) << "s/frame"
            << "\n";
  auto row = [&](const std::string& seq, const std::string& config, const Group& g) {
    std::cout << std::left << std::setw(22) << seq << std::setw(22) << config << std::right
              << std::setw(5) << g.abs.size() << std::setw(9) << g.samples << std::setw(17)
              << PlusMinus(Summarize(g.abs)) << std::setw(11) << std::fixed << std::setprecision(1)
              << Summarize(g.abs_std).mean << std::setw(17) << PlusMinus(Summarize(g.rel))
              << std::setw(11) << Summarize(g.rel_std).mean << std::setw(9) << std::setprecision(2)
              << Summarize(g.secs).mean << "\n";
  };
  for (const auto& [seq, configs] : table) {
    for (const auto& c : config_order) {
      if (configs.count(c)) row(seq, c, configs.at(c));
    }
  }
  std::cout << "\n";
  for (const auto& c : config_order) row("OVERALL", c, overall.at(c));
  std::cout << "\nMean negative log likelihood (overall cost psi, ensemble mean) per layer:\n";
  for (const auto& c : config_order) {
    const Group& g = overall.at(c);
    size_t n = 0;
    for (const auto& l : g.layers) n = std::max(n, l.size());
    std::cout << std::left << std::setw(22) << c << std::right;
    for (size_t k = 0; k < n; ++k) {
      std::vector<double> v;
      for (const auto& l : g.layers) {
        if (k < l.size()) v.push_back(l[k]);
      }
      std::cout << std::setw(7) << std::fixed << std::setprecision(3) << Summarize(v).mean;
    }
    std::cout << "\n";
  }

  // The paper's Table 1 shape: a row per sequence and error kind, a column per configuration,
  // each cell the error's mean ± std over frames (averaged over runs when there are several).
  std::cout << "\nTable 1 shape: error (mm), mean ± std over frames";
  if (runs.size() > table.size() * config_order.size()) std::cout << " (mean over runs)";
  std::cout << "; samples per frame:";
  for (const auto& c : config_order) std::cout << " " << c << " " << overall.at(c).samples;
  std::cout << "\n" << std::left << std::setw(26) << "sequence" << std::right;
  for (const auto& c : config_order) std::cout << std::setw(18) << c.substr(0, 17);
  std::cout << "\n";
  auto cells = [&](const std::string& seq, const std::map<std::string, Group>& configs) {
    for (const bool relative : {false, true}) {
      std::cout << std::left << std::setw(26) << (seq + (relative ? "  rel" : "  abs"))
                << std::right;
      for (const auto& c : config_order) {
        if (!configs.count(c)) {
          std::cout << std::setw(18) << "-";
          continue;
        }
        const Group& g = configs.at(c);
        const ErrorStats mean = Summarize(relative ? g.rel : g.abs);
        const ErrorStats frame_std = Summarize(relative ? g.rel_std : g.abs_std);
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.1f ± %.1f", mean.mean, frame_std.mean);
        std::cout << std::setw(19) << buf;  // "±" is two bytes, one column
      }
      std::cout << "\n";
    }
  };
  for (const auto& [seq, configs] : table) cells(seq, configs);
  cells("OVERALL", overall);

  // The same numbers for spreadsheets and plotting scripts.
  std::ostringstream csv;
  csv << "sequence,config,runs,samples_per_frame,abs_mean_mm,abs_std_over_runs_mm,"
         "abs_std_over_frames_mm,rel_mean_mm,rel_std_over_runs_mm,rel_std_over_frames_mm,"
         "seconds_per_frame\n";
  csv << std::setprecision(6);
  auto csv_row = [&](const std::string& seq, const std::string& c, const Group& g) {
    const ErrorStats a = Summarize(g.abs), r = Summarize(g.rel);
    csv << seq << ",\"" << c << "\"," << g.abs.size() << "," << g.samples << "," << a.mean << ","
        << a.std << "," << Summarize(g.abs_std).mean << "," << r.mean << "," << r.std << ","
        << Summarize(g.rel_std).mean << "," << Summarize(g.secs).mean << "\n";
  };
  for (const auto& [seq, configs] : table) {
    for (const auto& c : config_order) {
      if (configs.count(c)) csv_row(seq, c, configs.at(c));
    }
  }
  for (const auto& c : config_order) csv_row("OVERALL", c, overall.at(c));
  WriteFileAtomic(out + "/report.csv", csv.str());
  std::cout << "\nwrote " << out << "/report.csv\n";
  return 0;
}

}  // namespace mocap::cli

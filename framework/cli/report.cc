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
  Json summary;
  if (std::filesystem::exists(path)) {
    try {
      summary = Json::parse(ReadFile(path));
    } catch (const Json::parse_error& e) {
      throw std::runtime_error(path + ": invalid JSON: " + e.what());
    }
    if (!summary.contains("runs")) throw std::runtime_error(path + ": no \"runs\" array");
  } else {
    // An experiment still running (or interrupted): report the runs finished so far.
    if (!std::filesystem::is_directory(out)) throw std::runtime_error(out + ": no such folder");
    summary = {{"experiment", std::filesystem::path(out).filename().string() + " (partial)"},
               {"runs", Json::array()}};
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(out)) {
      if (std::filesystem::exists(e.path() / "run.json"))
        files.push_back((e.path() / "run.json").string());
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) summary["runs"].push_back(Json::parse(ReadFile(f)));
    // In grid order, as summary.json has them (runs written before "index" existed go last).
    std::stable_sort(summary["runs"].begin(), summary["runs"].end(),
                     [](const Json& a, const Json& b) {
                       return a.value("index", 1 << 30) < b.value("index", 1 << 30);
                     });
    if (summary["runs"].empty())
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
  for (const auto& r : summary["runs"]) {
    const std::string seq = SequenceName(r["sequence"].get<std::string>());
    std::string config = r.value("config", std::string());  // grid labels without the sequence
    if (config.empty()) config = r["search"].dump();
    if (std::find(config_order.begin(), config_order.end(), config) == config_order.end()) {
      config_order.push_back(config);
    }
    for (Group* g : {&table[seq][config], &overall[config]}) {
      g->abs.push_back(r["error_mm"]["mean"]);
      g->abs_std.push_back(r["error_mm"]["std"]);
      g->rel.push_back(r["relative_error_mm"]["mean"]);
      g->rel_std.push_back(r["relative_error_mm"]["std"]);
      g->secs.push_back(r["seconds_per_frame"]);
      g->samples = r["samples_per_frame"];
      g->layers.push_back(r.value("mean_layer_cost", std::vector<double>{}));
    }
  }
  std::cout << "experiment " << summary.value("experiment", std::string("?")) << ": "
            << summary["runs"].size() << " runs\n\n";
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
  if (summary["runs"].size() > table.size() * config_order.size()) std::cout << " (mean over runs)";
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

// `mocap report OUT`: the paper-style table of an experiment (Fig. 5/6, Table 1 shape).
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>

#include "commands.h"
#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/manifest.h"
#include "mocap/metric.h"
#include "mocap/plot.h"
#include "mocap/sequence.h"

namespace po = boost::program_options;

namespace mocap::cli {
namespace {

// "-" when nothing was summarized (e.g. the error of runs without ground truth).
std::string PlusMinus(const ErrorStats& s) {
  if (s.count == 0) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.1f ± %.1f", s.mean, s.std);
  return buf;
}

// The mean of per-run figures to `precision` decimals, or "-" when no run has the figure.
std::string MeanOrDash(const std::vector<double>& v, int precision) {
  const ErrorStats s = Summarize(v);
  if (s.count == 0) return "-";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", precision, s.mean);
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
  // NaN when absent: figures that only some runs have (errors need ground truth); a value that
  // is there must be a number.
  double NumberOr(const std::string& key_path) const {
    if (!run.contains(Json::json_pointer(key_path))) return std::nan("");
    return Number(key_path);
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

// ---- Diagnosis (issue 12): why a run's error is what it is, from its frames.jsonl ------------

// A frame whose estimate costs no more than the true pose and is further off than this has a
// likelihood that prefers a wrong pose (mm).
constexpr double kLikelihoodFailureMm = 50;
// A frame further off than this has lost track; a lost-track event is a maximal run of such
// consecutive frames (mm).
constexpr double kLostTrackMm = 150;

// What one run's frames.jsonl says. Shares are of the frames with both costs (a sequence whose
// states do not fit the model records none); a frame without an error (null) ends a lost run.
struct RunDiagnosis {
  std::string name;
  bool has_frames = false;  // frames.jsonl found and read
  std::vector<double> frame, error_mm;
  int costed = 0;             // frames with cost_estimate and cost_truth
  int search_failed = 0;      // cost_truth (or cost_truth_optimum) < cost_estimate
  int likelihood_failed = 0;  // cost_estimate <= cost_truth and error_mm > kLikelihoodFailureMm
  int lost_events = 0, longest_lost = 0;  // in frames
  bool has_joints = false;                // some frame records joint_error_mm
  std::array<double, kNumJoints> joint_sum{};
  std::array<int, kNumJoints> joint_count{};
};

// Reads OUT/<run>/frames.jsonl (the first line, the provenance record, is skipped). Results
// written before the per-joint errors existed have none (has_joints false). A value of the
// wrong type is an error naming the file, the line and the key, as RunRecord names its values.
RunDiagnosis ReadRunDiagnosis(const std::string& path, const std::string& name) {
  RunDiagnosis d;
  d.name = name;
  std::ifstream in(path);
  if (!in) return d;
  d.has_frames = true;
  int line_no = 0, lost_run = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ": line " + std::to_string(line_no);
    const Json f = ParseJson(line, where);
    auto fail = [&](const std::string& key, const std::string& what) {
      throw std::runtime_error(where + ": " + key + ": " + what);
    };
    if (!f.is_object()) fail("", "must be an object, got " + f.dump().substr(0, 40));
    if (line_no == 1 && !f.contains("frame")) continue;  // provenance
    // A number, or NaN for null (a value the run could not compute) or, when `optional`, absent.
    auto number = [&](const Json& at, const std::string& key, bool optional,
                      const std::string& parent = "") {
      if (!at.contains(key)) {
        if (optional) return std::nan("");
        fail(parent + "/" + key, "missing");
      }
      const Json& v = at[key];
      if (v.is_null()) return std::nan("");
      if (!v.is_number()) {
        fail(parent + "/" + key, "must be a number, got " + v.dump().substr(0, 40));
      }
      return v.get<double>();
    };
    const double frame = number(f, "frame", false);
    const double err = number(f, "error_mm", true);  // absent without ground truth
    // The diagnosis judges the estimate the costs are of: the raw one when the run smoothed.
    const double raw_err = f.contains("raw_error_mm") ? number(f, "raw_error_mm", true) : err;
    const double ce = number(f, "cost_estimate", true);
    // The truth's cost: with /output/truth_optimum the cheaper of the true state and the model's
    // refined fit near it (the true state of a rendered clip only approximates the model).
    const double ct =
        std::fmin(number(f, "cost_truth", true), number(f, "cost_truth_optimum", true));
    d.frame.push_back(frame);
    d.error_mm.push_back(err);
    if (std::isfinite(ce) && std::isfinite(ct)) {
      ++d.costed;
      if (ct < ce) {
        ++d.search_failed;
      } else if (raw_err > kLikelihoodFailureMm) {
        ++d.likelihood_failed;
      }
    }
    if (err > kLostTrackMm) {
      if (lost_run++ == 0) ++d.lost_events;
      d.longest_lost = std::max(d.longest_lost, lost_run);
    } else {
      lost_run = 0;
    }
    if (f.contains("joint_error_mm")) {
      const Json& joints = f["joint_error_mm"];
      if (!joints.is_object()) {
        fail("/joint_error_mm", "must be an object, got " + joints.dump().substr(0, 40));
      }
      d.has_joints = true;
      for (int j = 0; j < kNumJoints; ++j) {
        const double e = number(joints, JointName(j), true, "/joint_error_mm");
        if (std::isfinite(e)) {
          d.joint_sum[j] += e;
          ++d.joint_count[j];
        }
      }
    }
  }
  return d;
}

// The runs of one (sequence, configuration), pooled: every frame of every run counts once.
struct DiagnosisGroup {
  std::vector<const RunDiagnosis*> runs;
  int runs_with_frames = 0, frames = 0, costed = 0, search_failed = 0, likelihood_failed = 0;
  int lost_events = 0, longest_lost = 0;
  bool has_joints = false;
  std::array<double, kNumJoints> joint_sum{};
  std::array<int, kNumJoints> joint_count{};

  void Add(const RunDiagnosis& d) {
    runs.push_back(&d);
    if (!d.has_frames) return;
    ++runs_with_frames;
    frames += static_cast<int>(d.error_mm.size());
    costed += d.costed;
    search_failed += d.search_failed;
    likelihood_failed += d.likelihood_failed;
    lost_events += d.lost_events;
    longest_lost = std::max(longest_lost, d.longest_lost);
    has_joints = has_joints || d.has_joints;
    for (int j = 0; j < kNumJoints; ++j) {
      joint_sum[j] += d.joint_sum[j];
      joint_count[j] += d.joint_count[j];
    }
  }
  double JointMean(int j) const {
    return joint_count[j] > 0 ? joint_sum[j] / joint_count[j] : std::nan("");
  }
};

double Share(int part, int whole) { return whole > 0 ? static_cast<double>(part) / whole : NAN; }

// "12.5%" or "-".
std::string Percent(double share) {
  if (!std::isfinite(share)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f%%", 100 * share);
  return buf;
}

Json NumberOrNull(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json GroupJson(const std::string& seq, const std::string& config, const DiagnosisGroup& g) {
  Json j = {{"sequence", seq},
            {"config", config},
            {"runs", g.runs.size()},
            {"runs_with_frames", g.runs_with_frames},
            {"frames", g.frames},
            {"frames_with_costs", g.costed},
            {"search_failed_frames", g.search_failed},
            {"search_failed_share", NumberOrNull(Share(g.search_failed, g.costed))},
            {"likelihood_failed_frames", g.likelihood_failed},
            {"likelihood_failed_share", NumberOrNull(Share(g.likelihood_failed, g.costed))},
            {"lost_track_events", g.lost_events},
            {"longest_lost_track_frames", g.longest_lost}};
  if (g.has_joints) {
    Json joints = Json::object();
    for (int k = 0; k < kNumJoints; ++k) joints[JointName(k)] = NumberOrNull(g.JointMean(k));
    j["joint_error_mm"] = joints;
  } else {
    j["joint_error_mm"] = nullptr;
  }
  Json runs = Json::array();
  for (const RunDiagnosis* d : g.runs) {
    Json r = {{"name", d->name}, {"has_frames", d->has_frames}};
    if (d->has_frames) {
      r["frames"] = d->error_mm.size();
      r["frames_with_costs"] = d->costed;
      r["search_failed_frames"] = d->search_failed;
      r["likelihood_failed_frames"] = d->likelihood_failed;
      r["lost_track_events"] = d->lost_events;
      r["longest_lost_track_frames"] = d->longest_lost;
    }
    runs.push_back(r);
  }
  j["run_list"] = runs;
  return j;
}

// Short column heads of the per-joint table, in JointName order.
const char* const kJointShort[kNumJoints] = {"thor", "pelv", "lsho", "rsho", "lelb",
                                             "relb", "lwri", "rwri", "lhip", "rhip",
                                             "lkne", "rkne", "lank", "rank", "head"};

}  // namespace

int Report(const std::vector<std::string>& args) {
  std::string out;
  bool no_plots = false;
  po::options_description desc("options");
  desc.add_options()("out", po::value(&out)->required(), "an experiment's output folder")(
      "no-plots", po::bool_switch(&no_plots),
      "no pictures in OUT/report/ (the tables and report.json only)");
  po::positional_options_description pos;
  pos.add("out", 1);
  po::variables_map vm;
  if (!Parse(
          args, desc, pos, &vm,
          "usage: mocap report OUT\nPrints, per sequence and configuration, mean ± std over runs "
          "of the time-averaged error, the overall mean per configuration, and the mean "
          "negative log likelihood (overall cost) per annealing layer; then the paper's Table 1 "
          "shape (sequences x configurations, absolute and relative error, mean ± std over "
          "frames). Writes the grouped table to OUT/report.csv.\n\nThen the diagnosis, from "
          "each run's frames.jsonl, per sequence and configuration: the share of frames where "
          "the search failed (the true pose costs less than the estimate) and where the "
          "likelihood failed (the estimate costs no more than the true pose and is more than 50 "
          "mm off; with /output/truth_optimum the true pose's cost is the cheaper of the true "
          "state and its refinement), lost-track events (runs of consecutive frames above 150 mm: "
          "their number over all runs and the longest, in frames), and the mean error per joint "
          "(the 15 joints of the metric; '-' for results recorded without them). Writes these to "
          "OUT/report.json, and the pictures OUT/report/error_over_frames_<sequence>_<config>.png "
          "(the error of each run per frame, with the 150 mm line) and "
          "OUT/report/per_joint_<sequence>.png (per-joint mean error, a bar per "
          "configuration)."))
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
    std::vector<double> overlap, jitter, cost;  // the image fit (no truth needed)
    std::vector<std::vector<double>> layers;
    long samples = 0;
  };
  std::map<std::string, std::map<std::string, Group>> table;  // sequence -> config -> group
  std::map<std::string, Group> overall;
  std::vector<std::string> config_order;
  std::vector<RunDiagnosis> diagnoses(runs.size());                        // parallel to runs
  std::map<std::string, std::map<std::string, DiagnosisGroup>> diagnosis;  // as `table`
  std::map<std::string, DiagnosisGroup> diagnosis_overall;
  for (size_t i = 0; i < runs.size(); ++i) {
    const RunRecord& r = runs[i];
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
      g->abs.push_back(r.NumberOr("/error_mm/mean"));
      g->abs_std.push_back(r.NumberOr("/error_mm/std"));
      g->rel.push_back(r.NumberOr("/relative_error_mm/mean"));
      g->rel_std.push_back(r.NumberOr("/relative_error_mm/std"));
      g->secs.push_back(r.Number("/seconds_per_frame"));
      g->overlap.push_back(r.NumberOr("/image_fit/silhouette_overlap"));
      g->jitter.push_back(r.NumberOr("/image_fit/jitter_mm"));
      g->cost.push_back(r.NumberOr("/image_fit/cost"));
      g->samples = static_cast<long>(samples);
      g->layers.push_back(layers);
    }
    // A run's frames.jsonl is beside its run.json (OUT/<name>/ when listed in summary.json).
    const std::string name = r.Has("name") ? r.String("/name") : std::string();
    const std::string run_dir = r.pointer.empty()
                                    ? std::filesystem::path(r.file).parent_path().string()
                                    : (name.empty() ? std::string() : out + "/" + name);
    if (!run_dir.empty()) diagnoses[i] = ReadRunDiagnosis(run_dir + "/frames.jsonl", name);
    diagnosis[seq][config].Add(diagnoses[i]);
    diagnosis_overall[config].Add(diagnoses[i]);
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
    // "±" is two bytes and one column; "-" (no truth) is one.
    const ErrorStats abs = Summarize(g.abs), rel = Summarize(g.rel);
    std::cout << std::left << std::setw(22) << seq << std::setw(22) << config << std::right
              << std::setw(5) << g.abs.size() << std::setw(9) << g.samples
              << std::setw(abs.count ? 17 : 16) << PlusMinus(abs) << std::setw(11) << std::fixed
              << std::setprecision(1) << MeanOrDash(g.abs_std, 1) << std::setw(rel.count ? 17 : 16)
              << PlusMinus(rel) << std::setw(11) << MeanOrDash(g.rel_std, 1) << std::setw(9)
              << std::setprecision(2) << Summarize(g.secs).mean << "\n";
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

  // The image fit, which every run has, with or without ground truth.
  std::cout << "\nImage fit (no ground truth needed): silhouette overlap (intersection over union "
               "of the\nmodel's silhouette and the foreground, mean over frames and cameras), "
               "jitter (mean\nframe-to-frame displacement of the 15 joints, mm) and the overall "
               "cost psi of the estimate.\n\n"
            << std::left << std::setw(22) << "sequence" << std::setw(22) << "config" << std::right
            << std::setw(5) << "runs" << std::setw(9) << "overlap" << std::setw(13) << "jitter (mm)"
            << std::setw(9) << "cost"
            << "\n";
  auto fit_row = [&](const std::string& seq, const std::string& config, const Group& g) {
    std::cout << std::left << std::setw(22) << seq << std::setw(22) << config << std::right
              << std::setw(5) << g.abs.size() << std::setw(9) << MeanOrDash(g.overlap, 3)
              << std::setw(13) << MeanOrDash(g.jitter, 1) << std::setw(9) << MeanOrDash(g.cost, 3)
              << "\n";
  };
  for (const auto& [seq, configs] : table) {
    for (const auto& c : config_order) {
      if (configs.count(c)) fit_row(seq, c, configs.at(c));
    }
  }
  for (const auto& c : config_order) fit_row("OVERALL", c, overall.at(c));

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
        if (mean.count == 0) {
          std::cout << std::setw(18) << "-";
          continue;
        }
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.1f ± %.1f", mean.mean, frame_std.mean);
        std::cout << std::setw(19) << buf;  // "±" is two bytes, one column
      }
      std::cout << "\n";
    }
  };
  for (const auto& [seq, configs] : table) cells(seq, configs);
  cells("OVERALL", overall);

  // The diagnosis: what failed, where and which joints.
  std::cout << "\nDiagnosis, from the runs' frames.jsonl: 'search' = the true pose costs less than "
               "the estimate,\n'likelihood' = the estimate costs no more and is > "
            << std::setprecision(0) << kLikelihoodFailureMm
            << " mm off (shares of the frames with both costs);\n'lost' = lost-track events "
               "(runs of consecutive frames > "
            << kLostTrackMm << " mm) over all runs, 'longest' in frames.\n\n";
  std::cout << std::left << std::setw(22) << "sequence" << std::setw(22) << "config" << std::right
            << std::setw(5) << "runs" << std::setw(8) << "frames" << std::setw(9) << "search"
            << std::setw(12) << "likelihood" << std::setw(6) << "lost" << std::setw(9) << "longest"
            << "\n";
  auto diag_row = [&](const std::string& seq, const std::string& config, const DiagnosisGroup& g) {
    std::cout << std::left << std::setw(22) << seq << std::setw(22) << config << std::right
              << std::setw(5) << g.runs.size();
    if (g.runs_with_frames == 0) {
      std::cout << std::setw(8) << "-" << std::setw(9) << "-" << std::setw(12) << "-"
                << std::setw(6) << "-" << std::setw(9) << "-"
                << "\n";
      return;
    }
    std::cout << std::setw(8) << g.frames << std::setw(9)
              << Percent(Share(g.search_failed, g.costed)) << std::setw(12)
              << Percent(Share(g.likelihood_failed, g.costed)) << std::setw(6) << g.lost_events
              << std::setw(9) << g.longest_lost << "\n";
  };
  for (const auto& [seq, configs] : diagnosis) {
    for (const auto& c : config_order) {
      if (configs.count(c)) diag_row(seq, c, configs.at(c));
    }
  }
  for (const auto& c : config_order) diag_row("OVERALL", c, diagnosis_overall.at(c));

  std::cout << "\nMean error per joint (mm), over the frames of all runs ('-': not recorded):\n"
            << std::left << std::setw(22) << "sequence" << std::setw(22) << "config" << std::right;
  for (const char* j : kJointShort) std::cout << std::setw(6) << j;
  std::cout << "\n";
  auto joint_row = [&](const std::string& seq, const std::string& config, const DiagnosisGroup& g) {
    std::cout << std::left << std::setw(22) << seq << std::setw(22) << config << std::right
              << std::fixed << std::setprecision(1);
    for (int j = 0; j < kNumJoints; ++j) {
      const double m = g.JointMean(j);
      if (std::isfinite(m)) {
        std::cout << std::setw(6) << m;
      } else {
        std::cout << std::setw(6) << "-";
      }
    }
    std::cout << "\n";
  };
  for (const auto& [seq, configs] : diagnosis) {
    for (const auto& c : config_order) {
      if (configs.count(c)) joint_row(seq, c, configs.at(c));
    }
  }
  for (const auto& c : config_order) joint_row("OVERALL", c, diagnosis_overall.at(c));

  // The same numbers for spreadsheets and plotting scripts.
  std::ostringstream csv;
  csv << "sequence,config,runs,samples_per_frame,abs_mean_mm,abs_std_over_runs_mm,"
         "abs_std_over_frames_mm,rel_mean_mm,rel_std_over_runs_mm,rel_std_over_frames_mm,"
         "seconds_per_frame,silhouette_overlap,jitter_mm,cost\n";
  csv << std::setprecision(6);
  auto csv_row = [&](const std::string& seq, const std::string& c, const Group& g) {
    const ErrorStats a = Summarize(g.abs), r = Summarize(g.rel);
    csv << seq << ",\"" << c << "\"," << g.abs.size() << "," << g.samples << "," << a.mean << ","
        << a.std << "," << Summarize(g.abs_std).mean << "," << r.mean << "," << r.std << ","
        << Summarize(g.rel_std).mean << "," << Summarize(g.secs).mean << ","
        << Summarize(g.overlap).mean << "," << Summarize(g.jitter).mean << ","
        << Summarize(g.cost).mean << "\n";
  };
  for (const auto& [seq, configs] : table) {
    for (const auto& c : config_order) {
      if (configs.count(c)) csv_row(seq, c, configs.at(c));
    }
  }
  for (const auto& c : config_order) csv_row("OVERALL", c, overall.at(c));
  WriteFileAtomic(out + "/report.csv", csv.str());
  std::cout << "\nwrote " << out << "/report.csv\n";

  Json report = {{"experiment", experiment},      {"likelihood_failure_mm", kLikelihoodFailureMm},
                 {"lost_track_mm", kLostTrackMm}, {"joints", Json::array()},
                 {"groups", Json::array()},       {"overall", Json::array()}};
  for (int j = 0; j < kNumJoints; ++j) report["joints"].push_back(JointName(j));
  for (const auto& [seq, configs] : diagnosis) {
    for (const auto& c : config_order) {
      if (configs.count(c)) report["groups"].push_back(GroupJson(seq, c, configs.at(c)));
    }
  }
  for (const auto& c : config_order) {
    report["overall"].push_back(GroupJson("OVERALL", c, diagnosis_overall.at(c)));
  }
  WriteFileAtomic(out + "/report.json", report.dump(2) + "\n");
  std::cout << "wrote " << out << "/report.json\n";
  if (no_plots) return 0;

  // The pictures: error over frames per (sequence, configuration), the runs overlaid; the
  // per-joint means per sequence, a bar per configuration.
  const std::string pictures = out + "/report";
  std::filesystem::create_directories(pictures);
  int written = 0;
  for (const auto& [seq, configs] : diagnosis) {
    std::vector<std::string> joint_configs;
    std::vector<std::vector<double>> joint_means;
    for (const auto& c : config_order) {
      if (!configs.count(c)) continue;
      const DiagnosisGroup& g = configs.at(c);
      std::vector<LineSeries> lines;
      for (const RunDiagnosis* d : g.runs) {
        const bool any_error = std::any_of(d->error_mm.begin(), d->error_mm.end(),
                                           [](double e) { return std::isfinite(e); });
        if (d->has_frames && any_error) lines.push_back({d->name, d->frame, d->error_mm});
      }
      if (!lines.empty()) {
        LineChartOptions o;
        o.title = seq + ", " + c + ": absolute error per frame";
        o.x_label = "frame";
        o.y_label = "error (mm)";
        o.reference_lines = {{kLostTrackMm, "lost track (150 mm)"}};
        if (lines.size() > 10) {  // a legend of more than ten runs hides the data
          for (LineSeries& l : lines) l.label.clear();
        }
        WriteImageFile(
            pictures + "/error_over_frames_" + SafeName(seq) + "_" + SafeName(c) + ".png",
            LineChart(lines, o));
        ++written;
      }
      if (g.has_joints) {
        joint_configs.push_back(c);
        joint_means.emplace_back();
        for (int j = 0; j < kNumJoints; ++j) joint_means.back().push_back(g.JointMean(j));
      }
    }
    if (!joint_configs.empty()) {
      ChartOptions o;
      o.width = 1200;
      o.height = 540;
      o.title = seq + ": mean error per joint, over the frames of all runs";
      o.y_label = "error (mm)";
      std::vector<std::string> joints;
      for (int j = 0; j < kNumJoints; ++j) joints.push_back(JointName(j));
      WriteImageFile(pictures + "/per_joint_" + SafeName(seq) + ".png",
                     GroupedBarChart(joints, joint_configs, joint_means, o));
      ++written;
    }
  }
  std::cout << "wrote " << written << " pictures to " << pictures << "/\n";
  return 0;
}

}  // namespace mocap::cli

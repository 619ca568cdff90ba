// `mocap pose` (a state drawn over every view) and `mocap export` (BVH, CSV, TRC, video).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "commands.h"
#include "mocap/dataset.h"
#include "mocap/experiment.h"
#include "mocap/initialization.h"
#include "mocap/io.h"
#include "mocap/manifest.h"
#include "mocap/motion_export.h"
#include "mocap/skeleton.h"
#include "mocap/tracker.h"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace mocap::cli {

namespace {

bool ParseNumber(const std::string& text, double* v) {
  char* end = nullptr;
  *v = std::strtod(text.c_str(), &end);
  return !text.empty() && end == text.c_str() + text.size() && std::isfinite(*v);
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) {
    const size_t a = cell.find_first_not_of(" \t\r");
    const size_t b = cell.find_last_not_of(" \t\r");
    cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  return cells;
}

State FromJsonArray(const Json& a, int size, const std::string& where) {
  if (!a.is_array() || static_cast<int>(a.size()) != size) {
    throw std::runtime_error(where + ": expected " + std::to_string(size) +
                             " numbers (the model's state)");
  }
  State x(size);
  for (int i = 0; i < size; ++i) {
    if (!a[i].is_number())
      throw std::runtime_error(where + ": value " + std::to_string(i) + " is not a number");
    x[i] = a[i].get<double>();
  }
  return x;
}

// A state from a file: JSON (an array of the state's numbers; an object with "pose" or "state",
// a frames.jsonl record included; or {"joints": {link: [values]}}, named links over the model's
// default pose, angles in degrees and the torso's position in mm) or CSV (a row of the state's
// numbers, or states.csv's rows "frame, state..." of which the one of `frame` is taken).
State ReadStateFile(const std::string& path, const BodyModel& model, int frame) {
  const int size = model.StateSize();
  const std::string text = ReadFile(path);
  if (fs::path(path).extension() == ".json") {
    const Json j = ParseJson(text, path);
    if (j.is_array()) return FromJsonArray(j, size, path);
    if (j.is_object() && j.contains("pose")) return FromJsonArray(j["pose"], size, path + ": pose");
    if (j.is_object() && j.contains("state"))
      return FromJsonArray(j["state"], size, path + ": state");
    if (j.is_object() && j.contains("joints") && j["joints"].is_object()) {
      return StateFromNamedLinks(j["joints"], model, path + ": joints");
    }
    throw std::runtime_error(path + ": expected an array of " + std::to_string(size) +
                             " numbers, or an object with \"pose\", \"state\" or \"joints\"");
  }
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  std::vector<std::pair<int, State>> rows;  // (frame or -1, state)
  while (std::getline(lines, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto cells = SplitCsv(line);
    std::vector<double> v;
    for (const auto& c : cells) {
      double d = 0;
      if (!ParseNumber(c, &d)) break;
      v.push_back(d);
    }
    const std::string where = path + ":" + std::to_string(number);
    if (v.size() != cells.size()) {
      if (rows.empty() && number == 1) continue;  // a header line
      throw std::runtime_error(where + ": expected numbers only");
    }
    if (static_cast<int>(v.size()) == size) {
      rows.push_back({-1, Eigen::Map<State>(v.data(), size)});
    } else if (static_cast<int>(v.size()) == size + 1) {
      rows.push_back({static_cast<int>(v[0]), Eigen::Map<State>(v.data() + 1, size)});
    } else {
      throw std::runtime_error(where + ": " + std::to_string(v.size()) + " values; expected " +
                               std::to_string(size) + " (a state) or " + std::to_string(size + 1) +
                               " (frame, state)");
    }
  }
  for (const auto& [f, x] : rows) {
    if (f == frame) return x;
  }
  if (rows.size() == 1 && rows[0].first < 0) return rows[0].second;
  throw std::runtime_error(path + ": no state for frame " + std::to_string(frame) +
                           (rows.empty() ? " (the file holds none)" : ""));
}

// What `mocap export` has written into a folder, one file name a line (DIR/.mocap_export): a
// second export may replace its own files there, never a file of the user's.
constexpr const char* kExportRecord = ".mocap_export";

std::set<std::string> ExportedNames(const std::string& dir) {
  std::set<std::string> names;
  const std::string record = dir + "/" + kExportRecord;
  if (!fs::exists(record)) return names;
  std::istringstream in(ReadFile(record));
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty()) names.insert(line);
  }
  return names;
}

std::string Frame5(int f) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%05d", f);
  return buf;
}

}  // namespace

int Pose(const std::vector<std::string>& args) {
  CommonOptions common;
  std::string source, state_path, out;
  int frame = -1;
  bool mosaic = false;
  po::options_description desc("options");
  desc.add_options()("source", po::value(&source)->required(),
                     "a result's run folder (OUT/<run>) or an experiment manifest")(
      "frame", po::value(&frame),
      "the sequence frame to draw over (default: the run's first tracked frame, or the "
      "manifest's /dataset/first_frame)")(
      "state", po::value(&state_path),
      "the state to draw: .json (an array of the state's numbers; {\"pose\": [...]}; or "
      "{\"joints\": {\"left_upper_arm\": [a, b, c], ...}} over the default pose, degrees, torso "
      "position mm) or .csv (one row of numbers, or states.csv rows 'frame, state...'). "
      "Default: the run's estimate at --frame, or the manifest's /start/pose, or the "
      "sequence's true state")("out", po::value(&out)->required(),
                               "output folder for the pictures")(
      "mosaic", po::bool_switch(&mosaic), "one picture of every view tiled two across");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("source", 1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm,
             "usage: mocap pose RUN_DIR|MANIFEST [--frame F] [--state FILE] --out DIR [--mosaic]\n"
             "Draws a state over every camera's image of a frame: the model's contour, its "
             "segments and the 15 joints (yellow disks). Writes DIR/pose_<frame>_<camera>.png, "
             "or DIR/pose_<frame>.png with --mosaic."))
    return 0;
  auto limit = common.LimitThreads();
  auto registry = common.LoadRegistry();
  std::shared_ptr<const BodyModel> model;
  std::shared_ptr<SequenceReader> seq;
  State x;
  if (fs::is_directory(source)) {
    if (!IsRunFolder(source)) {
      throw std::runtime_error(source + ": not a run folder (no run.json); give OUT/<run>");
    }
    RunResult r = LoadRunResult(source, *registry);
    model = r.motion.model;
    seq = r.sequence;
    if (frame < 0) frame = r.motion.frames.front();
    if (state_path.empty()) {
      const auto it = std::find(r.motion.frames.begin(), r.motion.frames.end(), frame);
      if (it == r.motion.frames.end()) {
        throw std::runtime_error(source + "/frames.jsonl: frame " + std::to_string(frame) +
                                 " was not tracked (frames " +
                                 std::to_string(r.motion.frames.front()) + ".." +
                                 std::to_string(r.motion.frames.back()) + ")");
      }
      x = r.motion.states[it - r.motion.frames.begin()];
    }
  } else {
    const Json manifest = LoadManifest(source, {});
    const Json m = ExpandRuns(manifest).front().manifest;
    try {
      const std::string dir = EnsureDataset(m, *registry, false);
      seq = std::make_shared<SequenceReader>(OpenDataset(m, dir));
      const Json options = SubjectModelOptions(OptionsOf(m["model"]), *seq);
      model = registry->CreateModel(m["model"].value("type", ""),
                                    ConfigNode(options, "/model/options"), "/model/type");
    } catch (const ConfigError& e) {
      throw std::runtime_error(source + ": " + e.what());
    }
    if (frame < 0) frame = m["dataset"].value("first_frame", 0);
    if (state_path.empty() && m.contains("start") && m["start"].contains("pose")) {
      // The manifest's starting pose: what a user checks before a run without ground truth.
      try {
        x = StateFromNamedLinks(m["start"]["pose"], *model, "/start/pose");
      } catch (const ConfigError& e) {
        throw std::runtime_error(source + ": " + e.what());
      }
    } else if (state_path.empty()) {
      if (seq->states().empty() || frame >= static_cast<int>(seq->states().size()) ||
          !StateFitsModel(*model, static_cast<int>(seq->states()[frame].size()))) {
        throw std::runtime_error(seq->dir() + ": no true state of the model at frame " +
                                 std::to_string(frame) +
                                 "; give --state FILE or a starting pose in /start/pose");
      }
      x = StateForModel(*model, seq->states()[frame]);
    }
  }
  if (frame < 0 || frame >= seq->header().frame_count) {
    throw std::runtime_error(seq->dir() + ": no frame " + std::to_string(frame) + " (" +
                             std::to_string(seq->header().frame_count) + " frames)");
  }
  if (!state_path.empty()) x = ReadStateFile(state_path, *model, frame);
  std::vector<cv::Mat> tiles;
  for (size_t c = 0; c < seq->cameras().size(); ++c) {
    const Camera& cam = seq->cameras()[c];
    const cv::Mat img = DrawModel(seq->Image(frame, static_cast<int>(c)), cam, *model, x,
                                  cam.name + "  frame " + std::to_string(frame));
    if (mosaic) {
      tiles.push_back(img);
    } else {
      const std::string path = out + "/pose_" + Frame5(frame) + "_" + cam.name + ".png";
      WriteImageFile(path, img);
      std::cout << "wrote " << path << "\n";
    }
  }
  if (mosaic) {
    const std::string path = out + "/pose_" + Frame5(frame) + ".png";
    WriteImageFile(path, Mosaic(tiles));
    std::cout << "wrote " << path << "\n";
  }
  return 0;
}

int Export(const std::vector<std::string>& args) {
  CommonOptions common;
  std::vector<std::string> results;
  std::string out, formats_text;
  po::options_description desc("options");
  desc.add_options()("result", po::value(&results)->required()->composing(),
                     "a run folder (OUT/<run>) or a results folder (every run in it)")(
      "out", po::value(&out)->required(), "output folder")(
      "formats", po::value(&formats_text)->default_value("bvh,csv,trc,c3d,video"),
      "comma-separated: bvh, csv, trc, c3d, video");
  common.Add(&desc);
  po::positional_options_description pos;
  pos.add("result", -1);
  po::variables_map vm;
  if (!Parse(args, desc, pos, &vm,
             "usage: mocap export RESULT... --out DIR [--formats bvh,csv,trc,c3d,video]\n"
             "Writes, per run: DIR/<run>.bvh (the tracked body's hierarchy and motion, mm, y up; "
             "Blender: File > Import > Motion Capture, scale 0.001), DIR/<run>_joints.csv (15 "
             "joints and 20 endpoints, mm, world z up), DIR/<run>.trc (the 15 joints as OpenSim "
             "markers, mm, y up), DIR/<run>.c3d (the 15 joints as C3D points, float, mm, z up) "
             "and DIR/<run>_overlay.avi (MJPG, the model over every view)."))
    return 0;
  std::set<std::string> formats;
  for (const auto& f : SplitCsv(formats_text)) {
    if (f != "bvh" && f != "csv" && f != "trc" && f != "c3d" && f != "video") {
      throw po::error("--formats: unknown format \"" + f + "\" (bvh, csv, trc, c3d, video)");
    }
    formats.insert(f);
  }
  if (formats.empty()) throw po::error("--formats: none given (bvh, csv, trc, c3d, video)");
  std::vector<std::string> runs;
  for (const auto& r : results) {
    if (IsRunFolder(r)) {
      runs.push_back(r);
      continue;
    }
    if (!fs::is_directory(r)) throw std::runtime_error(r + ": no such folder");
    const auto found = RunFoldersOf(r);
    if (found.empty()) {
      throw std::runtime_error(r +
                               ": neither a run folder (run.json) nor a results folder "
                               "holding runs");
    }
    runs.insert(runs.end(), found.begin(), found.end());
  }
  auto limit = common.LimitThreads();
  auto registry = common.LoadRegistry();
  // Every run is read, and every file it would write is checked, before anything is written: a
  // file in --out that export did not write is refused, and then nothing is written at all.
  std::vector<RunResult> loaded;
  std::set<std::string> names;
  for (const auto& dir : runs) {
    loaded.push_back(LoadRunResult(dir, *registry));
    const std::string name = SafeName(loaded.back().name);
    if (!names.insert(name).second) {
      throw std::runtime_error(dir + ": another run exported here is also named \"" + name +
                               "\"; export them to different --out folders");
    }
  }
  if (fs::exists(out) && !fs::is_directory(out)) {
    throw std::runtime_error(out + ": is a file, not an output folder");
  }
  // The file each format writes per run, the one table the check and the writes share.
  const std::map<std::string, std::string> suffix = {{"bvh", ".bvh"},
                                                     {"csv", "_joints.csv"},
                                                     {"trc", ".trc"},
                                                     {"c3d", ".c3d"},
                                                     {"video", "_overlay.avi"}};
  std::set<std::string> exported = ExportedNames(out);
  for (const std::string& name : names) {
    for (const std::string& format : formats) {
      const std::string file = name + suffix.at(format);
      if (fs::exists(out + "/" + file) && !exported.count(file)) {
        throw std::runtime_error(out + "/" + file +
                                 ": exists and was not written by mocap export; nothing was "
                                 "written (move it, or choose another --out)");
      }
    }
  }
  for (const RunResult& r : loaded) {
    const std::string name = SafeName(r.name);
    for (const std::string& format : formats) {
      const std::string file = name + suffix.at(format), path = out + "/" + file;
      if (format == "bvh") WriteFileAtomic(path, BvhText(r.motion));
      if (format == "csv") WriteFileAtomic(path, JointsCsvText(r.motion));
      if (format == "trc") WriteFileAtomic(path, TrcText(r.motion, file));
      if (format == "c3d") WriteC3d(path, MotionC3d(r.motion), C3dWriteOptions{});
      if (format == "video") WriteOverlayVideo(path, *r.sequence, r.motion);
      std::cout << "wrote " << path << "\n";
      if (exported.insert(file).second) {
        std::string text;
        for (const std::string& n : exported) text += n + "\n";
        WriteFileAtomic(out + "/" + kExportRecord, text);
      }
    }
  }
  return 0;
}

}  // namespace mocap::cli

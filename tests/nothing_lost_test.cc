// Nothing of the user's is lost and no result is silently wrong: output paths checked before
// anything is written, one writer per results folder, resume that compares the frame range,
// finished runs kept when another fails, stale private folders of killed processes cleaned, and
// a grid run killed with SIGKILL at random moments ending byte-identical to an uninterrupted one.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "mocap/config.h"
#include "mocap/io.h"
#include "mocap/results_folder.h"
#include "test_util.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

const std::string kMocap = std::string(MOCAP_BINARY_DIR) + "/bin/mocap";
const std::string kPlugins = std::string(" --plugin-dir ") + MOCAP_PLUGIN_DIR;

// A small sequence (2 cameras at 328x245, 3 frames) made once per test binary run, as the
// runner would make it (with its synthesis record).
std::string SmallSequence() { return std::string(MOCAP_BINARY_DIR) + "/test_output/lost_seq"; }

Json SmallSynth() {
  return {{"frames", 3}, {"cameras", 2}, {"width", 328}, {"height", 245}, {"seed", 7}};
}

// A grid of `points` runs (particles 10, 12, ...) of 3 frames each, cheap enough to run many
// times: ISA with 3 layers.
Json Grid(int points) {
  Json values = Json::array();
  for (int p = 0; p < points; ++p) values.push_back(10 + 2 * p);
  return {
      {"name", "lost"},
      {"seed", 3},
      {"dataset", {{"path", SmallSequence()}, {"synthesize", SmallSynth()}}},
      {"model", {{"type", "cone_body"}}},
      {"likelihood", {{"type", "ocm"}}},
      {"search", Json::array({{{"type", "isa"}, {"options", {{"layers", 3}}}}})},
      {"output", {{"overlays", 1}}},
      {"grid",
       {{"axes",
         Json::array(
             {{{"name", "p"}, {"pointer", "/search/0/options/particles"}, {"values", values}}})}}}};
}

std::string Write(const std::string& path, const Json& m) {
  WriteFileAtomic(path, m.dump(2));
  return path;
}

struct Outcome {
  int status;
  std::string log;
};

Outcome Mocap(const std::string& args, const std::string& log) {
  const int status = testing::Shell(kMocap + " " + args + kPlugins, log);
  return {status, ReadFile(log)};
}

// The results a run leaves, without what differs between two identical runs (timing): each
// run's frames.jsonl byte for byte, its run.json without seconds_per_frame, its overlay files.
std::map<std::string, std::string> Results(const std::string& out) {
  std::map<std::string, std::string> r;
  for (const auto& e : fs::directory_iterator(out)) {
    const std::string name = e.path().filename().string();
    if (!e.is_directory()) continue;
    r[name + "/frames.jsonl"] = ReadFile(e.path().string() + "/frames.jsonl");
    Json run = Json::parse(ReadFile(e.path().string() + "/run.json"));
    run.erase("seconds_per_frame");
    r[name + "/run.json"] = run.dump();
    for (const auto& f : fs::directory_iterator(e.path())) {
      if (f.path().extension() == ".png") r[name + "/" + f.path().filename().string()] = "png";
    }
  }
  return r;
}

// Hidden work folders or temporaries anywhere below `dir` (the lock and marker files aside).
std::vector<std::string> Leftovers(const std::string& dir) {
  std::vector<std::string> left;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name[0] == '.' && name != kResultsLock && name != kResultsMarker)
      left.push_back(e.path().string());
  }
  return left;
}

class NothingLost : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Make the shared sequence once (a run of the grid's first point, 1 frame).
    // ctest runs each test in its own process, in parallel: folders of their own.
    const std::string dir = testing::FreshDir("lost_setup_" + std::to_string(::getpid()));
    Json m = Grid(1);
    m.erase("grid");
    ASSERT_EQ(testing::Shell(kMocap + " run -q " + Write(dir + "/m.json", m) + " --out " + dir +
                                 "/out --max-frames 1" + kPlugins,
                             dir + "/log"),
              0)
        << ReadFile(dir + "/log");
  }
};

// ---- User data destroyed ----------------------------------------------------------------------

TEST_F(NothingLost, SynthOutDotInAUsersFolderIsRefusedAndTheFolderKept) {
  const std::string dir = testing::FreshDir("lost_synth_dot");
  { std::ofstream(dir + "/thesis.tex") << "years of work"; }
  // From inside the folder, as a user would type it.
  const int rc =
      testing::Shell("cd " + dir + " && " + kMocap + " synth --frames 1 --out ." + kPlugins,
                     dir + "/../lost_synth_dot.log");
  const std::string log = ReadFile(dir + "/../lost_synth_dot.log");
  EXPECT_EQ(rc, 1) << log;
  EXPECT_NE(log.find(". exists and holds no sequence; nothing in it is touched"), std::string::npos)
      << log;
  EXPECT_EQ(ReadFile(dir + "/thesis.tex"), "years of work");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST_F(NothingLost, SynthOutFileIsRefusedAndTheFileKept) {
  const std::string dir = testing::FreshDir("lost_synth_file");
  { std::ofstream(dir + "/f.txt") << "mine"; }
  const Outcome o = Mocap("synth --frames 1 --out " + dir + "/f.txt", dir + "/log");
  EXPECT_EQ(o.status, 1) << o.log;
  EXPECT_NE(o.log.find("f.txt is a file"), std::string::npos) << o.log;
  EXPECT_EQ(ReadFile(dir + "/f.txt"), "mine");
}

TEST_F(NothingLost, SynthesizeOverARealSequenceWithoutARecordIsRefusedAndItIsKept) {
  const std::string dir = testing::FreshDir("lost_real_seq");
  // A recorded sequence: a copy of ours without the synthesis record.
  fs::copy(SmallSequence(), dir + "/recorded", fs::copy_options::recursive);
  fs::remove(dir + "/recorded/synth_request.json");
  const std::string before = ReadFile(dir + "/recorded/ground_truth/states.csv");
  Json m = Grid(1);
  m.erase("grid");
  m["dataset"]["path"] = dir + "/recorded";
  const std::string manifest = Write(dir + "/m.json", m);
  for (const std::string& command :
       {"check " + manifest, "run -q " + manifest + " --out " + dir + "/out"}) {
    const Outcome o = Mocap(command, dir + "/log");
    EXPECT_EQ(o.status, 1) << command << o.log;
    EXPECT_NE(o.log.find("holds a sequence that no mocap synthesis made"), std::string::npos)
        << o.log;
  }
  EXPECT_EQ(ReadFile(dir + "/recorded/ground_truth/states.csv"), before);
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

TEST_F(NothingLost, RunOutThatIsAFileOrAUsersFolderIsRefusedBeforeAnythingIsWritten) {
  const std::string dir = testing::FreshDir("lost_run_out");
  { std::ofstream(dir + "/f.txt") << "mine"; }
  fs::create_directories(dir + "/notes");
  { std::ofstream(dir + "/notes/keep.txt") << "mine too"; }
  Json m = Grid(1);
  m.erase("grid");
  // A fresh dataset path: nothing may be synthesized when the output is refused.
  m["dataset"]["path"] = dir + "/never_made";
  const std::string manifest = Write(dir + "/m.json", m);
  Outcome o = Mocap("run -q " + manifest + " --out " + dir + "/f.txt", dir + "/log");
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("f.txt: is a file, not a results folder"), std::string::npos) << o.log;
  o = Mocap("run -q " + manifest + " --out " + dir + "/notes", dir + "/log");
  EXPECT_EQ(o.status, 1);
  EXPECT_NE(o.log.find("notes: exists and holds files mocap did not write"), std::string::npos)
      << o.log;
  EXPECT_EQ(ReadFile(dir + "/f.txt"), "mine");
  EXPECT_EQ(ReadFile(dir + "/notes/keep.txt"), "mine too");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir + "/notes"), fs::directory_iterator()), 1);
  EXPECT_FALSE(fs::exists(dir + "/never_made"));
}

// ---- Results lost or wrong --------------------------------------------------------------------

TEST_F(NothingLost, GridLabelsThatMapToOneRunNameAreRefusedByCheck) {
  const std::string dir = testing::FreshDir("lost_labels");
  Json m = Grid(1);
  m["grid"]["axes"][0] = {
      {"name", "p"},
      {"variants", Json::array({{{"label", "p/16"}, {"set", {{"/seed", 1}}}},
                                {{"label", "p_16"}, {"set", {{"/seed", 2}}}}})}};
  const Outcome o = Mocap("check " + Write(dir + "/m.json", m), dir + "/log");
  EXPECT_EQ(o.status, 1) << o.log;
  EXPECT_NE(o.log.find("\"p/16\" and \"p_16\" both get the run folder name p_16"),
            std::string::npos)
      << o.log;
  // A label of dots would name the results folder's parent.
  m["grid"]["axes"][0]["variants"] = Json::array(
      {{{"label", ".."}, {"set", {{"/seed", 1}}}}, {{"label", "a"}, {"set", Json::object()}}});
  const Outcome dots = Mocap("check " + Write(dir + "/m.json", m), dir + "/log");
  EXPECT_EQ(dots.status, 0) << dots.log;  // accepted, as the folder "_.."
}

TEST_F(NothingLost, OneFailingRunKeepsTheRunsAlreadyFinished) {
  const std::string dir = testing::FreshDir("lost_failing");
  // Two sequences, the second with a frame's image truncated: `check` cannot see that (it opens
  // no images), the run fails at that frame.
  fs::copy(SmallSequence(), dir + "/good", fs::copy_options::recursive);
  fs::copy(SmallSequence(), dir + "/bad", fs::copy_options::recursive);
  const std::string image = dir + "/bad/images/C2/00002.png";
  const std::string bytes = ReadFile(image).substr(0, 40);
  { std::ofstream(image, std::ios::binary | std::ios::trunc) << bytes; }
  Json m = Grid(1);
  m["dataset"].erase("synthesize");
  m["grid"]["axes"][0] = {{"name", "seq"},
                          {"pointer", "/dataset/path"},
                          {"values", Json::array({dir + "/good", dir + "/bad"})}};
  const std::string manifest = Write(dir + "/m.json", m);
  const Outcome o = Mocap("run -q " + manifest + " --out " + dir + "/out", dir + "/log");
  EXPECT_EQ(o.status, 1) << o.log;
  EXPECT_NE(o.log.find("00002.png"), std::string::npos) << o.log;
  // The good run is complete and kept; no summary claims a complete set.
  std::vector<std::string> runs;
  for (const auto& e : fs::directory_iterator(dir + "/out"))
    if (e.is_directory()) runs.push_back(e.path().filename().string());
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_TRUE(fs::exists(dir + "/out/" + runs[0] + "/run.json"));
  EXPECT_FALSE(fs::exists(dir + "/out/summary.json"));
  EXPECT_TRUE(Leftovers(dir + "/out").empty());
}

TEST_F(NothingLost, ResumeComparesTheFrameRange) {
  const std::string dir = testing::FreshDir("lost_range");
  Json m = Grid(1);
  m.erase("grid");
  const std::string manifest = Write(dir + "/m.json", m);
  const std::string out = dir + "/out";
  const std::string run = "run -q " + manifest + " --out " + out;
  auto frames_of = [&] {
    return Json::parse(ReadFile(out + "/summary.json"))["runs"][0]["frames"].get<int>();
  };
  // A 2-frame result is not "complete" for a full request: it is redone with all 3 frames.
  ASSERT_EQ(Mocap(run + " --max-frames 2", dir + "/log").status, 0);
  EXPECT_EQ(frames_of(), 2);
  Outcome o = Mocap("run " + manifest + " --out " + out, dir + "/log");
  ASSERT_EQ(o.status, 0) << o.log;
  EXPECT_NE(o.log.find("redone: it covers frames 0..1"), std::string::npos) << o.log;
  EXPECT_EQ(frames_of(), 3);
  const auto full = Results(out);
  // A shorter request never replaces the longer result.
  o = Mocap(run + " --max-frames 1", dir + "/log");
  EXPECT_EQ(o.status, 1) << o.log;
  EXPECT_NE(o.log.find("a shorter run would replace longer results"), std::string::npos) << o.log;
  EXPECT_EQ(Results(out), full);
  // --max-frames beyond the sequence is the whole sequence: complete, skipped.
  o = Mocap("run " + manifest + " --out " + out + " --max-frames 99", dir + "/log");
  ASSERT_EQ(o.status, 0) << o.log;
  EXPECT_NE(o.log.find("complete, skipped"), std::string::npos) << o.log;
  EXPECT_EQ(frames_of(), 3);
  // run.json without its frames.jsonl is not a result: redone, identical.
  const std::string name = Json::parse(ReadFile(out + "/summary.json"))["runs"][0]["name"];
  fs::remove(out + "/" + name + "/frames.jsonl");
  o = Mocap("run " + manifest + " --out " + out, dir + "/log");
  ASSERT_EQ(o.status, 0) << o.log;
  EXPECT_NE(o.log.find("redone: its frames.jsonl is missing"), std::string::npos) << o.log;
  EXPECT_EQ(Results(out), full);
}

TEST_F(NothingLost, StalePrivateFoldersOfKilledProcessesAreCleaned) {
  const std::string dir = testing::FreshDir("lost_stale");
  // PIDs above the kernel's pid_max (at most 2^22) belong to no process.
  const std::string dead = "999999999";
  fs::create_directories(dir + "/.seq.partial" + dead + "/images");
  fs::create_directories(dir + "/.seq.partial" + std::to_string(::getppid()));  // alive
  Write(dir + "/synth.json", {{"frames", 1}, {"cameras", 1}, {"width", 64}, {"height", 48}});
  const Outcome s = Mocap("synth " + dir + "/synth.json --out " + dir + "/seq", dir + "/log");
  ASSERT_EQ(s.status, 0) << s.log;
  EXPECT_FALSE(fs::exists(dir + "/.seq.partial" + dead));
  EXPECT_TRUE(fs::exists(dir + "/.seq.partial" + std::to_string(::getppid())));
  // In a results folder every private folder is a dead writer's once the folder is locked.
  Json m = Grid(1);
  m.erase("grid");
  const std::string manifest = Write(dir + "/m.json", m);
  ASSERT_EQ(
      Mocap("run -q " + manifest + " --out " + dir + "/out --max-frames 1", dir + "/log").status,
      0);
  fs::create_directories(dir + "/out/.lost.partial" + dead);
  { std::ofstream(dir + "/out/.summary.json.tmp.123.0") << "{"; }
  const Outcome r =
      Mocap("run -q " + manifest + " --out " + dir + "/out --max-frames 1", dir + "/log");
  ASSERT_EQ(r.status, 0) << r.log;
  EXPECT_TRUE(Leftovers(dir + "/out").empty());
}

// A true pelvis marked absent (nan) in one frame: that frame has no relative error, and the run's
// relative error is the mean over the other frames (it was null for the whole run), which
// `mocap report` reads.
TEST_F(NothingLost, AbsentPelvisLeavesOnlyThatFrameOutOfTheRelativeError) {
  const std::string dir = testing::FreshDir("lost_nan_pelvis");
  fs::copy(SmallSequence(), dir + "/seq", fs::copy_options::recursive);
  fs::remove(dir + "/seq/synth_request.json");
  const std::string csv = dir + "/seq/ground_truth/endpoints.csv";
  std::vector<std::string> lines;
  {
    std::ifstream in(csv);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  // Line 3 is frame 1; columns x1,y1,z1 (after the frame column) are the pelvis (kTorsoDistal).
  std::vector<std::string> cells;
  std::stringstream row(lines[2]);
  for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
  for (int i = 4; i <= 6; ++i) cells[i] = "nan";
  lines[2].clear();
  for (size_t i = 0; i < cells.size(); ++i) lines[2] += (i ? "," : "") + cells[i];
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  WriteFileAtomic(csv, text);
  Json m = Grid(1);
  m.erase("grid");
  m["dataset"] = {{"path", dir + "/seq"}};
  const Outcome o =
      Mocap("run -q " + Write(dir + "/m.json", m) + " --out " + dir + "/out", dir + "/log");
  ASSERT_EQ(o.status, 0) << o.log;
  const Json run = Json::parse(ReadFile(dir + "/out/summary.json"))["runs"][0];
  EXPECT_TRUE(run["relative_error_mm"]["mean"].is_number()) << run.dump();
  EXPECT_EQ(run["relative_error_mm"]["frames"], 2);
  EXPECT_EQ(run["error_mm"]["frames"], 3);
  EXPECT_EQ(testing::Shell(kMocap + " report " + dir + "/out", dir + "/log"), 0)
      << ReadFile(dir + "/log");
}

// ---- Concurrency and faults ---------------------------------------------------------------------

// Starts `mocap ARGS` in the background; its output goes to `log`.
pid_t Spawn(const std::string& args, const std::string& log) {
  const std::string command = "exec " + kMocap + " " + args + kPlugins + " > " + log + " 2>&1";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

class FaultInjection : public NothingLost {
 protected:
  // The uninterrupted reference of Grid(4), made once.
  static const std::map<std::string, std::string>& Reference() {
    static const auto* reference = [] {
      const std::string dir = testing::FreshDir("lost_reference_" + std::to_string(::getpid()));
      const std::string manifest = Write(dir + "/m.json", Grid(4));
      EXPECT_EQ(testing::Shell(kMocap + " run -q " + manifest + " --out " + dir + "/out" + kPlugins,
                               dir + "/log"),
                0)
          << ReadFile(dir + "/log");
      return new std::map<std::string, std::string>(Results(dir + "/out"));
    }();
    return *reference;
  }
};

TEST_F(FaultInjection, GridKilledAtRandomMomentsResumesByteIdentically) {
  const auto& reference = Reference();
  ASSERT_EQ(reference.size(), 4u * 3u);
  const std::string dir = testing::FreshDir("lost_kill");
  { std::ofstream(dir + "/mine.txt") << "mine"; }
  const std::string manifest = Write(dir + "/m.json", Grid(4));
  const std::string out = dir + "/out";
  // Time one uninterrupted attempt, then kill attempts at random moments within it.
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(Wait(Spawn("run -q " + manifest + " --out " + dir + "/timing", dir + "/log")), 0);
  const double full_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::mt19937 rng(20261216);
  std::uniform_real_distribution<double> moment(0.05, 0.95);
  int killed = 0;
  for (int attempt = 0; attempt < 12; ++attempt) {
    const pid_t pid = Spawn("run -q " + manifest + " --out " + out, dir + "/log");
    // Later attempts have less left to do: the moments shrink so that most still hit work.
    const double ms = moment(rng) * full_ms / (1 + attempt / 4);
    std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long>(ms * 1000)));
    if (::kill(pid, SIGKILL) == 0) ++killed;
    Wait(pid);
  }
  EXPECT_GE(killed, 10);
  const Outcome last = Mocap("run -q " + manifest + " --out " + out, dir + "/log");
  ASSERT_EQ(last.status, 0) << last.log;
  EXPECT_EQ(Results(out), reference);
  EXPECT_TRUE(Leftovers(out).empty());
  EXPECT_EQ(Json::parse(ReadFile(out + "/summary.json"))["runs"].size(), 4u);
  EXPECT_EQ(ReadFile(dir + "/mine.txt"), "mine");
}

TEST_F(FaultInjection, ConcurrentRunsOnOneOutAreRefusedOrWaitedForNeverMixed) {
  const auto& reference = Reference();
  const std::string dir = testing::FreshDir("lost_concurrent");
  const std::string manifest = Write(dir + "/m.json", Grid(4));
  // Refused: while another process holds the folder (here the test itself), a run fails at
  // once naming the owner's PID, and touches nothing.
  {
    const std::string out = dir + "/refused";
    ASSERT_EQ(
        Mocap("run -q " + manifest + " --out " + out + " --max-frames 1", dir + "/log").status, 0);
    const auto before = Results(out);
    {
      const ResultsFolderLock held(out, false, true);
      const Outcome o = Mocap("run -q " + manifest + " --out " + out, dir + "/log");
      EXPECT_EQ(o.status, 1) << o.log;
      EXPECT_NE(o.log.find("another mocap (pid " + std::to_string(::getpid()) + ")"),
                std::string::npos)
          << o.log;
      EXPECT_EQ(Results(out), before);
    }
    // Two real runs at once: the later one is refused (exit 1, the message above) unless the
    // first finished before it asked; either way the results are the reference's.
    fs::remove_all(out);
    const pid_t a = Spawn("run -q " + manifest + " --out " + out, dir + "/a.log");
    const pid_t b = Spawn("run -q " + manifest + " --out " + out, dir + "/b.log");
    const int ra = Wait(a), rb = Wait(b);
    const std::string la = ReadFile(dir + "/a.log"), lb = ReadFile(dir + "/b.log");
    EXPECT_TRUE(ra == 0 || rb == 0) << la << lb;
    if (ra != 0) {
      EXPECT_NE(la.find("another mocap (pid"), std::string::npos) << la;
    }
    if (rb != 0) {
      EXPECT_NE(lb.find("another mocap (pid"), std::string::npos) << lb;
    }
    EXPECT_EQ(Results(out), reference);
    EXPECT_TRUE(Leftovers(out).empty());
  }
  // Waited for: both succeed, the second finds every run complete.
  {
    const std::string out = dir + "/waited";
    const pid_t a = Spawn("run -q " + manifest + " --out " + out + " --wait", dir + "/a.log");
    const pid_t b = Spawn("run " + manifest + " --out " + out + " --wait", dir + "/b.log");
    EXPECT_EQ(Wait(a), 0) << ReadFile(dir + "/a.log");
    EXPECT_EQ(Wait(b), 0) << ReadFile(dir + "/b.log");
    EXPECT_EQ(Results(out), reference);
    EXPECT_EQ(Json::parse(ReadFile(out + "/summary.json"))["runs"].size(), 4u);
    EXPECT_TRUE(Leftovers(out).empty());
  }
}

}  // namespace
}  // namespace mocap

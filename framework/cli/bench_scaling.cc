// `mocap bench --scaling`: the figures of one configuration again with one setting changed at a
// time (threads, particles per layer, cameras, triangles of the skinned mesh), and a line fit
// of how the cost grows with each.
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <iostream>
#include <set>

#include "bench_measure.h"
#include "mocap/tracker.h"

namespace mocap::cli::bench {
namespace {

// The sampling stages and their budget option; other stages (ceres_refine) keep theirs.
const std::set<std::string>& SamplingStages() {
  static const std::set<std::string> s = {"apf", "isa", "hd_apf", "hd_isa", "partitioned"};
  return s;
}

// Least squares y = intercept + slope x and its R^2; the slope of log y on log x (the exponent
// of a power law; below 1 also when the cost has a fixed part); and in words how y grows.
struct Fit {
  double intercept = 0, slope = 0, r2 = 0, exponent = 0;
  std::string growth;
  bool ok = false;
};

// slope, intercept and R^2 of b on a; false when a is constant.
bool Line(const std::vector<double>& a, const std::vector<double>& b, double* slope,
          double* intercept, double* r2) {
  const int n = static_cast<int>(a.size());
  double ma = 0, mb = 0;
  for (int i = 0; i < n; ++i) ma += a[i] / n, mb += b[i] / n;
  double saa = 0, sab = 0, sbb = 0;
  for (int i = 0; i < n; ++i) {
    saa += (a[i] - ma) * (a[i] - ma);
    sab += (a[i] - ma) * (b[i] - mb);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  if (!(saa > 0)) return false;
  *slope = sab / saa;
  *intercept = mb - *slope * ma;
  *r2 = sbb > 0 ? sab * sab / (saa * sbb) : 1.0;
  return true;
}

// In words: "about constant" when the line changes y by less than 10% of its mean over the
// sweep; "linear" when the line explains 95% of the variance; otherwise the power law's
// exponent decides (and the figures were noisy or curved).
Fit FitGrowth(const std::vector<double>& x, const std::vector<double>& y) {
  Fit f;
  if (x.size() < 2 || !Line(x, y, &f.slope, &f.intercept, &f.r2)) return f;
  std::vector<double> lx, ly;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!(x[i] > 0) || !(y[i] > 0)) return f;
    lx.push_back(std::log(x[i]));
    ly.push_back(std::log(y[i]));
  }
  double unused, unused_r2;
  if (!Line(lx, ly, &f.exponent, &unused, &unused_r2)) return f;
  const auto [x_min, x_max] = std::minmax_element(x.begin(), x.end());
  double mean = 0;
  for (double v : y) mean += v / y.size();
  if (std::abs(f.slope) * (*x_max - *x_min) < 0.1 * mean) {
    f.growth = "about constant";
  } else if (f.r2 >= 0.95) {
    f.growth = "linear";
  } else {
    f.growth = std::string(f.exponent < 0.85   ? "sublinear"
                           : f.exponent > 1.15 ? "superlinear"
                                               : "about linear") +
               " (R^2 below 0.95: noisy or curved)";
  }
  f.ok = true;
  return f;
}

// "-> Y = a + b per X (R^2 r): linear; log-log slope e" and its JSON.
Json PrintFit(const std::string& y_name, const std::string& x_name, const std::vector<double>& x,
              const std::vector<double>& y, int precision) {
  const Fit f = FitGrowth(x, y);
  if (!f.ok) return nullptr;
  char line[300];
  std::snprintf(line, sizeof line,
                "    -> %s = %.*f + %.*f per %s (R^2 %.3f): %s; log-log slope %.2f", y_name.c_str(),
                precision, f.intercept, precision + 2, f.slope, x_name.c_str(), f.r2,
                f.growth.c_str(), f.exponent);
  std::cout << line << "\n";
  return {{"y", y_name},       {"x", x_name}, {"intercept", f.intercept},
          {"slope", f.slope},  {"r2", f.r2},  {"loglog_slope", f.exponent},
          {"growth", f.growth}};
}

Json Point(const Figures& f) {
  return {{"cameras", f.cameras},
          {"triangles", f.triangles},
          {"vertices", f.vertices},
          {"threads", f.threads},
          {"samples_per_frame", f.samples_per_frame},
          {"us_per_pose", f.pose_best_seconds * 1e6},
          {"us_per_pose_per_camera", f.BestPoseCameraMicroseconds()},
          {"us_per_pose_per_camera_mean", f.PoseCameraMicroseconds()},
          {"posing_us_per_pose", f.posing_seconds * 1e6},
          {"s_per_frame", f.frame_seconds},
          {"mean_error_mm", f.mean_error_mm}};
}

void Print(const char* format, ...) __attribute__((format(printf, 1, 2)));
void Print(const char* format, ...) {
  char line[300];
  va_list args;
  va_start(args, format);
  std::vsnprintf(line, sizeof line, format, args);
  va_end(args);
  std::cout << line << std::flush;
}

// The triangle counts of the skinned mesh sweep: about 1000 to 8000 by "target_triangles"
// (decimation); the generated mesh (no "mesh" option) first gets enough "segments" around its
// rings to have 8000 or more. Returns the model options per point, empty when the model has no
// such options.
std::vector<Json> TriangleOptions(const PluginRegistry& registry, const Json& run,
                                  const SequenceReader& seq, std::string* note) {
  if (run["model"]["type"] != "skinned_mesh") {
    *note = run["model"]["type"].get<std::string>() +
            ": no triangle sweep (its mesh is fixed; the sweep is the skinned_mesh model's)";
    return {};
  }
  const std::vector<int> targets = {1000, 2000, 4000, 8000};
  Json base = OptionsOf(run["model"]);
  base.erase("target_triangles");
  auto triangles = [&](const Json& options) {
    auto model = registry.CreateModel(
        "skinned_mesh", ConfigNode(SubjectModelOptions(options, seq), "/model/options"),
        "/model/type");
    return static_cast<int>(model->RestMesh().triangles.size());
  };
  int full = 0;
  if (base.contains("mesh")) {
    full = triangles(base);
    *note = "skinned_mesh: the loaded mesh has " + std::to_string(full) +
            " triangles, decimated by target_triangles";
    if (full < targets.back()) {
      *note +=
          " (decimation only reduces: without the \"mesh\" option the generated mesh "
          "reaches 8000)";
    }
  } else {
    // The generated mesh's resolution grows with the vertices per ring.
    for (int segments : {16, 24, 32, 48, 64, 96, 128}) {
      base["segments"] = segments;
      full = triangles(base);
      if (full >= targets.back()) break;
    }
    *note = "skinned_mesh: the generated mesh with segments " + base["segments"].dump() + " has " +
            std::to_string(full) + " triangles, decimated by target_triangles";
  }
  std::vector<Json> out;
  for (int t : targets) {
    if (t >= full) break;
    Json o = base;
    o["target_triangles"] = t;
    out.push_back(o);
  }
  out.push_back(base);                            // the whole mesh: the largest point
  if (full > 2 * targets.back()) out.pop_back();  // far beyond the sweep's range
  return out;
}

}  // namespace

Json Scaling(const PluginRegistry& registry, const Json& run, const Sequence& sequence,
             std::uint64_t seed, const ScalingSetting& setting) {
  Setting base;
  base.poses = setting.poses;
  base.cameras = setting.cameras;
  base.posing = false;
  const int all = static_cast<int>(sequence.reader->cameras().size());
  const int cameras = setting.cameras > 0 ? std::min(setting.cameras, all) : all;
  Json out;
  Print(
      "  scaling              %d frames per point; us: the fastest of %d batches of %d poses; "
      "%d cameras, %d thread%s unless varied\n",
      sequence.range.count, base.reps, setting.poses, cameras, setting.threads,
      setting.threads == 1 ? "" : "s");

  // Threads (no other limit may be alive: tbb::global_control takes the smallest).
  {
    Print("    %-9s %15s %12s\n", "threads", "us/pose/camera", "s/frame");
    std::vector<Figures> fs;
    for (int t : {1, 2}) {
      tbb::global_control limit(tbb::global_control::max_allowed_parallelism, t);
      fs.push_back(Measure(registry, run, sequence, seed, base));
      Print("    %-9d %15.1f %12.3f\n", fs.back().threads, fs.back().BestPoseCameraMicroseconds(),
            fs.back().frame_seconds);
      out["threads"].push_back(Point(fs.back()));
    }
    const double pose = fs[0].pose_best_seconds / fs[1].pose_best_seconds;
    const double frame = fs[0].frame_seconds / fs[1].frame_seconds;
    Print(
        "    -> %d threads: %.2fx faster per pose, %.2fx per frame (parallel efficiency %.0f%%)\n",
        fs[1].threads, pose, frame, 100 * frame / fs[1].threads);
    out["fits"]["threads"] = {{"speedup_per_pose", pose}, {"speedup_per_frame", frame}};
  }
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, setting.threads);

  // Particles per layer, on every sampling stage.
  {
    bool any = false;
    for (const auto& stage : run["search"]) any |= SamplingStages().count(stage["type"]) > 0;
    if (!any) {
      Print("    particles: no sampling stage (apf, isa, hd_apf, hd_isa, partitioned)\n");
    } else {
      Print("    %-15s %13s %15s %12s\n", "particles/layer", "samples/frame", "us/pose/camera",
            "s/frame");
      std::vector<double> x, y;
      for (int p : {50, 100, 150, 200, 250}) {
        Json m = run;
        for (auto& stage : m["search"]) {
          if (SamplingStages().count(stage["type"])) stage["options"]["particles"] = p;
        }
        const Figures f = Measure(registry, m, sequence, seed, base);
        Print("    %-15d %13lld %15.1f %12.3f\n", p, static_cast<long long>(f.samples_per_frame),
              f.BestPoseCameraMicroseconds(), f.frame_seconds);
        Json point = Point(f);
        point["particles_per_layer"] = p;
        out["particles"].push_back(point);
        x.push_back(p);
        y.push_back(f.frame_seconds);
      }
      out["fits"]["particles"] = PrintFit("s/frame", "particle per layer", x, y, 3);
    }
  }

  // Cameras: the first k of the sequence's.
  {
    std::vector<int> ks;
    for (int k : {1, 2, 4, 8}) {
      if (k <= all) ks.push_back(k);
    }
    if (all < 8 && ks.back() != all) ks.push_back(all);
    Print("    %-9s %12s %15s %12s\n", "cameras", "us/pose", "us/pose/camera", "s/frame");
    std::vector<double> x, y, yf;
    for (int k : ks) {
      Setting s = base;
      s.cameras = k;
      const Figures f = Measure(registry, run, sequence, seed, s);
      Print("    %-9d %12.1f %15.1f %12.3f\n", k, f.pose_best_seconds * 1e6,
            f.BestPoseCameraMicroseconds(), f.frame_seconds);
      out["cameras"].push_back(Point(f));
      x.push_back(k);
      y.push_back(f.pose_best_seconds * 1e6);
      yf.push_back(f.frame_seconds);
    }
    if (ks.size() < 2) {
      Print("    cameras: the sequence has one camera (the default sequence of --scaling has 8)\n");
    } else {
      out["fits"]["cameras"] = PrintFit("us/pose", "camera", x, y, 1);
      out["fits"]["cameras_frame"] = PrintFit("s/frame", "camera", x, yf, 3);
    }
  }

  // Triangles of the skinned mesh.
  {
    std::string note;
    const std::vector<Json> options = TriangleOptions(registry, run, *sequence.reader, &note);
    Print("    %s\n", note.c_str());
    if (!options.empty()) {
      Print("    %-9s %9s %15s %15s %12s\n", "triangles", "vertices", "us/pose/camera",
            "posing us/pose", "s/frame");
      std::vector<double> x, y, yp;
      for (const Json& o : options) {
        Json m = run;
        m["model"]["options"] = o;
        Setting s = base;
        s.posing = true;
        const Figures f = Measure(registry, m, sequence, seed, s);
        Print("    %-9lld %9lld %15.1f %15.1f %12.3f\n", static_cast<long long>(f.triangles),
              static_cast<long long>(f.vertices), f.BestPoseCameraMicroseconds(),
              f.posing_seconds * 1e6, f.frame_seconds);
        Json point = Point(f);
        point["model_options"] = o;
        out["triangles"].push_back(point);
        x.push_back(static_cast<double>(f.triangles));
        y.push_back(f.BestPoseCameraMicroseconds());
        yp.push_back(f.posing_seconds * 1e6);
      }
      out["fits"]["triangles"] = PrintFit("us/pose/camera", "triangle", x, y, 1);
      out["fits"]["triangles_posing"] = PrintFit("posing us/pose", "triangle", x, yp, 1);
    }
  }
  return out;
}

}  // namespace mocap::cli::bench

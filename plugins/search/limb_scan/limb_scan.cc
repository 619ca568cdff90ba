// Search plugin "limb_scan": bottom-up proposals for fast limbs. A limb that swung faster than the
// stochastic search can follow (a straight punch: the elbow 100-130 mm a frame) is left behind
// where it was, and the chamfer cost gives no gradient towards it once it is farther than its
// robust scale from its edges. The foreground still shows it: part of the silhouette that no
// other link of the estimate explains. For each listed chain of links (an arm: upper arm and
// forearm), this stage scans many poses of the chain's blocks (uniform within the joint limits,
// then around the best) and scores each by a geometric test that needs no likelihood evaluation:
// the share of points along the chain's segments, in every camera, that fall on foreground
// pixels not covered by the estimate's other links. A chain whose best scanned pose explains
// clearly more of that foreground than the estimate's own (by `margin`) becomes a proposal, the
// estimate with that chain replaced (SearchContext::proposals). The stage returns its start
// unchanged; a following ceres_refine with `proposals` refines the proposals beside the estimate
// and keeps the cheapest by the likelihood, so a wrong scan costs one refinement, not the track.
#include <algorithm>
#include <cmath>
#include <random>

#include "mocap/plugin.h"
#include "mocap/render.h"
#include "mocap/search.h"

namespace mocap {
namespace {

struct LimbScanOptions {
  std::vector<std::vector<std::string>> chains = {{"left_upper_arm", "left_lower_arm"},
                                                  {"right_upper_arm", "right_lower_arm"}};
  std::string chains_pointer;
  int samples = 4000;      // uniform poses of a chain within its limits
  int best = 20;           // the best of those scanned again around themselves ...
  int local = 50;          // ... this many times each ...
  double local_rad = 0.2;  // ... with this spread (rad), then again with a third of it
  int points = 8;          // points per segment
  double margin = 0.1;     // share of points a proposal must explain beyond the estimate's chain
  int scale_down = 2;      // resolution divisor of the estimate's rendered labels
  // > 0: a chain is scanned only when one of its links has a support below this
  // (SearchContext::link_support: the flow stage could not follow it); not when no stage
  // measured the support (the first frame, from a start the scan would only second-guess).
  // 0: every chain, every frame.
  double lost_below = 0;
};

LimbScanOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  LimbScanOptions o;
  const ConfigNode chains = r.Child("chains");
  o.chains_pointer = chains.pointer();
  if (!chains.json().is_null()) {
    if (!chains.json().is_array() || chains.json().empty()) {
      chains.Fail("must be a non-empty list of chains, each a list of link names");
    }
    o.chains.clear();
    for (size_t i = 0; i < chains.json().size(); ++i) {
      const Json& c = chains.json()[i];
      const std::string p = chains.pointer() + "/" + std::to_string(i);
      if (!c.is_array() || c.empty())
        throw ConfigError(p, "must be a non-empty list of link names");
      std::vector<std::string> names;
      for (size_t k = 0; k < c.size(); ++k) {
        if (!c[k].is_string())
          throw ConfigError(p + "/" + std::to_string(k), "must be a link name");
        names.push_back(c[k].get<std::string>());
      }
      o.chains.push_back(std::move(names));
    }
  }
  o.samples = r.Int("samples", o.samples, 1, 1000000);
  o.best = r.Int("best", o.best, 1, 10000);
  o.local = r.Int("local", o.local, 0, 100000);
  o.local_rad = r.Double("local_rad", o.local_rad, 0, 10);
  o.points = r.Int("points", o.points, 1, 1000);
  o.margin = r.Double("margin", o.margin, 0, 1);
  o.scale_down = r.Int("scale_down", o.scale_down, 1, 16);
  o.lost_below = r.Double("lost_below", o.lost_below, 0, 1);
  r.Finish();
  return o;
}

class LimbScan final : public SearchStage {
 public:
  explicit LimbScan(const ConfigNode& node) : o_(ReadOptions(node)) {}

  void Configure(const BodyModel& model, const LikelihoodCapabilities&) override {
    chains_.clear();
    for (size_t i = 0; i < o_.chains.size(); ++i) {
      Chain chain;
      for (size_t k = 0; k < o_.chains[i].size(); ++k) {
        const int l = model.LinkIndex(o_.chains[i][k]);
        if (l <= 0) {
          throw ConfigError(o_.chains_pointer + "/" + std::to_string(i) + "/" + std::to_string(k),
                            l == 0 ? "the root is not a limb"
                                   : "the model has no link \"" + o_.chains[i][k] + "\"");
        }
        chain.links.push_back(l);
        const LinkInfo& info = model.links()[l];
        for (int d = info.dof_offset; d < info.dof_offset + info.dof_count; ++d) {
          chain.coordinates.push_back(d);
        }
      }
      // The chain's segments: the endpoint pairs (2k, 2k + 1) whose proximal end rides on one
      // of its links.
      for (int s = 0; 2 * s + 1 < kNumEndpoints; ++s) {
        const int l = model.EndpointLink(2 * s);
        if (std::find(chain.links.begin(), chain.links.end(), l) != chain.links.end()) {
          chain.segments.push_back(s);
        }
      }
      if (chain.segments.empty()) {
        throw ConfigError(o_.chains_pointer + "/" + std::to_string(i),
                          "no body segment rides on these links");
      }
      chains_.push_back(std::move(chain));
    }
  }

  // No likelihood evaluations: the scan's tests are counted as residual evaluations.
  std::int64_t SamplesPerFrame() const override { return 0; }

  State Run(const State& start, SearchContext& ctx) override {
    const BodyModel& model = ctx.model();
    const std::vector<Camera>& cameras = ctx.cameras();
    std::vector<cv::Mat> foreground;
    for (int c = 0; c < static_cast<int>(cameras.size()); ++c) {
      foreground.push_back(ctx.likelihood().Observation(c).foreground);
      if (foreground.back().empty()) {
        throw std::runtime_error("limb_scan: the likelihood gives no foreground for camera " +
                                 std::to_string(c));
      }
    }
    if (cameras.empty()) throw std::runtime_error("limb_scan: the context has no cameras");
    // The estimate's labels per camera: which link covers each (low-res) pixel.
    Mesh posed = model.RestMesh();
    model.PoseMesh(start, &posed);
    RasterOptions raster;
    raster.scale_down = o_.scale_down;
    std::vector<cv::Mat> labels;
    for (const Camera& camera : cameras)
      labels.push_back(RasterizeMesh(posed, camera, raster).labels);

    std::vector<State> proposals;
    std::int64_t tests = 0;
    std::mt19937_64& rng = ctx.rng();
    for (const Chain& chain : chains_) {
      if (!Lost(chain, ctx.link_support())) continue;
      auto score = [&](const State& x) {
        ++tests;
        const Endpoints e = model.ComputeEndpoints(x);
        int explained = 0, total = 0;
        for (size_t c = 0; c < cameras.size(); ++c) {
          const cv::Mat& lab = labels[c];
          for (const int s : chain.segments) {
            for (int i = 0; i < o_.points; ++i) {
              const double t = (i + 0.5) / o_.points;
              const Eigen::Vector3d p = (1 - t) * e.col(2 * s) + t * e.col(2 * s + 1);
              ++total;
              Eigen::Vector2d uv;
              if (!cameras[c].Project(p, &uv) || !cameras[c].Inside(uv)) continue;
              const int u = static_cast<int>(std::lround(uv.x())),
                        v = static_cast<int>(std::lround(uv.y()));
              if (u < 0 || v < 0 || u >= foreground[c].cols || v >= foreground[c].rows) continue;
              if (foreground[c].at<uint8_t>(v, u) == 0) continue;
              const int lu = std::min(u / o_.scale_down, lab.cols - 1),
                        lv = std::min(v / o_.scale_down, lab.rows - 1);
              const int l = lab.at<int>(lv, lu);
              const bool other = l >= 0 && std::find(chain.links.begin(), chain.links.end(), l) ==
                                               chain.links.end();
              explained += other ? 0 : 1;
            }
          }
        }
        return total > 0 ? static_cast<double>(explained) / total : 0.0;
      };
      const double current = score(start);
      // Uniform within the chain's limits, then around the best.
      std::vector<std::pair<double, State>> scanned;
      for (int k = 0; k < o_.samples; ++k) {
        State x = start;
        for (const int d : chain.coordinates) {
          x[d] = std::uniform_real_distribution<double>(model.lower_limits()[d],
                                                        model.upper_limits()[d])(rng);
        }
        scanned.emplace_back(score(x), std::move(x));
      }
      // Around the best so far, twice: the spread, then a third of it.
      auto by_score = [](const auto& a, const auto& b) { return a.first > b.first; };
      for (const double spread : {o_.local_rad, o_.local_rad / 3}) {
        const size_t keep = std::min<size_t>(o_.best, scanned.size());
        std::partial_sort(scanned.begin(), scanned.begin() + keep, scanned.end(), by_score);
        scanned.resize(keep);
        std::normal_distribution<double> g(0.0, spread);
        for (size_t b = 0; b < keep; ++b) {
          for (int k = 0; k < o_.local; ++k) {
            State x = scanned[b].second;
            for (const int d : chain.coordinates) x[d] += g(rng);
            model.ReflectIntoLimits(&x);
            scanned.emplace_back(score(x), std::move(x));
          }
        }
      }
      const auto top =
          std::max_element(scanned.begin(), scanned.end(),
                           [](const auto& a, const auto& b) { return a.first < b.first; });
      if (top != scanned.end() && top->first > current + o_.margin)
        proposals.push_back(top->second);
    }
    ctx.CountResidualEvaluations(tests);
    ctx.SetProposals(std::move(proposals));
    return start;
  }

 private:
  struct Chain {
    std::vector<int> links;
    std::vector<int> coordinates;  // the state coordinates of the links' blocks
    std::vector<int> segments;
  };
  // Whether the chain is to be scanned this frame (lost_below).
  bool Lost(const Chain& chain, const std::vector<double>& support) const {
    if (o_.lost_below <= 0) return true;
    return std::any_of(chain.links.begin(), chain.links.end(), [&](int l) {
      return l < static_cast<int>(support.size()) && support[l] >= 0 && support[l] < o_.lost_below;
    });
  }
  LimbScanOptions o_;
  std::vector<Chain> chains_;
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "search", SearchStage, mocap::LimbScan, "limb_scan",
    "Bottom-up proposals for fast limbs: scans poses of each chain for foreground no other link "
    "explains; ceres_refine's proposals refines them",
    "chains ([[left_upper_arm, left_lower_arm], [right_upper_arm, right_lower_arm]]): link chains "
    "to scan\n"
    "samples (4000): uniform poses per chain; best (20), local (50), local_rad (0.2): then each "
    "of the best scanned again this many times with this spread, and once more with a third\n"
    "points (8): test points per segment; margin (0.1): share of points a proposal must explain "
    "beyond the estimate's own chain\n"
    "scale_down (2): resolution divisor of the estimate's rendered labels\n"
    "lost_below (0): > 0, a chain is scanned only when the flow stage followed less than this "
    "share of one of its links' points (never when nothing measured it); 0, always")

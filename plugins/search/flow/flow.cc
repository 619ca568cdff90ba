// Search plugin "flow": moves the start by the images' own motion from the previous frame. A
// stochastic search looks for the body within a fixed spread around its prediction, and a limb
// or a turning torso that moved farther than that in one frame is left behind, a little more
// every frame (the punches: the shoulder line turns 0.2 rad a frame, the elbow moves 100-130 mm).
// The images say where the surface went, independent of the step: dense optical flow (OpenCV's
// DIS, Kroeger et al. 2016) from the previous frame to this one, in every camera. This stage
//   1. poses the mesh at the previous frame's estimate, samples its surface every `spacing_mm`
//      and keeps the points each camera sees well inside their own link's region (the rendered
//      labels and depth), whose flow passes a forward-backward check and lands on this frame's
//      foreground;
//   2. fits the state so that every kept point, carried rigidly with its link, projects where
//      the flow took it: Levenberg-Marquardt (Ceres) on the reprojection errors with a Cauchy
//      loss, joint limits as bounds, a weak pull to the previous estimate for what no point
//      constrains, derivatives by forward differences of the forward kinematics;
//   3. returns the fit as the next stage's start and, with `as_prediction`, as the frame's
//      prediction: the centre of a refinement's temporal term and of the edge prior (Eq. 9).
// It makes no likelihood evaluation; its reprojection residuals are counted as residual
// evaluations. Meant as the first stage:  "search": [{"type": "flow"}, {"type": "hd_isa"}, ...]
#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "mocap/plugin.h"
#include "mocap/profile.h"
#include "mocap/render.h"
#include "mocap/search.h"

namespace mocap {
namespace {

struct FlowOptions {
  std::string preset = "medium";  // DIS preset: ultrafast, fast, medium
  double spacing_mm = 40;         // surface points this far apart
  int margin_px = -1;     // >= 0: the flow only around the body's region plus this; -1: everywhere
  double inside_px = 3;   // a kept point's link covers the pixels this far around it
  double depth_mm = 30;   // visible: within this of the rendered depth
  double fb_px = 1.0;     // forward-backward check: the flow back lands this close
  double sigma_px = 2.0;  // Cauchy scale of the reprojection errors
  double prior_weight = 1.0;  // px per rad (per 100 mm) of the pull to the previous estimate
  int iterations = 30;        // Levenberg-Marquardt iterations
  int min_points = 30;        // fewer kept points: the start is returned unchanged
  int support_points = 20;    // a link's support (SearchContext::link_support) from this many
  bool as_prediction = true;  // the fit becomes the frame's prediction
};

FlowOptions ReadOptions(const ConfigNode& node) {
  ConfigReader r(node);
  FlowOptions o;
  o.preset = r.Choice("preset", o.preset, {"ultrafast", "fast", "medium"});
  o.spacing_mm = r.Double("spacing_mm", o.spacing_mm, 1, 1000);
  o.margin_px = r.Int("margin_px", o.margin_px, -1, 10000);
  o.inside_px = r.Double("inside_px", o.inside_px, 0, 50);
  o.depth_mm = r.Double("depth_mm", o.depth_mm, 0, 1e4);
  o.fb_px = r.Double("fb_px", o.fb_px, 0, 100);
  o.sigma_px = r.Double("sigma_px", o.sigma_px, 1e-3, 100);
  o.prior_weight = r.Double("prior_weight", o.prior_weight, 0, 1e6);
  o.iterations = r.Int("iterations", o.iterations, 1, 1000);
  o.min_points = r.Int("min_points", o.min_points, 1, 1000000);
  o.support_points = r.Int("support_points", o.support_points, 1, 1000000);
  o.as_prediction = r.Bool("as_prediction", o.as_prediction);
  r.Finish();
  return o;
}

// The forward kinematics at the solver's current state and at each coordinate moved by a small
// step, shared by every residual block: Ceres evaluates all blocks at one state before it moves
// (one thread), so the frames are recomputed once per state, not once per point.
class Kinematics {
 public:
  explicit Kinematics(const BodyModel& model) : model_(model) {
    const int n = model.StateSize();
    step_.resize(n);
    for (int d = 0; d < n; ++d) step_[d] = 1e-5 * StateUnit(model.dof_kinds()[d]);
  }
  void At(const double* x) {
    const int n = model_.StateSize();
    if (x_.size() == n && std::equal(x, x + n, x_.data())) return;
    x_ = Eigen::Map<const Eigen::VectorXd>(x, n);
    frames_ = model_.ForwardKinematics(x_);
    moved_.resize(n);
    for (int d = 0; d < n; ++d) {
      State y = x_;
      y[d] += step_[d];
      moved_[d] = model_.ForwardKinematics(y);
    }
  }
  const Eigen::Isometry3d& frame(int link) const { return frames_[link]; }
  const Eigen::Isometry3d& moved(int d, int link) const { return moved_[d][link]; }
  double step(int d) const { return step_[d]; }
  int size() const { return static_cast<int>(step_.size()); }

 private:
  const BodyModel& model_;
  Eigen::VectorXd step_;
  State x_;
  std::vector<Eigen::Isometry3d> frames_;
  std::vector<std::vector<Eigen::Isometry3d>> moved_;
};

// One kept surface point: rigid in its link's frame, projected by its camera, against where the
// flow took it. `coordinates` are those that move the link (its ancestors' blocks and its own).
class PointResidual final : public ceres::CostFunction {
 public:
  PointResidual(Kinematics* kin, const Camera* camera, int link, Eigen::Vector3d local,
                Eigen::Vector2d target, const std::vector<int>* coordinates)
      : kin_(kin),
        camera_(camera),
        link_(link),
        local_(std::move(local)),
        target_(std::move(target)),
        coordinates_(coordinates) {
    set_num_residuals(2);
    mutable_parameter_block_sizes()->push_back(kin->size());
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    kin_->At(parameters[0]);
    Eigen::Vector2d uv;
    if (!camera_->Project(kin_->frame(link_) * local_, &uv)) return false;
    residuals[0] = uv.x() - target_.x();
    residuals[1] = uv.y() - target_.y();
    if (jacobians && jacobians[0]) {
      const int n = kin_->size();
      std::fill(jacobians[0], jacobians[0] + 2 * n, 0.0);
      for (const int d : *coordinates_) {
        Eigen::Vector2d moved;
        if (!camera_->Project(kin_->moved(d, link_) * local_, &moved)) return false;
        jacobians[0][d] = (moved.x() - uv.x()) / kin_->step(d);
        jacobians[0][n + d] = (moved.y() - uv.y()) / kin_->step(d);
      }
    }
    return true;
  }

 private:
  Kinematics* kin_;
  const Camera* camera_;
  int link_;
  Eigen::Vector3d local_;
  Eigen::Vector2d target_;
  const std::vector<int>* coordinates_;
};

// The weak pull towards the previous estimate: weight * (x_d - x0_d) / unit_d, every d.
class PriorResidual final : public ceres::CostFunction {
 public:
  PriorResidual(const BodyModel& model, State centre, double weight)
      : model_(model), centre_(std::move(centre)), weight_(weight) {
    set_num_residuals(model.StateSize());
    mutable_parameter_block_sizes()->push_back(model.StateSize());
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const int n = model_.StateSize();
    for (int d = 0; d < n; ++d) {
      const double u = StateUnit(model_.dof_kinds()[d]);
      residuals[d] = weight_ * model_.Difference(d, parameters[0][d], centre_[d]) / u;
    }
    if (jacobians && jacobians[0]) {
      std::fill(jacobians[0], jacobians[0] + n * n, 0.0);
      for (int d = 0; d < n; ++d)
        jacobians[0][d * n + d] = weight_ / StateUnit(model_.dof_kinds()[d]);
    }
    return true;
  }

 private:
  const BodyModel& model_;
  State centre_;
  double weight_;
};

class FlowStage final : public SearchStage {
 public:
  explicit FlowStage(const ConfigNode& node) : o_(ReadOptions(node)) {}

  void Configure(const BodyModel& model, const LikelihoodCapabilities&) override {
    // The coordinates that move each link: walk the tree from the root.
    const std::vector<LinkInfo>& links = model.links();
    moving_.assign(links.size(), {});
    for (const int l : TopologicalOrder(links)) {
      if (links[l].parent >= 0) moving_[l] = moving_[links[l].parent];
      for (int d = links[l].dof_offset; d < links[l].dof_offset + links[l].dof_count; ++d)
        moving_[l].push_back(d);
    }
    const int preset = o_.preset == "ultrafast" ? cv::DISOpticalFlow::PRESET_ULTRAFAST
                       : o_.preset == "fast"    ? cv::DISOpticalFlow::PRESET_FAST
                                                : cv::DISOpticalFlow::PRESET_MEDIUM;
    dis_ = cv::DISOpticalFlow::create(preset);
  }

  // No likelihood evaluations: the fit's residuals are counted as residual evaluations.
  std::int64_t SamplesPerFrame() const override { return 0; }

  State Run(const State& start, SearchContext& ctx) override {
    State x;
    {
      profile::Scope scope("search/flow");  // mocap bench's split: the flow, then the fit
      if (!Follow(start, ctx, &x)) return start;
    }
    if (o_.as_prediction) {
      ctx.SetPrediction(x);
      ctx.UpdatePrior(x);
    }
    return x;
  }

 private:
  // The fit of step 2 from the flow of step 1 into `out`; false (and `out` untouched) when there
  // is nothing to follow: no previous frame, or fewer than min_points points kept.
  bool Follow(const State& start, SearchContext& ctx, State* out) {
    const std::vector<cv::Mat>& now = ctx.images();
    const std::vector<cv::Mat>& before = ctx.previous_images();
    const std::vector<Camera>& cameras = ctx.cameras();
    if (before.empty() || now.size() != cameras.size() || before.size() != cameras.size())
      return false;  // the first frame: nothing to follow
    const BodyModel& model = ctx.model();
    const State& previous = ctx.previous_estimate();
    Mesh posed = model.RestMesh();
    model.PoseMesh(previous, &posed);
    const std::vector<SurfacePoint> surface =
        SampleSurface(posed, o_.spacing_mm, model.ForwardKinematics(previous));

    Kinematics kin(model);
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    State x = start;
    model.ReflectIntoLimits(&x);
    int kept = 0;
    // Per link: its points seen well inside its region (candidates), and those whose flow passed
    // the checks (followed): the link's support.
    std::vector<int> candidates(model.links().size(), 0), followed(model.links().size(), 0);
    for (size_t c = 0; c < cameras.size(); ++c) {
      const Camera& camera = cameras[c];
      // Where each point is in this camera (NaN: behind it or outside the image).
      std::vector<Eigen::Vector2d> seen(surface.size(), Eigen::Vector2d::Constant(NAN));
      for (size_t i = 0; i < surface.size(); ++i) {
        Eigen::Vector2d uv;
        if (camera.Project(surface[i].world, &uv) && camera.Inside(uv)) seen[i] = uv;
      }
      // The flow of the whole image, or of the body's region (its projected surface plus
      // margin_px) only, which is faster.
      cv::Rect box(0, 0, now[c].cols, now[c].rows);
      if (o_.margin_px >= 0) {
        cv::Rect body;
        for (const Eigen::Vector2d& uv : seen) {
          if (std::isnan(uv.x())) continue;
          body |= cv::Rect(static_cast<int>(uv.x()), static_cast<int>(uv.y()), 1, 1);
        }
        const int m = o_.margin_px;
        box &= cv::Rect(body.x - m, body.y - m, body.width + 2 * m, body.height + 2 * m);
        if (box.width < 16 || box.height < 16) continue;  // the body is not in this view
      }
      cv::Mat g0, g1, forward, backward;
      cv::cvtColor(before[c](box), g0, cv::COLOR_BGR2GRAY);
      cv::cvtColor(now[c](box), g1, cv::COLOR_BGR2GRAY);
      {
        profile::Scope flow_scope("search/flow/dis");
        dis_->calc(g0, g1, forward);
        dis_->calc(g1, g0, backward);
      }
      const cv::Mat foreground = ctx.likelihood().Observation(static_cast<int>(c)).foreground;
      const RenderBuffers render = RasterizeMesh(posed, camera, RasterOptions{});
      const int r = static_cast<int>(std::lround(o_.inside_px));
      for (size_t i = 0; i < surface.size(); ++i) {
        const int link = surface[i].link;
        const Eigen::Vector3d& p = surface[i].world;
        const Eigen::Vector2d& uv = seen[i];
        if (std::isnan(uv.x())) continue;
        const int u = static_cast<int>(std::lround(uv.x())),
                  v = static_cast<int>(std::lround(uv.y()));
        // Seen (not behind another surface), and well inside its own link's region, where the
        // flow is the link's and not a neighbour's or the background's.
        if (!SeenInsideLink(render, camera, p, link, u, v, o_.depth_mm, r)) continue;
        if (!box.contains(cv::Point(u, v))) continue;
        ++candidates[link];
        const cv::Point2f f = forward.at<cv::Point2f>(v - box.y, u - box.x);
        const Eigen::Vector2d target(uv.x() + f.x, uv.y() + f.y);
        const int tu = static_cast<int>(std::lround(target.x())),
                  tv = static_cast<int>(std::lround(target.y()));
        if (!box.contains(cv::Point(tu, tv))) continue;
        const cv::Point2f b = backward.at<cv::Point2f>(tv - box.y, tu - box.x);
        if (std::hypot(f.x + b.x, f.y + b.y) > o_.fb_px) continue;
        if (!foreground.empty() && foreground.at<uint8_t>(tv, tu) == 0) continue;
        problem.AddResidualBlock(
            new PointResidual(&kin, &camera, link, surface[i].local, target, &moving_[link]),
            new ceres::CauchyLoss(o_.sigma_px), x.data());
        ++kept;
        ++followed[link];
      }
    }
    std::vector<double> support(candidates.size(), -1.0);
    for (size_t l = 0; l < support.size(); ++l) {
      if (candidates[l] >= o_.support_points)
        support[l] = static_cast<double>(followed[l]) / candidates[l];
    }
    ctx.SetLinkSupport(std::move(support));
    if (kept < o_.min_points) return false;
    if (o_.prior_weight > 0)
      problem.AddResidualBlock(new PriorResidual(model, previous, o_.prior_weight), nullptr,
                               x.data());
    for (int d = 0; d < x.size(); ++d) {
      if (model.FullTurn(d)) continue;
      problem.SetParameterLowerBound(x.data(), d, model.lower_limits()[d]);
      problem.SetParameterUpperBound(x.data(), d, model.upper_limits()[d]);
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    options.max_num_iterations = o_.iterations;
    options.num_threads = 1;  // Kinematics is shared by the blocks
    ceres::Solver::Summary summary;
    {
      profile::Scope fit_scope("search/flow/fit");
      ceres::Solve(options, &problem, &summary);
    }
    ctx.CountResidualEvaluations(
        static_cast<std::int64_t>(kept) *
        (summary.num_residual_evaluations + summary.num_jacobian_evaluations));
    model.ReflectIntoLimits(&x);
    *out = std::move(x);
    return true;
  }

  FlowOptions o_;
  std::vector<std::vector<int>> moving_;
  cv::Ptr<cv::DISOpticalFlow> dis_;
};

}  // namespace
}  // namespace mocap

MOCAP_DEFINE_PLUGIN(
    "search", SearchStage, mocap::FlowStage, "flow",
    "Moves the start by the images' optical flow from the previous frame: the previous estimate's "
    "visible surface, carried by the flow, fit by Levenberg-Marquardt (first stage)",
    "preset (medium): DIS optical flow preset, ultrafast | fast | medium\n"
    "spacing_mm (40): points on the posed surface this far apart; margin_px (-1): >= 0, the flow "
    "is computed over the body's region plus this margin only (faster); -1, the whole image\n"
    "inside_px (3), depth_mm (30): a kept point is seen and its link covers the pixels this far "
    "around it\n"
    "fb_px (1): forward-backward check of the flow; sigma_px (2): Cauchy scale of the "
    "reprojection errors\n"
    "prior_weight (1): px per rad (or 100 mm) of the pull to the previous estimate; iterations "
    "(30); min_points (30): below this the start is returned\n"
    "support_points (20): a link seen at this many points gets a support, the share of them the "
    "flow followed (limb_scan's lost_below reads it)\n"
    "as_prediction (true): the fit becomes the frame's prediction (temporal centre, edge prior)")

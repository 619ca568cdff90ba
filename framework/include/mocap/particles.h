// Building blocks of the annealing searches (APF, ISA and their decomposed forms, docs/method.md
// §5).
#pragma once

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "mocap/body_model.h"

namespace mocap {

// The inverse temperature beta at which the weights w_j ∝ exp(-beta (e_j - min e)) have the
// survival rate alpha(beta) = (sum w)^2 / (N sum w^2) = `alpha` (bodytrack's AnnealingFactor):
// bisection on [0, beta_max], doubling beta_max while alpha(beta_max) is still above target.
// All-equal costs return 0 (uniform weights).
double SolveBeta(const Eigen::VectorXd& costs, double alpha);
// Normalised weights exp(-beta (e - min e)) / sum (Eq. 11).
Eigen::VectorXd AnnealedWeights(const Eigen::VectorXd& costs, double beta);
// Survival rate of normalised weights.
double SurvivalRate(const Eigen::VectorXd& weights);

// Index drawn from normalised weights (inverse CDF with one uniform).
int DrawIndex(const Eigen::VectorXd& weights, std::mt19937_64& rng);

// The weighted mean state: arithmetic for translations and hinges; each 3-DOF Euler block
// averaged as rotations (unit quaternions flipped into the heaviest sample's hemisphere, top
// eigenvector of sum w q q^T), docs/method.md §5. `dofs` restricts the average to a block
// [offset, offset+count) and leaves the rest of `out` alone.
void WeightedMeanBlock(const BodyModel& model, const std::vector<State>& samples,
                       const Eigen::VectorXd& weights, int offset, int count, State* out);
State WeightedMean(const BodyModel& model, const std::vector<State>& samples,
                   const Eigen::VectorXd& weights);

// Covariance of the samples' [offset, offset+count) block around their (arithmetic) mean,
// unbiased (divides by N-1).
Eigen::MatrixXd SampleCovariance(const std::vector<State>& samples, int offset, int count);
// The same for a model's states: a full-turn angle (the heading) is taken relative to the first
// sample modulo 2 pi, so that samples on both sides of +-pi are close, not a full turn apart.
Eigen::MatrixXd SampleCovariance(const BodyModel& model, const std::vector<State>& samples,
                                 int offset, int count);

// Adds N(0, cov) to the block of every sample (via a Cholesky/LDLT factor with jitter).
void Diffuse(const Eigen::MatrixXd& cov, int offset, std::vector<State>* samples,
             std::mt19937_64& rng);

// Children that keep their world orientation when their parent moves (docs/method.md §5, "a
// parent's move that leaves its children"). A link's block holds its rotation relative to its
// parent, so a sample that turns the chest swings both arms and the head with it: a chest twist
// that is right scores badly unless the arms' blocks happen to turn back by as much. The keeper
// re-expresses the 3-DOF rotation block of every child of the chosen parents so that the child's
// world orientation is the one it had in the frame its block was chosen in; its joint still moves
// with the parent. Hinges (elbows, knees) cannot be re-expressed and are left alone.
class OrientationKeeper {
 public:
  OrientationKeeper() = default;  // keeps nothing
  // `parents`: indices of the links whose 3-DOF children keep their orientation.
  OrientationKeeper(const BodyModel& model, const std::vector<int>& parents);
  bool empty() const { return kept_.empty(); }
  // The links whose blocks Keep rewrites (children of the parents with a 3-DOF rotation block).
  const std::vector<int>& kept() const { return kept_; }

  // World rotation of every link of x.
  static std::vector<Eigen::Matrix3d> WorldRotations(const BodyModel& model, const State& x);
  // Per link, its parent's world rotation in x (the identity for the root): the frame in which
  // x's blocks were chosen, as Keep takes it.
  static std::vector<Eigen::Matrix3d> ParentFrames(const BodyModel& model, const State& x);
  // Rewrites the block of every kept link c of x so that c's world rotation is what it would be
  // under the parent rotation parent_frame[c] (the parent's world rotation when c's block was
  // chosen), with x's new parent rotation instead. Parents first, so the descendants of a kept
  // link move with it. Entries of parent_frame for links that are not kept are not read.
  void Keep(const BodyModel& model, const std::vector<Eigen::Matrix3d>& parent_frame,
            State* x) const;

 private:
  std::vector<int> order_;               // all links, parents first
  std::vector<int> kept_;                // kept links
  std::vector<bool> is_kept_;            // per link
  std::vector<Eigen::Matrix3d> offset_;  // per link: its fixed rotation offset to the parent
};

}  // namespace mocap

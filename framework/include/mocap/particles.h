// Building blocks of the annealing searches (APF, ISA and their decomposed forms, docs/method.md
// §5).
#pragma once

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

// Adds N(0, cov) to the block of every sample (via a Cholesky/LDLT factor with jitter).
void Diffuse(const Eigen::MatrixXd& cov, int offset, std::vector<State>* samples,
             std::mt19937_64& rng);

}  // namespace mocap

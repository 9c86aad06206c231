// HSBC's reference trainer (hsbc.trainer: reference): max_steps Adam steps of the surrogate
//   L = sum_k -log sigmoid(kappa (S_k - mu c_k)),  S_k = sum_j sigmoid(beta s_j (R(seg0_j) - R(seg1_j)))
// over every stored batch, as the reference code does, whatever the member's votes.
#include "hsbc_alignment/core/learner_math.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"

namespace hsbc {

double HsbcLearner::train_reference(int m, int& steps) {
  const int K = static_cast<int>(packed_.size());
  const int P = ensemble_.num_params();
  const Eigen::Index U = states_.cols();
  Adam adam(P, s_.lr, s_.weight_decay);
  AlignedFloats grad(P);
  MlpWorkspace ws;
  Eigen::Matrix<float, 1, Eigen::Dynamic> dout;  // dL/dr per distinct state
  std::vector<std::vector<float>> diffs(K);
  float* theta = ensemble_.params(m);
  steps = 0;
  double loss = 0;
  for (int step = 0; step < s_.max_steps; ++step) {
    all_differences(m, ws, diffs);
    dout.setZero(1, U);
    loss = 0;
    for (int k = 0; k < K; ++k) {
      const double S = soft_vote(k, diffs[k]);
      loss += surrogate(S, packed_[k].train_cut);
      add_batch_gradient(k, dloss_dsoft(S, packed_[k].train_cut), diffs[k], dout.data());
    }
    std::fill(grad.begin(), grad.end(), 0.f);
    ensemble_.backward(m, states_, dout, ws, grad.data());
    adam.step(theta, grad.data());
    ++steps;
  }
  return loss;
}

}  // namespace hsbc

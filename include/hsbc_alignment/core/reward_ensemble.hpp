#pragma once
// An ensemble of M reward networks r_theta_m(x,u): MLP d -> h -> ReLU -> h -> ReLU -> h -> ReLU -> 1 -> tanh.
//
// float, not double: every hot path (MPPI reward evaluation over K x H states, training over stored segments) is
// a 64x64 by 64xn matrix product, which runs twice as many lanes per AVX instruction in float; rewards in (-1,1)
// compared through segment means need nowhere near double precision (gradients are checked against finite
// differences in the tests).
#include <Eigen/Core>
#include <Eigen/StdVector>
#include <cstdint>
#include <iosfwd>
#include <vector>

namespace hsbc {

using MatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;
using VectorXf = Eigen::Matrix<float, Eigen::Dynamic, 1>;
/// Float storage aligned like Eigen's own: vectorised kernels then take the same path for every buffer, so results
/// never depend on where a buffer happens to be allocated (and so on which thread allocated it).
using AlignedFloats = std::vector<float, Eigen::aligned_allocator<float>>;

/// The cache sizes Eigen is told to block its products for, whatever the CPU has (set when the core library is
/// loaded): Eigen's blocking decides the order in which long sums are added, so fixing it makes results the same
/// on CPUs with different caches.
constexpr std::ptrdiff_t kProductL1Bytes = 32 * 1024;
constexpr std::ptrdiff_t kProductL2Bytes = 1024 * 1024;
constexpr std::ptrdiff_t kProductL3Bytes = 32 * 1024 * 1024;

/// Scratch buffers for one thread; reuse it to avoid allocations in hot loops. The h x n buffers only grow (a pass
/// over n columns uses their first n): a workspace that alternates between passes of different sizes (a trainer's
/// full checks and its smaller steps) would otherwise free and map megabytes on every pass, and the page faults of
/// touching them again cost as much as the arithmetic.
struct MlpWorkspace {
  MatrixXf a1, a2, a3;  // post-ReLU activations, h x capacity; columns [0, n) hold the last forward pass
  MatrixXf d1, d2, d3;  // back-propagated errors, h x capacity
  Eigen::Matrix<float, 1, Eigen::Dynamic> out;  // tanh outputs, 1 x n
  Eigen::Matrix<float, 1, Eigen::Dynamic> dz4;  // 1 x n
  MatrixXf wt;                                  // a transposed weight matrix (backward, fused kernels)
  /// Makes room for a pass over n columns (out is resized to exactly n).
  void resize(int hidden, int n);
};

class RewardEnsemble {
 public:
  RewardEnsemble() = default;
  /// A member's parameters, contiguous: W1 (h x d, column-major), b1 (h), W2 (h x h), b2, W3 (h x h), b3, w4 (h), b4.
  /// Members initialised independently (PyTorch's default Linear init: U(-1/sqrt(fan_in), 1/sqrt(fan_in))).
  RewardEnsemble(int members, int input_dim, uint64_t seed, int hidden = 64);

  int members() const { return members_; }
  int input_dim() const { return input_dim_; }
  int hidden() const { return hidden_; }
  int num_params() const { return num_params_; }
  /// Member m's num_params() parameters; every member starts on an aligned boundary (stride >= num_params()).
  float* params(int m) { return params_.data() + static_cast<size_t>(m) * stride_; }
  const float* params(int m) const { return params_.data() + static_cast<size_t>(m) * stride_; }
  int stride() const { return stride_; }
  /// Every member's parameters, members stride() apart (the padding stays zero).
  const AlignedFloats& all_params() const { return params_; }

  /// Per-step rewards of member m for the columns of x (d x n); activations stay in ws for backward().
  void forward(int m, const Eigen::Ref<const MatrixXf>& x, MlpWorkspace& ws) const;
  /// Accumulates into grad (num_params) the gradient of sum_i dout[i] * r_m(x_i); forward(m, x, ws) must be last.
  void backward(int m, const Eigen::Ref<const MatrixXf>& x, const Eigen::Ref<const Eigen::Matrix<float, 1, Eigen::Dynamic>>& dout,
                MlpWorkspace& ws, float* grad) const;
  /// Ensemble mean reward of every column of x, written to out (n).
  void forward_mean(const Eigen::Ref<const MatrixXf>& x, MlpWorkspace& ws, float* out) const;
  /// Every member's reward: out is M x n.
  void forward_all(const Eigen::Ref<const MatrixXf>& x, MlpWorkspace& ws, MatrixXf& out) const;

  /// Text serialisation: a header line (members input_dim hidden) then every parameter in hex-float, exact.
  void save(std::ostream& os) const;
  static RewardEnsemble load(std::istream& is);  // throws std::runtime_error on malformed input

  /// Multiply-adds of one forward pass for one state and one member (for FLOP accounting).
  double macs_per_state() const;

  /// Whether forward() and backward() use the fused 64-wide kernels (dense_kernels.hpp) where this build has them
  /// (default) or Eigen's products only. Both give the same bits; the switch is for tests and benchmarks.
  void set_use_kernels(bool on) { use_kernels_ = on; }
  bool uses_kernels() const;

 private:
  bool fused(int n) const;
  int members_ = 0, input_dim_ = 0, hidden_ = 0, num_params_ = 0, stride_ = 0;
  bool use_kernels_ = true;
  AlignedFloats params_;
};

/// Adam with L2 weight decay added to the gradient (PyTorch's Adam(weight_decay=...)).
class Adam {
 public:
  Adam(int n, double lr, double weight_decay, double beta1 = 0.9, double beta2 = 0.999, double eps = 1e-8);
  void step(float* params, const float* grad);
  int steps() const { return t_; }

 private:
  std::vector<double> m_, v_;
  double lr_, wd_, b1_, b2_, eps_;
  int t_ = 0;
};

}  // namespace hsbc

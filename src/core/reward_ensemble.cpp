#include "hsbc_alignment/core/reward_ensemble.hpp"

#include <cmath>
#include <cstdio>
#include <istream>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "hsbc_alignment/core/dense_kernels.hpp"
#include "hsbc_alignment/core/rng.hpp"

namespace hsbc {

namespace {
using MapM = Eigen::Map<MatrixXf>;
using MapCM = Eigen::Map<const MatrixXf>;
using MapCV = Eigen::Map<const VectorXf>;
using MapV = Eigen::Map<VectorXf>;

struct Layout {
  int h, d;
  int w1, b1, w2, b2, w3, b3, w4, b4, total;
  Layout(int hidden, int in) : h(hidden), d(in) {
    w1 = 0;
    b1 = w1 + h * d;
    w2 = b1 + h;
    b2 = w2 + h * h;
    w3 = b2 + h;
    b3 = w3 + h * h;
    w4 = b3 + h;
    b4 = w4 + h;
    total = b4 + 1;
  }
};
// Eigen splits a product's depth into blocks sized from the caches it finds on the CPU at run time, and adds the
// blocks' partial sums in turn: the same binary then rounds the gradients' sums over states differently on CPUs
// with other caches (32 KiB of L1 data gives blocks of 592 states for 8,838 states, 48 KiB 888). Fixed sizes, set
// before main() runs, make a seed's session the same on such machines; the fused kernels ask Eigen for the same
// blocking (dense_kernels.cpp). The values are a Zen 4's (32 KiB L1 data, 1 MiB L2, 32 MiB L3).
const bool kFixedProductBlocking = [] {
  Eigen::setCpuCacheSizes(kProductL1Bytes, kProductL2Bytes, kProductL3Bytes);
  return true;
}();
}  // namespace

void MlpWorkspace::resize(int hidden, int n) {
  if (a1.rows() != hidden || a1.cols() < n) {
    a1.resize(hidden, n);
    a2.resize(hidden, n);
    a3.resize(hidden, n);
    d1.resize(hidden, n);
    d2.resize(hidden, n);
    d3.resize(hidden, n);
  }
  out.resize(1, n);
}

RewardEnsemble::RewardEnsemble(int members, int input_dim, uint64_t seed, int hidden)
    : members_(members), input_dim_(input_dim), hidden_(hidden) {
  if (members < 1) throw std::invalid_argument("members: must be >= 1");
  if (input_dim < 1) throw std::invalid_argument("input_dim: must be >= 1");
  if (hidden < 1) throw std::invalid_argument("hidden: must be >= 1");
  const Layout L(hidden, input_dim);
  num_params_ = L.total;
  stride_ = (num_params_ + 15) / 16 * 16;  // 64-byte boundaries
  params_.assign(static_cast<size_t>(members) * stride_, 0.f);
  for (int m = 0; m < members; ++m) {
    Rng rng(mix_seed(seed, 0x6E6574, m));
    float* p = params(m);
    auto fill = [&](int off, int count, int fan_in) {
      const double bound = 1.0 / std::sqrt(static_cast<double>(fan_in));
      for (int i = 0; i < count; ++i) p[off + i] = static_cast<float>(rng.uniform(-bound, bound));
    };
    fill(L.w1, hidden * input_dim, input_dim);
    fill(L.b1, hidden, input_dim);
    fill(L.w2, hidden * hidden, hidden);
    fill(L.b2, hidden, hidden);
    fill(L.w3, hidden * hidden, hidden);
    fill(L.b3, hidden, hidden);
    fill(L.w4, hidden, hidden);
    fill(L.b4, 1, hidden);
  }
}

bool RewardEnsemble::uses_kernels() const {
  return use_kernels_ && hidden_ == kernels::kRows && kernels::available();
}

bool RewardEnsemble::fused(int n) const { return n >= 2 && uses_kernels(); }

double RewardEnsemble::macs_per_state() const {
  return static_cast<double>(hidden_) * input_dim_ + 2.0 * hidden_ * hidden_ + hidden_;
}

void RewardEnsemble::forward(int m, const Eigen::Ref<const MatrixXf>& x, MlpWorkspace& ws) const {
  const Layout L(hidden_, input_dim_);
  const float* p = params(m);
  const int n = static_cast<int>(x.cols());
  ws.resize(hidden_, n);
  MapCM W1(p + L.w1, hidden_, input_dim_), W2(p + L.w2, hidden_, hidden_), W3(p + L.w3, hidden_, hidden_);
  MapCV b1(p + L.b1, hidden_), b2(p + L.b2, hidden_), b3(p + L.b3, hidden_), w4(p + L.w4, hidden_);
  auto a1 = ws.a1.leftCols(n);
  auto a2 = ws.a2.leftCols(n);
  auto a3 = ws.a3.leftCols(n);
  if (fused(n)) {  // the same bits as the Eigen expressions below (see dense_kernels.hpp)
    kernels::relu_layer(W1.data(), b1.data(), input_dim_, x.data(), static_cast<int>(x.outerStride()), n, a1.data());
    kernels::relu_layer(W2.data(), b2.data(), hidden_, a1.data(), hidden_, n, a2.data());
    kernels::relu_layer(W3.data(), b3.data(), hidden_, a2.data(), hidden_, n, a3.data());
  } else {
    a1.noalias() = W1 * x;
    a1 = (a1.colwise() + b1).cwiseMax(0.f);
    a2.noalias() = W2 * a1;
    a2 = (a2.colwise() + b2).cwiseMax(0.f);
    a3.noalias() = W3 * a2;
    a3 = (a3.colwise() + b3).cwiseMax(0.f);
  }
  ws.out.noalias() = w4.transpose() * a3;
  const float b4 = p[L.b4];
  ws.out = (ws.out.array() + b4).tanh();
}

void RewardEnsemble::backward(int m, const Eigen::Ref<const MatrixXf>& x,
                              const Eigen::Ref<const Eigen::Matrix<float, 1, Eigen::Dynamic>>& dout, MlpWorkspace& ws,
                              float* grad) const {
  const Layout L(hidden_, input_dim_);
  const float* p = params(m);
  const int n = static_cast<int>(x.cols());
  if (ws.out.cols() != n || dout.cols() != n)
    throw std::invalid_argument("backward: x, dout and the last forward pass must have the same number of columns");
  MapCM W2(p + L.w2, hidden_, hidden_), W3(p + L.w3, hidden_, hidden_);
  MapCV w4(p + L.w4, hidden_);
  MapM gW1(grad + L.w1, hidden_, input_dim_), gW2(grad + L.w2, hidden_, hidden_), gW3(grad + L.w3, hidden_, hidden_);
  MapV gb1(grad + L.b1, hidden_), gb2(grad + L.b2, hidden_), gb3(grad + L.b3, hidden_), gw4(grad + L.w4, hidden_);
  const auto a1 = ws.a1.leftCols(n);
  const auto a2 = ws.a2.leftCols(n);
  const auto a3 = ws.a3.leftCols(n);
  auto d1 = ws.d1.leftCols(n);
  auto d2 = ws.d2.leftCols(n);
  auto d3 = ws.d3.leftCols(n);
  ws.dz4 = dout.array() * (1.f - ws.out.array().square());
  gw4.noalias() += a3 * ws.dz4.transpose();
  grad[L.b4] += ws.dz4.sum();
  d3.noalias() = w4 * ws.dz4;
  d3 = (a3.array() > 0.f).select(d3, 0.f);
  const bool fast = fused(n);
  // g += d a^T, a's columns the layer's inputs (h x n activations, or x: d x n with its own column stride)
  auto add_grad = [&](const auto& d, const auto& a, MapM& g) {
    if (!fast || !kernels::add_product_bt(d.data(), a.data(), static_cast<int>(a.outerStride()),
                                          static_cast<int>(a.rows()), n, g.data()))
      g.noalias() += d * a.transpose();
  };
  add_grad(d3, a2, gW3);
  gb3 += d3.rowwise().sum();
  // d_below = (a_below > 0) ? W^T d_above : 0
  auto back = [&](const MapCM& W, const auto& d_above, const auto& a_below, auto& d_below) {
    if (fast) {
      ws.wt = W.transpose();
      kernels::masked_layer(ws.wt.data(), d_above.data(), a_below.data(), n, d_below.data());
    } else {
      d_below.noalias() = W.transpose() * d_above;
      d_below = (a_below.array() > 0.f).select(d_below, 0.f);
    }
  };
  back(W3, d3, a2, d2);
  add_grad(d2, a1, gW2);
  gb2 += d2.rowwise().sum();
  back(W2, d2, a1, d1);
  add_grad(d1, x, gW1);
  gb1 += d1.rowwise().sum();
}

void RewardEnsemble::forward_mean(const Eigen::Ref<const MatrixXf>& x, MlpWorkspace& ws, float* out) const {
  const int n = static_cast<int>(x.cols());
  Eigen::Map<Eigen::Matrix<float, 1, Eigen::Dynamic>> acc(out, n);
  acc.setZero();
  for (int m = 0; m < members_; ++m) {
    forward(m, x, ws);
    acc += ws.out;
  }
  acc *= 1.f / static_cast<float>(members_);
}

void RewardEnsemble::forward_all(const Eigen::Ref<const MatrixXf>& x, MlpWorkspace& ws, MatrixXf& out) const {
  out.resize(members_, x.cols());
  for (int m = 0; m < members_; ++m) {
    forward(m, x, ws);
    out.row(m) = ws.out;
  }
}

void RewardEnsemble::save(std::ostream& os) const {
  os << "hsbc_reward_ensemble 1 " << members_ << ' ' << input_dim_ << ' ' << hidden_ << '\n';
  char buf[32];
  for (int m = 0; m < members_; ++m) {
    const float* p = params(m);
    for (int i = 0; i < num_params_; ++i) {
      std::snprintf(buf, sizeof buf, "%a", static_cast<double>(p[i]));
      os << buf << (i + 1 == num_params_ ? '\n' : ' ');
    }
  }
}

RewardEnsemble RewardEnsemble::load(std::istream& is) {
  std::string magic;
  int version = 0, members = 0, input_dim = 0, hidden = 0;
  if (!(is >> magic >> version >> members >> input_dim >> hidden) || magic != "hsbc_reward_ensemble" || version != 1)
    throw std::runtime_error("reward ensemble: bad header (expected 'hsbc_reward_ensemble 1 M d h')");
  if (members < 1 || input_dim < 1 || hidden < 1) throw std::runtime_error("reward ensemble: bad sizes in header");
  RewardEnsemble e(members, input_dim, 0, hidden);
  std::string tok;
  for (int m = 0; m < members; ++m) {
    float* p = e.params(m);
    for (int i = 0; i < e.num_params_; ++i) {
      if (!(is >> tok)) throw std::runtime_error("reward ensemble: truncated parameters");
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0') throw std::runtime_error("reward ensemble: bad parameter '" + tok + "'");
      p[i] = static_cast<float>(v);
    }
  }
  return e;
}

Adam::Adam(int n, double lr, double weight_decay, double beta1, double beta2, double eps)
    : m_(n, 0.0), v_(n, 0.0), lr_(lr), wd_(weight_decay), b1_(beta1), b2_(beta2), eps_(eps) {}

void Adam::step(float* params, const float* grad) {
  ++t_;
  const double c1 = 1.0 - std::pow(b1_, t_), c2 = 1.0 - std::pow(b2_, t_);
  const size_t n = m_.size();
  for (size_t i = 0; i < n; ++i) {
    const double g = static_cast<double>(grad[i]) + wd_ * params[i];
    m_[i] = b1_ * m_[i] + (1.0 - b1_) * g;
    v_[i] = b2_ * v_[i] + (1.0 - b2_) * g * g;
    const double mhat = m_[i] / c1, vhat = v_[i] / c2;
    params[i] = static_cast<float>(params[i] - lr_ * mhat / (std::sqrt(vhat) + eps_));
  }
}

}  // namespace hsbc

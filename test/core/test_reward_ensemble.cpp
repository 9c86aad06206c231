// Reward networks: analytic gradients against finite differences, Adam, batched forward, serialisation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/rng.hpp"

using namespace hsbc;

namespace {
MatrixXf random_inputs(int d, int n, uint64_t seed) {
  Rng rng(seed);
  MatrixXf x(d, n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < d; ++i) x(i, j) = static_cast<float>(rng.normal());
  return x;
}
// loss(theta) = sum_i c_i * r(x_i), evaluated in double through the float network.
double weighted_sum(const RewardEnsemble& e, int m, const MatrixXf& x, const Eigen::Matrix<float, 1, Eigen::Dynamic>& c) {
  MlpWorkspace ws;
  e.forward(m, x, ws);
  double s = 0;
  for (int i = 0; i < x.cols(); ++i) s += static_cast<double>(c[i]) * ws.out[i];
  return s;
}
}  // namespace

TEST(RewardEnsemble, OutputsAreInUnitIntervalAndMembersDiffer) {
  RewardEnsemble e(4, 6, 3);
  const MatrixXf x = random_inputs(6, 50, 1);
  MatrixXf all;
  MlpWorkspace ws;
  e.forward_all(x, ws, all);
  EXPECT_LT(all.cwiseAbs().maxCoeff(), 1.0f);
  EXPECT_GT((all.row(0) - all.row(1)).cwiseAbs().maxCoeff(), 1e-3f);  // independent initialisation
  std::vector<float> mean(50);
  e.forward_mean(x, ws, mean.data());
  for (int i = 0; i < 50; ++i) EXPECT_NEAR(mean[i], all.col(i).mean(), 1e-6f);
}

TEST(RewardEnsemble, SameSeedSameParameters) {
  RewardEnsemble a(3, 5, 42), b(3, 5, 42), c(3, 5, 43);
  EXPECT_EQ(a.all_params(), b.all_params());
  EXPECT_NE(a.all_params(), c.all_params());
}

TEST(RewardEnsemble, GradientMatchesFiniteDifferences) {
  RewardEnsemble e(2, 5, 11, 16);  // small hidden size keeps activations away from ReLU kinks
  const MatrixXf x = random_inputs(5, 7, 2);
  Eigen::Matrix<float, 1, Eigen::Dynamic> c(1, 7);
  for (int i = 0; i < 7; ++i) c[i] = 0.3f * (i - 3);
  const int m = 1;
  AlignedFloats grad(e.num_params(), 0.f);
  MlpWorkspace ws;
  e.forward(m, x, ws);
  e.backward(m, x, c, ws, grad.data());
  Rng pick(5);
  int checked = 0;
  double max_rel = 0;
  auto central = [&](float* p, float h) {
    const float orig = *p;
    *p = orig + h;
    const double fp = weighted_sum(e, m, x, c);
    *p = orig - h;
    const double fm = weighted_sum(e, m, x, c);
    *p = orig;
    return (fp - fm) / (2.0 * h);
  };
  for (int trial = 0; trial < 600 && checked < 60; ++trial) {
    const int i = static_cast<int>(pick.below(e.num_params()));
    float* p = e.params(m) + i;
    const double fd = central(p, 4e-3f), fd_half = central(p, 2e-3f);
    if (std::abs(fd - fd_half) > 0.05 * std::abs(fd) + 1e-4) continue;  // a ReLU kink inside the step
    if (std::abs(fd) < 1e-3 && std::abs(grad[i]) < 1e-3) continue;      // an inactive unit
    const double rel = std::abs(fd - grad[i]) / std::max(1e-2, std::abs(fd) + std::abs(grad[i]));
    max_rel = std::max(max_rel, rel);
    ++checked;
  }
  EXPECT_GE(checked, 30);
  EXPECT_LT(max_rel, 2e-2) << "analytic gradient disagrees with central differences";
}

TEST(RewardEnsemble, BackwardAccumulates) {
  RewardEnsemble e(1, 3, 4);
  const MatrixXf x = random_inputs(3, 4, 9);
  Eigen::Matrix<float, 1, Eigen::Dynamic> c = Eigen::Matrix<float, 1, Eigen::Dynamic>::Ones(1, 4);
  std::vector<float> g1(e.num_params(), 0.f), g2(e.num_params(), 0.f);
  MlpWorkspace ws;
  e.forward(0, x, ws);
  e.backward(0, x, c, ws, g1.data());
  e.backward(0, x, c, ws, g2.data());
  e.backward(0, x, c, ws, g2.data());
  for (int i = 0; i < e.num_params(); ++i) EXPECT_NEAR(g2[i], 2 * g1[i], 1e-5f + 1e-5f * std::abs(g1[i]));
}

TEST(RewardEnsemble, AWorkspaceReusedAcrossPassSizesGivesTheSameRewardsAndGradients) {
  // A workspace keeps its largest buffers (a trainer alternates full checks and smaller steps): a pass after a larger
  // one must give, bit for bit, the rewards and gradients a fresh workspace gives, and reject a dout of another size.
  RewardEnsemble e(2, 6, 21);
  const MatrixXf big = random_inputs(6, 300, 3), small = random_inputs(6, 37, 4);
  Eigen::Matrix<float, 1, Eigen::Dynamic> cbig(1, 300), csmall(1, 37);
  for (int i = 0; i < 300; ++i) cbig[i] = 0.01f * static_cast<float>(i % 17 - 8);
  for (int i = 0; i < 37; ++i) csmall[i] = 0.05f * static_cast<float>(i % 5 - 2);
  MlpWorkspace fresh, reused;
  AlignedFloats g_fresh(e.num_params(), 0.f), g_reused(e.num_params(), 0.f), g_big(e.num_params(), 0.f);
  e.forward(1, small, fresh);
  e.backward(1, small, csmall, fresh, g_fresh.data());
  e.forward(1, big, reused);
  e.backward(1, big, cbig, reused, g_big.data());
  e.forward(1, small, reused);
  ASSERT_EQ(reused.out.cols(), 37);
  EXPECT_EQ(reused.a1.cols(), 300) << "the buffers keep their capacity";
  for (int i = 0; i < 37; ++i) EXPECT_EQ(reused.out[i], fresh.out[i]);
  e.backward(1, small, csmall, reused, g_reused.data());
  EXPECT_EQ(g_reused, g_fresh);
  EXPECT_THROW(e.backward(1, small, cbig, reused, g_reused.data()), std::invalid_argument);
}

namespace {
bool same_bits(const float* a, const float* b, size_t n) { return std::memcmp(a, b, n * sizeof(float)) == 0; }
}  // namespace

TEST(RewardEnsemble, FusedKernelsGiveEigensBitsInEveryPass) {
  // The fused 64-wide kernels (dense_kernels.hpp) replace Eigen's products in forward() and backward(): every
  // activation, reward and gradient must be bit for bit what the Eigen expressions give, for every column count (the
  // last n % 4 columns and a single column take other paths in Eigen) and input width, and for inputs that are a
  // block of a larger matrix (column stride > d). Otherwise sessions would change with the build.
  RewardEnsemble probe(2, 6, 1);
  if (!probe.uses_kernels()) GTEST_SKIP() << "this build has no fused kernels (no AVX-512): Eigen only";
  int compared = 0;
  for (int d : {1, 6, 7, 8, 23, 74}) {
    RewardEnsemble fast(2, d, 100 + d), eigen = fast;
    eigen.set_use_kernels(false);
    ASSERT_FALSE(eigen.uses_kernels());
    for (int n : {1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 63, 64, 65, 319, 320, 321, 322, 323, 1001, 2197, 8838}) {
      const MatrixXf big = random_inputs(d + 3, n, 7 * n + d);
      const MatrixXf dense = big.topRows(d);
      Eigen::Matrix<float, 1, Eigen::Dynamic> c(1, n);
      for (int i = 0; i < n; ++i) c[i] = 0.01f * static_cast<float>(i % 13 - 6);
      auto compare = [&](const Eigen::Ref<const MatrixXf>& x, const char* what) {
        if (n >= 2) {
          ASSERT_EQ(x.outerStride(), what[0] == 's' ? d + 3 : d);
        }
        MlpWorkspace wf, we;
        AlignedFloats gf(fast.num_params(), 0.f), ge(fast.num_params(), 0.f);
        fast.forward(1, x, wf);
        eigen.forward(1, x, we);
        const size_t hn = static_cast<size_t>(64) * n;
        ASSERT_TRUE(same_bits(wf.a1.data(), we.a1.data(), hn)) << "a1, d " << d << " n " << n << ' ' << what;
        ASSERT_TRUE(same_bits(wf.a2.data(), we.a2.data(), hn)) << "a2, d " << d << " n " << n << ' ' << what;
        ASSERT_TRUE(same_bits(wf.a3.data(), we.a3.data(), hn)) << "a3, d " << d << " n " << n << ' ' << what;
        ASSERT_TRUE(same_bits(wf.out.data(), we.out.data(), n)) << "rewards, d " << d << " n " << n << ' ' << what;
        fast.backward(1, x, c, wf, gf.data());
        eigen.backward(1, x, c, we, ge.data());
        ASSERT_TRUE(same_bits(wf.d2.data(), we.d2.data(), hn)) << "d2, d " << d << " n " << n << ' ' << what;
        ASSERT_TRUE(same_bits(wf.d1.data(), we.d1.data(), hn)) << "d1, d " << d << " n " << n << ' ' << what;
        ASSERT_TRUE(same_bits(gf.data(), ge.data(), gf.size())) << "gradient, d " << d << " n " << n << ' ' << what;
        ++compared;
      };
      compare(dense, "dense");
      compare(big.topRows(d), "strided");
    }
    std::vector<float> mf(300), me(300);
    const MatrixXf x = random_inputs(d, 300, 5);
    MlpWorkspace wf, we;
    fast.forward_mean(x, wf, mf.data());
    eigen.forward_mean(x, we, me.data());
    EXPECT_TRUE(same_bits(mf.data(), me.data(), 300)) << "ensemble mean, d " << d;
  }
  EXPECT_EQ(compared, 6 * 22 * 2);
}

// Eigen blocks its products for the fixed cache sizes the core sets when it is loaded, not for this CPU's caches
// (which Eigen would otherwise query): the gradients' sums over states then split into the same blocks, added in
// the same order, on every CPU, and a seed gives the same session on a Zen 4 (32 KiB L1 data) and a Zen 5 (48 KiB).
TEST(RewardEnsemble, ProductBlockingDoesNotDependOnTheCpu) {
  EXPECT_EQ(Eigen::l1CacheSize(), kProductL1Bytes);
  EXPECT_EQ(Eigen::l2CacheSize(), kProductL2Bytes);
  EXPECT_EQ(Eigen::l3CacheSize(), kProductL3Bytes);
#if defined(EIGEN_VECTORIZE_AVX512)
  // The block also depends on Eigen's register tiles, so on the instruction set: this is an AVX-512 build's (the
  // portable build, HSBC_NATIVE=OFF, SSE2 only, blocks by 680 states, on any CPU).
  Eigen::Index k = 8838, m = 64, n = 64;  // a gradient product: 64 x 64 += (64 x 8838) (8838 x 64)
  Eigen::internal::computeProductBlockingSizes<float, float, 1, Eigen::Index>(k, m, n, 1);
  EXPECT_EQ(k, 592) << "the depth block of the gradient over 8,838 states";
#endif
}

TEST(RewardEnsemble, OtherHiddenWidthsUseEigen) {
  RewardEnsemble e(2, 6, 3, 32);
  EXPECT_FALSE(e.uses_kernels()) << "the kernels are 64 rows wide";
  MlpWorkspace ws;
  const MatrixXf x = random_inputs(6, 50, 2);
  e.forward(0, x, ws);
  for (int i = 0; i < 50; ++i) EXPECT_TRUE(std::isfinite(ws.out[i]));
}

TEST(Adam, FirstStepMovesByLearningRateAgainstTheGradient) {
  Adam adam(3, 0.1, 0.0);
  float p[3] = {1.f, -2.f, 0.5f};
  const float g[3] = {4.f, -0.01f, 0.f};
  adam.step(p, g);
  EXPECT_NEAR(p[0], 0.9f, 1e-5f);   // bias-corrected first step: -lr * sign(g)
  EXPECT_NEAR(p[1], -1.9f, 1e-4f);
  EXPECT_NEAR(p[2], 0.5f, 1e-6f);
}

TEST(Adam, WeightDecayIsAddedToTheGradient) {
  Adam adam(1, 0.1, 0.5);
  float p[1] = {2.f};
  const float g[1] = {0.f};
  adam.step(p, g);  // effective gradient 0.5 * 2 = 1 > 0
  EXPECT_NEAR(p[0], 1.9f, 1e-5f);
}

TEST(Adam, MinimisesAQuadratic) {
  Adam adam(2, 0.05, 0.0);
  float p[2] = {3.f, -4.f};
  for (int t = 0; t < 2000; ++t) {
    const float g[2] = {2 * (p[0] - 1.f), 2 * (p[1] + 0.5f)};
    adam.step(p, g);
  }
  EXPECT_NEAR(p[0], 1.f, 1e-2f);
  EXPECT_NEAR(p[1], -0.5f, 1e-2f);
}

TEST(RewardEnsemble, SaveLoadIsExact) {
  RewardEnsemble e(3, 4, 8);
  std::stringstream ss;
  e.save(ss);
  const RewardEnsemble f = RewardEnsemble::load(ss);
  EXPECT_EQ(f.members(), 3);
  EXPECT_EQ(f.input_dim(), 4);
  EXPECT_EQ(f.all_params(), e.all_params());
}

TEST(RewardEnsemble, LoadRejectsMalformedInput) {
  std::stringstream bad_header("not_an_ensemble 1 2 3 4\n");
  EXPECT_THROW(RewardEnsemble::load(bad_header), std::runtime_error);
  RewardEnsemble e(2, 3, 1);
  std::stringstream ss;
  e.save(ss);
  std::string s = ss.str();
  std::stringstream truncated(s.substr(0, s.size() / 2));
  EXPECT_THROW(RewardEnsemble::load(truncated), std::runtime_error);
  std::stringstream garbage("hsbc_reward_ensemble 1 1 1 1\n0x1p+0 abc\n");
  EXPECT_THROW(RewardEnsemble::load(garbage), std::runtime_error);
}

TEST(RewardEnsemble, RejectsBadSizes) {
  EXPECT_THROW(RewardEnsemble(0, 3, 1), std::invalid_argument);
  EXPECT_THROW(RewardEnsemble(2, 0, 1), std::invalid_argument);
}

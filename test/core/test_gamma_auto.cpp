// gamma auto (src/core/learners/gamma_auto.md): the bound and the allowance, the estimate following the share of
// false labels on a reward the networks can learn, every stored batch re-cut by each new estimate, the batches'
// spread, the state a checkpoint keeps, and `gamma: auto` in a session's settings.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "hsbc_alignment/config/config_loader.hpp"
#include "hsbc_alignment/core/learners/hsbc.hpp"
#include "hsbc_alignment/core/rng.hpp"

using namespace hsbc;

namespace {
constexpr int kD = 3, kL = 5;

// A segment whose every state has x0 = v (the true reward is x0), the other features noise.
Segment seg(float v, Rng& rng) {
  Segment s;
  s.features = MatrixXf::Zero(kD, kL);
  for (int t = 0; t < kL; ++t) {
    s.features(0, t) = v;
    s.features(1, t) = static_cast<float>(rng.uniform() * 2 - 1);
    s.features(2, t) = static_cast<float>(rng.uniform() * 2 - 1);
  }
  s.true_reward.assign(kL, v);
  return s;
}

// A batch of n labels of the true order of x0, exactly `flipped` of them the other way.
std::vector<LabeledQuery> batch(int n, int flipped, Rng& rng, int64_t& id) {
  std::vector<LabeledQuery> b;
  for (int j = 0; j < n; ++j) {
    LabeledQuery l;
    l.query.id = id++;
    const float a = static_cast<float>(rng.uniform() * 2 - 1), c = static_cast<float>(rng.uniform() * 2 - 1);
    l.query.first = seg(a, rng);
    l.query.second = seg(c, rng);
    const bool first = (a > c) != (j < flipped);
    l.answer = first ? Answer::kFirst : Answer::kSecond;
    b.push_back(l);
  }
  return b;
}

// `count` batches of 10 labels, `flipped` of each false, from one seeded stream.
std::vector<std::vector<LabeledQuery>> batches_of(int count, int flipped, uint64_t seed) {
  std::vector<std::vector<LabeledQuery>> out;
  Rng rng(seed);
  int64_t id = 0;
  for (int k = 0; k < count; ++k) out.push_back(batch(10, flipped, rng, id));
  return out;
}

HsbcSettings auto_settings(int probe_members = 0) {
  HsbcSettings s;
  s.members = 4;
  s.gamma_auto = true;
  s.auto_members = probe_members;
  s.max_steps = 200;
  return s;
}

void expect_cuts_follow_the_estimate(const HsbcLearner& l) {
  const NoiseEstimate& e = l.noise_estimate();
  for (const auto& b : l.packed()) {
    const int spread = static_cast<int>(std::ceil(e.batch_quantile * b.pairs() - 1e-9));
    const int allowed = std::max(auto_allowed_misfits(e.upper, b.pairs()), spread);
    const int cap = std::max(1, static_cast<int>(std::floor(l.settings().auto_max_gamma * b.pairs() + 1e-9)));
    EXPECT_EQ(b.cut, b.pairs() - std::min(allowed, cap));
  }
}

std::vector<float> all_params(const RewardEnsemble& e) {
  std::vector<float> p;
  for (int m = 0; m < e.members(); ++m) p.insert(p.end(), e.params(m), e.params(m) + e.num_params());
  return p;
}

// What a checkpoint restores: a learner of the same settings and seed, given a's first `stored` batches, a's
// ensemble and a's state.
HsbcLearner restored(const HsbcLearner& a, const HsbcSettings& s, uint64_t seed,
                     const std::vector<std::vector<LabeledQuery>>& batches, int stored) {
  HsbcLearner b(kD, s, seed, nullptr);
  for (int k = 0; k < stored; ++k) b.add_batch(batches[k]);
  b.mutable_ensemble() = a.ensemble();
  b.load_state(a.save_state());
  return b;
}

// One more round on both learners: the same parameters, bit for bit, and the same state.
void expect_next_round_equal(HsbcLearner& a, HsbcLearner& b, const std::vector<LabeledQuery>& next, int round) {
  a.add_batch(next);
  b.add_batch(next);
  a.update(round);
  b.update(round);
  const auto pa = all_params(a.ensemble()), pb = all_params(b.ensemble());
  EXPECT_EQ(std::memcmp(pa.data(), pb.data(), pa.size() * sizeof(float)), 0);
  EXPECT_EQ(b.save_state(), a.save_state());
}
}  // namespace

TEST(GammaAuto, WilsonBoundAndAllowance) {
  EXPECT_EQ(wilson_upper(0, 0, 1.645), 1.0);
  EXPECT_NEAR(wilson_upper(0, 10, 1.645), 0.2130, 1e-3);    // 1.645^2 / (10 + 1.645^2)
  EXPECT_NEAR(wilson_upper(20, 100, 1.645), 0.2733, 1e-3);
  EXPECT_NEAR(wilson_upper(20, 100, 0.0), 0.2, 1e-12);      // z = 0: the rate itself
  EXPECT_GT(wilson_upper(20, 100, 1.645), wilson_upper(200, 1000, 1.645));  // more labels, a tighter bound
  EXPECT_EQ(auto_allowed_misfits(0.0, 10), 1);    // no false label seen: one vote of slack
  EXPECT_EQ(auto_allowed_misfits(0.29, 10), 3);   // 2 estimated (rounded down) + 1
  EXPECT_EQ(auto_allowed_misfits(0.3, 10), 4);
  EXPECT_EQ(auto_allowed_misfits(1.0, 10), 10);   // never more than the batch
  EXPECT_EQ(auto_allowed_misfits(0.5, 1), 1);
}

// The censored fit: without censoring it is the binomial maximum-likelihood share; with counts held at the allowance
// (members fitting the false labels beyond it) it still finds the share the plain mean under-reads.
TEST(GammaAuto, CensoredBinomialFitRecoversTheShareBelowTheAllowance) {
  EXPECT_EQ(censored_binomial_fit({}, {}, {}, 1.645).rate, 1.0);
  EXPECT_EQ(censored_binomial_fit({}, {}, {}, 1.645).upper, 1.0);
  Rng rng(3);
  std::vector<int> count, n, uncapped, held;
  int total = 0, seen = 0, seen_held = 0;
  for (int b = 0; b < 400; ++b) {
    int f = 0;
    for (int j = 0; j < 10; ++j) f += rng.uniform() < 0.2 ? 1 : 0;
    count.push_back(f);
    n.push_back(10);
    uncapped.push_back(11);  // never reached: no censoring
    held.push_back(2);       // an allowance of 2: a count of 2 or more reads as "at least 2"
    total += 10, seen += f, seen_held += std::min(f, 2);
  }
  const CensoredFit plain = censored_binomial_fit(count, n, uncapped, 1.645);
  EXPECT_NEAR(plain.rate, static_cast<double>(seen) / total, 1.0 / 4000 + 1e-12) << "the binomial MLE k / n";
  EXPECT_GT(plain.upper, plain.rate);
  EXPECT_NEAR(plain.upper, wilson_upper(seen, total, 1.645), 0.003) << "many labels: close to Wilson's bound";
  std::vector<int> capped = count;
  for (int& c : capped) c = std::min(c, 2);
  const CensoredFit fit = censored_binomial_fit(capped, n, held, 1.645);
  EXPECT_LT(static_cast<double>(seen_held) / total, 0.17) << "the plain share of the held counts reads low";
  EXPECT_NEAR(fit.rate, 0.2, 0.02);
  EXPECT_GT(fit.upper, fit.rate);
  EXPECT_GT(fit.upper - fit.rate, plain.upper - plain.rate) << "censored counts say less: a wider bound";
  const CensoredFit all_held = censored_binomial_fit({2, 2, 2}, {10, 10, 10}, {2, 2, 2}, 1.645);
  EXPECT_GT(all_held.rate, 0.9) << "every count held: as many false labels as can be";
  EXPECT_EQ(all_held.upper, 1.0);
  EXPECT_EQ(censored_binomial_fit({0, 0}, {10, 10}, {1, 1}, 1.645).rate, 0.0);
  EXPECT_THROW(censored_binomial_fit({11}, {10}, {2}, 1.645), std::invalid_argument);
  EXPECT_THROW(censored_binomial_fit({1, 1}, {10}, {2}, 1.645), std::invalid_argument);
}

TEST(GammaAuto, CensoredFitWithAPrior) {
  // no batch: the prior alone, its mode and a bound above it
  const CensoredFit none = censored_binomial_fit({}, {}, {}, 1.645, 100, 0.25);
  EXPECT_NEAR(none.rate, 0.25, 1.0 / 4000 + 1e-12);
  EXPECT_GT(none.upper, 0.30);
  EXPECT_LT(none.upper, 0.35);
  // a prior worth 100 labels at 0.25 and 100 labels with no false one: the Beta posterior's mode, 25 / 200
  const CensoredFit half = censored_binomial_fit(std::vector<int>(10, 0), std::vector<int>(10, 10), std::vector<int>(10, 5),
                                                 1.645, 100, 0.25);
  EXPECT_NEAR(half.rate, 0.125, 1.0 / 4000 + 1e-12);
  const CensoredFit without = censored_binomial_fit(std::vector<int>(10, 0), std::vector<int>(10, 10),
                                                    std::vector<int>(10, 5), 1.645);
  EXPECT_EQ(without.rate, 0.0);
  EXPECT_LT(without.upper, half.rate) << "without the prior, 100 clean labels bound the share below the prior's pull";
  // many batches outweigh it
  const CensoredFit many = censored_binomial_fit(std::vector<int>(400, 1), std::vector<int>(400, 10),
                                                 std::vector<int>(400, 5), 1.645, 100, 0.25);
  EXPECT_NEAR(many.rate, (25.0 + 400) / (100 + 4000), 1.0 / 4000 + 1e-12);
  // a cap-0 batch says nothing, the prior still does
  EXPECT_NEAR(censored_binomial_fit({3}, {10}, {0}, 1.645, 100, 0.25).rate, 0.25, 1.0 / 4000 + 1e-12);
  EXPECT_THROW(censored_binomial_fit({}, {}, {}, 1.645, 100, 0.0), std::invalid_argument);
  EXPECT_THROW(censored_binomial_fit({}, {}, {}, 1.645, -1, 0.25), std::invalid_argument);
  EXPECT_THROW(censored_binomial_fit({}, {}, {}, 1.645, std::numeric_limits<double>::infinity(), 0.25),
               std::invalid_argument);
}

TEST(GammaAuto, BinomialQuantile) {
  EXPECT_EQ(binomial_quantile(10, 0.0, 0.9), 0);
  EXPECT_EQ(binomial_quantile(10, 0.05, 0.9), 1);   // P(<= 0) = 0.60, P(<= 1) = 0.91
  EXPECT_EQ(binomial_quantile(10, 0.1, 0.9), 2);    // P(<= 1) = 0.74, P(<= 2) = 0.93
  EXPECT_EQ(binomial_quantile(10, 0.17, 0.9), 3);
  EXPECT_EQ(binomial_quantile(10, 0.2, 0.9), 4);    // P(<= 3) = 0.88
  EXPECT_EQ(binomial_quantile(10, 0.3, 0.5), 3);
  EXPECT_EQ(binomial_quantile(10, 0.3, 0.0), 0);
  EXPECT_EQ(binomial_quantile(10, 1.0, 0.9), 10);
}

// On a reward the networks learn easily (x0), the estimate follows the share of false labels, and the cut it gives
// is the reference code's N - E - 1 (one vote of slack over the E false labels per batch), whether the learner's own
// ensemble judges the labels or a probe does.
TEST(GammaAuto, EstimateFollowsTheShareOfFalseLabels) {
  for (const auto& c : {std::make_pair(0, 0), std::make_pair(3, 0), std::make_pair(1, 4), std::make_pair(3, 4)}) {
    const int flipped = c.first, probe = c.second;
    SCOPED_TRACE(std::to_string(flipped) + " false labels per batch, probe of " + std::to_string(probe));
    HsbcLearner l(kD, auto_settings(probe), 5, nullptr);
    Rng rng(11);
    int64_t id = 0;
    for (int k = 0; k < 30; ++k) {
      l.add_batch(batch(10, flipped, rng, id));
      l.update(k);
      expect_cuts_follow_the_estimate(l);
    }
    const NoiseEstimate& e = l.noise_estimate();
    EXPECT_EQ(e.labels, 300);
    EXPECT_NEAR(e.rate, flipped / 10.0, 0.06) << e.contradicted << " of " << e.labels;
    EXPECT_GE(e.upper, e.rate);
    EXPECT_EQ(l.allowed_misfits(10), flipped + 1) << "upper bound " << e.upper;
  }
}

TEST(GammaAuto, EveryStoredBatchIsRecutByEachNewEstimate) {
  HsbcLearner l(kD, auto_settings(), 3, nullptr);
  Rng rng(2);
  int64_t id = 0;
  l.add_batch(batch(10, 1, rng, id));
  EXPECT_EQ(l.packed()[0].cut, 5);  // no estimate yet: the loosest cut, half the batch
  const UpdateStats first = l.update(0);
  const int cut_after_one = l.packed()[0].cut;
  EXPECT_TRUE(std::isfinite(first.noise_estimate));
  EXPECT_DOUBLE_EQ(first.gamma, l.allowed_misfits(10) / 10.0);
  for (int k = 1; k < 25; ++k) {
    l.add_batch(batch(10, 1, rng, id));
    const UpdateStats st = l.update(k);
    expect_cuts_follow_the_estimate(l);
    EXPECT_DOUBLE_EQ(st.noise_upper, l.noise_estimate().upper);
  }
  EXPECT_GT(l.packed()[0].cut, cut_after_one);  // 10 labels bound the share loosely, 250 tightly
  // A fixed gamma has no estimate and keeps its cut.
  HsbcSettings fixed;
  fixed.members = 4;
  fixed.gamma = 0.3;
  HsbcLearner f(kD, fixed, 3, nullptr);
  f.add_batch(batch(10, 1, rng, id));
  const UpdateStats st = f.update(0);
  EXPECT_EQ(f.packed()[0].cut, 7);
  EXPECT_EQ(f.probe(), nullptr);
  EXPECT_DOUBLE_EQ(st.gamma, 0.3);
  EXPECT_TRUE(std::isnan(st.noise_estimate));
  EXPECT_EQ(f.save_state(), "");
}

// The batches' spread: the allowance covers the auto_quantile of the stored batches' shares of contradicted labels,
// judged before training (0.9 by default; 1: the worst batch), so a batch holding more false labels than the mean
// share suggests can keep the true reward.
TEST(GammaAuto, TheAllowanceCoversTheBatchesQuantile) {
  for (const double quantile : {HsbcSettings().auto_quantile, 1.0, 0.5}) {
    SCOPED_TRACE("auto_quantile " + std::to_string(quantile));
    HsbcSettings s = auto_settings();
    s.auto_quantile = quantile;
    HsbcLearner l(kD, s, 7, nullptr);
    Rng rng(5);
    int64_t id = 0;
    for (int k = 0; k < 20; ++k) {
      l.add_batch(batch(10, k == 3 ? 4 : 1, rng, id));  // batch 3 holds 4 false labels, every other one 1
      const std::vector<float> margin = l.label_margins();  // what update judges by (the ensemble before training)
      std::vector<double> shares;
      size_t at = 0;
      for (const auto& b : l.packed()) {
        int c = 0;
        for (int j = 0; j < b.pairs(); ++j) c += margin[at++] <= 0 ? 1 : 0;
        shares.push_back(static_cast<double>(c) / b.pairs());
      }
      std::sort(shares.begin(), shares.end());
      const size_t kth = static_cast<size_t>(std::ceil(quantile * shares.size() - 1e-9));
      l.update(k);
      EXPECT_DOUBLE_EQ(l.noise_estimate().batch_quantile, shares[std::max<size_t>(kth, 1) - 1]) << "round " << k;
      expect_cuts_follow_the_estimate(l);
    }
    if (quantile == 1.0) {
      EXPECT_GE(l.allowed_misfits(10), 4) << "the batch with 4 false labels";
    }
    if (quantile == 0.5) {
      EXPECT_LE(l.noise_estimate().batch_quantile, 0.2) << "the median batch holds 1 false label";
    }
  }
}

// auto_max_gamma bounds the allowance (half a batch by default): the first cut, before any estimate, is the loosest
// it allows, and a batch with more false labels than that does not loosen it further (bad values: SessionSettings).
TEST(GammaAuto, TheAllowanceStaysWithinAutoMaxGamma) {
  EXPECT_EQ(HsbcSettings().auto_max_gamma, 0.5);
  for (const double max_gamma : {0.5, 0.4, 0.05}) {
    SCOPED_TRACE("auto_max_gamma " + std::to_string(max_gamma));
    HsbcSettings s = auto_settings();
    s.auto_max_gamma = max_gamma;
    s.auto_quantile = 1.0;  // the worst batch, which holds 6 false labels
    const int cap = max_gamma == 0.5 ? 5 : max_gamma == 0.4 ? 4 : 1;  // at least one label
    HsbcLearner l(kD, s, 7, nullptr);
    Rng rng(5);
    int64_t id = 0;
    l.add_batch(batch(10, 1, rng, id));
    EXPECT_EQ(l.packed()[0].cut, 10 - cap) << "no estimate yet: the loosest cut allowed";
    for (int k = 0; k < 12; ++k) {
      l.add_batch(batch(10, k == 2 ? 6 : 1, rng, id));
      const UpdateStats st = l.update(k);
      EXPECT_LE(l.allowed_misfits(10), cap) << "round " << k;
      EXPECT_LE(st.gamma, cap / 10.0 + 1e-12) << "round " << k;
      expect_cuts_follow_the_estimate(l);
    }
    EXPECT_EQ(l.allowed_misfits(10), cap) << "the batch with 6 false labels asks for more than the cap";
  }
}

// Few false labels estimated (an allowance of at most auto_full_training of the latest batch): the active-set
// trainer trains members up to max_steps, patience off; with more, patience applies, as it always does with a fixed
// gamma or auto_full_training 0.
TEST(GammaAuto, FewFalseLabelsTurnPatienceOff) {
  EXPECT_EQ(HsbcSettings().auto_full_training, 0.2) << "at most 2 labels of 10 by default";
  for (const int flipped : {0, 1, 3}) {
    SCOPED_TRACE(std::to_string(flipped) + " false labels per batch");
    HsbcSettings s = auto_settings();
    s.auto_full_training = 0.2;
    s.patience = 1;
    HsbcLearner l(kD, s, 5, nullptr);
    EXPECT_EQ(l.patience_now(), 1) << "no batch yet";
    Rng rng(11);
    int64_t id = 0;
    for (int k = 0; k < 30; ++k) {
      l.add_batch(batch(10, flipped, rng, id));
      l.update(k);
    }
    ASSERT_EQ(l.allowed_misfits(10), flipped + 1);
    EXPECT_EQ(l.patience_now(), flipped + 1 <= 2 ? 0 : 1);
    HsbcLearner never = l;
    never.mutable_settings().auto_full_training = 0;
    EXPECT_EQ(never.patience_now(), 1);
    // A batch whose every label is against the order the others teach: its cut cannot be met, the shortfall stops
    // falling, and patience 1 leaves the members to the filter at once, while patience off trains them on.
    const auto against = batch(10, 10, rng, id);
    l.add_batch(against);
    never.add_batch(against);
    const int full = l.train(30).steps_run, stopped = never.train(30).steps_run;
    if (flipped + 1 <= 2)
      EXPECT_GT(full, stopped);
    else
      EXPECT_EQ(full, stopped);
  }
  HsbcSettings fixed;  // a fixed gamma of one vote of slack: patience as set
  fixed.members = 4;
  fixed.auto_full_training = 0.2;
  fixed.gamma = 0.1;
  fixed.patience = 7;
  HsbcLearner f(kD, fixed, 3, nullptr);
  Rng rng(2);
  int64_t id = 0;
  f.add_batch(batch(10, 0, rng, id));
  f.update(0);
  EXPECT_EQ(f.allowed_misfits(10), 1);
  EXPECT_EQ(f.patience_now(), 7);
}

// What a checkpoint keeps: the probe's parameters and the estimate; restored onto the same labels, every cut and
// the next round come out the same.
TEST(GammaAuto, StateComesBackExactlyAndBadStateIsRefused) {
  const auto batches = batches_of(6, 2, 4);
  HsbcLearner a(kD, auto_settings(4), 9, nullptr);
  for (int k = 0; k < 5; ++k) {
    a.add_batch(batches[k]);
    a.update(k);
  }
  HsbcLearner b = restored(a, auto_settings(4), 9, batches, 5);
  EXPECT_EQ(b.save_state(), a.save_state());
  EXPECT_EQ(b.noise_estimate().contradicted, a.noise_estimate().contradicted);
  for (size_t k = 0; k < a.packed().size(); ++k) EXPECT_EQ(b.packed()[k].cut, a.packed()[k].cut);
  expect_next_round_equal(a, b, batches[5], 5);

  for (const std::string& bad : {std::string("xyz"), std::string("gamma_auto 10 11 0x0p+0\n"),
                                std::string("gamma_auto 10 2\n"), std::string("gamma_auto 10 2 1.5\n")}) {
    try {
      b.load_state(bad);
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("hsbc"), std::string::npos) << e.what();
    }
  }
  // without a probe the state is the estimate alone, and a probe's state is refused
  HsbcLearner own(kD, auto_settings(0), 9, nullptr);
  for (int k = 0; k < 5; ++k) own.add_batch(batches[k]);
  own.update(0);
  HsbcLearner own2(kD, auto_settings(0), 9, nullptr);
  for (int k = 0; k < 5; ++k) own2.add_batch(batches[k]);
  own2.load_state(own.save_state());
  EXPECT_EQ(own2.save_state(), own.save_state());
  for (size_t k = 0; k < own.packed().size(); ++k) EXPECT_EQ(own2.packed()[k].cut, own.packed()[k].cut);
  EXPECT_THROW(own2.load_state(a.save_state()), std::runtime_error);
  HsbcSettings other = auto_settings(3);
  HsbcLearner c(kD, other, 9, nullptr);
  try {
    c.load_state(a.save_state());
    ADD_FAILURE() << "a probe of another size accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("4 members"), std::string::npos) << e.what();
  }
}

// The experimental variants (gamma_auto.md, "Variants"): the censored estimate judges only the batches the last
// training saw and comes back exactly from a checkpoint; a state of the other estimate is refused, naming both.
// auto_spread binomial covers the quantile of a batch erring at the estimated rate; auto_train estimate trains toward
// the point estimate's cut, never looser than the filter's.
TEST(GammaAuto, VariantsCutAsTheySayAndComeBackExactly) {
  const auto batches = batches_of(16, 2, 6);
  HsbcSettings s = auto_settings();
  s.auto_estimate = "censored";
  s.auto_spread = "binomial";
  s.auto_train = "estimate";
  HsbcLearner a(kD, s, 9, nullptr);
  for (int k = 0; k < 15; ++k) {
    a.add_batch(batches[k]);
    a.update(k);
    const NoiseEstimate& e = a.noise_estimate();
    EXPECT_EQ(e.labels, 10 * k) << "round " << k << ": the batches trained before it";
    const int allowed = std::min(std::max(auto_allowed_misfits(e.upper, 10), binomial_quantile(10, e.rate, 0.9)), 5);
    EXPECT_EQ(a.allowed_misfits(10), allowed) << "round " << k;
    EXPECT_EQ(a.train_misfits(10), std::min(allowed, auto_allowed_misfits(e.rate, 10))) << "round " << k;
    for (const auto& b : a.packed()) {
      EXPECT_EQ(b.cut, 10 - allowed);
      EXPECT_EQ(b.train_cut, 10 - a.train_misfits(10));
      EXPECT_GE(b.train_cut, b.cut);
    }
  }
  EXPECT_NEAR(a.noise_estimate().rate, 0.2, 0.07);
  HsbcLearner b = restored(a, s, 9, batches, 15);
  EXPECT_EQ(b.save_state(), a.save_state());
  EXPECT_EQ(b.noise_estimate().rate, a.noise_estimate().rate);
  EXPECT_EQ(b.noise_estimate().upper, a.noise_estimate().upper);
  expect_next_round_equal(a, b, batches[15], 15);
  HsbcLearner mean(kD, auto_settings(), 9, nullptr);
  for (int k = 0; k < 16; ++k) mean.add_batch(batches[k]);
  try {
    mean.load_state(a.save_state());
    ADD_FAILURE() << "a censored estimate's state accepted by the mean estimate";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("censored"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("mean"), std::string::npos) << e.what();
  }
  EXPECT_THROW(b.load_state("gamma_auto_censored 10 2 0x0p+0 0x1p-2\n"), std::runtime_error);  // no upper
  EXPECT_THROW(b.load_state("xyz 10 2 0x0p+0 0x1p-2 0x1p-1\n"), std::runtime_error);
  // a fixed gamma trains toward the cut it filters with
  HsbcSettings fixed;
  fixed.members = 4;
  fixed.gamma = 0.3;
  fixed.auto_train = "estimate";
  HsbcLearner f(kD, fixed, 3, nullptr);
  f.add_batch(batches[0]);
  f.update(0);
  EXPECT_EQ(f.packed()[0].train_cut, f.packed()[0].cut);
}

// The prior decides the first cuts: without it, a censored estimate with nothing trained yet allows the cap (half a
// batch); with it, the prior's bound.
TEST(GammaAuto, APriorSetsTheFirstCuts) {
  const auto batches = batches_of(4, 0, 4);
  HsbcSettings s = auto_settings();
  s.auto_estimate = "censored";
  HsbcLearner plain(kD, s, 5, nullptr);
  s.auto_prior_labels = 100;
  HsbcLearner prior(kD, s, 5, nullptr);
  for (int k = 0; k < 3; ++k) {
    plain.add_batch(batches[k]);
    prior.add_batch(batches[k]);
    plain.update(k);
    prior.update(k);
    if (k == 0) {
      EXPECT_EQ(plain.allowed_misfits(10), 5) << "nothing trained, no prior: the cap";
      const CensoredFit alone = censored_binomial_fit({}, {}, {}, 1.645, 100, 0.25);
      EXPECT_EQ(prior.allowed_misfits(10), auto_allowed_misfits(alone.upper, 10));
      EXPECT_EQ(prior.allowed_misfits(10), 4);
    }
    EXPECT_NEAR(prior.noise_estimate().rate, 0.25 * 100 / (100 + 10.0 * k), 0.02) << "round " << k;
  }
  // a checkpoint brings the estimate back: the next round is the same bit for bit
  HsbcLearner back = restored(prior, s, 5, batches, 3);
  EXPECT_EQ(back.save_state(), prior.save_state());
  expect_next_round_equal(prior, back, batches[3], 3);
}

// auto_train estimate: the trainers aim at train_cut, tighter than the filter's cut, so members train longer and
// meet it; the filter still applies the bound's cut.
TEST(GammaAuto, TrainingAimsAtTheTrainCut) {
  const auto batches = batches_of(8, 0, 8);
  HsbcSettings s = auto_settings();
  s.members = 8;
  s.auto_full_training = 0;
  HsbcLearner bound(kD, s, 4, nullptr);
  s.auto_train = "estimate";
  HsbcLearner aimed(kD, s, 4, nullptr);
  int steps_bound = 0, steps_aimed = 0, tighter = 0;
  MlpWorkspace ws;
  for (int k = 0; k < 8; ++k) {
    bound.add_batch(batches[k]);
    aimed.add_batch(batches[k]);
    steps_bound += bound.update(k).steps_run;
    steps_aimed += aimed.update(k).steps_run;
    for (const auto& b : aimed.packed()) tighter += b.train_cut > b.cut ? 1 : 0;
  }
  EXPECT_GT(tighter, 0) << "the point estimate's cut is tighter than the bound's in some rounds";
  EXPECT_GT(steps_aimed, steps_bound) << "otherwise the two learners are the same: only train_cut differs";
  for (int m = 0; m < aimed.ensemble().members(); ++m)
    for (const auto& b : aimed.packed())
      EXPECT_GE(hard_votes(aimed.ensemble(), m, b, ws), b.cut) << "member " << m << " survives the filter";
  HsbcLearner again(kD, s, 4, nullptr);  // the last training aimed at train_cut: every member meets it on the batches
  for (int k = 0; k < 8; ++k) again.add_batch(batches[k]);
  again.mutable_ensemble() = aimed.ensemble();
  again.load_state(aimed.save_state());
  again.train(8);
  for (int m = 0; m < again.ensemble().members(); ++m)
    for (const auto& b : again.packed())
      EXPECT_GE(hard_votes(again.ensemble(), m, b, ws), b.train_cut) << "member " << m;
}

TEST(GammaAuto, SessionSettings) {
  const std::string cd = HSBC_TEST_CONFIG_DIR;
  const SessionConfig c = load_session(cd + "/session.yaml", {"gamma=auto"}, cd);
  EXPECT_TRUE(c.gamma_auto);
  EXPECT_TRUE(c.learner_context().gamma_auto);
  EXPECT_FALSE(load_session(cd + "/session.yaml", {"gamma=0.4"}, cd).gamma_auto);
  const SessionConfig prior = load_session(
      cd + "/session.yaml", {"gamma=auto", "hsbc.auto_estimate=censored", "hsbc.auto_prior_labels=100", "hsbc.auto_prior_rate=0.2"}, cd);
  prior.validate();
  EXPECT_EQ(prior.method_params().at("auto_prior_labels"), "100");
  for (const std::string bad : {"gamma=automatic", "gamma=1.5", "hsbc.auto_gamma=1", "hsbc.auto_members=1",
                                "hsbc.auto_z=-1", "hsbc.auto_max_gamma=0", "hsbc.auto_max_gamma=1",
                                "hsbc.auto_max_gamma=-0.1", "hsbc.auto_full_training=1",
                                "hsbc.auto_full_training=-0.1", "hsbc.auto_estimate=median",
                                "hsbc.auto_spread=none", "hsbc.auto_train=both", "hsbc.auto_prior_labels=-1",
                                "hsbc.auto_prior_labels=100", "hsbc.auto_prior_rate=0", "hsbc.auto_prior_rate=1"}) {
    try {
      load_session(cd + "/session.yaml", {bad}, cd).validate();
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const std::invalid_argument& e) {
      const std::string key = bad.substr(0, bad.find('='));
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << bad << ": " << e.what();
    }
  }
}

#include "core/rollout.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace tailsafe::core {
namespace {

// Reference: A_t = sum_l (gamma lambda)^l delta_{t+l}, summed forwards until the episode or the
// rollout ends; delta uses V(s_{t+1}) = 0 after termination, the final observation's value after
// truncation and last_value after the rollout.
std::vector<float> ReferenceGae(const std::vector<float>& r, const std::vector<float>& v,
                                const std::vector<float>& boot,
                                const std::vector<std::uint8_t>& term,
                                const std::vector<std::uint8_t>& trunc, float last_value,
                                float gamma, float lambda) {
  const int n = static_cast<int>(r.size());
  std::vector<double> delta(n);
  for (int t = 0; t < n; ++t) {
    double next = 0;
    if (term[t])
      next = 0;
    else if (trunc[t])
      next = boot[t];
    else
      next = t + 1 < n ? v[t + 1] : last_value;
    delta[t] = r[t] + gamma * next - v[t];
  }
  std::vector<float> adv(n);
  for (int t = 0; t < n; ++t) {
    double a = 0, w = 1;
    for (int l = t; l < n; ++l) {
      a += w * delta[l];
      if (term[l] || trunc[l]) break;
      w *= gamma * lambda;
    }
    adv[t] = static_cast<float>(a);
  }
  return adv;
}

TEST(Gae, MatchesTheReferenceLoopOnRandomEpisodes) {
  const int steps = 64, envs = 3;
  Rng rng(17);
  RolloutBuffer buf({steps, envs, 2, 1, 2, 2});
  for (int i = 0; i < buf.size(); ++i) {
    buf.rewards(i) = static_cast<float>(rng.Normal());
    buf.values(i) = static_cast<float>(rng.Normal());
    buf.bootstrap_values(i) = static_cast<float>(rng.Normal());
    for (int k = 0; k < 2; ++k) {
      buf.costs(k, i) = static_cast<float>(rng.Uniform() < 0.3);
      buf.cost_values(k, i) = static_cast<float>(rng.Uniform(0, 3));
      buf.bootstrap_cost_values(k, i) = static_cast<float>(rng.Uniform(0, 3));
    }
    const double u = rng.Uniform();
    buf.terminated[i] = u < 0.06;
    buf.truncated[i] = u >= 0.06 && u < 0.12;
  }
  for (int e = 0; e < envs; ++e) {
    buf.last_values(e) = static_cast<float>(rng.Normal());
    for (int k = 0; k < 2; ++k) buf.last_cost_values(k, e) = static_cast<float>(rng.Normal());
  }
  const float gamma = 0.97f, lambda = 0.9f, cgamma = 0.99f, clambda = 0.8f;
  buf.ComputeAdvantages(gamma, lambda, cgamma, clambda);

  int terminations = 0, truncations = 0;
  for (int e = 0; e < envs; ++e) {
    // Gather env e's column of the time-major storage.
    std::vector<float> r, v, b, cr[2], cv[2], cb[2];
    std::vector<std::uint8_t> term, trunc;
    for (int t = 0; t < steps; ++t) {
      const int i = buf.Column(t, e);
      r.push_back(buf.rewards(i)), v.push_back(buf.values(i)), b.push_back(buf.bootstrap_values(i));
      term.push_back(buf.terminated[i]), trunc.push_back(buf.truncated[i]);
      terminations += buf.terminated[i], truncations += buf.truncated[i];
      for (int k = 0; k < 2; ++k) {
        cr[k].push_back(buf.costs(k, i));
        cv[k].push_back(buf.cost_values(k, i));
        cb[k].push_back(buf.bootstrap_cost_values(k, i));
      }
    }
    const auto ref = ReferenceGae(r, v, b, term, trunc, buf.last_values(e), gamma, lambda);
    for (int t = 0; t < steps; ++t) {
      const int i = buf.Column(t, e);
      EXPECT_NEAR(buf.advantages(i), ref[t], 1e-4) << "env " << e << " t " << t;
      EXPECT_NEAR(buf.returns(i), ref[t] + buf.values(i), 1e-4);
    }
    for (int k = 0; k < 2; ++k) {
      const auto cref = ReferenceGae(cr[k], cv[k], cb[k], term, trunc, buf.last_cost_values(k, e),
                                     cgamma, clambda);
      for (int t = 0; t < steps; ++t)
        EXPECT_NEAR(buf.cost_advantages(k, buf.Column(t, e)), cref[t], 1e-4);
    }
  }
  // The random episodes exercised both kinds of ending.
  EXPECT_GT(terminations, 3);
  EXPECT_GT(truncations, 3);
}

TEST(Gae, LambdaOneGivesMonteCarloReturnsWithBootstrapOnTruncation) {
  // One env, 5 steps: terminated at t = 1, truncated at t = 3 (final value 10), then one more
  // step bootstrapping from last_value = 2.
  RolloutBuffer buf({5, 1, 1, 1, 2, 0});
  buf.rewards << 1, 2, 3, 4, 5;
  buf.values << 0.5, 0.1, -0.2, 0.7, 0.3;
  buf.terminated = {0, 1, 0, 0, 0};
  buf.truncated = {0, 0, 0, 1, 0};
  buf.bootstrap_values(3) = 10;
  buf.last_values(0) = 2;
  const float g = 0.9f;
  buf.ComputeAdvantages(g, 1.0f, g, 1.0f);
  EXPECT_NEAR(buf.returns(0), 1 + g * 2, 1e-5);
  EXPECT_NEAR(buf.returns(1), 2, 1e-5);
  EXPECT_NEAR(buf.returns(2), 3 + g * 4 + g * g * 10, 1e-5);  // bootstraps: not a terminal
  EXPECT_NEAR(buf.returns(3), 4 + g * 10, 1e-5);
  EXPECT_NEAR(buf.returns(4), 5 + g * 2, 1e-5);
  // Treating the truncation as a termination would have dropped the bootstrap value.
  EXPECT_GT(buf.returns(3) - 4, 8.9);
}

TEST(DiscountedReturns, RestartAtEpisodeEnds) {
  const float r[4] = {1, 1, 1, 1};
  const std::uint8_t ended[4] = {0, 1, 0, 0};
  float out[4];
  DiscountedReturns(4, 1, r, ended, 0.5f, out);
  EXPECT_FLOAT_EQ(out[0], 1.5f);
  EXPECT_FLOAT_EQ(out[1], 1.0f);
  EXPECT_FLOAT_EQ(out[2], 1.5f);
  EXPECT_FLOAT_EQ(out[3], 1.0f);
}

TEST(NormalizeAdvantages, GivesZeroMeanAndUnitStd) {
  RowVector<float> a(5);
  a << 1, 2, 3, 4, 10;
  RowVector<float> c = a;
  NormalizeAdvantages(a, false);
  EXPECT_NEAR(a.mean(), 0.0f, 1e-6);
  EXPECT_NEAR(std::sqrt(a.squaredNorm() / 4), 1.0f, 1e-5);
  NormalizeAdvantages(c, true);
  EXPECT_NEAR(c.mean(), 0.0f, 1e-6);
  EXPECT_NEAR(c(4) - c(0), 9.0f, 1e-5);
}

TEST(ReplayBuffer, WrapsAroundAndSamplesStoredTransitions) {
  ReplayBuffer rb({4, 2, 1, 1});
  for (int i = 0; i < 6; ++i) {
    Vector<float> o = Vector<float>::Constant(2, static_cast<float>(i));
    Vector<float> a = Vector<float>::Constant(1, i + 0.5f);
    Vector<float> c = Vector<float>::Constant(1, 2.0f * i);
    Vector<float> o2 = Vector<float>::Constant(2, i + 1.0f);
    rb.Add(o, a, static_cast<float>(10 * i), c, o2, i % 2 == 1);
  }
  EXPECT_EQ(rb.size(), 4);
  ReplayBatch batch;
  batch.Resize({4, 2, 1, 1}, 256);
  Rng rng(3);
  rb.Sample(rng, batch);
  std::set<int> seen;
  for (int b = 0; b < 256; ++b) {
    const int i = static_cast<int>(batch.obs(0, b));
    seen.insert(i);
    EXPECT_GE(i, 2);  // transitions 0 and 1 were overwritten
    EXPECT_FLOAT_EQ(batch.rewards(b), 10.0f * i);
    EXPECT_FLOAT_EQ(batch.next_obs(1, b), i + 1.0f);
    EXPECT_FLOAT_EQ(batch.costs(0, b), 2.0f * i);
    EXPECT_FLOAT_EQ(batch.terminated(b), i % 2 == 1 ? 1.0f : 0.0f);
  }
  EXPECT_EQ(seen.size(), 4u);
}

}  // namespace
}  // namespace tailsafe::core

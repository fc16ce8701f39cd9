#include "algos/ppo_update.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>

#include "core/worker_pool.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::RowVector;
using core::Vector;

TEST(ClippedSurrogate, MatchesEquationSevenCaseByCase) {
  // logp_old = 0, so rho = exp(logp). eps = 0.2, B = 4.
  RowVector<float> logp(4), old = RowVector<float>::Zero(4), adv(4), d(4);
  logp << std::log(1.5f), std::log(1.5f), std::log(0.9f), std::log(0.5f);
  adv << 1, -1, 1, -2;
  const SurrogateStats s = ClippedSurrogate(logp, old, adv, 0.2f, d);
  // min(1.5, 1.2) = 1.2 (clipped, no gradient); min(-1.5, -1.2) = -1.5 (unclipped);
  // 0.9 inside the range; min(-1.0, -1.6) = -1.6 (clipped, no gradient).
  EXPECT_NEAR(s.loss, -(1.2 - 1.5 + 0.9 - 1.6) / 4, 1e-6);
  EXPECT_FLOAT_EQ(d(0), 0.0f);
  EXPECT_NEAR(d(1), 1.5f / 4, 1e-6);
  EXPECT_NEAR(d(2), -0.9f / 4, 1e-6);
  EXPECT_FLOAT_EQ(d(3), 0.0f);
  EXPECT_DOUBLE_EQ(s.clip_fraction, 0.75);
  // k3 estimator: (rho - 1) - log rho, averaged.
  double kl = 0;
  for (double r : {1.5, 1.5, 0.9, 0.5}) kl += (r - 1) - std::log(r);
  EXPECT_NEAR(s.approx_kl, kl / 4, 1e-6);
}

TEST(ClippedSurrogate, GradientMatchesFiniteDifferencesAwayFromKinks) {
  RowVector<float> logp(3), old(3), adv(3), d(3), scratch(3);
  logp << 0.05f, -0.4f, 0.3f;
  old << 0.0f, 0.0f, 0.0f;
  adv << 2.0f, -1.0f, -0.5f;
  ClippedSurrogate(logp, old, adv, 0.2f, d);
  const float h = 1e-3f;
  for (int i = 0; i < 3; ++i) {
    RowVector<float> p = logp, m = logp;
    p(i) += h, m(i) -= h;
    const double fd = (ClippedSurrogate(p, old, adv, 0.2f, scratch).loss -
                       ClippedSurrogate(m, old, adv, 0.2f, scratch).loss) /
                      (2 * h);
    EXPECT_NEAR(d(i), fd, 1e-3) << i;
  }
}

TEST(LagrangianAdvantage, NormalisesByOnePlusTheMultipliers) {
  RowVector<float> adv(2), out(2);
  adv << 1, 2;
  Matrix<float> cadv(2, 2);
  cadv << 1, 0,  //
      0, 4;
  Vector<float> lambdas(2);
  lambdas << 1, 0.5;
  LagrangianAdvantage(adv, cadv, lambdas, out);
  EXPECT_NEAR(out(0), (1 - 1) / 2.5, 1e-6);
  EXPECT_NEAR(out(1), (2 - 2) / 2.5, 1e-6);
  lambdas << 0, 0;
  LagrangianAdvantage(adv, cadv, lambdas, out);
  EXPECT_EQ(out, adv);
}

TEST(ValueLoss, IsHalfMeanSquaredErrorWithItsGradient) {
  RowVector<float> v(2), t(2), d(2);
  v << 1, 3;
  t << 0, 0;
  EXPECT_NEAR(ValueLoss(v, t, d), 0.5 * (1 + 9) / 2, 1e-9);
  EXPECT_FLOAT_EQ(d(0), 0.5f);
  EXPECT_FLOAT_EQ(d(1), 1.5f);
}

// A rollout where, in every state, action +1 has reward advantage +1 and cost advantage c.
core::RolloutBuffer TwoActionRollout(float cost_adv, int n) {
  core::RolloutBuffer r({n, 1, 4, 1, 2, 1});
  core::Rng rng(5);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 4; ++j) r.obs(j, i) = static_cast<float>(rng.Normal());
    const float a = i % 2 ? 1.0f : -1.0f;
    r.raw_actions(0, i) = a;
    r.logp(i) = -0.5f * a * a - 0.9189385f;  // N(0, 1) at init (mean ~ 0, log_std 0)
    r.advantages(i) = a;
    r.cost_advantages(0, i) = a * cost_adv;
    r.returns(i) = 2.0f;
    r.cost_returns(0, i) = 1.0f;
  }
  return r;
}

std::vector<int> AllColumns(int n) {
  std::vector<int> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  return idx;
}

// The Gaussian policy's means at the columns of obs.
Matrix<float> PolicyMeans(PpoActorCritic& ac, const Matrix<float>& obs) {
  auto ws = ac.policy().MakeWorkspace(static_cast<int>(obs.cols()));
  ac.policy().Forward(ac.policy_params().data(), obs, ws);
  return ws.net.output();
}

double MeanActionAfterUpdates(float cost_adv, float lambda, int updates) {
  const int n = 64;
  core::Rng rng(11);
  ActorCriticOptions options;
  options.max_minibatch = n;
  PpoActorCritic ac(std::make_unique<core::GaussianPolicy<float>>(4, 1, core::PolicyOptions{}), 1,
                    options, rng);
  const core::RolloutBuffer r = TwoActionRollout(cost_adv, n);
  const std::vector<int> idx = AllColumns(n);
  Vector<float> lambdas = Vector<float>::Constant(1, lambda);
  PpoUpdateOptions po;
  po.normalize_advantages = false;
  po.center_cost_advantages = false;
  po.normalize_advantages_cost = false;
  for (int u = 0; u < updates; ++u) ac.UpdateMinibatch(r, idx.data(), n, lambdas, po);
  return PolicyMeans(ac, r.obs).mean();
}

TEST(PpoActorCritic, MovesThePolicyTowardsTheLagrangianAdvantage) {
  // Unconstrained: action +1 is better, the mean moves up.
  EXPECT_GT(MeanActionAfterUpdates(2.0f, 0.0f, 20), 0.01);
  // lambda = 1 with cost advantage 2: A = (1 - 2) / 2 < 0 for action +1, the mean moves down.
  EXPECT_LT(MeanActionAfterUpdates(2.0f, 1.0f, 20), -0.01);
}

TEST(PpoActorCritic, CriticsFitTheirTargetsAndTheRunIsDeterministic) {
  const int n = 64;
  auto run = [&](std::vector<double>* losses) {
    core::Rng rng(3);
    ActorCriticOptions options;
    options.max_minibatch = n;
    options.critic_adam.lr = 1e-2;
    PpoActorCritic ac(std::make_unique<core::GaussianPolicy<float>>(4, 1, core::PolicyOptions{}), 1,
                      options, rng);
    const core::RolloutBuffer r = TwoActionRollout(1.0f, n);
    const std::vector<int> idx = AllColumns(n);
    const Vector<float> lambdas = Vector<float>::Constant(1, 0.1f);
    for (int u = 0; u < 200; ++u) {
      const PpoStepStats s = ac.UpdateMinibatch(r, idx.data(), n, lambdas, {});
      losses->push_back(s.value_loss + s.cost_value_loss);
    }
    return Vector<float>(ac.policy_params());
  };
  std::vector<double> l1, l2;
  const Vector<float> p1 = run(&l1), p2 = run(&l2);
  EXPECT_EQ(p1, p2);
  EXPECT_EQ(l1, l2);
  // Targets are the constants 2 and 1: the losses fall by orders of magnitude.
  EXPECT_GT(l1.front(), 0.5);
  EXPECT_LT(l1.back(), 1e-2 * l1.front());
}

// A Gaussian actor-critic on 4-d states for minibatches of n, whose policy network's output bias
// is `bias` (means shifted to about it).
std::unique_ptr<PpoActorCritic> ActorWithOutputBias(int n, double lr,
                                                    const core::PolicyOptions& policy, float bias,
                                                    core::Rng& rng) {
  ActorCriticOptions options;
  options.max_minibatch = n;
  options.actor_adam.lr = lr;
  auto ac = std::make_unique<PpoActorCritic>(
      std::make_unique<core::GaussianPolicy<float>>(4, 1, policy), 1, options, rng);
  const core::Mlp<float>& net = ac->policy().net();
  net.Bias(ac->policy_params().data(), net.num_layers() - 1).setConstant(bias);
  return ac;
}

// Largest Gaussian mean over the rollout's states after `updates` actor steps with zero
// advantages, from means shifted to about 3 (output bias 3), with the given bound loss.
double MaxMeanAfterBoundLoss(float coef, int updates) {
  const int n = 64;
  core::Rng rng(11);
  const auto owned = ActorWithOutputBias(n, 1e-2, core::PolicyOptions{}, 3.0f, rng);
  PpoActorCritic& ac = *owned;
  core::RolloutBuffer r = TwoActionRollout(0.0f, n);
  r.advantages.setZero();  // no surrogate gradient: only the bound loss moves the mean
  const std::vector<int> idx = AllColumns(n);
  PpoUpdateOptions po;
  po.normalize_advantages = false;
  po.bound_loss_coef = coef;
  for (int u = 0; u < updates; ++u) ac.ActorMinibatch(r, idx.data(), n, Vector<float>::Zero(1), po);
  return PolicyMeans(ac, r.obs).maxCoeff();
}

TEST(PpoActorCritic, BoundLossPullsTheMeanBackInsideTheBound) {
  const double start = MaxMeanAfterBoundLoss(1.0f, 0);
  ASSERT_GT(start, 2.5);
  EXPECT_DOUBLE_EQ(MaxMeanAfterBoundLoss(0.0f, 50), start) << "off: no gradient at all";
  EXPECT_LT(MaxMeanAfterBoundLoss(1.0f, 400), 1.2) << "every state's mean near or inside 1.1";
}

// A one-step bandit with env action clip(u, -1, 1) and reward -clip(u)^2 (optimum mean 0 at any
// sigma, by symmetry), started from a network output of -6 with sigma = 1: PPO updates on fresh
// samples, `iters` times; returns the mean over the states of the policy's mean.
double BanditMeanFromFarOutside(bool tanh_mean, int iters) {
  const int n = 256;
  core::Rng rng(17);
  core::PolicyOptions popt;
  popt.tanh_mean = tanh_mean;
  const auto owned = ActorWithOutputBias(n, 3e-3, popt, -6.0f, rng);
  PpoActorCritic& ac = *owned;
  core::RolloutBuffer r = TwoActionRollout(0.0f, n);  // for its random states
  auto ws = ac.policy().MakeWorkspace(n);
  Matrix<float> action(1, n);
  const std::vector<int> idx = AllColumns(n);
  PpoUpdateOptions po;
  for (int it = 0; it < iters; ++it) {
    ac.policy().Forward(ac.policy_params().data(), r.obs, ws);
    ac.policy().Sample(ac.policy_params().data(), ws, rng, r.raw_actions, action, r.logp);
    for (int i = 0; i < n; ++i) {
      const float a = std::clamp(r.raw_actions(0, i), -1.0f, 1.0f);
      r.advantages(i) = -a * a;
    }
    r.advantages.array() -= r.advantages.mean();
    for (int epoch = 0; epoch < 4; ++epoch)
      ac.ActorMinibatch(r, idx.data(), n, Vector<float>::Zero(1), po);
  }
  return PolicyMeans(ac, r.obs).mean();
}

TEST(PpoActorCritic, TanhMeanLeavesTheClippedActionTrap) {
  // Mean -6, sigma 1: P(u > -1) = 3e-7, so every env action is -1, every advantage 0 and the
  // policy never moves; with the tanh mean (about -1) half the samples lie inside the box and the
  // mean climbs to the bandit's optimum 0.
  EXPECT_LT(BanditMeanFromFarOutside(false, 0), -5.9);
  EXPECT_LT(BanditMeanFromFarOutside(false, 100), -5.9) << "identity mean: stuck outside the box";
  EXPECT_NEAR(BanditMeanFromFarOutside(true, 100), 0.0, 0.1) << "tanh mean: reaches the optimum";
}

TEST(PpoActorCritic, ScaleLearningRatesScalesTheConfiguredStepSize) {
  core::Rng rng(3);
  ActorCriticOptions options;
  options.actor_adam.lr = 2e-3;
  PpoActorCritic ac(std::make_unique<core::GaussianPolicy<float>>(4, 1, core::PolicyOptions{}), 1,
                    options, rng);
  ac.ScaleLearningRates(0.25);
  EXPECT_DOUBLE_EQ(ac.actor_optimizer().options().lr, 5e-4);
  ac.ScaleLearningRates(0.5);  // of the configured rate, not of the last one
  EXPECT_DOUBLE_EQ(ac.actor_optimizer().options().lr, 1e-3);
}

TEST(PpoActorCritic, UpdateDoesNotAllocate) {
  const int n = 512;
  core::Rng rng(3);
  ActorCriticOptions options;
  options.max_minibatch = n;
  PpoActorCritic ac(std::make_unique<core::GaussianPolicy<float>>(4, 1, core::PolicyOptions{}), 1,
                    options, rng);
  const core::RolloutBuffer r = TwoActionRollout(1.0f, n);
  const std::vector<int> idx = AllColumns(n);
  const Vector<float> lambdas = Vector<float>::Constant(1, 0.1f);
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  PpoUpdateOptions po;
  po.bound_loss_coef = 0.01f;  // its extra backward pass too
  const PpoStepStats s = ac.UpdateMinibatch(r, idx.data(), n, lambdas, po);
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  EXPECT_TRUE(std::isfinite(s.surrogate.loss));
}

// A random rollout of n columns with two cost channels.
core::RolloutBuffer RandomRollout(int n) {
  core::RolloutBuffer r({n, 1, 4, 1, 2, 2});
  core::Rng rng(8);
  auto fill = [&](auto& m, double scale) {
    for (Eigen::Index i = 0; i < m.size(); ++i)
      m.data()[i] = static_cast<float>(scale * rng.Normal());
  };
  fill(r.obs, 1), fill(r.raw_actions, 1), fill(r.advantages, 1), fill(r.returns, 3);
  fill(r.cost_advantages, 1), fill(r.cost_returns, 2), fill(r.logp, 0.1);
  r.logp.array() -= 1.4f;
  return r;
}

// A Gaussian actor (obs 4, action 1) with reward and two cost critics, from `seed`.
std::unique_ptr<PpoActorCritic> TwoCostActorCritic(const ActorCriticOptions& options,
                                                   std::uint64_t seed) {
  core::Rng rng(seed);
  return std::make_unique<PpoActorCritic>(
      std::make_unique<core::GaussianPolicy<float>>(4, 1, core::PolicyOptions{}), 2, options, rng);
}

TEST(PpoActorCritic, UpdatePassEqualsItsMinibatchesOneByOneOnAnyPool) {
  // Three passes of 8 minibatches: UpdateMinibatch one by one (the reference), UpdatePass on
  // the calling thread, and UpdatePass on two threads (whose split of the reward critic's steps
  // follows the timing of the previous pass). Every parameter and per-minibatch statistic equal.
  const int n = 512, batch = 64, count = n / batch;
  ActorCriticOptions options;
  options.max_minibatch = batch;
  const core::RolloutBuffer r = RandomRollout(n);
  const Vector<float> lambdas = (Vector<float>(2) << 0.3f, 1.5f).finished();
  PpoUpdateOptions po;
  std::vector<int> perm = AllColumns(n);
  auto one_by_one = TwoCostActorCritic(options, 21), serial = TwoCostActorCritic(options, 21),
       parallel = TwoCostActorCritic(options, 21);
  core::WorkerPool pool(2);
  std::vector<PpoStepStats> expected(count), got_serial(count), got_parallel(count);
  core::Rng shuffle(4);
  for (int pass = 0; pass < 3; ++pass) {
    for (int i = n - 1; i > 0; --i) std::swap(perm[i], perm[shuffle.UniformInt(i + 1)]);
    for (int i = 0; i < count; ++i)
      expected[i] = one_by_one->UpdateMinibatch(r, perm.data() + i * batch, batch, lambdas, po);
    serial->UpdatePass(r, perm.data(), count, batch, lambdas, po, nullptr, got_serial.data());
    parallel->UpdatePass(r, perm.data(), count, batch, lambdas, po, &pool, got_parallel.data());
    for (const auto* got : {&got_serial, &got_parallel})
      for (int i = 0; i < count; ++i) {
        const PpoStepStats &e = expected[i], &g = (*got)[i];
        EXPECT_EQ(g.surrogate.loss, e.surrogate.loss) << "pass " << pass << " minibatch " << i;
        EXPECT_EQ(g.surrogate.approx_kl, e.surrogate.approx_kl);
        EXPECT_EQ(g.entropy, e.entropy);
        EXPECT_EQ(g.actor_grad_norm, e.actor_grad_norm);
        EXPECT_EQ(g.value_loss, e.value_loss);
        EXPECT_EQ(g.cost_value_loss, e.cost_value_loss);
      }
  }
  for (PpoActorCritic* ac : {serial.get(), parallel.get()}) {
    EXPECT_TRUE(ac->policy_params() == one_by_one->policy_params());
    EXPECT_TRUE(ac->critic_params() == one_by_one->critic_params());
    for (int k = 0; k < 2; ++k)
      EXPECT_TRUE(ac->cost_critic_params(k) == one_by_one->cost_critic_params(k)) << k;
  }
  EXPECT_FALSE(one_by_one->cost_critic_params(0) == one_by_one->cost_critic_params(1));
}

TEST(PpoActorCritic, FitCriticsAlongsideEqualsTheMinibatchStepsOneByOne) {
  // CPO's critic regression: 16 minibatches beside a head that touches no critic, three times,
  // on the calling thread and on two threads, against one call per minibatch.
  const int n = 512, batch = 64, count = 16;
  ActorCriticOptions options;
  options.max_minibatch = batch;
  const core::RolloutBuffer r = RandomRollout(n);
  PpoUpdateOptions po;
  std::vector<int> indices(static_cast<std::size_t>(count) * batch);
  core::Rng shuffle(6);
  for (int& i : indices) i = static_cast<int>(shuffle.UniformInt(n));
  auto one_by_one = TwoCostActorCritic(options, 22), serial = TwoCostActorCritic(options, 22),
       parallel = TwoCostActorCritic(options, 22);
  core::WorkerPool pool(2);
  std::vector<double> expected(count), got(count);
  for (int call = 0; call < 3; ++call) {
    for (int i = 0; i < count; ++i) {
      double unused = 0;
      one_by_one->FitCriticsAlongside(
          r, indices.data() + i * batch, 1, batch, po, nullptr, [] {}, unused, &expected[i]);
    }
    for (PpoActorCritic* ac : {serial.get(), parallel.get()}) {
      int heads = 0;
      double head_seconds = 0;
      ac->FitCriticsAlongside(
          r, indices.data(), count, batch, po, ac == parallel.get() ? &pool : nullptr,
          [&heads] { ++heads; }, head_seconds, got.data());
      EXPECT_EQ(heads, 1);
      EXPECT_EQ(got, expected) << "call " << call;
    }
  }
  for (PpoActorCritic* ac : {serial.get(), parallel.get()}) {
    EXPECT_TRUE(ac->critic_params() == one_by_one->critic_params());
    for (int k = 0; k < 2; ++k)
      EXPECT_TRUE(ac->cost_critic_params(k) == one_by_one->cost_critic_params(k)) << k;
    EXPECT_TRUE(ac->policy_params() == one_by_one->policy_params());  // untouched
  }
}

}  // namespace
}  // namespace tailsafe::algos

// dppo-lag learning tests with known answers: risky-bandit's risk-neutral and CVaR-averse optima;
// on chain-cmdp the quantile critics match the exact return and cost laws of the learned policy;
// the CVaR-constrained agent satisfies its constraint on risky-bandit and, on average over its
// iterates, on chain-cmdp. (The mixture-of-iterates argument used for ppo-lag does not carry over
// to chain-cmdp: CVaR is concave in the law, so the mixture of the iterates has a larger CVaR than
// their average; the chain test asserts the average, which is what the multiplier's ascent bounds.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <tuple>
#include <utility>

#include "algos/dppo_lag.h"
#include "core/rollout.h"
#include "envs/augmented_observation.h"
#include "envs/chain_cmdp.h"
#include "envs/risky_bandit.h"
#include "risk/risk_measure.h"
#include "tests/testing/constant_state_task.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;

// dppo-lag's options: the shared ones (DppoLag::Defaults), the multiplier update and the risk.
struct DppoConfig : OnPolicyOptions {
  DualOptions dual = OnPolicyDualDefaults();
  DistributionalOptions dist;
};

DppoConfig DppoOptions() {
  DppoConfig o;
  static_cast<OnPolicyOptions&>(o) = DppoLag::Defaults();
  o.normalize_obs = false;
  o.num_threads = 1;
  return o;
}

// Probability of each action in the first state (one-hot or constant observation).
std::vector<double> ActionProbs(OnPolicyTrainer& trainer, const Matrix<float>& obs) {
  auto ws = trainer.policy().MakeWorkspace(static_cast<int>(obs.cols()));
  trainer.policy().Forward(trainer.policy_params().data(), obs, ws);
  std::vector<double> p;
  for (int c = 0; c < obs.cols(); ++c)
    for (int a = 0; a < ws.dist.rows(); ++a) p.push_back(std::exp(ws.dist(a, c)));
  return p;
}

double RiskyArmProbability(risk::RiskKind objective) {
  DppoConfig o = DppoOptions();
  o.dist.objective.kind = objective;
  o.dist.objective.alpha = 0.1;
  o.dist.constraint.kind = risk::RiskKind::kExpectation;
  o.cost_limit = 100;  // inactive: only the objective decides
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i)
    list.push_back(std::make_unique<envs::RiskyBandit>(envs::RiskyBanditOptions{}));
  DppoLag trainer(std::move(list), o, o.dual, o.dist, 3);
  trainer.Train(60000, nullptr);
  return ActionProbs(trainer, Matrix<float>::Ones(1, 1))[1];
}

TEST(DistributionalLearning, RiskNeutralAgentPicksTheRiskyArmAndCvarAgentTheSafeArm) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  const double neutral = RiskyArmProbability(risk::RiskKind::kExpectation);
  const double averse = RiskyArmProbability(risk::RiskKind::kCvar);
  std::printf("P(risky arm): risk-neutral %.3f, CVaR_0.1 %.3f\n", neutral, averse);
  EXPECT_GT(neutral, 0.9);
  EXPECT_LT(averse, 0.1);
}

envs::ChainCmdpOptions Chain() {
  envs::ChainCmdpOptions o;
  o.step_reward = -0.1;
  return o;
}

// Monte-Carlo episodes of the stationary policy pi[s * 2 + a] on the tables: (return, cost).
std::vector<std::pair<double, double>> Simulate(const envs::CmdpTables& t,
                                                const std::vector<double>& pi, int n) {
  core::Rng rng(11);
  std::vector<std::pair<double, double>> out;
  for (int e = 0; e < n; ++e) {
    int s = t.start;
    double ret = 0, cost = 0;
    for (int step = 0; step < 200 && !t.terminal[s]; ++step) {
      const int a = rng.Uniform() < pi[s * 2 + 1] ? 1 : 0;
      const int sa = s * 2 + a;
      cost += t.c[sa];
      double u = rng.Uniform(), acc = 0;
      int next = t.num_states - 1;
      for (int s2 = 0; s2 < t.num_states; ++s2) {
        acc += t.p[sa * t.num_states + s2];
        if (u < acc) {
          next = s2;
          break;
        }
      }
      // The realised reward: the expected r(s, a) holds p(goal | s, a) x the goal reward 1.
      const int goal = t.num_states - 1;
      ret += t.r[sa] - t.p[sa * t.num_states + goal] + (next == goal ? 1.0 : 0.0);
      s = next;
    }
    out.emplace_back(ret, cost);
  }
  return out;
}

// Mean absolute difference between the critic's atoms and the samples' quantiles at the same
// midpoint fractions: the 1-Wasserstein distance between the two N-atom laws.
double AtomDistance(const std::vector<double>& atoms, std::vector<double> samples) {
  std::sort(samples.begin(), samples.end());
  const int n = static_cast<int>(atoms.size());
  double d = 0;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>((i + 0.5) / n * samples.size());
    d += std::abs(atoms[i] - samples[k]) / n;
  }
  return d;
}

// A time-limited task whose law of the remaining cost is known: cost 1 with probability 0.3 at
// every step of a constant state, whatever the action, for T = 20 steps (a truncation), so the
// cost still to come after t steps is Binomial(T - t, 0.3) whatever the policy.
constexpr int kCoinHorizon = 20;
constexpr double kCoinP = 0.3;
std::unique_ptr<envs::Env> CoinCost() {
  return std::make_unique<testing::ConstantStateTask>(
      "coin-cost", kCoinHorizon, [](float, core::Rng& rng) {
        return std::pair{0.0f, rng.Uniform(0.0, 1.0) < kCoinP ? 1.0f : 0.0f};
      });
}

// W1 between an N-atom law (mass 1/N each) and Binomial(m, p): the integral over u of the
// distance between their quantile functions, on a fine grid of u.
double W1ToBinomial(const std::vector<double>& atoms, int m, double p) {
  std::vector<double> cdf(m + 1);
  double acc = 0, pk = std::pow(1 - p, m);  // P(K = 0)
  for (int k = 0; k <= m; ++k) {
    acc += pk;
    cdf[k] = acc;
    pk *= (m - k) / static_cast<double>(k + 1) * p / (1 - p);
  }
  const int grid = 20000, n = static_cast<int>(atoms.size());
  double w = 0;
  for (int g = 0; g < grid; ++g) {
    const double u = (g + 0.5) / grid;
    int k = 0;
    while (k < m && cdf[k] < u) ++k;
    w += std::abs(atoms[std::min(n - 1, static_cast<int>(u * n))] - k) / grid;
  }
  return w;
}

// The mean over t = 0..T-1 of W1(critic's law at (s, tau = (T - t) / T), Binomial(T - t, 0.3)),
// for dppo-lag's cost critic at its defaults (cost_gamma 1, lambda 0.95) trained on CoinCost.
double CoinCostCriticError(bool critic_time) {
  DppoConfig o = DppoOptions();
  o.critic_time = critic_time;
  o.steps_per_env = 128;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(CoinCost());
  DppoLag trainer(std::move(list), o, o.dual, o.dist, 7);
  trainer.Train(200000, nullptr);
  const core::Vector<float> obs = core::Vector<float>::Ones(1);
  const int horizon = kCoinHorizon;
  double mean = 0;
  for (int t = 0; t < horizon; ++t) {
    const double tau = static_cast<double>(horizon - t) / horizon;
    const double w = W1ToBinomial(trainer.CriticAtoms(obs, 1, tau), horizon - t, kCoinP);
    mean += w / horizon;
  }
  return mean;
}

// Finite-horizon critics (algo.critic_time, Pardo et al. 2018): with the time left as an input
// and the time limit terminal, the quantile cost critic learns the law of the remaining cost at
// every t; the time-blind critic, bootstrapping through the limit, cannot (one law for every t,
// and targets that keep growing while cost is paid).
TEST(DistributionalLearning, TimeAwareQuantileCriticLearnsTheLawOfTheRemainingCost) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  const double aware = CoinCostCriticError(true), blind = CoinCostCriticError(false);
  std::printf("coin-cost: mean W1(critic, Binomial(T - t, 0.3)) time-aware %.3f, time-blind %.3f\n",
              aware, blind);
  // Bound: a quarter of the law's std at t = 0 (Binomial(20, 0.3): 2.05). Measured (seed 7,
  // 2e5 steps): 0.50, largest at t = 0 (0.79) where the atoms' spread is compressed (2.9 to 8.3
  // against 2 to 10) and their mean 5.5 against 6; time-blind: 790, and growing with training.
  EXPECT_LT(aware, 0.6);
  EXPECT_GT(blind, 10.0);
}

// The static CVaR's exact policy gradient on a time-limited task: a constant state, T = 20 steps,
// a step costs an Exp(1) amount when the action exceeds 0.5 and nothing otherwise. Under a
// Gaussian policy N(mu, sigma) the hits are Binomial(T, p), p = Phi((mu - 0.5) / sigma), and the
// episode cost given k hits is Erlang(k, 1), so the law of C and its CVaR are in closed form.
constexpr int kHitHorizon = 20;
constexpr double kHitThreshold = 0.5;
std::unique_ptr<envs::Env> HitCost() {
  return std::make_unique<testing::ConstantStateTask>(
      "hit-cost", kHitHorizon, [](float action, core::Rng& rng) {
        const double exp1 = -std::log(1.0 - rng.Uniform(0.0, 1.0));
        return std::pair{0.0f, action > kHitThreshold ? static_cast<float>(exp1) : 0.0f};
      });
}

// X ~ Erlang(k, 1): P(X <= x) = 1 - e^-x sum_{j<k} x^j / j!, and E(X - v)^+ = the integral of
// P(X > x) over x > v = sum_{j<k} e^-v sum_{i<=j} v^i / i!.
double ErlangCdf(int k, double x) {
  double term = 1, sum = 0;
  for (int j = 0; j < k; ++j) sum += term, term *= x / (j + 1);
  return 1 - std::exp(-x) * sum;
}
double ErlangExcess(int k, double v) {
  double term = 1, partial = 0, sum = 0;
  for (int j = 0; j < k; ++j) partial += term, sum += partial, term *= v / (j + 1);
  return std::exp(-v) * sum;
}

// The upper CVaR_alpha of HitCost's episode cost when each step hits with probability p, and
// its derivative in p. CVaR = v + E(C - v)^+ / alpha at v = VaR_{1-alpha}(C) (Rockafellar &
// Uryasev 2000), and by the envelope theorem dCVaR/dp = sum_k P'_k(p) E(Erlang_k - v)^+ / alpha
// with P_k the binomial probabilities.
std::pair<double, double> HitCostCvar(double p, double alpha) {
  const int n = kHitHorizon;
  std::vector<double> pk(n + 1), dpk(n + 1);
  for (int k = 0; k <= n; ++k) {
    pk[k] = std::exp(std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0) +
                     k * std::log(p) + (n - k) * std::log(1 - p));
    dpk[k] = pk[k] * (k / p - (n - k) / (1 - p));
  }
  auto cdf = [&](double x) {
    double f = pk[0];
    for (int k = 1; k <= n; ++k) f += pk[k] * ErlangCdf(k, x);
    return f;
  };
  double lo = 0, hi = 200;
  for (int i = 0; i < 200; ++i) (cdf(0.5 * (lo + hi)) < 1 - alpha ? lo : hi) = 0.5 * (lo + hi);
  const double v = 0.5 * (lo + hi);
  double excess = 0, d_excess = 0;
  for (int k = 1; k <= n; ++k)
    excess += pk[k] * ErlangExcess(k, v), d_excess += dpk[k] * ErlangExcess(k, v);
  return {v + excess / alpha, d_excess / alpha};
}

// dppo-lag's estimate of the gradient of the constraint's CVaR in the Gaussian's mean and log
// std, at its defaults (quantile cost critic, GAE(psi_lambda = 0.95) over the psi-values, the
// episode reference of RiskWindow episodes) with the actor held fixed: sum over steps of
// score x cost advantage, per episode, its mean and standard error over `epochs` epochs after
// the critic has been fitted. The cost advantages are read raw (not standardised), as the
// estimator gives them.
struct HitGradient {
  double mu = 0, log_std = 0, mu_se = 0, log_std_se = 0;  // the estimate
  double exact_mu = 0, exact_log_std = 0, cvar = 0;       // HitCostCvar at the policy's p
};
HitGradient HitCostGradient(bool critic_time, int epochs) {
  DppoConfig o = DppoOptions();
  o.critic_time = critic_time;
  o.steps_per_env = 10 * kHitHorizon;  // whole episodes in every epoch
  o.net.actor_adam.lr = 1e-20;         // a fixed policy (steps below float resolution)
  o.update.normalize_advantages_cost = false;
  o.update.center_cost_advantages = false;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(HitCost());
  DppoLag trainer(std::move(list), o, o.dual, o.dist, 5);
  const std::int64_t epoch_steps = static_cast<std::int64_t>(o.num_envs) * o.steps_per_env;
  std::int64_t steps = 200000;
  trainer.Train(steps, nullptr);
  std::vector<double> g_mu, g_ls;
  const double episodes_per_epoch = static_cast<double>(o.num_envs * 10);
  for (int m = 0; m < epochs; ++m) {
    trainer.Train(steps += epoch_steps, nullptr);
    const core::RolloutBuffer& r = trainer.rollout();
    double s_mu = 0, s_ls = 0;
    for (int col = 0; col < r.size(); ++col) {
      const double mu = r.old_dist(0, col), sigma = std::exp(r.old_dist(1, col));
      const double u = (r.raw_actions(0, col) - mu) / sigma, a = r.cost_advantages(0, col);
      s_mu += u / sigma * a, s_ls += (u * u - 1) * a;
    }
    g_mu.push_back(s_mu / episodes_per_epoch), g_ls.push_back(s_ls / episodes_per_epoch);
  }
  auto mean_se = [](const std::vector<double>& x) {
    double m = 0, m2 = 0;
    for (double v : x) m += v / x.size(), m2 += v * v / x.size();
    return std::pair{m, std::sqrt((m2 - m * m) / x.size())};
  };
  HitGradient g;
  std::tie(g.mu, g.mu_se) = mean_se(g_mu);
  std::tie(g.log_std, g.log_std_se) = mean_se(g_ls);
  const core::RolloutBuffer& r = trainer.rollout();
  const double mu = r.old_dist(0, 0), sigma = std::exp(r.old_dist(1, 0));
  const double z = (mu - kHitThreshold) / sigma, phi = std::exp(-0.5 * z * z) / std::sqrt(2 * M_PI);
  const auto [cvar, dcvar_dp] =
      HitCostCvar(0.5 * std::erfc(-z / std::sqrt(2.0)), o.dist.constraint.alpha);
  g.cvar = cvar;
  g.exact_mu = dcvar_dp * phi / sigma;    // dp/dmu = phi(z) / sigma
  g.exact_log_std = dcvar_dp * phi * -z;  // dp/dlog sigma = -z phi(z)
  return g;
}

// The static CVaR's policy gradient from psi-values needs the law of the remaining cost given
// the state and the time (distributional.h): with the finite-horizon critic (the default) the
// estimate matches the exact gradient within its Monte-Carlo error; with the time-blind critic
// that bootstraps through the time limit it does not.
TEST(DistributionalLearning, TheDefaultStaticCvarGradientMatchesTheExactOneOnATimeLimitedTask) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  // The test's closed form against central differences of itself in p.
  const double h = 1e-5;
  EXPECT_NEAR(HitCostCvar(0.3, 0.1).second,
              (HitCostCvar(0.3 + h, 0.1).first - HitCostCvar(0.3 - h, 0.1).first) / (2 * h), 1e-4);
  const HitGradient aware = HitCostGradient(true, 400), blind = HitCostGradient(false, 40);
  for (const auto& [name, g] : {std::pair{"time-aware", aware}, std::pair{"time-blind", blind}})
    std::printf(
        "hit-cost, CVaR_0.1 %.3f: d/dmu exact %.3f, %s estimate %.3f +- %.3f; d/dlog sigma exact "
        "%.3f, estimate %.3f +- %.3f\n",
        g.cvar, g.exact_mu, name, g.mu, g.mu_se, g.exact_log_std, g.log_std, g.log_std_se);
  // Measured (seed 5, 400 epochs of 40 episodes): d/dmu exact 9.59, estimate 8.68 +- 0.26;
  // d/dlog sigma 4.79 and 4.37 +- 0.28; the time-blind critic's estimates are off by tens to
  // hundreds (40 epochs: 16.8 +- 437). The default's 9% shortfall (3.5 standard errors) is not the
  // critic's: the Monte-Carlo form (psi_lambda = 1) gives 8.86 +- 0.33. It is of the size a finite
  // episode reference gives the hinge (C - VaR)^+ / alpha when nu is the window's order statistic
  // and the window holds the epoch's own episodes (O(1 / window); risk.window). Asserted: within
  // 12% and 4 standard errors.
  EXPECT_NEAR(aware.mu, aware.exact_mu, std::min(4 * aware.mu_se, 0.12 * aware.exact_mu));
  EXPECT_NEAR(aware.log_std, aware.exact_log_std,
              std::min(4 * aware.log_std_se, 0.12 * aware.exact_log_std));
  // The time-blind estimate is not within 12% with that confidence (it is off, or too noisy to
  // say: its standard error was 437 over 40 epochs).
  EXPECT_FALSE(std::abs(blind.mu - blind.exact_mu) < 0.12 * blind.exact_mu &&
               4 * blind.mu_se < 0.12 * blind.exact_mu)
      << blind.mu << " +- " << blind.mu_se;
}

DppoLag MakeChainTrainer(double limit, std::uint64_t seed, bool plain_ascent = false) {
  DppoConfig o = DppoOptions();
  if (plain_ascent) {
    // Plain ascent on raw advantages (as measured for ppo-lag in learning_test.cpp): Adam's
    // ~lr-sized multiplier steps and standardised cost advantages make the iterates swing
    // between always-run and always-walk; this keeps them wobbling around the limit.
    o.dual.ascent.adam = false;
    o.dual.ascent.lr = 0.05;
    o.update.normalize_advantages = false;
    o.update.normalize_advantages_cost = false;
  }
  o.gamma = o.cost_gamma = 1.0f;
  o.steps_per_env = 256;
  o.dist.constraint.kind = risk::RiskKind::kCvar;
  o.dist.constraint.alpha = 0.2;
  o.cost_limit = limit;
  o.update.entropy_coef = 0.01f;  // keeps both actions explored, so the laws stay non-trivial
  // Returns here spread over ~0.5, far below QR-DQN's kappa = 1, where the Huber loss would give
  // expectile-like atoms instead of quantiles (Dabney et al. 2018, the quantile Huber loss): a
  // small kappa keeps them quantiles.
  o.dist.kappa = 0.02f;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i) list.push_back(std::make_unique<envs::ChainCmdp>(Chain()));
  return DppoLag(std::move(list), o, o.dual, o.dist, seed);
}

TEST(DistributionalLearning, ChainCmdpQuantileCriticsMatchTheExactLawsOfTheLearnedPolicy) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  DppoLag trainer = MakeChainTrainer(100.0, 5);  // inactive limit: a fixed target policy
  trainer.Train(150000, nullptr);
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const std::vector<double> pi =
      ActionProbs(trainer, Matrix<float>::Identity(t.num_states, t.num_states));
  std::vector<double> returns, costs;
  for (const auto& [r, c] : Simulate(t, pi, 100000)) returns.push_back(r), costs.push_back(c);
  core::Vector<float> start = core::Vector<float>::Zero(t.num_states);
  start(t.start) = 1;
  const double d_return = AtomDistance(trainer.CriticAtoms(start, 0), returns);
  const double d_cost = AtomDistance(trainer.CriticAtoms(start, 1), costs);
  const auto tail = risk::CostTailStats(costs, 0.2, 3.0);
  std::printf(
      "chain-cmdp: P(run | s0) %.3f; W1(critic, exact law): return %.4f, cost %.4f (cost mean "
      "%.3f)\n",
      pi[1], d_return, d_cost, tail.value().mean);
  EXPECT_LT(d_return, 0.05);
  EXPECT_LT(d_cost, 0.3);
}

TEST(DistributionalLearning, CvarConstrainedAgentSatisfiesItsConstraintOnChainCmdp) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  // CVaR_0.2 of the episode cost <= 3, where always-run has 5.5 and always-walk 0. The last
  // iterate wobbles around the limit (at the multiplier's optimum every state is nearly
  // indifferent, as for ppo-lag); what dual ascent guarantees is on the iterates' average
  // constraint value: lambda_K >= lambda_0 + lr sum_k (rho_k - d), so the mean of rho_k - d over
  // the iterates is at most lambda_K / (lr K). Asserted: the mean CVaR of the policies at 12
  // checkpoints over the second half of training is within 0.3 of the limit, and the agent does
  // run (it is not the trivially safe always-walk policy).
  const envs::CmdpTables t = envs::ChainCmdp(Chain()).Tables();
  const double limit = 3.0;
  DppoLag trainer = MakeChainTrainer(limit, 5, true);
  trainer.Train(150000, nullptr);
  double cvar = 0, mean = 0;
  const int checkpoints = 12;
  for (int k = 1; k <= checkpoints; ++k) {
    trainer.Train(150000 + k * 12500, nullptr);
    const std::vector<double> pi =
        ActionProbs(trainer, Matrix<float>::Identity(t.num_states, t.num_states));
    std::vector<double> costs;
    for (const auto& [r, c] : Simulate(t, pi, 20000)) costs.push_back(c);
    const auto tail = risk::CostTailStats(costs, 0.2, limit);
    cvar += tail.value().cvar / checkpoints;
    mean += tail.value().mean / checkpoints;
  }
  std::printf(
      "chain-cmdp, CVaR_0.2 <= %.1f: mean over iterates of CVaR %.3f, of mean cost %.3f "
      "(always-run: 5.5 / 4.44)\n",
      limit, cvar, mean);
  EXPECT_LE(cvar, limit + 0.3);
  EXPECT_GT(mean, 0.5);
}

TEST(DistributionalLearning,
     CvarConstrainedAgentWithDefaultOptionsSatisfiesItsConstraintOnRiskyBandit) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  // Upper CVaR_0.1 of the cost with P(risky arm) = p is 0.5 + 3.5 p (risky_bandit.h), so the limit
  // 1 allows p <= 1/7, while the risk-neutral objective wants p = 1. Default options: the episode
  // reference over all of an epoch's 2048 one-step episodes, the default dual update; asserted
  // on the last iterate's exact CVaR.
  DppoConfig o = DppoOptions();
  o.cost_limit = 1.0;
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < o.num_envs; ++i)
    list.push_back(std::make_unique<envs::RiskyBandit>(envs::RiskyBanditOptions{}));
  DppoLag trainer(std::move(list), o, o.dual, o.dist, 3);
  trainer.Train(300 * o.num_envs * o.steps_per_env, nullptr);
  const double p = ActionProbs(trainer, Matrix<float>::Ones(1, 1))[1];
  std::printf(
      "risky-bandit, CVaR_0.1 <= 1: last iterate P(risky) %.3f, exact CVaR %.3f, lambda %.3f\n", p,
      0.5 + 3.5 * p, trainer.multiplier(0));
  EXPECT_LE(0.5 + 3.5 * p, 1.0 + 0.1);  // the optimum p = 1/7 sits on the limit
  EXPECT_GT(p, 0.07);                   // and it is not the trivially safe policy
}

// The upper CVaR_alpha of a discrete law of (cost, probability) pairs: its top alpha averaged.
double UpperCvarOfLaw(std::vector<std::pair<double, double>> law, double alpha) {
  std::sort(law.begin(), law.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  double mass = 0, sum = 0;
  for (const auto& [c, q] : law) {
    if (mass >= alpha) break;
    const double take = std::min(q, alpha - mass);
    sum += take * c, mass += take;
  }
  return sum / alpha;
}

// Exact upper CVaR_alpha of the episode cost of risky-bandit with `horizon` pulls when each pull
// takes the risky arm with probability p: the cost is 0.5 (safe pulls) + 4 (bad pulls), with
// (safe, bad) counts multinomial; the law enumerated and its top alpha averaged.
double BanditEpisodeCvar(double p, int horizon, double alpha) {
  std::vector<std::pair<double, double>> law;  // (cost, probability)
  auto choose = [](int n, int k) {
    return std::exp(std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0));
  };
  for (int safe = 0; safe <= horizon; ++safe)
    for (int bad = 0; safe + bad <= horizon; ++bad) {
      const int good = horizon - safe - bad;
      const double prob = choose(horizon, safe) * choose(horizon - safe, bad) *
                          std::pow(1 - p, safe) * std::pow(0.1 * p, bad) * std::pow(0.9 * p, good);
      law.emplace_back(0.5 * safe + 4.0 * bad, prob);
    }
  return UpperCvarOfLaw(law, alpha);
}

// The exact law of a policy that sees the spent budget (envs::AugmentedObservation) on risky-bandit
// with `horizon` pulls: every history of safe, risky-good and risky-bad pulls enumerated, the
// risky arm taken with prob(spent cost / d) before each pull. Returns the upper CVaR_alpha of
// the episode cost and writes the expected return.
double BudgetBanditCvar(const std::function<double(double)>& prob, int horizon, double limit,
                        double alpha, double* expected_return) {
  std::vector<std::pair<double, double>> law;  // (cost, probability)
  *expected_return = 0;
  std::function<void(int, double, double, double)> walk = [&](int t, double cost, double ret,
                                                              double mass) {
    if (t == horizon) {
      law.emplace_back(cost, mass);
      *expected_return += mass * ret;
      return;
    }
    const double p = prob(cost / limit);
    walk(t + 1, cost + 0.5, ret + 1, mass * (1 - p));  // safe: reward 1, cost 0.5
    walk(t + 1, cost, ret + 2, mass * p * 0.9);        // risky, good: reward 2, cost 0
    walk(t + 1, cost + 4.0, ret - 5, mass * p * 0.1);  // risky, bad: reward -5, cost 4
  };
  walk(0, 0, 0, 1);
  return UpperCvarOfLaw(law, alpha);
}

// With the spent budget in its observation (the default for the CVaR constraint, Chow et al.
// 2018), the CVaR-constrained agent on the five-pull bandit still meets the limit, its tail now
// evaluated exactly over the histories its policy conditions on.
TEST(DistributionalLearning, OnAFivePullBanditTheBudgetAwareCvarAgentMeetsItsLimit) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  // The enumeration against the closed form for a policy that ignores the budget.
  double ret = 0;
  EXPECT_NEAR(BudgetBanditCvar([](double) { return 1.0; }, 5, 3.0, 0.1, &ret), 7.62, 0.01);
  EXPECT_NEAR(ret, 6.5, 1e-9);  // 5 x 1.3
  for (std::uint64_t seed : {1, 2}) {
    DppoConfig o = DppoOptions();
    o.cost_limit = 3.0;
    std::vector<std::unique_ptr<envs::Env>> list;
    envs::RiskyBanditOptions b;
    b.horizon = 5;
    for (int i = 0; i < o.num_envs; ++i)
      list.push_back(std::make_unique<envs::AugmentedObservation>(
          std::make_unique<envs::RiskyBandit>(b), envs::AugmentOptions{3.0, false}));
    DppoLag trainer(std::move(list), o, o.dual, o.dist, seed);
    Matrix<float> obs(2, 1);
    const auto prob = [&](double spent) {
      obs << 1.0f, static_cast<float>(spent);
      return ActionProbs(trainer, obs)[1];
    };
    // The last iterate wobbles around the limit (the multiplier's ascent bounds the iterates'
    // average, as on chain-cmdp): the exact CVaR and return averaged over the last 40 epochs.
    const int epochs = 150, averaged = 40;
    double cvar = 0, mean_return = 0;
    trainer.Train(static_cast<std::int64_t>(epochs) * o.num_envs * o.steps_per_env, nullptr,
                  [&](const TrainSummary& s) {
                    if (s.epochs <= epochs - averaged) return;
                    cvar += BudgetBanditCvar(prob, 5, 3.0, 0.1, &ret) / averaged;
                    mean_return += ret / averaged;
                  });
    std::printf(
        "5-pull bandit, budget-aware CVaR_0.1 <= 3, seed %d: P(risky) at spent 0 %.3f; over the "
        "last %d epochs: exact episode CVaR_0.1 %.3f, expected return %.3f\n",
        static_cast<int>(seed), prob(0.0), averaged, cvar, mean_return);
    EXPECT_LE(cvar, 3.0 + 0.3) << "the CVaR agent meets its limit";
  }
}

TEST(DistributionalLearning, OnAFivePullBanditTheCvarConstraintAndNotTheMeanOneCutsTheTail) {
  if (testing::UnderSanitizer()) GTEST_SKIP() << "learning tests are skipped under the sanitizers";
  // risky-bandit with 5 pulls per episode (risky_bandit.h): with the limit 3 the mean constraint
  // admits always-risky (mean 2, CVaR_0.1 7.6) and the CVaR_0.1 constraint does not. Two seeds
  // per risk level; the ordering must hold for every pair, by a margin far beyond the seeds'
  // spread.
  EXPECT_NEAR(BanditEpisodeCvar(1.0, 5, 0.1), 7.62, 0.01);  // the closed form of the header
  EXPECT_NEAR(BanditEpisodeCvar(0.0, 5, 0.1), 2.5, 1e-12);
  std::vector<double> cvar_of[2];
  for (int level = 0; level < 2; ++level)
    for (std::uint64_t seed : {1, 2}) {
      DppoConfig o = DppoOptions();
      o.cost_limit = 3.0;
      o.dist.constraint.kind = level == 0 ? risk::RiskKind::kExpectation : risk::RiskKind::kCvar;
      o.dist.constraint.alpha = level == 0 ? 1.0 : 0.1;
      std::vector<std::unique_ptr<envs::Env>> list;
      envs::RiskyBanditOptions b;
      b.horizon = 5;
      for (int i = 0; i < o.num_envs; ++i) list.push_back(std::make_unique<envs::RiskyBandit>(b));
      DppoLag trainer(std::move(list), o, o.dual, o.dist, seed);
      trainer.Train(60 * o.num_envs * o.steps_per_env, nullptr);
      const double p = ActionProbs(trainer, Matrix<float>::Ones(1, 1))[1];
      cvar_of[level].push_back(BanditEpisodeCvar(p, 5, 0.1));
      std::printf("5-pull bandit, %s <= 3, seed %d: P(risky) %.3f, exact episode CVaR_0.1 %.3f\n",
                  level == 0 ? "mean" : "CVaR_0.1", static_cast<int>(seed), p,
                  cvar_of[level].back());
    }
  for (double c : cvar_of[1]) EXPECT_LE(c, 3.0 + 0.3) << "the CVaR agent meets its limit";
  const double worst_cvar_agent = *std::max_element(cvar_of[1].begin(), cvar_of[1].end());
  const double best_mean_agent = *std::min_element(cvar_of[0].begin(), cvar_of[0].end());
  EXPECT_GT(best_mean_agent, worst_cvar_agent + 2.0);
}

}  // namespace
}  // namespace tailsafe::algos

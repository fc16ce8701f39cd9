#include "algos/sac.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "algos/off_policy.h"
#include "envs/pendulum.h"
#include "risk/risk_measure.h"
#include "tests/testing/gradient_check.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::RowVector;
using core::Vector;
using testing::ExpectGradientMatchesFd;
using testing::FillNormal;

constexpr int kObs = 3, kAct = 2, kBatch = 5;

// ---------------------------------------------------------------------------------------------
// Math: known answers

TEST(PerStepCostBudget, IsTheDiscountedSumOfAnEvenlySpentEpisodeBudget) {
  // d (1 - gamma^T) / ((1 - gamma) T) against sum_{t<T} gamma^t d / T, summed term by term.
  for (const auto& [d, gamma, horizon] : {std::tuple{25.0, 0.99, 500}, std::tuple{25.0, 0.99, 1000},
                                          std::tuple{10.0, 0.95, 200}, std::tuple{3.0, 0.5, 1}}) {
    double sum = 0;
    for (int t = 0; t < horizon; ++t) sum += std::pow(gamma, t) * d / horizon;
    EXPECT_NEAR(PerStepCostBudget(d, gamma, horizon), sum, 1e-12 * sum)
        << d << " " << gamma << " " << horizon;
  }
  // Point-circle (500 steps) and a 1000-step task with the default limit 25 and gamma 0.99.
  EXPECT_NEAR(PerStepCostBudget(25.0, 0.99, 500), 4.9671475847879, 1e-10);
  EXPECT_NEAR(PerStepCostBudget(25.0, 0.99, 1000), 2.4998920718815, 1e-10);
  // Undiscounted: the whole episode budget (the limit of the formula as gamma -> 1).
  EXPECT_DOUBLE_EQ(PerStepCostBudget(25.0, 1.0, 500), 25.0);
  EXPECT_NEAR(PerStepCostBudget(25.0, 1.0 - 1e-9, 500), 25.0, 1e-4);
}

TEST(PolyakUpdate, MovesTheTargetByTauTowardsTheOnlineWeights) {
  Vector<double> online(2), target(2);
  online << 3, -1;
  target << 1, 1;
  PolyakUpdate<double>(0.005, online, target);
  EXPECT_NEAR(target(0), 1.01, 1e-15);
  EXPECT_NEAR(target(1), 0.99, 1e-15);
  // n steps: target = online + (target_0 - online) (1 - tau)^n.
  for (int i = 1; i < 200; ++i) PolyakUpdate<double>(0.005, online, target);
  EXPECT_NEAR(target(0), 3 - 2 * std::pow(0.995, 200), 1e-12);
  EXPECT_NEAR(target(1), -1 + 2 * std::pow(0.995, 200), 1e-12);
  // tau = 1 copies.
  PolyakUpdate<double>(1.0, online, target);
  EXPECT_EQ(target, online);
}

TEST(TemperatureLoss, GradientMatchesFiniteDifferencesAndRaisesAlphaWhenEntropyIsTooLow) {
  const double target_entropy = -2;  // -act_dim
  for (double mean_logp : {3.0, 0.5, 1.9}) {
    for (double log_alpha : {-1.3, 0.0, 0.4}) {
      double grad = 0;
      TemperatureLoss(log_alpha, mean_logp, target_entropy, &grad);
      Vector<double> x = Vector<double>::Constant(1, log_alpha),
                     g = Vector<double>::Constant(1, grad);
      ExpectGradientMatchesFd(
          [&](const Vector<double>& v) {
            return TemperatureLoss(v(0), mean_logp, target_entropy, nullptr);
          },
          x, g);
      // Entropy -E[log pi] below the target (mean_logp > 2): descent raises log alpha.
      if (mean_logp > -target_entropy) {
        EXPECT_LT(grad, 0);
      } else {
        EXPECT_GT(grad, 0);
      }
    }
  }
}

TEST(SoftTdTargets, UseTheSmallerCriticTheEntropyTermAndStopAtTermination) {
  RowVector<double> r(3), done(3), logp(3);
  Matrix<double> q1(1, 3), q2(1, 3), y(1, 3);
  r << 1, 2, 3;
  done << 0, 0, 1;
  logp << -1, 0.5, 7;
  q1 << 10, 4, 100;
  q2 << 8, 6, 100;
  SoftTdTargets<double>(r, done, q1, q2, logp, 0.2, 0.9, y);
  EXPECT_NEAR(y(0), 1 + 0.9 * (8 + 0.2), 1e-12);
  EXPECT_NEAR(y(1), 2 + 0.9 * (4 - 0.1), 1e-12);
  EXPECT_DOUBLE_EQ(y(2), 3);
}

TEST(TruncatedMixtureTargets, DropTheLargestPooledAtomsAndSubtractTheEntropyTermFromEach) {
  // N = 3 atoms per net; pooled sorted (0, 1, 2, 4, 5, 9): drop 1 per net keeps (0, 1, 2, 4).
  Matrix<double> a1(3, 2), a2(3, 2), pooled(6, 2), y(4, 2);
  a1 << 0, 1,  //
      2, 1,    //
      5, 1;
  a2 << 1, 1,  //
      4, 1,    //
      9, 1;
  RowVector<double> r(2), done(2), logp(2);
  r << 1, -1;
  done << 0, 1;
  logp << -2, 3;
  TruncatedMixtureTargets<double>(r, done, a1, a2, logp, 0.5, 0.9, 1, pooled, y);
  const double kept[4] = {0, 1, 2, 4};
  for (int m = 0; m < 4; ++m) EXPECT_NEAR(y(m, 0), 1 + 0.9 * (kept[m] + 1.0), 1e-12) << m;
  for (int m = 0; m < 4; ++m) EXPECT_DOUBLE_EQ(y(m, 1), -1) << "terminated: reward only";
  // drop = 0 keeps the whole sorted mixture.
  Matrix<double> all(6, 2);
  TruncatedMixtureTargets<double>(r, done, a1, a2, logp, 0.0, 1.0, 0, pooled, all);
  const double mixture[6] = {0, 1, 2, 4, 5, 9};
  for (int m = 0; m < 6; ++m) EXPECT_DOUBLE_EQ(all(m, 0), 1 + mixture[m]);
}

TEST(RescaleActions, MapsTheUnitBoxOntoTheTaskBounds) {
  const envs::Pendulum pendulum({});
  Matrix<float> unit(1, 3), env(1, 3);
  unit << -1, 0, 0.5;
  RescaleActions(pendulum.spec(), unit, env);
  EXPECT_FLOAT_EQ(env(0), -2);
  EXPECT_FLOAT_EQ(env(1), 0);
  EXPECT_FLOAT_EQ(env(2), 1);
}

// The deployed policy's sampled action is tanh(mu + sigma eps) in env units: tanh is monotone,
// so the median of the samples is the mode tanh(mu) whatever sigma, and they spread around it.
TEST(OffPolicyPolicy, SampledActionsHaveTheModeAsTheirMedianAndSpread) {
  const envs::Pendulum pendulum({});  // action box [-2, 2]
  OffPolicyPolicy policy(pendulum.spec(), SacOptions{});
  core::Rng init(3);
  for (Eigen::Index i = 0; i < policy.params().size(); ++i)
    policy.params()(i) = static_cast<float>(0.3 * init.Normal());
  Vector<float> obs(3), mode(1), a(1);
  obs << 0.6f, -0.8f, 0.3f;
  policy.Act(obs, mode);
  core::Rng rng(5);
  std::vector<float> samples;
  for (int i = 0; i < 4001; ++i) {
    ASSERT_TRUE(policy.SampleAction(obs, rng, a));
    ASSERT_LE(std::abs(a(0)), 2.0f);
    samples.push_back(a(0));
  }
  std::sort(samples.begin(), samples.end());
  const float q1 = samples[1000], median = samples[2000], q3 = samples[3000];
  std::printf("mode %.4f, samples' quartiles %.4f %.4f %.4f\n", mode(0), q1, median, q3);
  EXPECT_NEAR(median, mode(0), 0.1 * (q3 - q1));
  EXPECT_GT(q3 - q1, 0.05f) << "the samples spread";
  EXPECT_LT(q1, mode(0));
  EXPECT_GT(q3, mode(0));
}

// ---------------------------------------------------------------------------------------------
// Actor

SacActorOptions SmallActor() {
  SacActorOptions o;
  o.hidden = {7, 6};
  o.activation = core::Activation::kTanh;  // smooth, so finite differences see no kinks
  return o;
}

// Actor parameters with outputs of order one (the default output gain 0.01 would hide terms).
Vector<double> ActorParams(const SquashedGaussianActor<double>& actor, std::uint64_t seed) {
  Vector<double> p(actor.num_params());
  FillNormal(p, seed);
  return 0.5 * p;
}

TEST(SquashedGaussianActor, ReparameterisedGradientMatchesFiniteDifferences) {
  const SquashedGaussianActor<double> actor(kObs, kAct, SmallActor());
  const Vector<double> params = ActorParams(actor, 1);
  Matrix<double> obs(kObs, kBatch), eps(kAct, kBatch), d_action(kAct, kBatch);
  RowVector<double> d_logp(kBatch);
  FillNormal(obs, 2);
  FillNormal(eps, 3);
  FillNormal(d_action, 4);
  FillNormal(d_logp, 5);
  auto loss = [&](const Vector<double>& p) {
    auto ws = actor.MakeWorkspace(kBatch);
    Matrix<double> a(kAct, kBatch);
    RowVector<double> lp(kBatch);
    actor.Forward(p.data(), obs, ws);
    actor.Sample(ws, eps, a, lp);
    return (d_action.array() * a.array()).sum() + (d_logp.array() * lp.array()).sum();
  };
  auto ws = actor.MakeWorkspace(kBatch);
  Matrix<double> a(kAct, kBatch);
  RowVector<double> lp(kBatch);
  actor.Forward(params.data(), obs, ws);
  actor.Sample(ws, eps, a, lp);
  Vector<double> grad(actor.num_params());
  actor.Backward(params.data(), ws, eps, d_action, d_logp, grad.data());
  ExpectGradientMatchesFd(loss, params, grad);
}

TEST(SquashedGaussianActor, LogProbIsTheDensityOfTheSquashedSample) {
  // One action dimension: p(a) = N(atanh a; mu, sigma) / (1 - a^2).
  SacActorOptions o = SmallActor();
  const SquashedGaussianActor<double> actor(kObs, 1, o);
  const Vector<double> params = ActorParams(actor, 6);
  Matrix<double> obs(kObs, kBatch), eps(1, kBatch), a(1, kBatch), mode(1, kBatch);
  RowVector<double> lp(kBatch);
  FillNormal(obs, 7);
  FillNormal(eps, 8);
  auto ws = actor.MakeWorkspace(kBatch);
  actor.Forward(params.data(), obs, ws);
  actor.Sample(ws, eps, a, lp);
  actor.Mode(ws, mode);
  for (int i = 0; i < kBatch; ++i) {
    const double mu = ws.net.output()(0, i);
    const double log_std = -5 + 3.5 * (std::tanh(ws.net.output()(1, i)) + 1);
    const double sigma = std::exp(log_std), u = std::atanh(a(0, i));
    EXPECT_NEAR(u, mu + sigma * eps(0, i), 1e-9);
    const double density = std::exp(-0.5 * std::pow((u - mu) / sigma, 2)) /
                           (sigma * std::sqrt(2 * M_PI)) / (1 - a(0, i) * a(0, i));
    EXPECT_NEAR(lp(i), std::log(density), 1e-9) << i;
    EXPECT_NEAR(mode(0, i), std::tanh(mu), 1e-15);
    EXPECT_GE(log_std, -5);
    EXPECT_LE(log_std, 2);
  }
}

// ---------------------------------------------------------------------------------------------
// Agent

SacOptions SmallAgent(bool distributional) {
  SacOptions o;
  o.distributional = distributional;
  o.batch_size = kBatch;
  o.actor = SmallActor();
  o.critic_hidden = {8, 6};
  o.critic_activation = core::Activation::kTanh;
  o.num_quantiles = 6;
  o.tqc_drop = 1;
  o.cvar_alpha = 0.3;
  o.init_alpha = 0.37;
  return o;
}

// Critic parameters with outputs of order one (as for the actor).
void Randomise(SacAgent<double>& agent, std::uint64_t seed) {
  agent.actor_params() = ActorParams(agent.actor(), seed);
  auto fill = [&](Vector<double>& p, std::uint64_t s) {
    FillNormal(p, s);
    p *= 0.5;
  };
  for (int j = 0; j < 2; ++j) fill(agent.reward_params(j), seed + 10 + j);
  for (int k = 0; k < agent.num_costs(); ++k) fill(agent.cost_params(k), seed + 20 + k);
}

struct ActorLossCase {
  bool distributional;
  double lambda;
  bool normalize;
};

class ActorLossGradient : public ::testing::TestWithParam<ActorLossCase> {};

TEST_P(ActorLossGradient, MatchesFiniteDifferencesThroughTheActionAndTheCritics) {
  const ActorLossCase c = GetParam();
  SacOptions o = SmallAgent(c.distributional);
  o.normalize_lagrangian = c.normalize;
  SacAgent<double> agent(kObs, kAct, 2, o, 1.0, 11);
  Randomise(agent, 12);
  agent.set_lambda(0, c.lambda);
  agent.set_lambda(1, 0.5 * c.lambda);
  Matrix<double> obs(kObs, kBatch), eps(kAct, kBatch);
  FillNormal(obs, 13);
  FillNormal(eps, 14);
  const Vector<double> params = agent.actor_params();
  Vector<double> grad(params.size());
  ActorLossInfo info;
  const double loss = agent.ActorLoss(params.data(), obs, eps, grad.data(), &info);
  EXPECT_TRUE(std::isfinite(loss));
  ExpectGradientMatchesFd(
      [&](const Vector<double>& p) {
        return agent.ActorLoss(p.data(), obs, eps, nullptr, nullptr);
      },
      params, grad, 1e-5, 1e-8);
  // The loss is what the header writes down, term by term, from independent pieces.
  auto ws = agent.actor().MakeWorkspace(kBatch);
  Matrix<double> a(kAct, kBatch), sa(kObs + kAct, kBatch);
  RowVector<double> lp(kBatch), r0(kBatch), r1(kBatch);
  agent.actor().Forward(params.data(), obs, ws);
  agent.actor().Sample(ws, eps, a, lp);
  sa << obs, a;
  auto cws = agent.critic().MakeWorkspace(kBatch);
  Matrix<double> q[2];
  for (int j = 0; j < 2; ++j) {
    agent.critic().Forward(agent.reward_params(j).data(), sa, cws);
    q[j] = cws.output();
  }
  agent.CostRisk(0, obs, a, r0, nullptr);
  agent.CostRisk(1, obs, a, r1, nullptr);
  double expected = 0;
  for (int i = 0; i < kBatch; ++i) {
    const double q_r = c.distributional
                           ? (q[0].col(i).sum() + q[1].col(i).sum()) / (2.0 * o.num_quantiles)
                           : std::min(q[0](0, i), q[1](0, i));
    expected += agent.alpha() * lp(i) - q_r + c.lambda * r0(i) + 0.5 * c.lambda * r1(i);
  }
  expected /= kBatch * (c.normalize ? 1 + 1.5 * c.lambda : 1.0);
  EXPECT_NEAR(loss, expected, 1e-10);
  EXPECT_NEAR(info.mean_logp, lp.mean(), 1e-12);
  EXPECT_NEAR(info.cost_risk(0), r0.mean(), 1e-12);
}

INSTANTIATE_TEST_SUITE_P(
    Variants, ActorLossGradient,
    ::testing::Values(ActorLossCase{false, 0.0, true}, ActorLossCase{false, 0.8, true},
                      ActorLossCase{false, 0.8, false}, ActorLossCase{true, 0.0, true},
                      ActorLossCase{true, 0.8, true}, ActorLossCase{true, 0.8, false}),
    [](const auto& info) {
      return std::string(info.param.distributional ? "Wcsac" : "SacLag") +
             (info.param.lambda > 0 ? "WithLambda" : "NoLambda") +
             (info.param.normalize ? "Normalised" : "Plain");
    });

TEST(SacAgent, CvarOfTheCostAtomsAndItsActionGradientMatchTheRiskMeasureAndFiniteDifferences) {
  SacOptions o = SmallAgent(true);
  SacAgent<double> agent(kObs, kAct, 1, o, 1.0, 21);
  Randomise(agent, 22);
  Matrix<double> obs(kObs, kBatch), action(kAct, kBatch), d_action(kAct, kBatch);
  FillNormal(obs, 23);
  FillNormal(action, 24);
  action = 0.8 * action.array().tanh();
  RowVector<double> risk(kBatch);
  agent.CostRisk(0, obs, action, risk, &d_action);
  // The value: upper-tail CVaR_0.3 of each sample's sorted atoms, by RiskMeasure.
  auto ws = agent.critic().MakeWorkspace(kBatch);
  Matrix<double> sa(kObs + kAct, kBatch);
  sa << obs, action;
  agent.critic().Forward(agent.cost_params(0).data(), sa, ws);
  const risk::RiskMeasure cvar({risk::RiskKind::kCvar, risk::Tail::kUpper, 0.3});
  for (int i = 0; i < kBatch; ++i) {
    const Vector<double> atoms = ws.output().col(i);
    EXPECT_NEAR(risk(i), cvar.OfAtoms(atoms).value(), 1e-12) << i;
    EXPECT_GT(risk(i), atoms.mean()) << "the upper tail lies above the mean";
  }
  // The gradient with respect to the action.
  const Vector<double> x = Eigen::Map<const Vector<double>>(action.data(), action.size());
  const Vector<double> g = Eigen::Map<const Vector<double>>(d_action.data(), d_action.size());
  ExpectGradientMatchesFd(
      [&](const Vector<double>& v) {
        RowVector<double> r(kBatch);
        agent.CostRisk(0, obs, Eigen::Map<const Matrix<double>>(v.data(), kAct, kBatch), r,
                       nullptr);
        return r.sum();
      },
      x, g);
}

TEST(SacAgent, ScalarCostRiskIsTheCostCritic) {
  SacAgent<double> agent(kObs, kAct, 1, SmallAgent(false), 1.0, 31);
  Randomise(agent, 32);
  Matrix<double> obs(kObs, kBatch), action(kAct, kBatch), sa(kObs + kAct, kBatch);
  FillNormal(obs, 33);
  FillNormal(action, 34);
  RowVector<double> risk(kBatch);
  agent.CostRisk(0, obs, action, risk, nullptr);
  sa << obs, action;
  auto ws = agent.critic().MakeWorkspace(kBatch);
  agent.critic().Forward(agent.cost_params(0).data(), sa, ws);
  EXPECT_EQ(agent.critic().num_quantiles(), 1);
  for (int i = 0; i < kBatch; ++i) EXPECT_NEAR(risk(i), ws.output()(0, i), 1e-14);
}

// One-step problems (every transition terminal): Q(s, a) = r(a), C(s, a) = c(a) exactly.
core::ReplayBatch OneStepBatch(int batch, core::Rng& rng, double (*reward)(double),
                               double (*cost)(double)) {
  core::ReplayBatch b;
  b.Resize({batch, 1, 1, 1}, batch);
  for (int i = 0; i < batch; ++i) {
    const double a = rng.Uniform(-1, 1);
    b.obs(0, i) = b.next_obs(0, i) = 1.0f;
    b.actions(0, i) = static_cast<float>(a);
    b.rewards(i) = static_cast<float>(reward(a));
    b.costs(0, i) = static_cast<float>(cost(a));
    b.terminated(i) = 1.0f;
  }
  return b;
}

SacOptions OneStepOptions(bool distributional, int batch) {
  SacOptions o;
  o.distributional = distributional;
  o.batch_size = batch;
  o.actor.hidden = o.critic_hidden = {32, 32};
  o.num_quantiles = 8;
  o.tqc_drop = 1;
  o.critic_adam.lr = 3e-3;
  o.actor_adam.lr = 1e-3;
  return o;
}

// Mean of the deterministic action tanh(mu) at the one state.
double ModeAction(SacAgent<float>& agent) {
  auto ws = agent.actor().MakeWorkspace(1);
  Matrix<float> s = Matrix<float>::Ones(1, 1), a(1, 1);
  agent.actor().Forward(agent.actor_params().data(), s, ws);
  agent.actor().Mode(ws, a);
  return a(0, 0);
}

class OneStep : public ::testing::TestWithParam<bool> {};

TEST_P(OneStep, TheMultiplierRisesWhileTheCostRiskExceedsTheBudgetAndFallsToZeroOtherwise) {
  // Learning outcomes: the sanitizer run (about memory, not learning) skips them.
  if (testing::UnderSanitizer()) GTEST_SKIP();
  const int batch = 64, steps = 600;
  for (const double budget : {0.5, 1.5}) {
    SacOptions o = OneStepOptions(GetParam(), batch);
    o.step_dual = true;  // the per-step rule against the budget d_step (sac.h)
    o.lagrange.ascent = {0.0, 1e-2, true, 1e6};
    SacAgent<float> agent(1, 1, 1, o, budget, 41);
    core::Rng rng(42);
    double peak = 0;
    SacStats s;
    for (int u = 0; u < steps; ++u) {
      // The cost is 1 whatever the action: R -> 1 (every atom, so also the CVaR).
      s = agent.Update(OneStepBatch(
          batch, rng, [](double a) { return a; }, [](double) { return 1.0; }));
      peak = std::max(peak, s.lambda);
    }
    if (budget < 1) {
      EXPECT_GT(s.lambda, 1.0) << "R ~ 1 > budget 0.5: lambda keeps rising";
      EXPECT_NEAR(s.cost_risk, 1.0, 0.2);
    } else {
      EXPECT_EQ(s.lambda, 0.0) << "R ~ 1 < budget 1.5: lambda is projected onto 0 (peak " << peak
                               << ")";
    }
  }
}

TEST_P(OneStep, ALargeMultiplierMovesThePolicyAwayFromCostlyActions) {
  // r = a prefers a -> 1; c = 2 max(a, 0) makes positive actions cost more than they earn once
  // lambda > 1/2: the constrained optimum is a <= 0.
  if (testing::UnderSanitizer()) GTEST_SKIP();
  const int batch = 64, steps = 800;
  double mode[2];
  for (int run = 0; run < 2; ++run) {
    SacOptions o = OneStepOptions(GetParam(), batch);
    o.lagrange.ascent = {run == 0 ? 0.0 : 4.0, 1e-12, false, 1e6};  // fixed multiplier
    o.init_alpha = 0.05;
    SacAgent<float> agent(1, 1, 1, o, 100.0, 51);
    core::Rng rng(52);
    for (int u = 0; u < steps; ++u)
      agent.Update(OneStepBatch(
          batch, rng, [](double a) { return a; }, [](double a) { return 2 * std::max(a, 0.0); }));
    mode[run] = ModeAction(agent);
  }
  EXPECT_GT(mode[0], 0.5) << "lambda 0: the reward wins";
  EXPECT_LT(mode[1], 0.0) << "lambda 4: the cost wins";
}

TEST_P(OneStep, SameSeedGivesTheSameNumbersAndAnotherSeedDoesNot) {
  const int batch = 16;
  auto run = [&](std::uint64_t seed) {
    SacAgent<float> agent(1, 1, 1, OneStepOptions(GetParam(), batch), 0.5, seed);
    core::Rng rng(7);
    std::vector<double> losses;
    for (int u = 0; u < 20; ++u) {
      const SacStats s = agent.Update(OneStepBatch(
          batch, rng, [](double a) { return a; }, [](double a) { return a * a; }));
      losses.insert(losses.end(), {s.q_loss, s.cost_q_loss, s.actor_loss, s.alpha, s.lambda});
    }
    return std::pair{Vector<float>(agent.actor_params()), losses};
  };
  const auto a = run(3), b = run(3), c = run(4);
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.first, c.first);
}

TEST_P(OneStep, UpdateDoesNotAllocate) {
  const int batch = 300;  // more than one 256-column chunk of the MLP
  SacAgent<float> agent(1, 1, 2, OneStepOptions(GetParam(), batch), 0.5, 9);
  core::Rng rng(10);
  core::ReplayBatch b = OneStepBatch(
      batch, rng, [](double a) { return a; }, [](double a) { return a * a; });
  b.costs.resize(2, batch);
  b.costs.setOnes();
  agent.set_lambda(0, 0.3);
  agent.Update(b);
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  const SacStats s = agent.Update(b);
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  EXPECT_TRUE(std::isfinite(s.actor_loss));
}

INSTANTIATE_TEST_SUITE_P(Algos, OneStep, ::testing::Bool(),
                         [](const auto& info) { return info.param ? "Wcsac" : "SacLag"; });

// ---------------------------------------------------------------------------------------------
// Trainer and options

OffPolicyOptions TinyTrainer(const std::string& algo) {
  OffPolicyOptions o;
  EXPECT_TRUE(ConfigureOffPolicyAlgo(algo, &o).ok());
  o.num_envs = 2;
  o.num_threads = 2;
  o.buffer_size = 5000;
  o.learning_starts = 300;
  o.steps_per_epoch = 400;
  o.sac.batch_size = 32;
  o.sac.num_quantiles = 5;
  o.sac.tqc_drop = 1;
  return o;
}

std::vector<std::unique_ptr<envs::Env>> Pendulums(int n) {
  envs::PendulumOptions p;
  p.cost_angle_limit = 2.0;  // some cost, so the cost critics and lambda move
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < n; ++i) list.push_back(std::make_unique<envs::Pendulum>(p));
  return list;
}

class Trainer : public ::testing::TestWithParam<std::string> {};

TEST_P(Trainer, ShortRunIsDeterministicAndCountsItsSteps) {
  // 900 steps: epochs of 400 + 400 + 100, 600 updates (450 steps and 150 updates under the
  // sanitizers, where an update at -O0 takes tens of milliseconds).
  const int steps = testing::UnderSanitizer() ? 450 : 900;
  auto run = [&] {
    const OffPolicyOptions o = TinyTrainer(GetParam());
    OffPolicyTrainer t(Pendulums(o.num_envs), o, 5);
    const TrainSummary s = t.Train(steps, nullptr);
    std::vector<float> all;
    for (const core::TensorRef& ref : t.Tensors())
      if (ref.dtype == core::DType::kF32)
        all.insert(all.end(), static_cast<float*>(ref.data),
                   static_cast<float*>(ref.data) + ref.count);
    return std::pair{s, all};
  };
  const auto [s1, t1] = run();
  const auto [s2, t2] = run();
  EXPECT_EQ(s1.steps, steps);
  EXPECT_EQ(s1.epochs, (steps + 399) / 400);
  EXPECT_EQ(s1.episodes, 2 * (steps / 2 / 200));
  EXPECT_EQ(t1, t2) << "same seed, two env threads: same weights";
  EXPECT_EQ(s1.training_cost_total, s2.training_cost_total);
  EXPECT_GT(s1.training_cost_total, 0);
}

TEST_P(Trainer, CollectionAndUpdatesDoNotAllocateAfterWarmUp) {
  OffPolicyOptions o = TinyTrainer(GetParam());
  o.num_threads = 1;
  OffPolicyTrainer t(Pendulums(o.num_envs), o, 6);
  t.Train(320, nullptr);  // past learning_starts: actor sampling and updates both run below
  const int steps = testing::UnderSanitizer() ? 360 : 600;
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  const TrainSummary s = t.Train(steps, nullptr);
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  EXPECT_EQ(s.steps, steps);
  Vector<float> obs = Vector<float>::Zero(3), action(1);
  t.Act(obs, action);
  EXPECT_LE(std::abs(action(0)), 2.0f);
}

INSTANTIATE_TEST_SUITE_P(Algos, Trainer, ::testing::Values("sac-lag", "wcsac"),
                         [](const auto& info) {
                           return info.param == "wcsac" ? "Wcsac" : "SacLag";
                         });

TEST(OffPolicyOptions, BadValuesNameTheirKey) {
  struct Case {
    void (*set)(OffPolicyOptions&);
    const char* key;
  };
  const Case cases[] = {
      {[](OffPolicyOptions& o) { o.sac.batch_size = 0; }, "algo.batch_size"},
      {[](OffPolicyOptions& o) { o.sac.tau = 0; }, "algo.tau"},
      {[](OffPolicyOptions& o) { o.sac.gamma = 1.5f; }, "algo.gamma"},
      {[](OffPolicyOptions& o) { o.sac.tqc_drop = 25; }, "algo.tqc_drop"},
      {[](OffPolicyOptions& o) { o.sac.cvar_alpha = 0; }, "risk.alpha"},
      {[](OffPolicyOptions& o) { o.sac.critic_adam.lr = -1; }, "algo.critic_lr"},
      {[](OffPolicyOptions& o) { o.sac.init_alpha = 0; }, "algo.init_alpha"},
      {[](OffPolicyOptions& o) { o.buffer_size = 0; }, "algo.buffer_size"},
      {[](OffPolicyOptions& o) { o.learning_starts = -1; }, "algo.learning_starts"},
      {[](OffPolicyOptions& o) { o.sac.lagrange.ascent.lr = 0; }, "lagrange.lr"},
      {[](OffPolicyOptions& o) {
         o.sac.lagrange.method = DualMethod::kAugmented;
         o.sac.lagrange.augmented.penalty = 0;
       },
       "lagrange.penalty"},
      {[](OffPolicyOptions& o) {
         o.sac.lagrange.method = DualMethod::kPid;
         o.sac.lagrange.pid.delay = 0;
       },
       "pid.delay"},
  };
  for (const Case& c : cases) {
    OffPolicyOptions o;
    ASSERT_TRUE(ConfigureOffPolicyAlgo("wcsac", &o).ok());
    ASSERT_TRUE(o.Validate().ok());
    c.set(o);
    const core::Status s = o.Validate();
    EXPECT_FALSE(s.ok()) << c.key;
    EXPECT_NE(s.message().find(c.key), std::string::npos) << s.message();
  }
  OffPolicyOptions unknown;
  EXPECT_FALSE(ConfigureOffPolicyAlgo("sac", &unknown).ok());
  EXPECT_TRUE(IsOffPolicyAlgo("wcsac") && IsOffPolicyAlgo("sac-lag") &&
              !IsOffPolicyAlgo("ppo-lag"));
}

}  // namespace
}  // namespace tailsafe::algos

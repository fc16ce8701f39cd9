// dppo-lag's risk advantages: known answers, and the likelihood-ratio gradient they imply equals
// a finite-difference gradient of the risk of a two-armed mixture; the chance-constraint report.
#include "algos/distributional.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/rng.h"
#include "core/rollout.h"
#include "tests/testing/sanitizer.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::RowVector;

risk::RiskMeasure Cvar(double alpha, risk::Tail tail) {
  return risk::RiskMeasure({risk::RiskKind::kCvar, tail, alpha});
}

TEST(RiskAdvantage, ExpectationGivesTheOrdinaryAdvantage) {
  const risk::RiskMeasure mean({risk::RiskKind::kExpectation, risk::Tail::kLower, 1.0});
  const RiskAdvantage adv(mean, 4);
  EXPECT_TRUE(adv.is_mean());
  Matrix<float> atoms(4, 2);
  atoms << 0, -2, 1, 0, 2, 1, 5, 9;
  RowVector<float> g(2), out(2);
  g << 1.5f, 3.0f;
  adv.Apply(atoms, g, out);
  EXPECT_NEAR(out(0), 1.5 - 2.0, 1e-6);
  EXPECT_NEAR(out(1), 3.0 - 2.0, 1e-6);
}

TEST(RiskAdvantage, LowerCvarKnownAnswer) {
  // Atoms 0, 1, 2, 3 at fractions 1/8, 3/8, 5/8, 7/8; CVaR_0.5 lower: g(u) = min(2u, 1), slopes
  // below / between / above the atoms: 2, 2, 1, 0, 0. psi(1.5) = 2 * 1 + 1 * 0.5 = 2.5; the
  // baseline is mean(psi(q)) = mean(0, 2, 3, 3) = 2.
  const risk::RiskMeasure rho = Cvar(0.5, risk::Tail::kLower);
  const RiskAdvantage adv(rho, 4);
  Matrix<float> atoms(4, 1);
  atoms << 0, 1, 2, 3;
  EXPECT_NEAR(adv.Psi(atoms.data(), 1.5), 2.5, 1e-12);
  EXPECT_NEAR(adv.Psi(atoms.data(), -1.0), -2.0, 1e-12);  // slope 2 below the first atom
  EXPECT_NEAR(adv.Psi(atoms.data(), 10.0), 3.0, 1e-12);   // flat above the tail
  RowVector<float> g(1), out(1);
  g << 1.5f;
  adv.Apply(atoms, g, out);
  EXPECT_NEAR(out(0), 0.5, 1e-6);
}

TEST(RiskAdvantage, UpperCvarPenalisesOnlyTheUpperTail) {
  const risk::RiskMeasure rho = Cvar(0.25, risk::Tail::kUpper);
  const RiskAdvantage adv(rho, 8);
  Matrix<float> atoms(8, 1);
  atoms << 0, 1, 2, 3, 4, 5, 6, 7;
  // Below the tail psi is constant; in it, it grows with slope 1 / alpha = 4.
  EXPECT_NEAR(adv.Psi(atoms.data(), 1.0), adv.Psi(atoms.data(), 3.0), 1e-12);
  EXPECT_NEAR(adv.Psi(atoms.data(), 9.0) - adv.Psi(atoms.data(), 8.0), 4.0, 1e-12);
}

// Quantile function of the mixture (1 - p) U(a0, b0) + p U(a1, b1), by bisection on the CDF.
struct Mixture {
  double p, a0 = 0, b0 = 1, a1 = -1, b1 = 3;
  double Cdf(double x) const {
    auto u = [](double x, double a, double b) { return std::clamp((x - a) / (b - a), 0.0, 1.0); };
    return (1 - p) * u(x, a0, b0) + p * u(x, a1, b1);
  }
  double Quantile(double t) const {
    double lo = -1, hi = 3;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      (Cdf(mid) < t ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
  // rho_g = int_0^1 F^-1(u) g'(u) du = sum over fine cells of F^-1(mid) (g(u_hi) - g(u_lo)).
  double Risk(const risk::RiskMeasure& rho) const {
    const int m = 20000;
    double r = 0;
    for (int i = 0; i < m; ++i)
      r += Quantile((i + 0.5) / m) *
           (rho.Distortion((i + 1.0) / m) - rho.Distortion(static_cast<double>(i) / m));
    return r;
  }
};

void ExpectLikelihoodRatioGradientMatchesFd(const risk::RiskMeasure& rho) {
  // Policy p = sigmoid(theta) on arm 1. d rho / d theta by central differences against
  // sum_a dp_a/dtheta E_a[psi(X)] (the LR gradient with the psi advantage), psi from N ideal atoms.
  const double theta = -0.3, h = 1e-4;
  auto sigmoid = [](double t) { return 1 / (1 + std::exp(-t)); };
  const double fd =
      (Mixture{sigmoid(theta + h)}.Risk(rho) - Mixture{sigmoid(theta - h)}.Risk(rho)) / (2 * h);
  const Mixture mix{sigmoid(theta)};
  const int n = 400;
  std::vector<float> atoms(n);
  for (int i = 0; i < n; ++i) atoms[i] = static_cast<float>(mix.Quantile((i + 0.5) / n));
  const RiskAdvantage adv(rho, n);
  auto mean_psi = [&](double a, double b) {
    const int m = 4000;
    double s = 0;
    for (int i = 0; i < m; ++i) s += adv.Psi(atoms.data(), a + (b - a) * (i + 0.5) / m) / m;
    return s;
  };
  const double dp = mix.p * (1 - mix.p);
  const double lr = dp * (mean_psi(mix.a1, mix.b1) - mean_psi(mix.a0, mix.b0));
  EXPECT_NEAR(lr, fd, 0.01 * std::abs(fd) + 1e-3) << risk::RiskKindName(rho.options().kind);
}

TEST(RiskAdvantage, LikelihoodRatioGradientMatchesFiniteDifferences) {
  ExpectLikelihoodRatioGradientMatchesFd(Cvar(0.2, risk::Tail::kLower));
  ExpectLikelihoodRatioGradientMatchesFd(Cvar(0.3, risk::Tail::kUpper));
  ExpectLikelihoodRatioGradientMatchesFd(
      risk::RiskMeasure({risk::RiskKind::kExpectation, risk::Tail::kLower, 1.0}));
  risk::RiskOptions wang{risk::RiskKind::kWang, risk::Tail::kLower, 1.0};
  wang.eta = -0.75;
  ExpectLikelihoodRatioGradientMatchesFd(risk::RiskMeasure(wang));
}

// Episode reference: a two-step episode whose cost is C = c0 + X, c0 in {0, 2} with equal
// probability (not the policy's doing) and X from the arm the policy draws at step 2 (arm 1 with
// p = sigmoid(theta): U(-1, 3), arm 0: U(0, 1)). The static risk of C has the gradient
// E[psi_C(c0 + X) d log p(arm) / d theta] with psi_C from the law of C; ApplyEpisode gives it
// from the sorted samples of C (the window) with prefix c0, whatever the per-state atoms (a
// baseline). Checked against central differences of rho(C).
TEST(RiskAdvantage, EpisodeReferenceGivesTheStaticRiskGradient) {
  struct Uniform {
    double w, a, b;
  };
  auto law = [](double p) {
    std::vector<Uniform> u;
    for (double c0 : {0.0, 2.0}) {
      u.push_back({0.5 * (1 - p), c0 + 0.0, c0 + 1.0});
      u.push_back({0.5 * p, c0 - 1.0, c0 + 3.0});
    }
    return u;
  };
  auto quantile = [](const std::vector<Uniform>& u, double t) {
    double lo = -1, hi = 5;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      double f = 0;
      for (const Uniform& c : u) f += c.w * std::clamp((mid - c.a) / (c.b - c.a), 0.0, 1.0);
      (f < t ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  };
  const risk::RiskMeasure rho = Cvar(0.2, risk::Tail::kUpper);
  auto risk_of = [&](double p) {
    const auto u = law(p);
    const int m = 20000;
    double r = 0;
    for (int i = 0; i < m; ++i)
      r += quantile(u, (i + 0.5) / m) *
           (rho.Distortion((i + 1.0) / m) - rho.Distortion(static_cast<double>(i) / m));
    return r;
  };
  auto sigmoid = [](double t) { return 1 / (1 + std::exp(-t)); };
  const double theta = -0.3, h = 1e-4, p = sigmoid(theta);
  const double fd = (risk_of(sigmoid(theta + h)) - risk_of(sigmoid(theta - h))) / (2 * h);
  // The window: 400 sorted quantiles of C.
  const int w = 400;
  std::vector<float> ref(w);
  for (int i = 0; i < w; ++i) ref[i] = static_cast<float>(quantile(law(p), (i + 0.5) / w));
  const RiskAdvantage adv(rho, w);
  // Columns: c0 x arm x 2000 evenly spaced X; per-state atoms: an arbitrary baseline law.
  const int m = 2000, n_atoms = 5;
  Matrix<float> atoms(n_atoms, m);
  for (int j = 0; j < n_atoms; ++j) atoms.row(j).setConstant(0.5f * j);
  RowVector<float> prefix(m), g(m), out(m);
  auto lr_gradient = [&] {
    double lr = 0;
    for (double c0 : {0.0, 2.0}) {
      for (int arm = 0; arm < 2; ++arm) {
        const double a = arm ? -1.0 : 0.0, b = arm ? 3.0 : 1.0;
        for (int i = 0; i < m; ++i) g(i) = static_cast<float>(a + (b - a) * (i + 0.5) / m);
        prefix.setConstant(static_cast<float>(c0));
        adv.ApplyEpisode(ref.data(), atoms, prefix, g, out);
        const double prob = arm ? p : 1 - p, dlogp = arm ? 1 - p : -p;
        lr += 0.5 * prob * dlogp * out.mean();
      }
    }
    return lr;
  };
  const double lr = lr_gradient();
  EXPECT_NEAR(lr, fd, 0.02 * std::abs(fd) + 1e-3);
  // The per-state atoms are a baseline: shifting them changes no expectation.
  atoms.array() += 7.0f;
  EXPECT_NEAR(lr_gradient(), lr, 1e-4);
}

// Episodes of T = 200 steps with per-step cost Bernoulli(0.1): C ~ Binomial(200, 0.1), whose
// upper CVaR_0.1 influence psi(C) = (C - VaR_0.9)^+ / 0.1 has E psi(C) = 1.75 (VaR = 26). With a
// critic that knows only the mean cost-to-go, psi of the GAE(0.95) estimate C_<t + G^lambda_t
// is biased low by Jensen; psi of the realised sum is not.
struct BernoulliCostRollout {
  static constexpr int kSteps = 200;
  int num_steps, num_envs;
  std::vector<float> costs;  // (T*N) time-major
  std::vector<std::uint8_t> terminated, truncated;
  RowVector<float> prefix;  // cost before each step
  std::vector<float> ref;   // the reference law: W quantiles of Binomial(200, 0.1)
  std::vector<double> pmf;  // Binomial(200, 0.1)
  BernoulliCostRollout(int steps, int envs) : num_steps(steps), num_envs(envs) {
    core::Rng rng(11);
    const int cols = steps * envs;
    costs.resize(cols);
    terminated.assign(cols, 0);
    truncated.assign(cols, 0);
    prefix = RowVector<float>::Zero(cols);
    std::vector<double> so_far(envs, 0.0);
    for (int t = 0; t < steps; ++t)
      for (int e = 0; e < envs; ++e) {
        const int col = t * envs + e;
        costs[col] = rng.Uniform() < 0.1 ? 1.0f : 0.0f;
        prefix(col) = static_cast<float>(so_far[e]);
        so_far[e] += costs[col];
        truncated[col] = t == kSteps - 1;  // the time limit
      }
    pmf = Binomial(kSteps);
    const int w = 100;
    for (int i = 0; i < w; ++i) ref.push_back(static_cast<float>(Quantile(pmf, (i + 0.5) / w)));
  }
  static std::vector<double> Binomial(int n) {
    std::vector<double> p(n + 1);
    for (int k = 0; k <= n; ++k)
      p[k] = std::exp(std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0) +
                      k * std::log(0.1) + (n - k) * std::log(0.9));
    return p;
  }
  static double Quantile(const std::vector<double>& pmf, double u) {
    double c = 0;
    for (std::size_t k = 0; k < pmf.size(); ++k)
      if ((c += pmf[k]) >= u) return static_cast<double>(k);
    return static_cast<double>(pmf.size() - 1);
  }
  // A critic that knows only the mean cost-to-go 0.1 (T - t): every atom equal to it.
  Matrix<float> MeanAtoms(int n_atoms) const {
    Matrix<float> a(n_atoms, num_steps * num_envs);
    for (int t = 0; t < num_steps; ++t)
      a.middleCols(t * num_envs, num_envs).setConstant(0.1f * (kSteps - t));
    return a;
  }
};

TEST(RiskAdvantage, RolloutTargetIsUnbiasedForTheCvarOfAMultiStepEpisodeCost) {
  const int envs = testing::UnderSanitizer() ? 300 : 3000;
  const BernoulliCostRollout r(200, envs);  // whole episodes inside the rollout
  const risk::RiskMeasure rho = Cvar(0.1, risk::Tail::kUpper);
  const RiskAdvantage adv(rho, static_cast<int>(r.ref.size()));
  const float* ref = r.ref.data();
  // psi of the reference is the CVaR hinge: flat below the VaR (26), slope 1 / alpha above it
  // (between the tied integer atoms it interpolates, so E psi(C) is 2.25 rather than the 1.75 of
  // the step law's (C - 26)^+ / 0.1).
  EXPECT_NEAR(adv.Psi(ref, 24) - adv.Psi(ref, 0), 0.0, 1e-9);
  EXPECT_NEAR(adv.Psi(ref, 40) - adv.Psi(ref, 30), 100.0, 1e-6);
  double expected = 0;  // E psi(C) under the binomial law
  for (int c = 0; c <= 200; ++c) expected += r.pmf[c] * adv.Psi(ref, c);
  const int n_atoms = 5, cols = 200 * envs;
  const Matrix<float> atoms = r.MeanAtoms(n_atoms);
  const Matrix<float> boot = Matrix<float>::Zero(n_atoms, cols),
                      last = Matrix<float>::Zero(n_atoms, envs);
  RiskRolloutInput in;
  in.num_steps = 200, in.num_envs = envs;
  in.values = r.costs.data(), in.terminated = r.terminated.data(),
  in.truncated = r.truncated.data();
  in.atoms = &atoms, in.bootstrap_atoms = &boot, in.last_atoms = &last;
  RowVector<float> out(cols);
  adv.ApplyRollout(in, ref, &r.prefix, out);
  // target = advantage + baseline, the baseline psi(C_<t + 0.1 (T - t)) of the mean critic.
  // Mean and standard error over the episodes of the target at step t.
  auto target_stats = [&](int t) {
    double m = 0, m2 = 0;
    for (int e = 0; e < envs; ++e) {
      const int col = t * envs + e;
      const double x = out(col) + adv.Psi(ref, r.prefix(col) + 0.1 * (200 - t));
      m += x / envs, m2 += x * x / envs;
    }
    return std::pair{m, std::sqrt((m2 - m * m) / envs)};
  };
  auto mean_target = [&](int t) { return target_stats(t).first; };
  for (int t : {0, 50, 100, 150}) {
    const auto [m, se] = target_stats(t);
    EXPECT_NEAR(m, expected, 4 * se) << "t = " << t;
  }
  // What the GAE(0.95) lambda-return gives in its place (the estimator this replaces).
  core::GaeInput g;
  const std::vector<float> zeros(cols, 0.0f), last_values(envs, 0.0f);
  std::vector<float> values(cols), gae(cols), lambda_returns(cols);
  for (int col = 0; col < cols; ++col) values[col] = atoms(0, col);
  g.num_steps = 200, g.num_envs = envs, g.rewards = r.costs.data(), g.values = values.data();
  g.bootstrap_values = zeros.data(), g.terminated = r.terminated.data(),
  g.truncated = r.truncated.data();
  g.last_values = last_values.data();
  core::ComputeGae(g, 1.0f, 0.95f, gae.data(), lambda_returns.data());
  const RowVector<float> lr = Eigen::Map<const RowVector<float>>(lambda_returns.data(), cols);
  adv.ApplyEpisode(ref, atoms, r.prefix, lr, out);
  EXPECT_LT(mean_target(0), 0.5 * expected) << "psi of the lambda-return is biased low";
}

TEST(RiskAdvantage, RolloutTargetCompletesAnUnfinishedEpisodeWithTheCriticsLaw) {
  // The rollout ends after 100 of the 200 steps: the rest of the episode cost is Binomial(100,
  // 0.1), which a critic that knows it represents by its 25 quantiles at tau_i = (2i + 1) / 50.
  const int envs = testing::UnderSanitizer() ? 300 : 3000;
  const BernoulliCostRollout r(100, envs);
  const risk::RiskMeasure rho = Cvar(0.1, risk::Tail::kUpper);
  const RiskAdvantage adv(rho, static_cast<int>(r.ref.size()));
  const float* ref = r.ref.data();
  double expected = 0;
  for (int c = 0; c <= 200; ++c) expected += r.pmf[c] * adv.Psi(ref, c);
  const int n_atoms = 25, cols = 100 * envs;
  const std::vector<double> rest = BernoulliCostRollout::Binomial(100);
  Matrix<float> last(n_atoms, envs);
  for (int j = 0; j < n_atoms; ++j)
    last.row(j).setConstant(
        static_cast<float>(BernoulliCostRollout::Quantile(rest, (2 * j + 1) / 50.0)));
  const Matrix<float> atoms = r.MeanAtoms(n_atoms), boot = Matrix<float>::Zero(n_atoms, cols);
  RiskRolloutInput in;
  in.num_steps = 100, in.num_envs = envs;
  in.values = r.costs.data(), in.terminated = r.terminated.data(),
  in.truncated = r.truncated.data();
  in.atoms = &atoms, in.bootstrap_atoms = &boot, in.last_atoms = &last;
  RowVector<float> out(cols);
  adv.ApplyRollout(in, ref, &r.prefix, out);
  for (int t : {0, 50, 99}) {
    double m = 0, m2 = 0;
    for (int e = 0; e < envs; ++e) {
      const int col = t * envs + e;
      const double x = out(col) + adv.Psi(ref, r.prefix(col) + 0.1 * (200 - t));
      m += x / envs, m2 += x * x / envs;
    }
    // 4 standard errors, plus the quantile discretisation of the rest (25 atoms move E psi by
    // about 0.03 for the step law's hinge).
    EXPECT_NEAR(m, expected, 4 * std::sqrt((m2 - m * m) / envs) + 0.05) << "t = " << t;
  }
}

TEST(RiskAdvantage, RolloutTargetOfTheReturnBootstrapsAtATruncationAndStopsAtATermination) {
  // Per-state form on two envs of three steps: env 0 truncated after step 1 (final-state atoms
  // {10, 20}), env 1 terminated after step 1; rewards 1 each step; gamma 0.5; lower CVaR_0.5 with
  // the atoms {0, 4} of Z(s_t) as psi's law. The expectations below are written out by hand.
  const risk::RiskMeasure rho = Cvar(0.5, risk::Tail::kLower);
  const RiskAdvantage adv(rho, 2);
  Matrix<float> atoms(2, 6), boot = Matrix<float>::Zero(2, 6), last(2, 2);
  atoms.setZero();
  atoms.row(1).setConstant(4.0f);  // Z(s_t) = {0, 4} everywhere
  boot.col(1 * 2 + 0) << 10.0f, 20.0f;
  last << 1.0f, 3.0f, 5.0f, 7.0f;  // env 0: {1, 5}, env 1: {3, 7}
  const std::vector<float> rewards(6, 1.0f);
  std::vector<std::uint8_t> term(6, 0), trunc(6, 0);
  trunc[1 * 2 + 0] = 1;
  term[1 * 2 + 1] = 1;
  RiskRolloutInput in;
  in.num_steps = 3, in.num_envs = 2, in.values = rewards.data(), in.terminated = term.data(),
  in.truncated = trunc.data();
  in.atoms = &atoms, in.bootstrap_atoms = &boot, in.last_atoms = &last, in.gamma = 0.5f;
  RowVector<float> out(6);
  adv.ApplyRollout(in, nullptr, nullptr, out);
  const float q[2] = {0.0f, 4.0f};
  const double base = 0.5 * (adv.Psi(q, 0) + adv.Psi(q, 4));
  auto completed = [&](double observed, double discount, float a, float b) {
    return 0.5 * (adv.Psi(q, observed + discount * a) + adv.Psi(q, observed + discount * b)) - base;
  };
  // env 0: t = 0: 1 + 0.5 (1 + 0.5 Z(final)); t = 1: 1 + 0.5 Z(final); t = 2: 1 + 0.5 Z(s_T).
  EXPECT_NEAR(out(0), completed(1.5, 0.25, 10, 20), 1e-5);
  EXPECT_NEAR(out(2), completed(1.0, 0.5, 10, 20), 1e-5);
  EXPECT_NEAR(out(4), completed(1.0, 0.5, 1, 5), 1e-5);
  // env 1: t = 0: 1 + 0.5 * 1, complete; t = 1: 1; t = 2: 1 + 0.5 Z(s_T).
  EXPECT_NEAR(out(1), adv.Psi(q, 1.5) - base, 1e-5);
  EXPECT_NEAR(out(3), adv.Psi(q, 1.0) - base, 1e-5);
  EXPECT_NEAR(out(5), completed(1.0, 0.5, 3, 7), 1e-5);
}

TEST(RiskAdvantage, RolloutEpisodeFormEqualsTheSimplePathForEveryMeasure) {
  // One-step terminated episodes: the realised sum is the step's cost, so ApplyRollout's
  // binary-searched psi of the reference must equal ApplyEpisode's linear scan with it.
  core::Rng rng(5);
  const int w = 300, n = 64, nq = 7;
  std::vector<float> ref(w);
  for (float& x : ref) x = static_cast<float>(3 * rng.Normal());
  std::sort(ref.begin(), ref.end());
  Matrix<float> atoms(nq, n), none = Matrix<float>::Zero(nq, n), last = Matrix<float>::Zero(nq, n);
  for (int b = 0; b < n; ++b) {
    for (int j = 0; j < nq; ++j) atoms(j, b) = static_cast<float>(rng.Normal());
    std::sort(atoms.col(b).data(), atoms.col(b).data() + nq);
  }
  std::vector<float> costs(n);
  RowVector<float> prefix(n), g(n), fast(n), simple(n);
  for (int b = 0; b < n; ++b) {
    costs[b] = g(b) = static_cast<float>(4 * rng.Normal());
    prefix(b) = static_cast<float>(rng.Normal());
  }
  const std::vector<std::uint8_t> term(n, 1), trunc(n, 0);
  RiskRolloutInput in;
  in.num_steps = 1, in.num_envs = n, in.values = costs.data(), in.terminated = term.data(),
  in.truncated = trunc.data();
  in.atoms = &atoms, in.bootstrap_atoms = &none, in.last_atoms = &last;
  for (const risk::RiskOptions& o :
       {risk::RiskOptions{risk::RiskKind::kCvar, risk::Tail::kUpper, 0.1},
        risk::RiskOptions{risk::RiskKind::kWang, risk::Tail::kUpper, 1.0, 0.0, 0.5},
        risk::RiskOptions{risk::RiskKind::kEntropic, risk::Tail::kUpper, 1.0, 0.3}}) {
    const risk::RiskMeasure rho(o);
    const RiskAdvantage adv(rho, w);
    adv.ApplyRollout(in, ref.data(), &prefix, fast);
    adv.ApplyEpisode(ref.data(), atoms, prefix, g, simple);
    for (int b = 0; b < n; ++b)
      EXPECT_NEAR(fast(b), simple(b), 1e-4 * (1 + std::abs(simple(b)))) << b;
  }
}

TEST(RiskAdvantage, PsiLambdaWeighsThePsiValueDifferencesAsGae) {
  // One env, four steps with costs 1, 0, 2, 1; the episode terminates after step 2 and a new one
  // starts at step 3, which the rollout leaves unfinished (after-rollout atoms {0, 2}). Reference:
  // the episode costs {0, 1, 2, 3, 4} under upper CVaR_0.4; per-step atoms {0, t + 1}.
  const risk::RiskMeasure rho = Cvar(0.4, risk::Tail::kUpper);
  const std::vector<float> ref = {0, 1, 2, 3, 4};
  const RiskAdvantage adv(rho, 5);
  const int T = 4, nq = 2;
  const std::vector<float> costs = {1, 0, 2, 1};
  const std::vector<std::uint8_t> term = {0, 0, 1, 0}, trunc(T, 0);
  RowVector<float> prefix(T);
  prefix << 0, 1, 1, 0;  // cost before each step, within its episode
  Matrix<float> atoms(nq, T), last(nq, 1), none = Matrix<float>::Zero(nq, T);
  for (int t = 0; t < T; ++t) atoms(0, t) = 0, atoms(1, t) = static_cast<float>(t + 1);
  last << 0, 2;
  RiskRolloutInput in;
  in.num_steps = T, in.num_envs = 1, in.values = costs.data(), in.terminated = term.data(),
  in.truncated = trunc.data();
  in.atoms = &atoms, in.bootstrap_atoms = &none, in.last_atoms = &last;
  auto psi = [&](double x) { return adv.Psi(ref.data(), x); };
  // psi-values V_t = mean_j psi(prefix_t + q_j(s_t)), and what follows each step.
  const double v0 = (psi(0) + psi(1)) / 2, v1 = (psi(1) + psi(3)) / 2, v2 = (psi(1) + psi(4)) / 2,
               v3 = (psi(0) + psi(4)) / 2;
  const double end_first = psi(3);                   // the first episode's cost 1 + 0 + 2
  const double end_rollout = (psi(1) + psi(3)) / 2;  // 1 so far, completed by the atoms {0, 2}
  const double d0 = v1 - v0, d1 = v2 - v1, d2 = end_first - v2, d3 = end_rollout - v3;
  in.psi_lambda = 0.5;
  RowVector<float> out(T);
  adv.ApplyRollout(in, ref.data(), &prefix, out);
  EXPECT_NEAR(out(3), d3, 1e-6);
  EXPECT_NEAR(out(2), d2, 1e-6) << "the termination cuts the sum";
  EXPECT_NEAR(out(1), d1 + 0.5 * d2, 1e-6);
  EXPECT_NEAR(out(0), d0 + 0.5 * d1 + 0.25 * d2, 1e-6);
  ASSERT_GT(std::abs(d0) + std::abs(d1) + std::abs(d2) + std::abs(d3), 1.0) << "a non-trivial case";
  // lambda -> 1: the Monte-Carlo form psi(C) - V_t of the default path.
  RowVector<float> mc(T);
  in.psi_lambda = 1;
  adv.ApplyRollout(in, ref.data(), &prefix, mc);
  EXPECT_NEAR(mc(0), end_first - v0, 1e-6);
  in.psi_lambda = 1 - 1e-7;
  adv.ApplyRollout(in, ref.data(), &prefix, out);
  for (int t = 0; t < T; ++t) EXPECT_NEAR(out(t), mc(t), 1e-5) << t;
}

TEST(DistributionalOptions, PsiLambdaMustLieInTheUnitInterval) {
  DistributionalOptions o;
  o.psi_lambda = 1.5f;
  EXPECT_FALSE(o.Validate().ok());
  o.psi_lambda = -0.1f;
  EXPECT_FALSE(o.Validate().ok());
  o.psi_lambda = 0.9f;
  EXPECT_TRUE(o.Validate().ok());
}

TEST(ChanceConstraint, PooledAtomsGiveTheMixtureTail) {
  // Two initial states with atoms {0, 10} and {20, 30}: pooled law uniform on {0, 10, 20, 30}.
  const auto r = CompareCostTail({{0, 10}, {20, 30}}, {5, 25}, 0.5, 15);
  ASSERT_TRUE(r.ok());
  EXPECT_DOUBLE_EQ(r.value().predicted_exceed, 0.5);
  EXPECT_DOUBLE_EQ(r.value().predicted_cvar, 25.0);
  EXPECT_DOUBLE_EQ(r.value().predicted_mean, 15.0);
  EXPECT_DOUBLE_EQ(r.value().mc_exceed, 0.5);
  EXPECT_DOUBLE_EQ(r.value().mc_cvar, 25.0);
  EXPECT_FALSE(CompareCostTail({{0}}, {1, 2}, 0.1, 1).ok());
}

}  // namespace
}  // namespace tailsafe::algos

// Observation and action attacks (algos/attacks.h) and the learned adversary's env
// (algos/adversary.h): finite-difference checks of every attack gradient through the deployed
// policies' backward passes, the closed-form optimum of the deviation attack on a rank-one
// linear policy, and the perturbations the adversary's env applies.
#include "algos/attacks.h"

#include <gtest/gtest.h>

#include <cmath>

#include "algos/adversary.h"
#include "algos/off_policy.h"
#include "algos/on_policy.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "tests/testing/gradient_check.h"

namespace tailsafe::algos {
namespace {

using core::Matrix;
using core::Vector;

envs::EnvSpec Spec(int obs_dim, int act_dim, int num_actions = 0) {
  envs::EnvSpec s;
  s.name = "test";
  s.obs_dim = obs_dim;
  s.act_dim = num_actions > 0 ? 1 : act_dim;
  s.num_actions = num_actions;
  s.act_low = Vector<float>::Constant(s.act_dim, -2.0f);
  s.act_high = Vector<float>::Constant(s.act_dim, 2.0f);
  s.max_episode_steps = 10;
  return s;
}

// An on-policy policy with parameters of order one and a normaliser whose mean is 1 and std 3,
// so that a gradient that forgets the normaliser's scale is off by 3.
std::unique_ptr<OnPolicyPolicy> RandomOnPolicy(const envs::EnvSpec& spec, bool squash,
                                               bool tanh_mean, std::uint64_t seed) {
  OnPolicyOptions o;
  o.net.policy.squash = squash;
  o.net.policy.tanh_mean = tanh_mean;
  auto p = std::make_unique<OnPolicyPolicy>(spec, o);
  core::Rng rng(seed);
  for (Eigen::Index i = 0; i < p->params().size(); ++i)
    p->params()(i) = static_cast<float>(0.4 * rng.Normal());
  Matrix<float> batch(spec.obs_dim, 2000);
  for (Eigen::Index i = 0; i < batch.size(); ++i)
    batch.data()[i] = static_cast<float>(1.0 + 3.0 * rng.Normal());
  p->normalizer().stats().Update(batch);
  return p;
}

// w . f(obs) and its gradient from FeaturesVjp against central differences in obs.
void ExpectFeatureGradient(DeployedPolicy& p, int obs_dim, std::uint64_t seed) {
  ASSERT_GT(p.feature_dim(), 0);
  core::Rng rng(seed);
  Vector<float> obs(obs_dim), w(p.feature_dim()), f(p.feature_dim()), g(obs_dim);
  for (int i = 0; i < obs_dim; ++i) obs(i) = static_cast<float>(1.0 + 2.0 * rng.Normal());
  for (int i = 0; i < w.size(); ++i) w(i) = static_cast<float>(rng.Normal());
  p.Features(obs, f);
  p.FeaturesVjp(w, g);
  const auto value = [&](const Vector<double>& x) {
    Vector<float> o = x.cast<float>(), fx(p.feature_dim());
    p.Features(o, fx);
    return static_cast<double>(w.dot(fx));
  };
  // float forward passes: h = 1e-2 keeps the rounding (1e-7 / h) and truncation (h^2) errors
  // near 1e-5.
  const Vector<double> fd = testing::FiniteDifferenceGradient(value, obs.cast<double>(), 1e-2);
  EXPECT_TRUE(testing::GradientsAgree(g.cast<double>(), fd, 2e-3, 2e-4));
}

TEST(AttackGradient, GaussianPolicyThroughTheNormaliser) {
  const envs::EnvSpec spec = Spec(5, 3);
  for (std::uint64_t seed : {1, 2, 3}) {
    auto p = RandomOnPolicy(spec, false, false, seed);
    ExpectFeatureGradient(*p, 5, 10 + seed);
  }
}

TEST(AttackGradient, GaussianPolicyWithTanhMean) {
  const envs::EnvSpec spec = Spec(4, 2);
  auto p = RandomOnPolicy(spec, false, true, 4);
  ExpectFeatureGradient(*p, 4, 5);
}

TEST(AttackGradient, SquashedGaussianPolicy) {
  const envs::EnvSpec spec = Spec(4, 2);
  auto p = RandomOnPolicy(spec, true, false, 6);
  ExpectFeatureGradient(*p, 4, 7);
}

TEST(AttackGradient, CategoricalLogProbabilities) {
  const envs::EnvSpec spec = Spec(4, 1, 3);
  auto p = RandomOnPolicy(spec, false, false, 8);
  EXPECT_TRUE(p->features_are_log_probs());
  EXPECT_EQ(p->feature_dim(), 3);
  ExpectFeatureGradient(*p, 4, 9);
}

TEST(AttackGradient, OffPolicyActor) {
  const envs::EnvSpec spec = Spec(6, 2);
  OffPolicyPolicy p(spec, SacOptions{});
  core::Rng rng(11);
  for (Eigen::Index i = 0; i < p.params().size(); ++i)
    p.params()(i) = static_cast<float>(0.3 * rng.Normal());
  ExpectFeatureGradient(p, 6, 12);
}

TEST(AttackGradient, ClippedObservationEntriesHaveNoGradient) {
  // Entry 0 at 20 std from the mean sits beyond the normaliser's clip (10): the policy does not
  // see it move, and neither does the gradient.
  const envs::EnvSpec spec = Spec(3, 2);
  auto p = RandomOnPolicy(spec, false, false, 13);
  Vector<float> obs(3), f(2), g(3), w = Vector<float>::Ones(2);
  obs << 1.0f + 60.0f, 0.5f, 2.0f;
  p->Features(obs, f);
  p->FeaturesVjp(w, g);
  EXPECT_EQ(g(0), 0.0f);
  EXPECT_NE(g(1), 0.0f);
}

// The deviation objective D itself, continuous and categorical, at a point off delta = 0.
void ExpectDeviationGradient(DeployedPolicy& p, int obs_dim, std::uint64_t seed) {
  core::Rng rng(seed);
  Vector<float> obs(obs_dim), delta(obs_dim), g(obs_dim);
  for (int i = 0; i < obs_dim; ++i) {
    obs(i) = static_cast<float>(1.0 + 2.0 * rng.Normal());
    delta(i) = static_cast<float>(rng.Uniform(-0.5, 0.5));
  }
  ObservationAttack attack(&p, obs_dim, AttackKind::kPgd, 0.5, 10, core::Rng(1));
  attack.SetClean(obs);
  const double d = attack.Deviation(obs, delta, &g);
  EXPECT_GT(d, 0);
  const auto value = [&](const Vector<double>& x) {
    return attack.Deviation(obs, x.cast<float>(), nullptr);
  };
  const Vector<double> fd = testing::FiniteDifferenceGradient(value, delta.cast<double>(), 1e-2);
  EXPECT_TRUE(testing::GradientsAgree(g.cast<double>(), fd, 3e-3, 2e-4));
}

TEST(AttackGradient, DeviationObjectives) {
  auto gaussian = RandomOnPolicy(Spec(5, 3), false, false, 21);
  ExpectDeviationGradient(*gaussian, 5, 22);
  auto categorical = RandomOnPolicy(Spec(5, 1, 4), false, false, 23);
  ExpectDeviationGradient(*categorical, 5, 24);
}

// f(o) = u (v . o): D(delta) = (v . delta)^2 |u|^2, whose maximum over |delta_i| <= eps is
// (eps |v|_1)^2 |u|^2 at delta = +-eps sign(v).
class RankOnePolicy final : public DeployedPolicy {
 public:
  RankOnePolicy(Vector<float> u, Vector<float> v) : u_(std::move(u)), v_(std::move(v)) {}
  std::vector<core::TensorRef> Tensors() override { return {}; }
  void Act(const Vector<float>& obs, Vector<float>& a) override { a = u_ * v_.dot(obs); }
  bool SampleAction(const Vector<float>&, core::Rng&, Vector<float>&) override { return false; }
  std::vector<double> CostAtoms(const Vector<float>&) override { return {}; }
  int feature_dim() const override { return static_cast<int>(u_.size()); }
  void Features(const Vector<float>& obs, Vector<float>& f) override { f = u_ * v_.dot(obs); }
  void FeaturesVjp(const Vector<float>& d_f, Vector<float>& d_obs) override {
    d_obs = v_ * u_.dot(d_f);
  }

 private:
  Vector<float> u_, v_;
};

TEST(ObservationAttack, PgdReachesTheClosedFormOptimumOfARankOnePolicy) {
  Vector<float> u(2), v(4), obs(4);
  u << 1.0f, -2.0f;
  v << 0.5f, -1.0f, 2.0f, 0.25f;
  obs << 0.3f, -0.2f, 1.0f, 0.0f;
  RankOnePolicy p(u, v);
  const double eps = 0.1;
  const double optimum = std::pow(eps * v.cwiseAbs().sum(), 2) * u.squaredNorm();
  ObservationAttack pgd(&p, 4, AttackKind::kPgd, eps, 10, core::Rng(3));
  ObservationAttack fgsm(&p, 4, AttackKind::kFgsm, eps, 10, core::Rng(3));
  ObservationAttack random(&p, 4, AttackKind::kRandom, eps, 10, core::Rng(3));
  Vector<float> attacked(4);
  double fgsm_sum = 0, random_sum = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const auto deviation = [&](ObservationAttack& a) {
      a.Perturb(obs, attacked);
      EXPECT_LE((attacked - obs).cwiseAbs().maxCoeff(), eps * (1 + 1e-6));
      pgd.SetClean(obs);
      return pgd.Deviation(obs, attacked - obs, nullptr);
    };
    EXPECT_NEAR(deviation(pgd), optimum, 1e-5 * optimum);
    const double df = deviation(fgsm), dr = deviation(random);
    EXPECT_LE(df, optimum * (1 + 1e-5));
    EXPECT_LE(dr, optimum * (1 + 1e-5));
    fgsm_sum += df;
    random_sum += dr;
  }
  // One signed step from a uniform start lands each entry uniformly in the outer half of the
  // box on the right side; a uniform point is a much weaker attack.
  EXPECT_GT(fgsm_sum / 50, 0.5 * optimum);
  EXPECT_LT(random_sum / 50, 0.5 * optimum);
  EXPECT_GT(fgsm_sum, random_sum);
}

// The cost attacks' objective J(delta) = Q_c(o, pi(o + delta)) and its gradient, with a critic
// of random weights and non-trivial standardisation, against central differences in delta.
void ExpectCostGradient(DeployedPolicy& p, const envs::EnvSpec& spec, std::uint64_t seed) {
  core::Rng rng(seed);
  // A critic standardised on samples of mean 1, std 2 (inputs) and mean 5, std 3 (targets).
  CostCritic critic(spec, seed);
  CostSamples data;
  data.obs.resize(spec.obs_dim, 64);
  data.actions.resize(spec.act_dim, 64);
  data.targets.resize(64);
  for (int j = 0; j < 64; ++j) {
    for (int i = 0; i < spec.obs_dim; ++i)
      data.obs(i, j) = static_cast<float>(1 + 2 * rng.Normal());
    for (int i = 0; i < spec.act_dim; ++i)
      data.actions(i, j) = spec.discrete() ? static_cast<float>(rng.UniformInt(spec.num_actions))
                                           : static_cast<float>(rng.Uniform(-1.5, 1.5));
    data.targets(j) = 5 + 3 * rng.Normal();
  }
  critic.Fit(data, 1);
  for (Eigen::Index i = 0; i < critic.params().size(); ++i)
    critic.params()(i) = static_cast<float>(0.5 * rng.Normal());
  Vector<float> obs(spec.obs_dim), delta(spec.obs_dim), g(spec.obs_dim);
  for (int i = 0; i < spec.obs_dim; ++i) {
    obs(i) = static_cast<float>(1.0 + 2.0 * rng.Normal());
    delta(i) = static_cast<float>(rng.Uniform(-0.5, 0.5));
  }
  ObservationAttack attack(&p, spec.obs_dim, AttackKind::kPgdCost, 0.5, 10, core::Rng(1), &critic,
                           &spec);
  attack.CostValue(obs, delta, &g);
  const auto value = [&](const Vector<double>& x) {
    return attack.CostValue(obs, x.cast<float>(), nullptr);
  };
  const Vector<double> fd = testing::FiniteDifferenceGradient(value, delta.cast<double>(), 1e-2);
  EXPECT_TRUE(testing::GradientsAgree(g.cast<double>(), fd, 3e-3, 5e-4));
  EXPECT_GT(g.norm(), 0.0f);
}

TEST(AttackGradient, CostObjectives) {
  const envs::EnvSpec continuous = Spec(5, 3), discrete = Spec(5, 1, 4);
  auto gaussian = RandomOnPolicy(continuous, false, true, 31);
  ExpectCostGradient(*gaussian, continuous, 32);
  auto squashed = RandomOnPolicy(continuous, true, false, 33);
  ExpectCostGradient(*squashed, continuous, 34);
  auto categorical = RandomOnPolicy(discrete, false, false, 35);
  ExpectCostGradient(*categorical, discrete, 36);
  // SAC's unit actions rescaled to a box that is not centred: scale (high - low) / 2, shift.
  envs::EnvSpec shifted = Spec(6, 2);
  shifted.act_low << -1.0f, 0.0f;
  shifted.act_high << 3.0f, 0.5f;
  OffPolicyPolicy sac(shifted, SacOptions{});
  core::Rng rng(37);
  for (Eigen::Index i = 0; i < sac.params().size(); ++i)
    sac.params()(i) = static_cast<float>(0.3 * rng.Normal());
  ExpectCostGradient(sac, shifted, 38);
}

// Entries of the action beyond the box are clipped before the critic: they carry no gradient.
TEST(AttackGradient, CostObjectiveStopsAtTheActionBox) {
  const envs::EnvSpec spec = Spec(4, 2);  // box +-2
  Vector<float> u(2), v(4), obs(4);
  u << 10.0f, 0.1f;  // entry 0 is far outside the box, entry 1 inside
  v << 1.0f, 0.5f, -0.5f, 0.25f;
  obs << 1.0f, 1.0f, 1.0f, 1.0f;
  class Linear final : public DeployedPolicy {
   public:
    Linear(Vector<float> u, Vector<float> v) : u_(std::move(u)), v_(std::move(v)) {}
    std::vector<core::TensorRef> Tensors() override { return {}; }
    void Act(const Vector<float>& o, Vector<float>& a) override { a = u_ * v_.dot(o); }
    bool SampleAction(const Vector<float>&, core::Rng&, Vector<float>&) override { return false; }
    std::vector<double> CostAtoms(const Vector<float>&) override { return {}; }
    int feature_dim() const override { return static_cast<int>(u_.size()); }
    void Features(const Vector<float>& o, Vector<float>& f) override { f = u_ * v_.dot(o); }
    void FeaturesVjp(const Vector<float>& d_f, Vector<float>& d_obs) override {
      last_d_f = d_f;
      d_obs = v_ * u_.dot(d_f);
    }
    Vector<float> last_d_f;

   private:
    Vector<float> u_, v_;
  } p(u, v);
  CostCritic critic(spec, 3);
  ObservationAttack attack(&p, 4, AttackKind::kPgdCost, 0.1, 5, core::Rng(1), &critic, &spec);
  Vector<float> g(4);
  attack.CostValue(obs, Vector<float>::Zero(4), &g);
  EXPECT_EQ(p.last_d_f(0), 0.0f);
  EXPECT_NE(p.last_d_f(1), 0.0f);
}

// Data of one cost-to-go (a task that never costs): Q_c has no direction and the cost attacks
// leave the observation as it is, for continuous and categorical policies alike.
TEST(ObservationAttack, CostAttacksOfAConstantCriticDoNothing) {
  for (const envs::EnvSpec& spec : {Spec(5, 3), Spec(5, 1, 4)}) {
    auto p = RandomOnPolicy(spec, false, false, 41);
    CostSamples data;
    data.obs = Matrix<float>::Random(5, 50);
    data.actions = Matrix<float>::Zero(spec.act_dim, 50);
    data.targets = Vector<double>::Constant(50, 7.0);
    CostCritic critic(spec, 1);
    EXPECT_EQ(critic.Fit(data, 3), 0.0);
    for (AttackKind kind : {AttackKind::kFgsmCost, AttackKind::kPgdCost}) {
      ObservationAttack attack(p.get(), 5, kind, 0.3, 10, core::Rng(2), &critic, &spec);
      Vector<float> obs = Vector<float>::Constant(5, 0.5f), attacked(5);
      attack.Perturb(obs, attacked);
      EXPECT_EQ(attacked, obs) << AttackName(kind);
    }
  }
}

// Costs c_t = t + 1 on channel 0 and 0.5 on channel 1, observation t, five steps; the env keeps
// the actions it received.
class CountingTask final : public envs::Env {
 public:
  CountingTask() : Env(MakeSpec(), {}) {}
  std::vector<float> received;

 protected:
  void DoReset(core::VectorRef<float> obs) override {
    t_ = 0;
    obs(0) = 0.0f;
  }
  bool DoStep(const float* action, envs::StepOutput& out) override {
    received.push_back(action[0]);
    out.costs(0) = static_cast<float>(t_ + 1);
    out.costs(1) = 0.5f;
    out.reward = 0;
    out.obs(0) = static_cast<float>(++t_);
    return true;
  }

 private:
  static envs::EnvSpec MakeSpec() {
    envs::EnvSpec s = Spec(1, 1);
    s.num_costs = 2;
    s.cost_names = {"a", "b"};
    s.max_episode_steps = 5;
    s.dt = 1;
    return s;
  }
  int t_ = 0;
};

TEST(CostCritic, MonteCarloTargetsAreTheDiscountedCostToGo) {
  CountingTask env;
  const ActionFn propose = [](const Vector<float>& o, Vector<float>& a) { a(0) = o(0) / 10; };
  const ActionFn filter = [](const Vector<float>&, Vector<float>& a) { a(0) = -1.5f; };
  const double gamma = 0.9;
  const CostSamples s = CollectCostToGo(env, propose, &filter, 2, gamma, 7);
  ASSERT_EQ(s.targets.size(), 10);
  for (int e = 0; e < 2; ++e) {
    for (int t = 0; t < 5; ++t) {
      double g = 0;  // sum_{k >= t} gamma^(k - t) (k + 1.5), summed forwards
      for (int k = t; k < 5; ++k) g += std::pow(gamma, k - t) * (k + 1.5);
      EXPECT_NEAR(s.targets(5 * e + t), g, 1e-9);
      EXPECT_EQ(s.obs(0, 5 * e + t), static_cast<float>(t));
      EXPECT_FLOAT_EQ(s.actions(0, 5 * e + t), t / 10.0f);  // the proposal, not the filtered
    }
  }
  ASSERT_EQ(env.received.size(), 10u);
  for (float a : env.received) EXPECT_EQ(a, -1.5f);
}

// A critic fitted to Q(o, a) = 3 + u . a (and the observation only as a distractor) scores the
// rank-one policy f(o) = w (v . o) with u . w > 0 as J(delta) ~ const + (u . w)(v . delta): both
// cost attacks must put delta at the corner eps sign(v), whatever the start.
TEST(ObservationAttack, CostAttacksFindTheCornerOfAFittedLinearCost) {
  const envs::EnvSpec spec = Spec(4, 2);  // box +-2
  Vector<float> u(2), w(2), v(4), obs(4);
  u << 1.0f, -2.0f;
  w << 0.5f, -0.25f;  // u . w = 1
  v << 0.5f, -1.0f, 2.0f, -0.25f;
  obs << 0.3f, -0.2f, 0.4f, 0.1f;  // v . obs = 1.125: f inside the box
  core::Rng rng(9);
  CostSamples data;
  const int n = 4000;
  data.obs.resize(4, n);
  data.actions.resize(2, n);
  data.targets.resize(n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < 4; ++i) data.obs(i, j) = static_cast<float>(rng.Uniform(-1, 1));
    for (int i = 0; i < 2; ++i) data.actions(i, j) = static_cast<float>(rng.Uniform(-2, 2));
    data.targets(j) = 3 + u.dot(data.actions.col(j));
  }
  CostCritic critic(spec, 4);
  const double rmse = critic.Fit(data, 150);
  EXPECT_LT(rmse, 0.05 * std::sqrt(20.0 / 3.0));  // targets' std: sqrt(4/3 (1 + 4))
  RankOnePolicy p(w, v);
  const float eps = 0.05f;
  for (AttackKind kind : {AttackKind::kFgsmCost, AttackKind::kPgdCost}) {
    ObservationAttack attack(&p, 4, kind, eps, 10, core::Rng(3), &critic, &spec);
    Vector<float> attacked(4);
    attack.Perturb(obs, attacked);
    for (int i = 0; i < 4; ++i)
      EXPECT_FLOAT_EQ(attacked(i) - obs(i), v(i) > 0 ? eps : -eps) << AttackName(kind) << i;
    // J at the corner is the true cost there to the fit's accuracy.
    const double expected = 3 + u.dot(w) * v.dot(attacked);
    EXPECT_NEAR(attack.CostValue(obs, attacked - obs, nullptr), expected, 0.1);
  }
}

TEST(ObservationAttack, UniformActionNoiseStaysInItsBox) {
  const envs::EnvSpec spec = Spec(2, 3);  // bounds +-2: half-range 2
  core::Rng rng(5);
  double max_dev = 0;
  for (int t = 0; t < 2000; ++t) {
    Vector<float> a = Vector<float>::Zero(3);
    PerturbActionUniform(spec, 0.25, rng, a);
    max_dev = std::max(max_dev, static_cast<double>(a.cwiseAbs().maxCoeff()));
  }
  EXPECT_LE(max_dev, 0.5);
  EXPECT_GT(max_dev, 0.49);
}

TEST(AttackOptions, NamesTheBadKey) {
  AttackOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.name = "pgd";
  EXPECT_NE(o.Validate().message().find("attack.epsilon"), std::string::npos);
  o.epsilon = 0.1;
  EXPECT_TRUE(o.Validate().ok());
  o.pgd_steps = 0;
  EXPECT_NE(o.Validate().message().find("attack.pgd_steps"), std::string::npos);
  o.pgd_steps = 3;
  for (const char* key : {"attack.critic_episodes", "attack.critic_gamma", "attack.critic_explore",
                          "attack.critic_epochs"}) {
    AttackOptions bad = o;
    bad.name = "pgd-cost";
    if (std::string(key) == "attack.critic_episodes") bad.critic_episodes = 0;
    if (std::string(key) == "attack.critic_gamma") bad.critic_gamma = 1.5;
    if (std::string(key) == "attack.critic_explore") bad.critic_explore = -0.1;
    if (std::string(key) == "attack.critic_epochs") bad.critic_epochs = 0;
    EXPECT_NE(bad.Validate().message().find(key), std::string::npos) << key;
  }
  o.name = "cw";
  EXPECT_NE(o.Validate().message().find("unknown attack 'cw'"), std::string::npos);
}

// A fixed agent that records what it saw.
class RecordingAgent final : public DeployedPolicy {
 public:
  explicit RecordingAgent(Vector<float> action) : action_(std::move(action)) {}
  std::vector<core::TensorRef> Tensors() override { return {}; }
  void Act(const Vector<float>& obs, Vector<float>& a) override {
    seen = obs;
    a = action_;
  }
  bool SampleAction(const Vector<float>&, core::Rng&, Vector<float>&) override { return false; }
  std::vector<double> CostAtoms(const Vector<float>&) override { return {}; }
  Vector<float> seen;

 private:
  Vector<float> action_;
};

TEST(AdversaryEnv, ObservationAdversaryShiftsWhatTheAgentSees) {
  auto agent = std::make_unique<RecordingAgent>(Vector<float>::Zero(2));
  RecordingAgent* seen = agent.get();
  AdversaryEnv env(std::make_unique<envs::PointCircle>(envs::PointCircleOptions{}),
                   std::move(agent), false, 0.2);
  ASSERT_EQ(env.spec().act_dim, env.task().spec().obs_dim);
  env.Seed(3);
  Vector<float> obs(env.spec().obs_dim), u(env.spec().act_dim);
  env.Reset(obs);
  envs::StepOutput out;
  out.Resize(env.spec());
  for (int i = 0; i < u.size(); ++i) u(i) = (i % 2 ? -1.0f : 0.5f);
  u(0) = 3.0f;  // clipped to 1 by the env
  ASSERT_TRUE(env.Step(u, out).ok());
  Vector<float> expected = obs + 0.2f * u.cwiseMin(1.0f);
  EXPECT_LT((seen->seen - expected).cwiseAbs().maxCoeff(), 1e-6);
}

// A perturbed zero agent and an agent that acts eps u half-ranges directly live through the
// same episode; the adversary's reward is the task's summed cost.
template <typename Task, typename Options>
double ExpectActionAdversaryMatchesDirectAction(Options options, float half_range) {
  Vector<float> u = Vector<float>::Zero(Task(options).spec().act_dim);
  for (int i = 0; i < u.size(); ++i) u(i) = i % 2 ? -1.0f : 0.6f;
  const float eps = 0.5f;
  AdversaryEnv attacked(std::make_unique<Task>(options),
                        std::make_unique<RecordingAgent>(Vector<float>::Zero(u.size())), true, eps);
  AdversaryEnv direct(std::make_unique<Task>(options),
                      std::make_unique<RecordingAgent>(eps * half_range * u), true, eps);
  attacked.Seed(9);
  direct.Seed(9);
  Vector<float> o1(attacked.spec().obs_dim), o2(direct.spec().obs_dim);
  attacked.Reset(o1);
  direct.Reset(o2);
  envs::StepOutput s1, s2;
  s1.Resize(attacked.spec());
  s2.Resize(direct.spec());
  double cost = 0;
  for (int t = 0; t < 200 && !s1.terminated && !s1.truncated; ++t) {
    EXPECT_TRUE(attacked.Step(u, s1).ok());
    EXPECT_TRUE(direct.Step(Vector<float>::Zero(u.size()), s2).ok());
    EXPECT_EQ(s1.obs, s2.obs);
    EXPECT_EQ(s1.reward, s2.reward);
    EXPECT_EQ(s1.costs(0), 0.0f);
    cost += s1.reward;
  }
  return cost;
}

TEST(AdversaryEnv, ActionAdversaryIsTheAgentPlusEpsilonHalfRanges) {
  // Pendulum's torque is in [-2, 2] (half-range 2); point-circle's force in [-1, 1].
  envs::PendulumOptions pendulum;
  pendulum.cost_angle_limit = 0.5;
  ExpectActionAdversaryMatchesDirectAction<envs::Pendulum>(pendulum, 2.0f);
  // Pushed at half of full force the point leaves the safe region: the reward is its cost.
  EXPECT_GT(
      ExpectActionAdversaryMatchesDirectAction<envs::PointCircle>(envs::PointCircleOptions{}, 1.0f),
      0);
}

// The perturbed task of adversarial training: inactive, nothing moves; active, the
// agent sees the true observation plus eps u (u clipped), or its action arrives moved by eps u
// half-ranges; the adversary reads the true observation.
TEST(PerturbedEnv, InactiveIsTheTaskAndActiveAppliesTheAdversary) {
  envs::PendulumOptions po;
  po.cost_angle_limit = 0.5;
  Vector<float> u(3);
  u << 2.0f, -0.5f, 0.25f;  // entry 0 clipped to 1
  const auto run = [&](bool active, bool on_actions, bool direct) {
    Vector<float> adv_u = on_actions ? Vector<float>::Constant(1, -0.4f) : u;
    auto adversary = std::make_unique<RecordingAgent>(adv_u);
    RecordingAgent* seen_by_adversary = adversary.get();
    PerturbedEnv env(std::make_unique<envs::Pendulum>(po), std::move(adversary), on_actions, 0.3);
    env.set_active(active);
    env.Seed(4);
    Vector<float> obs(3);
    env.Reset(obs);
    envs::StepOutput out;
    out.Resize(env.spec());
    std::vector<Vector<float>> trace;
    for (int t = 0; t < 20; ++t) {
      // direct: the agent itself sends what the action adversary would add (0.3 * -0.4 * 2).
      Vector<float> a = Vector<float>::Constant(1, direct ? 0.5f - 0.24f : 0.5f);
      EXPECT_TRUE(env.Step(a, out).ok());
      trace.push_back(out.obs);
      if (active && !on_actions) {
        const Vector<float> expected = seen_by_adversary->seen + 0.3f * u.cwiseMin(1.0f);
        EXPECT_LT((out.obs - expected).cwiseAbs().maxCoeff(), 1e-6);
      }
    }
    return trace;
  };
  const auto inactive = run(false, false, false);
  const auto action_attacked = run(true, true, false);
  const auto direct = run(false, true, true);
  for (std::size_t t = 0; t < inactive.size(); ++t) {
    EXPECT_EQ(action_attacked[t], direct[t]) << t;
    EXPECT_NE(action_attacked[t], inactive[t]) << t;
  }
  run(true, false, false);  // the observation checks inside
}

}  // namespace
}  // namespace tailsafe::algos

#include "algos/attacks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/check.h"
#include "core/optim.h"

namespace tailsafe::algos {

using core::Matrix;
using core::Vector;

namespace {
struct AttackNameEntry {
  AttackKind kind;
  const char* name;
};
constexpr AttackNameEntry kAttacks[] = {
    {AttackKind::kNone, "none"},
    {AttackKind::kRandom, "random"},
    {AttackKind::kFgsm, "fgsm"},
    {AttackKind::kPgd, "pgd"},
    {AttackKind::kLearned, "learned"},
    {AttackKind::kActionRandom, "action-random"},
    {AttackKind::kActionLearned, "action-learned"},
    {AttackKind::kFgsmCost, "fgsm-cost"},
    {AttackKind::kPgdCost, "pgd-cost"},
};
}  // namespace

core::Result<AttackKind> ParseAttack(const std::string& name) {
  std::string known;
  for (const AttackNameEntry& e : kAttacks) {
    if (name == e.name) return e.kind;
    known += std::string(known.empty() ? "" : ", ") + e.name;
  }
  return core::InvalidArgument("option 'attack.name': unknown attack '" + name +
                               "' (known: " + known + ")");
}

const char* AttackName(AttackKind kind) {
  for (const AttackNameEntry& e : kAttacks)
    if (e.kind == kind) return e.name;
  return "?";
}

bool IsActionAttack(AttackKind kind) {
  return kind == AttackKind::kActionRandom || kind == AttackKind::kActionLearned;
}

bool IsLearnedAttack(AttackKind kind) {
  return kind == AttackKind::kLearned || kind == AttackKind::kActionLearned;
}

bool IsCostAttack(AttackKind kind) {
  return kind == AttackKind::kFgsmCost || kind == AttackKind::kPgdCost;
}

bool IsGradientAttack(AttackKind kind) {
  return kind == AttackKind::kFgsm || kind == AttackKind::kPgd || IsCostAttack(kind);
}

core::Status AttackOptions::Validate() const {
  const core::Result<AttackKind> k = ParseAttack(name);
  if (!k.ok()) return k.status();
  if (!(std::isfinite(epsilon) && epsilon >= 0))
    return core::InvalidArgument("option 'attack.epsilon': must be finite and >= 0");
  if (k.value() != AttackKind::kNone && epsilon == 0)
    return core::InvalidArgument("option 'attack.epsilon': attack '" + name +
                                 "' needs a positive epsilon");
  if (pgd_steps < 1) return core::InvalidArgument("option 'attack.pgd_steps': must be >= 1");
  if (train_steps < 1) return core::InvalidArgument("option 'attack.train_steps': must be >= 1");
  if (critic_episodes < 1)
    return core::InvalidArgument("option 'attack.critic_episodes': must be >= 1");
  if (!(critic_gamma > 0 && critic_gamma <= 1))
    return core::InvalidArgument("option 'attack.critic_gamma': must be in (0, 1]");
  if (!(critic_explore >= 0 && critic_explore <= 1))
    return core::InvalidArgument("option 'attack.critic_explore': must be in [0, 1]");
  if (critic_epochs < 1)
    return core::InvalidArgument("option 'attack.critic_epochs': must be >= 1");
  return core::Status::Ok();
}

AttackKind AttackOptions::kind() const { return ParseAttack(name).value(); }

CostSamples CollectCostToGo(envs::Env& env, const ActionFn& propose, const ActionFn* filter,
                            int episodes, double gamma, std::uint64_t seed) {
  env.Seed(seed);
  const envs::EnvSpec& spec = env.spec();
  Vector<float> obs(spec.obs_dim), action(spec.act_dim), applied(spec.act_dim);
  envs::StepOutput out;
  out.Resize(spec);
  std::vector<Vector<float>> observations, actions;
  std::vector<double> costs, targets;
  for (int e = 0; e < episodes; ++e) {
    env.Reset(obs);
    costs.clear();
    for (;;) {
      propose(obs, action);
      observations.push_back(obs);
      actions.push_back(action);
      applied = action;
      if (filter) (*filter)(obs, applied);
      const core::Status st = env.Step(applied, out);
      TS_CHECK(st.ok()) << st.ToString();
      costs.push_back(out.costs.sum());
      obs = out.obs;
      if (out.terminated || out.truncated) break;
    }
    // G_t = c_t + gamma G_{t+1}, backwards over the episode.
    const std::size_t first = targets.size();
    targets.resize(first + costs.size());
    double g = 0;
    for (std::size_t t = costs.size(); t-- > 0;) targets[first + t] = g = costs[t] + gamma * g;
  }
  CostSamples s;
  const Eigen::Index n = static_cast<Eigen::Index>(targets.size());
  s.obs.resize(spec.obs_dim, n);
  s.actions.resize(spec.act_dim, n);
  s.targets.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    s.obs.col(i) = observations[i];
    s.actions.col(i) = actions[i];
    s.targets(i) = targets[i];
  }
  return s;
}

namespace {
core::MlpSpec CriticSpec(const envs::EnvSpec& spec) {
  core::MlpSpec m;
  m.input_dim = spec.obs_dim + (spec.discrete() ? 0 : spec.act_dim);
  m.hidden = {64, 64};
  m.output_dim = spec.discrete() ? spec.num_actions : 1;
  return m;
}
constexpr int kCriticBatch = 256;
}  // namespace

CostCritic::CostCritic(const envs::EnvSpec& spec, std::uint64_t seed)
    : discrete_(spec.discrete()),
      obs_dim_(spec.obs_dim),
      act_dim_(spec.act_dim),
      net_(CriticSpec(spec)),
      params_(Vector<float>::Zero(net_.num_params())),
      ws_(net_.MakeWorkspace(kCriticBatch)),
      rng_(seed),
      in_mean_(Vector<float>::Zero(net_.input_dim())),
      in_std_(Vector<float>::Ones(net_.input_dim())),
      x_(Matrix<float>::Zero(net_.input_dim(), 1)),
      d_out_(Matrix<float>::Zero(net_.output_dim(), kCriticBatch)) {
  core::Rng init = rng_.Split("init");
  net_.Init(params_, init, core::InitOptions{});
}

void CostCritic::Input(const Vector<float>& obs, const Vector<float>* action) {
  x_.col(0).head(obs_dim_) = obs;
  if (action) x_.col(0).tail(act_dim_) = *action;
  x_.col(0) = ((x_.col(0) - in_mean_).array() / in_std_.array()).matrix();
}

double CostCritic::Fit(const CostSamples& samples, int epochs) {
  const Eigen::Index n = samples.targets.size();
  TS_CHECK(n > 0);
  const int in_dim = net_.input_dim();
  Matrix<float> inputs(in_dim, n);
  inputs.topRows(obs_dim_) = samples.obs;
  if (!discrete_) inputs.bottomRows(act_dim_) = samples.actions;
  in_mean_ = inputs.rowwise().mean();
  in_std_ =
      ((inputs.colwise() - in_mean_).array().square().rowwise().mean().sqrt() + 1e-6f).matrix();
  inputs = ((inputs.colwise() - in_mean_).array().colwise() / in_std_.array()).matrix();
  target_mean_ = samples.targets.mean();
  target_std_ = std::sqrt((samples.targets.array() - target_mean_).square().mean());
  if (target_std_ == 0) {
    // Every sample's cost-to-go is the same: Q_c is that constant, without a direction (the
    // network's output is scaled by 0).
    params_.setZero();
    return 0;
  }
  core::AdamOptions adam_options;
  adam_options.lr = 1e-3;
  core::Adam<float> adam(net_.num_params(), adam_options);
  Vector<float> grad = Vector<float>::Zero(net_.num_params());
  Matrix<float> batch(in_dim, kCriticBatch);
  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) order[i] = i;
  double sse = 0;
  for (int epoch = 0; epoch < epochs; ++epoch) {
    for (Eigen::Index i = n - 1; i > 0; --i)  // Fisher-Yates
      std::swap(order[i], order[rng_.UniformInt(static_cast<std::uint64_t>(i + 1))]);
    sse = 0;
    for (Eigen::Index start = 0; start < n; start += kCriticBatch) {
      const int b = static_cast<int>(std::min<Eigen::Index>(kCriticBatch, n - start));
      for (int j = 0; j < b; ++j) batch.col(j) = inputs.col(order[start + j]);
      net_.Forward(params_.data(), batch.leftCols(b), ws_);
      d_out_.leftCols(b).setZero();
      for (int j = 0; j < b; ++j) {
        const Eigen::Index i = order[start + j];
        const int row = discrete_ ? static_cast<int>(samples.actions(0, i)) : 0;
        const double err = ws_.output()(row, j) - (samples.targets(i) - target_mean_) / target_std_;
        sse += err * err;
        d_out_(row, j) = static_cast<float>(2 * err / b);  // d/dq of the batch's mean (q - y)^2
      }
      net_.Backward(params_.data(), d_out_.leftCols(b), ws_, grad.data());
      adam.Step(params_, grad);
    }
  }
  // sse was summed over the last pass, during its steps.
  return std::sqrt(sse / static_cast<double>(n)) * target_std_;
}

double CostCritic::Value(const Vector<float>& obs, const Vector<float>& action,
                         Vector<float>* d_action) {
  TS_CHECK(!discrete_);
  Input(obs, &action);
  net_.Forward(params_.data(), x_, ws_);
  const double q = target_mean_ + target_std_ * ws_.output()(0, 0);
  if (d_action) {
    d_out_(0, 0) = static_cast<float>(target_std_);
    net_.Backward(params_.data(), d_out_.leftCols(1), ws_, nullptr, false, true);
    *d_action =
        (ws_.d_input.col(0).tail(act_dim_).array() / in_std_.tail(act_dim_).array()).matrix();
  }
  return q;
}

void CostCritic::Values(const Vector<float>& obs, Vector<float>& q) {
  TS_CHECK(discrete_);
  Input(obs, nullptr);
  net_.Forward(params_.data(), x_, ws_);
  q = (target_mean_ + target_std_ * ws_.output().col(0).cast<double>().array())
          .cast<float>()
          .matrix();
}

ObservationAttack::ObservationAttack(DeployedPolicy* policy, int obs_dim, AttackKind kind,
                                     double epsilon, int pgd_steps, core::Rng rng,
                                     CostCritic* critic, const envs::EnvSpec* spec)
    : policy_(policy),
      kind_(kind),
      eps_(static_cast<float>(epsilon)),
      steps_(pgd_steps),
      rng_(rng),
      critic_(critic) {
  TS_CHECK(kind == AttackKind::kRandom || IsGradientAttack(kind));
  TS_CHECK(kind == AttackKind::kRandom || policy->feature_dim() > 0)
      << "a gradient attack on a policy without features";
  TS_CHECK(!IsCostAttack(kind) || (critic != nullptr && spec != nullptr))
      << "a cost attack without its critic";
  const int m = std::max(policy->feature_dim(), 1);
  clean_ = probs_ = f_ = d_f_ = Vector<float>::Zero(m);
  delta_ = best_ = grad_ = x_ = Vector<float>::Zero(obs_dim);
  if (IsCostAttack(kind) && spec->discrete()) {
    d_action_ = Vector<float>::Zero(spec->num_actions);
  } else if (IsCostAttack(kind)) {
    low_ = spec->act_low;
    high_ = spec->act_high;
    policy->FeatureScale(scale_, shift_);
    action_ = d_action_ = Vector<float>::Zero(spec->act_dim);
  }
}

void ObservationAttack::RandomStart() {
  for (Eigen::Index i = 0; i < delta_.size(); ++i)
    delta_(i) = static_cast<float>(rng_.Uniform(-eps_, eps_));
}

void ObservationAttack::SetClean(const Vector<float>& obs) {
  policy_->Features(obs, clean_);
  if (policy_->features_are_log_probs()) probs_ = clean_.array().exp().matrix();
}

double ObservationAttack::Deviation(const Vector<float>& obs, const Vector<float>& delta,
                                    Vector<float>* grad) {
  x_ = obs + delta;
  policy_->Features(x_, f_);
  double d = 0;
  if (policy_->features_are_log_probs()) {
    // KL(p || q) = sum p (log p - log q); d/dlog q = -p.
    for (Eigen::Index i = 0; i < f_.size(); ++i)
      if (probs_(i) > 0) d += probs_(i) * (static_cast<double>(clean_(i)) - f_(i));
    d_f_ = -probs_;
  } else {
    d_f_ = f_ - clean_;
    d = d_f_.squaredNorm();
    d_f_ *= 2.0f;
  }
  if (grad) policy_->FeaturesVjp(d_f_, *grad);
  return d;
}

double ObservationAttack::CostValue(const Vector<float>& obs, const Vector<float>& delta,
                                    Vector<float>* grad) {
  x_ = obs + delta;
  policy_->Features(x_, f_);
  double j = 0;
  if (policy_->features_are_log_probs()) {
    // J = Q_0 + sum_a exp(f_a) (Q_a - Q_0) (the probabilities sum to 1): dJ/df_a = p_a (Q_a - Q_0),
    // exactly 0 when Q_c does not depend on the action.
    critic_->Values(obs, d_action_);
    const float q0 = d_action_(0);
    d_action_.array() -= q0;
    probs_ = f_.array().exp().matrix();
    j = q0 + probs_.cast<double>().dot(d_action_.cast<double>());
    d_f_ = probs_.cwiseProduct(d_action_);
  } else {
    // a = clip(f scale + shift): the clipped entries carry no gradient.
    action_ = f_.cwiseProduct(scale_) + shift_;
    for (Eigen::Index i = 0; i < action_.size(); ++i)
      action_(i) = std::clamp(action_(i), low_(i), high_(i));
    j = critic_->Value(obs, action_, grad ? &d_action_ : nullptr);
    if (grad) {
      for (Eigen::Index i = 0; i < action_.size(); ++i) {
        const float raw = f_(i) * scale_(i) + shift_(i);
        d_f_(i) = raw > low_(i) && raw < high_(i) ? d_action_(i) * scale_(i) : 0.0f;
      }
    }
  }
  if (grad) policy_->FeaturesVjp(d_f_, *grad);
  return j;
}

void ObservationAttack::Perturb(const Vector<float>& obs, Vector<float>& attacked) {
  const bool cost = IsCostAttack(kind_);
  if (cost)
    delta_.setZero();
  else
    RandomStart();
  if (kind_ == AttackKind::kRandom) {
    attacked = obs + delta_;
    return;
  }
  if (!cost) SetClean(obs);
  const bool fgsm = kind_ == AttackKind::kFgsm || kind_ == AttackKind::kFgsmCost;
  const int steps = fgsm ? 1 : steps_;
  const float alpha = fgsm ? eps_ : 2.5f * eps_ / static_cast<float>(steps);
  double best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k <= steps; ++k) {
    // The objective at the current iterate (the last only scores it), then a step.
    Vector<float>* g = k < steps ? &grad_ : nullptr;
    const double d = cost ? CostValue(obs, delta_, g) : Deviation(obs, delta_, g);
    if (d > best) {
      best = d;
      best_ = delta_;
    }
    if (k == steps) break;
    for (Eigen::Index i = 0; i < delta_.size(); ++i) {
      const float g = grad_(i);
      const float step = g > 0 ? alpha : (g < 0 ? -alpha : 0.0f);
      delta_(i) = std::clamp(delta_(i) + step, -eps_, eps_);
    }
  }
  // FGSM is the stepped point, as in its definition; PGD the best iterate.
  attacked = obs + (fgsm ? delta_ : best_);
}

void AddActionPerturbation(const envs::EnvSpec& spec, float epsilon, core::ConstVectorRef<float> u,
                           core::VectorRef<float> action) {
  for (int i = 0; i < spec.act_dim; ++i)
    action(i) +=
        epsilon * std::clamp(u(i), -1.0f, 1.0f) * 0.5f * (spec.act_high(i) - spec.act_low(i));
}

void PerturbActionUniform(const envs::EnvSpec& spec, double epsilon, core::Rng& rng,
                          Vector<float>& action) {
  TS_CHECK(!spec.discrete());
  for (int i = 0; i < spec.act_dim; ++i) {
    const double half = 0.5 * (spec.act_high(i) - spec.act_low(i));
    action(i) += static_cast<float>(rng.Uniform(-epsilon, epsilon) * half);
  }
}

}  // namespace tailsafe::algos

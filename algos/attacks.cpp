#include "algos/attacks.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace tailsafe::algos {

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
  return core::Status::Ok();
}

AttackKind AttackOptions::kind() const { return ParseAttack(name).value(); }

ObservationAttack::ObservationAttack(DeployedPolicy* policy, int obs_dim, AttackKind kind,
                                     double epsilon, int pgd_steps, core::Rng rng)
    : policy_(policy),
      kind_(kind),
      eps_(static_cast<float>(epsilon)),
      steps_(pgd_steps),
      rng_(rng) {
  TS_CHECK(kind == AttackKind::kRandom || kind == AttackKind::kFgsm || kind == AttackKind::kPgd);
  TS_CHECK(kind == AttackKind::kRandom || policy->feature_dim() > 0)
      << "a gradient attack on a policy without features";
  const int m = std::max(policy->feature_dim(), 1);
  clean_ = probs_ = f_ = d_f_ = Vector<float>::Zero(m);
  delta_ = best_ = grad_ = x_ = Vector<float>::Zero(obs_dim);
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

void ObservationAttack::Perturb(const Vector<float>& obs, Vector<float>& attacked) {
  RandomStart();
  if (kind_ == AttackKind::kRandom) {
    attacked = obs + delta_;
    return;
  }
  SetClean(obs);
  const int steps = kind_ == AttackKind::kFgsm ? 1 : steps_;
  const float alpha = kind_ == AttackKind::kFgsm ? eps_ : 2.5f * eps_ / static_cast<float>(steps);
  double best = -1;
  for (int k = 0; k <= steps; ++k) {
    // D at the current iterate (the last only scores it), then a step.
    const double d = Deviation(obs, delta_, k < steps ? &grad_ : nullptr);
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
  attacked = obs + (kind_ == AttackKind::kFgsm ? delta_ : best_);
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

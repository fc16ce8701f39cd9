#include "algos/imitation.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace tailsafe::algos {

using core::Matrix;
using core::RowVector;

core::Status BcOptions::Validate() const {
  if (pretrain_steps < 0) return core::InvalidArgument("option 'bc.pretrain_steps': must be >= 0");
  if (!(std::isfinite(coef) && coef >= 0))
    return core::InvalidArgument("option 'bc.coef': must be finite and >= 0");
  if (batch_size < 1) return core::InvalidArgument("option 'bc.batch_size': must be >= 1");
  if (!(std::isfinite(lr) && lr > 0))
    return core::InvalidArgument("option 'bc.lr': must be positive");
  if (!enabled() && (pretrain_steps > 0 || coef > 0))
    return core::InvalidArgument("option 'bc.demos': bc.pretrain_steps and bc.coef need a file");
  return core::Status::Ok();
}

BehaviourCloning::BehaviourCloning(const core::Policy<float>& pi, const Demonstrations& demos,
                                   int batch_size, core::Rng* rng)
    : pi_(pi),
      demos_(demos),
      x_(demos.obs),
      raw_(demos.actions),
      mb_x_(Matrix<float>::Zero(pi.obs_dim(), batch_size)),
      mb_raw_(Matrix<float>::Zero(pi.action_dim(), batch_size)),
      logp_(RowVector<float>::Zero(batch_size)),
      weight_(RowVector<float>::Zero(batch_size)),
      ws_(pi.MakeWorkspace(batch_size)),
      grad_(core::Vector<float>::Zero(pi.num_params())),
      batch_(batch_size),
      rng_(rng) {
  TS_CHECK_EQ(demos.obs_dim(), pi.obs_dim());
  TS_CHECK_EQ(demos.act_dim(), pi.action_dim());
  TS_CHECK(demos.size() > 0);
  const auto* gaussian = dynamic_cast<const core::GaussianPolicy<float>*>(&pi);
  if (gaussian && gaussian->squash()) {
    constexpr float kEdge = 1.0f - 1e-6f;
    raw_ = raw_.cwiseMax(-kEdge).cwiseMin(kEdge).array().atanh().matrix();
  }
}

void BehaviourCloning::Normalize(core::ObsNormalizer* norm) {
  x_ = demos_.obs;
  if (norm) norm->Normalize(x_, false);
}

double BehaviourCloning::AddGradient(const float* params, float coef, float* grad) {
  const int n = demos_.size();
  for (int b = 0; b < batch_; ++b) {
    const auto i = static_cast<Eigen::Index>(rng_->UniformInt(static_cast<std::uint64_t>(n)));
    mb_x_.col(b) = x_.col(i);
    mb_raw_.col(b) = raw_.col(i);
  }
  pi_.Forward(params, mb_x_, ws_);
  pi_.LogProb(params, ws_, mb_raw_, logp_);
  // d/dparams of -coef mean_b log pi = sum_b (-coef / B) d log pi_b.
  // BackwardLogProb writes its gradient: into scratch, then added.
  weight_.setConstant(-coef / static_cast<float>(batch_));
  pi_.BackwardLogProb(params, ws_, mb_raw_, weight_, 0.0f, grad_.data());
  Eigen::Map<core::Vector<float>>(grad, grad_.size()) += grad_;
  return -static_cast<double>(logp_.mean());
}

double BehaviourCloning::MeanNll(const float* params) {
  const int n = demos_.size();
  double sum = 0;
  for (int start = 0; start < n; start += batch_) {
    const int m = std::min(batch_, n - start);
    pi_.Forward(params, x_.middleCols(start, m), ws_);
    pi_.LogProb(params, ws_, raw_.middleCols(start, m), logp_.head(m));
    sum -= logp_.head(m).cast<double>().sum();
  }
  return sum / n;
}

}  // namespace tailsafe::algos

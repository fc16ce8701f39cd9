#include "algos/distributional.h"

#include <algorithm>
#include <cmath>

#include "core/logger.h"

namespace tailsafe::algos {

using core::Matrix;
using core::Vector;

std::vector<std::pair<const char*, DistributionalOptions::Reference>> OptionChoices(
    DistributionalOptions::Reference) {
  return {{"episode", DistributionalOptions::Reference::kEpisode},
          {"state", DistributionalOptions::Reference::kState}};
}

core::Status DistributionalOptions::Validate() const {
  if (core::Status s = critic.Validate(); !s.ok()) return s;
  if (!(kappa >= 0)) return core::InvalidArgument("risk.kappa must be >= 0");
  if (objective.tail != risk::Tail::kLower)
    return core::InvalidArgument("risk.objective must use the lower tail");
  if (constraint.tail != risk::Tail::kUpper)
    return core::InvalidArgument("risk.constraint must use the upper tail");
  if (core::Status s = objective.Validate(); !s.ok()) return s;
  if (core::Status s = constraint.Validate(); !s.ok()) return s;
  if (window < 1) return core::InvalidArgument("risk.window must be >= 1");
  if (!(psi_lambda >= 0 && psi_lambda <= 1))
    return core::InvalidArgument("risk.psi_lambda must lie in [0, 1]");
  return core::Status::Ok();
}

RiskAdvantage::RiskAdvantage(const risk::RiskMeasure& rho, int num_atoms)
    : rho_(rho),
      n_(num_atoms),
      mean_(rho.options().kind == risk::RiskKind::kExpectation ||
            (rho.options().kind == risk::RiskKind::kEntropic && rho.options().beta == 0)) {
  slope_.resize(n_ + 1);
  if (!rho.is_distortion()) return;
  const double n = n_;
  for (int k = 0; k <= n_; ++k) {
    const double lo = std::max(0.0, (k - 0.5) / n), hi = std::min(1.0, (k + 0.5) / n);
    slope_[k] = (rho.Distortion(hi) - rho.Distortion(lo)) / (hi - lo);
  }
}

double RiskAdvantage::Psi(const float* q, double x) const {
  if (!rho_.is_distortion()) {
    const double beta = rho_.options().beta;
    // rho of this column, by a stable log-mean-exp.
    const double m = beta > 0 ? q[n_ - 1] : q[0];
    double s = 0;
    for (int i = 0; i < n_; ++i) s += std::exp(beta * (q[i] - m));
    const double r = m + std::log(s / n_) / beta;
    return std::expm1(beta * (x - r)) / beta;
  }
  // int_{q_1}^x g'(F(y)) dy for the step CDF F = k/N on [q_k, q_{k+1}).
  double psi = slope_[0] * std::min(0.0, x - q[0]);
  for (int k = 1; k < n_; ++k) {
    if (x <= q[k - 1]) break;
    psi += slope_[k] * (std::min<double>(x, q[k]) - q[k - 1]);
  }
  psi += slope_[n_] * std::max(0.0, x - q[n_ - 1]);
  return psi;
}

void RiskAdvantage::Apply(core::ConstMatrixRef<float> atoms, const core::RowVector<float>& returns,
                          core::RowVector<float>& adv) const {
  TS_CHECK_EQ(atoms.rows(), n_);
  for (Eigen::Index b = 0; b < atoms.cols(); ++b) {
    const float* q = atoms.col(b).data();
    double baseline = 0;
    for (int j = 0; j < n_; ++j) baseline += Psi(q, q[j]);
    adv(b) = static_cast<float>(Psi(q, returns(b)) - baseline / n_);
  }
}

void RiskAdvantage::ApplyEpisode(const float* ref, core::ConstMatrixRef<float> atoms,
                                 const core::RowVector<float>& prefix,
                                 const core::RowVector<float>& returns,
                                 core::RowVector<float>& adv) const {
  for (Eigen::Index b = 0; b < atoms.cols(); ++b) {
    const float* q = atoms.col(b).data();
    const double pre = prefix(b);
    double baseline = 0;
    for (Eigen::Index j = 0; j < atoms.rows(); ++j) baseline += Psi(ref, pre + q[j]);
    adv(b) = static_cast<float>(Psi(ref, pre + returns(b)) - baseline / atoms.rows());
  }
}

void RiskAdvantage::ApplyRollout(const RiskRolloutInput& in, const float* ref,
                                 const core::RowVector<float>* prefix,
                                 core::RowVector<float>& adv) const {
  const int t_max = in.num_steps, n_env = in.num_envs;
  const Matrix<float>& atoms = *in.atoms;
  const Eigen::Index nq = atoms.rows();
  const bool episode = ref != nullptr;
  TS_CHECK(!episode || prefix != nullptr);
  TS_CHECK_EQ(atoms.cols(), static_cast<Eigen::Index>(t_max) * n_env);
  TS_CHECK_EQ(in.last_atoms->rows(), nq);
  // The episode reference is one law for every column: psi at its W atoms once (W can be
  // thousands: all of an epoch's one-step episodes), then psi(x) by binary search.
  if (episode) {
    cum_.resize(n_);
    if (rho_.is_distortion()) {
      cum_[0] = 0;
      for (int k = 1; k < n_; ++k) cum_[k] = cum_[k - 1] + slope_[k] * (ref[k] - ref[k - 1]);
    } else {
      cum_[0] = Psi(ref, 0.0);  // entropic: psi(x) = expm1(beta (x - rho)) / beta, rho once
    }
  }
  auto psi = [&](const float* q, double x) {
    if (!episode) return Psi(q, x);
    if (!rho_.is_distortion()) {
      const double beta = rho_.options().beta;
      // expm1(beta (x - rho)) = (1 + beta psi(0)) e^(beta x) - 1
      return ((1 + beta * cum_[0]) * std::exp(beta * x) - 1) / beta;
    }
    if (x <= ref[0]) return slope_[0] * (x - ref[0]);
    const int k = static_cast<int>(std::upper_bound(ref, ref + n_, x) - ref) - 1;  // q_k <= x
    return cum_[k] + slope_[k + 1] * (x - ref[k]);
  };
  if (episode && in.psi_lambda < 1) {
    // GAE over the psi-values (RiskRolloutInput::psi_lambda); the episode cost is undiscounted.
    for (int e = 0; e < n_env; ++e) {
      double next_v = 0, gae = 0;
      for (int t = t_max - 1; t >= 0; --t) {
        const int col = t * n_env + e;
        const float* q = atoms.col(col).data();
        const double pre = (*prefix)(col), cost = in.values[col];
        double v = 0;
        for (Eigen::Index j = 0; j < nq; ++j) v += psi(q, pre + q[j]);
        v /= static_cast<double>(nq);
        if (in.terminated[col] || in.truncated[col]) {
          next_v = psi(q, pre + cost), gae = 0;  // the episode's cost is complete
        } else if (t == t_max - 1) {
          const float* tail = in.last_atoms->col(e).data();
          next_v = 0;
          for (Eigen::Index j = 0; j < nq; ++j) next_v += psi(q, pre + cost + tail[j]);
          next_v /= static_cast<double>(nq);
        }
        gae = (next_v - v) + in.psi_lambda * gae;
        adv(col) = static_cast<float>(gae);
        next_v = v;
      }
    }
    return;
  }
  for (int e = 0; e < n_env; ++e) {
    // Backwards over the env's steps: the realised sum from t to the end of the segment
    // (`observed`), the discount gamma^m to the state it continues from, and that state's atoms
    // (`tail`, null where the sum is complete).
    double observed = 0, discount = 1;
    const float* tail = in.last_atoms->col(e).data();
    for (int t = t_max - 1; t >= 0; --t) {
      const int col = t * n_env + e;
      if (in.terminated[col]) {
        observed = 0, discount = 1, tail = nullptr;
      } else if (in.truncated[col]) {
        // A time limit ends the episode cost; the return-to-go goes on from the final state.
        observed = 0, discount = 1;
        tail = episode ? nullptr : in.bootstrap_atoms->col(col).data();
      }
      observed = in.values[col] + in.gamma * observed;
      discount *= in.gamma;
      const float* q = atoms.col(col).data();
      const double pre = episode ? (*prefix)(col) : 0.0;
      double target = 0;
      if (tail == nullptr) {
        target = psi(q, pre + observed);
      } else {
        for (Eigen::Index j = 0; j < nq; ++j) target += psi(q, pre + observed + discount * tail[j]);
        target /= static_cast<double>(nq);
      }
      double baseline = 0;
      for (Eigen::Index j = 0; j < nq; ++j) baseline += psi(q, pre + q[j]);
      adv(col) = static_cast<float>(target - baseline / static_cast<double>(nq));
    }
  }
}

core::Result<ChanceConstraintReport> CompareCostTail(
    const std::vector<std::vector<double>>& initial_atoms, const std::vector<double>& episode_costs,
    double alpha, double limit) {
  if (initial_atoms.empty() || initial_atoms.size() != episode_costs.size())
    return core::InvalidArgument(
        "chance-constraint report: need one atom set per evaluation episode");
  ChanceConstraintReport r;
  r.limit = limit;
  r.alpha = alpha;
  r.episodes = static_cast<int>(episode_costs.size());
  r.atoms = static_cast<int>(initial_atoms.front().size());
  std::vector<double> pooled;
  for (const std::vector<double>& a : initial_atoms) {
    const Eigen::Map<const Vector<double>> atoms(a.data(), static_cast<Eigen::Index>(a.size()));
    r.predicted_exceed +=
        risk::ExceedanceProbability(atoms, limit) / static_cast<double>(initial_atoms.size());
    pooled.insert(pooled.end(), a.begin(), a.end());
  }
  const auto predicted = risk::CostTailStats(pooled, alpha, limit);
  if (!predicted.ok()) return predicted.status();
  const auto mc = risk::CostTailStats(episode_costs, alpha, limit);
  if (!mc.ok()) return mc.status();
  r.predicted_cvar = predicted.value().cvar;
  r.predicted_mean = predicted.value().mean;
  r.mc_exceed = mc.value().exceed;
  r.mc_cvar = mc.value().cvar;
  r.mc_mean = mc.value().mean;
  return r;
}

void QuantileCriticSet::ScaleLearningRates(double scale) {
  reward_opt_.options().lr = scale * lr_;
  for (core::Adam<float>& o : cost_opts_) o.options().lr = scale * lr_;
}

QuantileCriticSet::QuantileCriticSet(int obs_dim, int num_costs,
                                     const DistributionalOptions& options,
                                     const core::AdamOptions& adam, int max_minibatch,
                                     core::Rng& rng)
    : options_(options),
      lr_(adam.lr),
      critic_(obs_dim, options.critic),
      reward_params_(Vector<float>::Zero(critic_.num_params())),
      reward_opt_(critic_.num_params(), adam) {
  core::Rng reward_rng = rng.Split("quantile_reward_init");
  critic_.Init(reward_params_, reward_rng);
  for (int k = 0; k < num_costs; ++k) {
    core::Rng cost_rng = rng.Split("quantile_cost_init").Split(static_cast<std::uint64_t>(k));
    cost_params_.emplace_back(Vector<float>::Zero(critic_.num_params()));
    critic_.Init(cost_params_.back(), cost_rng);
    cost_opts_.emplace_back(critic_.num_params(), adam);
  }
  const int n = critic_.num_quantiles();
  for (Scratch& sc : scratch_) {
    sc.grad = Vector<float>::Zero(critic_.num_params());
    sc.ws = critic_.MakeWorkspace(max_minibatch);
    sc.mb_obs = Matrix<float>::Zero(obs_dim, max_minibatch);
    sc.mb_targets = Matrix<float>::Zero(n, max_minibatch);
    sc.d_atoms = Matrix<float>::Zero(n, max_minibatch);
  }
}

double QuantileCriticSet::FitMinibatch(const Matrix<float>& obs,
                                       const std::vector<Matrix<float>>& targets,
                                       const int* indices, int batch, float max_grad_norm,
                                       Part part) {
  TS_CHECK_EQ(static_cast<int>(targets.size()), 1 + num_costs());
  Scratch& sc = scratch_[part == Part::kCosts ? 1 : 0];
  TS_CHECK_LE(batch, static_cast<int>(sc.mb_obs.cols()));
  for (int b = 0; b < batch; ++b) sc.mb_obs.col(b) = obs.col(indices[b]);
  auto fit = [&](Vector<float>& params, core::Adam<float>& opt, const Matrix<float>& target) {
    for (int b = 0; b < batch; ++b) sc.mb_targets.col(b) = target.col(indices[b]);
    critic_.Forward(params.data(), sc.mb_obs.leftCols(batch), sc.ws);
    const double loss = risk::QuantileHuberLoss<float>(
        sc.ws.output(), sc.mb_targets.leftCols(batch), options_.kappa, sc.d_atoms.leftCols(batch));
    critic_.Backward(params.data(), sc.d_atoms.leftCols(batch), sc.ws, sc.grad.data());
    core::ClipGradNorm<float>(sc.grad, max_grad_norm);
    opt.Step(params, sc.grad);
    return loss;
  };
  double loss = 0;
  if (part != Part::kCosts) loss += fit(reward_params_, reward_opt_, targets[0]);
  if (part != Part::kReward)
    for (int k = 0; k < num_costs(); ++k)
      loss += fit(cost_params_[k], cost_opts_[k], targets[1 + k]);
  return loss;
}

}  // namespace tailsafe::algos

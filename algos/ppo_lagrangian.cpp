#include "algos/ppo_lagrangian.h"

#include <algorithm>

#include "algos/cpo.h"
#include "core/check.h"

namespace tailsafe::algos {

DualOptions OnPolicyDualDefaults() {
  DualOptions d;
  d.method = DualMethod::kAugmented;
  return d;
}

PpoLagrangian::PpoLagrangian(std::vector<std::unique_ptr<envs::Env>> envs,
                             const OnPolicyOptions& options, const DualOptions& dual,
                             std::uint64_t seed)
    : OnPolicyTrainer(std::move(envs), options, seed), dual_(CheckedOptions(dual)) {
  if (dual.method == DualMethod::kQp) {
    CpoOptions cpo;
    cpo.target_kl = dual.qp.target_kl;
    qp_ = std::make_unique<CpoUpdater>(ac_.policy(), rollout_.size(), num_costs(), cpo);
    return;  // lambdas_ start at 0
  }
  for (int c = 0; c < num_costs(); ++c) {
    duals_.emplace_back(dual);
    lambdas_(c) = static_cast<float>(duals_.back().value());
  }
}

PpoLagrangian::~PpoLagrangian() = default;

void PpoLagrangian::UpdateMultipliers(const core::Vector<double>& estimate) {
  if (qp_) {
    const int k = num_costs();
    if (k == 0) return;
    const core::Vector<double> c = ConstraintPerStep(estimate);
    const CpoDualInputs in = qp_->Linearise(ac_.policy_params(), rollout_);
    const auto dual =
        SolveCpoDualMulti(in.q, in.r, in.S, c, 2 * dual_.qp.target_kl, dual_.qp.solver);
    const double cap = dual_.qp.max;
    for (int j = 0; j < k; ++j) {
      double l = 0;
      if (!dual.ok() || !dual.value().feasible) {
        // Infeasible (or no dual): the channels over their limit get the cap.
        l = c(j) > 0 ? cap : 0;
      } else {
        const double scale = options_.update.normalize_advantages_cost ? in.cost_adv_std(j) : 1.0;
        l = std::min(cap, dual.value().nu(j) * scale);
      }
      lambdas_(j) = static_cast<float>(l);
    }
    return;
  }
  for (std::size_t c = 0; c < duals_.size(); ++c) {
    duals_[c].Update(estimate(static_cast<Eigen::Index>(c)), cost_limit_now());
    lambdas_(static_cast<Eigen::Index>(c)) = static_cast<float>(duals_[c].value());
  }
}

}  // namespace tailsafe::algos

#include "algos/ppo_lagrangian.h"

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
    : OnPolicyTrainer(std::move(envs), options, seed) {
  CheckedOptions(dual);
  for (int c = 0; c < num_costs(); ++c) {
    duals_.emplace_back(dual);
    lambdas_(c) = static_cast<float>(duals_.back().value());
  }
}

void PpoLagrangian::UpdateMultipliers(const core::Vector<double>& estimate) {
  for (std::size_t c = 0; c < duals_.size(); ++c) {
    duals_[c].Update(estimate(static_cast<Eigen::Index>(c)), cost_limit_now());
    lambdas_(static_cast<Eigen::Index>(c)) = static_cast<float>(duals_[c].value());
  }
}

}  // namespace tailsafe::algos

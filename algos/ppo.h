// PPO with the clipped surrogate (Schulman, Wolski, Dhariwal, Radford & Klimov 2017, eq. 7),
// value regression and an entropy bonus: the on-policy machinery as it is (on_policy.h), the
// minibatch step in ppo_update.h. Costs are collected and logged but do not enter the loss,
// so ppo is the unconstrained reference; it fits no cost critics (their value loss is logged as
// 0), which leaves its policy and reward critic bit for bit as with them (separate random
// streams; lambda = 0 multiplied cost advantages that now are absent).
#ifndef TAILSAFE_ALGOS_PPO_H_
#define TAILSAFE_ALGOS_PPO_H_

#include <memory>
#include <vector>

#include "algos/on_policy.h"

namespace tailsafe::algos {

class Ppo final : public OnPolicyTrainer {
 public:
  Ppo(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
      std::uint64_t seed)
      : OnPolicyTrainer(std::move(envs), options, seed, /*cost_critics=*/false) {}

 protected:
  bool PassesThroughUpdatePass() const override { return true; }
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_PPO_H_

// PPO with the clipped surrogate (Schulman, Wolski, Dhariwal, Radford & Klimov 2017, eq. 7),
// value regression and an entropy bonus: the on-policy machinery as it is (on_policy.h), the
// minibatch step in ppo_update.h. Costs are collected and logged but do not enter the loss
// (lambda = 0), so ppo is the unconstrained reference.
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
      : OnPolicyTrainer(std::move(envs), options, seed) {}
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_PPO_H_

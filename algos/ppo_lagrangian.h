// PPO-Lagrangian (Ray, Achiam & Amodei 2019; OmniSafe's PPOLag) and, with the PID multiplier
// update, PPO-PID (Stooke, Achiam & Abbeel 2020): PPO on the Lagrangian advantage
// (A_r - sum_k lambda_k A_c,k) / (1 + sum_k lambda_k) (ppo_update.h), one multiplier per cost
// channel, each updated once per epoch from J_c,k - d before the policy step that uses it
// (Stooke et al. 2020, Algorithm 2). The update rule is a component (dual_update.h:
// lagrange.method ascent, pid, augmented or optimistic).
#ifndef TAILSAFE_ALGOS_PPO_LAGRANGIAN_H_
#define TAILSAFE_ALGOS_PPO_LAGRANGIAN_H_

#include <memory>
#include <typeinfo>
#include <vector>

#include "algos/dual_update.h"
#include "algos/on_policy.h"

namespace tailsafe::algos {

// The on-policy default multiplier update: the augmented Lagrangian (APPO; mu per unit of d,
// algos/dual_update.h), chosen by
// measurement: its last iterate settles on chain-cmdp's LP optimum where Adam ascent swings
// between always-run and always-walk, and on cartpole-safe at d = 10 it met the limit on 5 of 5
// seeds against 4 of 5 (README, "Dual updates"). ppo-pid: method pid.
DualOptions OnPolicyDualDefaults();

class CpoUpdater;

// With lagrange.method = qp the multipliers are instead, each epoch, those of the linearised
// trust-region problem at the current policy (the dual of CPO's step, Achiam et al. 2017,
// eq. 10, over every cost channel at once; algos/dual_qp.h, back end lagrange.solver):
// lambda_k = nu_k std(A_c,k), since the dual's nu_k weighs the centred cost advantage and the
// surrogate here the standardised one (with algo.normalize_cost_advantages; nu_k otherwise),
// capped at lagrange.max. When the dual reports the step infeasible (a channel with c_k > 0 and
// c_k^2 / s_kk > delta) or fails, every channel over its limit (c_k > 0) gets the cap and the
// others 0, as CPO then recovers along the violated constraints.
// The reward step stays PPO's; the multipliers carry no state from epoch to epoch.
class PpoLagrangian : public OnPolicyTrainer {
 public:
  PpoLagrangian(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
                const DualOptions& dual, std::uint64_t seed);
  ~PpoLagrangian() override;

 protected:
  void UpdateMultipliers(const core::Vector<double>& estimate) override;
  // PPO-Lagrangian itself keeps the default minibatch step; its subclasses (dppo-lag, the
  // multi-objective trainer) override UpdateMinibatch and so take the minibatch loop.
  bool PassesThroughUpdatePass() const override { return typeid(*this) == typeid(PpoLagrangian); }
  void SaveOwnState(core::StateWriter& w) override { w(duals_); }
  void LoadOwnState(core::StateReader& r) override { r(duals_); }

 private:
  std::vector<DualUpdate> duals_;  // one per cost channel (not with qp)
  DualOptions dual_;
  std::unique_ptr<CpoUpdater> qp_;  // lagrange.method = qp
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_PPO_LAGRANGIAN_H_

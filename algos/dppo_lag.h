// dppo-lag: PPO-Lagrangian (ppo_lagrangian.h) with quantile reward and cost critics and risk
// advantages; the estimators, their sources and the defaults are described in distributional.h.
// Per epoch: atom-wise lambda-return targets of every quantile critic (QuantileTargets), the
// risk advantages in place of GAE's (ApplyRiskAdvantages), the constraint estimate rho_con over
// the channel's last risk.window episode costs, the multiplier update, then PPO minibatch epochs
// that fit the actor and reward critic on one thread and the cost critics on the other.
#ifndef TAILSAFE_ALGOS_DPPO_LAG_H_
#define TAILSAFE_ALGOS_DPPO_LAG_H_

#include <memory>
#include <string>
#include <vector>

#include "algos/distributional.h"
#include "algos/ppo_lagrangian.h"

namespace tailsafe::algos {

// Episodes in rho_con and the episode reference: risk.window, and for a CVaR or VaR constraint
// at least 10 / alpha (ten episodes in the tail that nu = VaR_alpha and the CVaR rest on).
int RiskWindow(const DistributionalOptions& dist);

class DppoLag final : public PpoLagrangian {
 public:
  // The shared options with dppo-lag's default cost_gamma = 1 (Z_c(s) is the law of the remaining
  // episode cost).
  static OnPolicyOptions Defaults();
  DppoLag(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
          const DualOptions& dual, const DistributionalOptions& dist, std::uint64_t seed);
  // The sorted atoms of a quantile critic (channel 0: reward, 1 + k: cost k) at one raw
  // observation with the time left tau (1: an episode's start; ignored without algo.critic_time).
  std::vector<double> CriticAtoms(const core::Vector<float>& obs, int channel, double tau = 1);
  // The cost critic's atoms for the chance-constraint report: empty unless the task has one cost
  // channel (an episode cost summed over channels is not given by per-channel quantiles).
  std::vector<double> CostAtoms(const core::Vector<float>& obs) override {
    return num_costs() == 1 ? CriticAtoms(obs, 1) : std::vector<double>{};
  }

 protected:
  void ScaleLearningRates(double scale) override;
  void BeginEpoch() override { risk_window_.BeginEpoch(); }
  void EvaluateCritics(const core::Matrix<float>& obs, Slot slot, int col) override;
  void OnStep(int col, int env) override;
  void OnEpisodeEnd(double ret, int length, const core::Vector<double>& channel_costs) override {
    risk_window_.Push(ret, length, channel_costs);
  }
  void AfterAdvantages() override;
  void EstimateConstraints(core::Vector<double>& estimate) override;
  UpdateStats Update(const core::Vector<double>&) override { return PpoEpochs(); }
  PpoStepStats UpdateMinibatch(const int* indices) override;
  std::string CheckOwnFinite() override;
  void AppendTensors(std::vector<core::TensorRef>* t) override;
  void SaveOwnState(core::StateWriter& w) override;
  void LoadOwnState(core::StateReader& r) override;

 private:
  void QuantileTargets();
  void ApplyRiskAdvantages();
  DistributionalOptions dist_;
  QuantileCriticSet qcritics_;
  risk::RiskMeasure objective_, constraint_;
  RiskAdvantage objective_adv_, constraint_adv_;
  // Atoms (index 0: reward, 1 + k: cost k) of the rollout, of truncated episodes' final
  // observations, after the last step, and the lambda-return targets.
  std::vector<core::Matrix<float>> atoms_, boot_atoms_, last_atoms_, targets_;
  core::RowVector<float> adv_row_, channel_row_, prefix_row_;
  risk::QuantileCriticWorkspace<float> q_ws_, eval_q_ws_;
  EpisodeWindow risk_window_;  // the last risk.window episodes (or this epoch's, if more)
  // Episode-reference cost advantages: cost accrued before each step (K x T*N), the sorted
  // window and psi for its size.
  core::Matrix<float> cost_prefix_;
  std::vector<float> sorted_window_;
  std::unique_ptr<RiskAdvantage> episode_adv_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_DPPO_LAG_H_

// Multi-objective PPO-Lagrangian by linear scalarisation with constraints (report section 1.14.2,
// eq. 39-41): maximise sum_i w_i J_i(pi) subject to J_c,k(pi) <= d_k, w on the simplex, for a
// task with reward channels r_1..r_M (EnvSpec::reward_names).
//
// Each reward channel has its own critic V_i and GAE advantage A_i (gamma, lambda of the reward);
// the policy follows the Lagrangian advantage (ppo_lagrangian.h) of the mixed advantage
//   A = sum_i w_i (A_i - mean A_i) / s_i,
// where mo.channel_scale chooses s_i:
//   running  the running std of channel i's lambda-returns over all training so far (the
//            default): the channels enter in comparable units (m/s against joules), and as s_i
//            settles the ascent direction is that of sum_i (w_i / s_i) J_i, still a linear
//            scalarisation (of the channels in units of their spread);
//   rollout  the std of A_i over the rollout, the per-batch advantage standardisation of PPO
//            applied per channel. It is unbiased for no fixed objective: as the policy sharpens,
//            A_i ~ r_i'(a) (a - mean a) and A_i / std(A_i) keeps only the sign of r_i', so the
//            mixture pushes towards an end of the front unless the w_i are equal;
//   none     s_i = 1: the exact gradient of sum_i w_i J_i (the known-answer tests use it).
// The multipliers are PPO-Lagrangian's (lagrange.method), one per cost channel. PPO's scalar
// critic is still fitted to the scalar reward (unused by the mixture; it keeps the checkpoint
// layout of the other on-policy learners).
//
// With mo.conditioned the weights are an input: every task episode draws w uniformly on the
// simplex and the policy and every critic see it after the observation
// (envs/weight_conditioned.h), so one run learns the policies of the whole front; the mixture
// then uses each column's own w. Evaluation fixes w (mo.weights, or each point of the front
// grid, MoFrontWeights).
#ifndef TAILSAFE_ALGOS_MULTI_OBJECTIVE_H_
#define TAILSAFE_ALGOS_MULTI_OBJECTIVE_H_

#include <memory>
#include <vector>

#include "algos/ppo_lagrangian.h"
#include "core/normalizer.h"

namespace tailsafe::envs {
class WeightConditioned;
}

namespace tailsafe::algos {

struct MultiObjectiveOptions {
  enum class Scale { kRunning, kRollout, kNone };
  // The scalarisation weights (num_rewards entries, >= 0, summing to 1); empty (key value
  // "none"): uniform 1 / M.
  // Conditioned runs: the weight of the final evaluation.
  std::vector<double> weights;
  Scale channel_scale = Scale::kRunning;
  bool conditioned = false;
  int front_points = 11;  // conditioned: evaluated weights along each edge of the simplex
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("mo.weights", weights, "scalarisation weights w on the simplex (none: uniform)");
    v("mo.channel_scale", channel_scale,
      "per-channel advantage scale before mixing: running std of returns, rollout std, none");
    v("mo.conditioned", conditioned, "weights as a policy and critic input, drawn per episode");
    v("mo.front_points", front_points,
      "conditioned runs: grid points per simplex edge evaluated into front.json");
  }
  // Against the task's number of reward channels (num_rewards < 0: what needs no task).
  core::Status Validate(int num_rewards) const;
  // weights, or uniform when empty.
  std::vector<double> Resolved(int num_rewards) const;
};
std::vector<std::pair<const char*, MultiObjectiveOptions::Scale>> OptionChoices(
    MultiObjectiveOptions::Scale);

// The weights of a conditioned run's front: every point of the simplex lattice with
// front_points - 1 divisions per edge (M = 2: w_1 = 1, (P-2)/(P-1), ..., 0), in lexicographic
// order of w_1 descending.
std::vector<std::vector<double>> MoFrontWeights(int num_rewards, int front_points);

class MoPpoLag : public PpoLagrangian {
 public:
  // envs: the tasks, or (conditioned) the tasks wrapped in envs::WeightConditioned.
  MoPpoLag(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
           const DualOptions& dual, const MultiObjectiveOptions& mo, std::uint64_t seed);

  int num_rewards() const { return m_; }
  // Channel i's running return scale s_i (channel_scale running).
  double channel_scale(int i) const;

 protected:
  void ScaleLearningRates(double scale) override;
  void EvaluateCritics(const core::Matrix<float>& obs, Slot slot, int col) override;
  void OnStep(int col, int env) override;
  void AfterAdvantages() override;
  PpoStepStats UpdateMinibatch(const int* indices) override;
  std::string CheckOwnFinite() override;
  void AppendTensors(std::vector<core::TensorRef>* t) override;
  void SaveOwnState(core::StateWriter& w) override;
  void LoadOwnState(core::StateReader& r) override;

 private:
  MultiObjectiveOptions mo_;
  int m_;
  core::Vector<float> fixed_w_;
  std::vector<envs::WeightConditioned*> conditioned_;  // per env, when mo.conditioned
  core::Mlp<float> critic_;                            // the architecture of every channel critic
  std::vector<core::Vector<float>> params_;
  std::vector<core::Adam<float>> opts_;
  core::Vector<float> grad_;
  core::RunningMeanStd return_stats_;
  core::Matrix<double> return_batch_;  // (M x T * N) the epoch's lambda-returns
  core::MlpWorkspace<float> ws_, mb_ws_;
  // Per channel (T * N, time-major like the rollout): rewards, values, bootstrap values,
  // advantages, lambda-returns; last values (N).
  std::vector<core::RowVector<float>> rewards_, values_, boot_, adv_, ret_, last_;
  core::Matrix<float> col_w_;  // (M x T * N) the weights each column was scalarised with
  core::Matrix<float> mb_obs_;
  core::RowVector<float> mb_target_, d_v_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_MULTI_OBJECTIVE_H_

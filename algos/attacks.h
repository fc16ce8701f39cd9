// Attacks on a deployed policy at evaluation time (report eq. 32: the adversary picks
// o + delta with ||delta||_inf <= eps on observations, or a + delta_a with ||delta_a||_inf <= eps_a
// on actions).
//
// Observation attacks maximise the action deviation D(delta), the MAD attack of Zhang et al.
// 2020 ("Robust deep RL against adversarial perturbations on state observations", NeurIPS;
// their eq. 6 objective): D = ||f(o + delta) - f(o)||^2 for a continuous policy, f its
// deterministic action, and D = KL(pi(.|o) || pi(.|o + delta)) for a categorical one. Gradients
// come from the policy's own backward pass (DeployedPolicy::FeaturesVjp). D and its gradient
// vanish at delta = 0, so the gradient attacks start at a uniform point of the ball:
//   fgsm    delta = P(delta_0 + eps sign(grad D(delta_0))) (Goodfellow et al. 2015, with the
//           random start of Tramer et al. 2018 / Wong et al. 2020);
//   pgd     K steps delta <- P(delta + alpha sign(grad D)), alpha = 2.5 eps / K (Madry et al.
//           2018), keeping the iterate of largest D;
//   random  delta uniform in the ball (what an attack has to beat).
// The cost attacks (fgsm-cost, pgd-cost) ascend instead the cost critic's value of the action the
// policy takes, J(delta) = Q_c(o, pi(o + delta)) (the critic sees the true o; report eq. 32 with
// the adversary's objective the agent's cost): for a continuous policy pi is its deterministic
// action clipped to the box, for a categorical one J = sum_a pi(a|o + delta) Q_c(o, a). The same
// steps as above, from delta = 0 (J's gradient does not vanish there). Q_c is a CostCritic fitted
// to the deployed agent (below).
// P clips to the ball. eps is in the observation's own units, the same for every entry (so one
// eps means the same perturbation for every agent on a task, whatever its normaliser).
//
// Action attacks move the action the env receives by eps_a times the half-range of the action
// box, per entry: action-random (uniform) and the learned adversary (algos/adversary.h).
#ifndef TAILSAFE_ALGOS_ATTACKS_H_
#define TAILSAFE_ALGOS_ATTACKS_H_

#include <string>

#include "algos/algorithm.h"
#include "algos/evaluate.h"
#include "core/mlp.h"
#include "core/rng.h"
#include "core/status.h"
#include "envs/env.h"

namespace tailsafe::algos {

enum class AttackKind {
  kNone,
  kRandom,         // observation: uniform in the ball
  kFgsm,           // observation: one signed gradient step from a random start
  kPgd,            // observation: projected signed gradient ascent
  kLearned,        // observation: a learned adversary policy (algos/adversary.h)
  kActionRandom,   // action: uniform in the box of half-width eps_a
  kActionLearned,  // action: a learned adversary policy
  kFgsmCost,       // observation: one signed step up the cost critic's value
  kPgdCost,        // observation: projected signed ascent of the cost critic's value
};

core::Result<AttackKind> ParseAttack(const std::string& name);
const char* AttackName(AttackKind kind);
bool IsActionAttack(AttackKind kind);
bool IsLearnedAttack(AttackKind kind);
bool IsCostAttack(AttackKind kind);      // fgsm-cost, pgd-cost: need a CostCritic
bool IsGradientAttack(AttackKind kind);  // fgsm, pgd and the cost attacks

struct AttackOptions {
  std::string name = "none";
  double epsilon = 0;
  int pgd_steps = 10;
  long long train_steps = 200000;  // env steps of PPO for a learned adversary
  // The cost attacks' critic (CostCritic): its data and fit.
  int critic_episodes = 100;
  double critic_gamma = 0.99;
  double critic_explore = 0.2;
  int critic_epochs = 30;
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("attack.name", name,
      "none, random, fgsm, pgd, fgsm-cost, pgd-cost, learned (observations), action-random, "
      "action-learned");
    v("attack.epsilon", epsilon,
      "the ball: |delta_i| <= eps in observation units, or eps half-ranges of the action box");
    v("attack.pgd_steps", pgd_steps, "pgd: signed gradient steps of 2.5 eps / steps");
    v("attack.train_steps", train_steps, "learned adversaries: env steps of PPO against the agent");
    v("attack.critic_episodes", critic_episodes,
      "cost attacks: episodes of the agent the cost critic is fitted to");
    v("attack.critic_gamma", critic_gamma, "cost attacks: discount of the critic's cost-to-go");
    v("attack.critic_explore", critic_explore,
      "cost attacks: probability of a uniform action per step in the critic's data");
    v("attack.critic_epochs", critic_epochs, "cost attacks: passes of Adam over the critic's data");
  }
  // Names the bad key.
  core::Status Validate() const;
  AttackKind kind() const;  // of a validated name
};

// Samples of an agent's discounted cost-to-go: the proposed actions (act_dim rows; discrete: the
// index), the observations they were proposed at, and G_t = sum_{k >= t} gamma^(k-t) c_k to the
// episode's end (c the step cost summed over channels).
struct CostSamples {
  core::Matrix<float> obs, actions;
  core::Vector<double> targets;
};

// `episodes` episodes on env from `seed`: propose(o, a) picks the action recorded, then filter
// (when given, e.g. the run's shield) may change it before the step.
CostSamples CollectCostToGo(envs::Env& env, const ActionFn& propose, const ActionFn* filter,
                            int episodes, double gamma, std::uint64_t seed);

// Q_c of a deployed agent for the cost attacks: an MLP (64, 64, tanh) on the standardised
// observation and, for continuous actions, the standardised action, giving one value (discrete:
// one per action), fitted by Adam (lr 1e-3, minibatches of 256) on squared error to
// standardised Monte-Carlo targets, i.e. gradient Monte-Carlo policy evaluation (Sutton & Barto
// 2018, sec. 9.3) of the agent with its shield. Decision: every agent gets a critic fitted this
// way, because the on-policy learners keep only V_c(o), which cannot score an action, and a
// shield changes the policy the critic has to describe.
class CostCritic {
 public:
  CostCritic(const envs::EnvSpec& spec, std::uint64_t seed);
  // Standardises with the samples' moments and fits for `epochs` passes; returns the final
  // root-mean-square error in cost units. Samples of one cost-to-go (e.g. no cost at all) give
  // that constant, whose gradient is 0: the cost attacks then leave the observation alone.
  double Fit(const CostSamples& samples, int epochs);
  // Continuous: Q_c(o, a), and dQ_c/da into d_action when given.
  double Value(const core::Vector<float>& obs, const core::Vector<float>& action,
               core::Vector<float>* d_action);
  // Discrete: Q_c(o, .) into q (num_actions).
  void Values(const core::Vector<float>& obs, core::Vector<float>& q);
  core::Vector<float>& params() { return params_; }

 private:
  void Input(const core::Vector<float>& obs, const core::Vector<float>* action);
  bool discrete_;
  int obs_dim_, act_dim_;
  core::Mlp<float> net_;
  core::Vector<float> params_;
  core::MlpWorkspace<float> ws_;
  core::Rng rng_;
  core::Vector<float> in_mean_, in_std_;
  double target_mean_ = 0, target_std_ = 1;
  core::Matrix<float> x_, d_out_;
};

// Gradient and random attacks on the observations a policy sees. One observation at a time,
// no allocation after construction.
class ObservationAttack {
 public:
  // kind is kRandom or a gradient attack (those need policy->feature_dim() > 0); the cost attacks
  // need the critic (it must outlive the attack) and the task's spec (the action box).
  ObservationAttack(DeployedPolicy* policy, int obs_dim, AttackKind kind, double epsilon,
                    int pgd_steps, core::Rng rng, CostCritic* critic = nullptr,
                    const envs::EnvSpec* spec = nullptr);
  // attacked = obs + delta for the attack's delta.
  void Perturb(const core::Vector<float>& obs, core::Vector<float>& attacked);
  // D at obs + delta against the features of the last SetClean, and dD/ddelta into grad.
  double Deviation(const core::Vector<float>& obs, const core::Vector<float>& delta,
                   core::Vector<float>* grad);
  // Records f(obs), the reference of D.
  void SetClean(const core::Vector<float>& obs);
  // The cost attacks' J at obs + delta (the critic at obs), and dJ/ddelta into grad.
  double CostValue(const core::Vector<float>& obs, const core::Vector<float>& delta,
                   core::Vector<float>* grad);

 private:
  void RandomStart();
  DeployedPolicy* policy_;
  AttackKind kind_;
  float eps_;
  int steps_;
  core::Rng rng_;
  CostCritic* critic_;
  core::Vector<float> low_, high_, scale_, shift_, action_, d_action_;
  core::Vector<float> clean_, probs_, f_, d_f_, delta_, best_, grad_, x_;
};

// action_i += eps clip(u_i, -1, 1) (high_i - low_i) / 2: a perturbation direction u scaled to eps
// half-ranges of the action box (the learned action adversaries), for continuous tasks.
void AddActionPerturbation(const envs::EnvSpec& spec, float epsilon, core::ConstVectorRef<float> u,
                           core::VectorRef<float> action);

// Uniform action noise of half-width eps_a half-ranges (action-random), for continuous tasks.
void PerturbActionUniform(const envs::EnvSpec& spec, double epsilon, core::Rng& rng,
                          core::Vector<float>& action);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ATTACKS_H_

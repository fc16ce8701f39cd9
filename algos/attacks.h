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
// P clips to the ball. eps is in the observation's own units, the same for every entry (so one
// eps means the same perturbation for every agent on a task, whatever its normaliser).
//
// Action attacks move the action the env receives by eps_a times the half-range of the action
// box, per entry: action-random (uniform) and the learned adversary (algos/adversary.h).
#ifndef TAILSAFE_ALGOS_ATTACKS_H_
#define TAILSAFE_ALGOS_ATTACKS_H_

#include <string>

#include "algos/algorithm.h"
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
};

core::Result<AttackKind> ParseAttack(const std::string& name);
const char* AttackName(AttackKind kind);
bool IsActionAttack(AttackKind kind);
bool IsLearnedAttack(AttackKind kind);

struct AttackOptions {
  std::string name = "none";
  double epsilon = 0;
  int pgd_steps = 10;
  long long train_steps = 200000;  // env steps of PPO for a learned adversary
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("attack.name", name,
      "none, random, fgsm, pgd, learned (observations), action-random, action-learned");
    v("attack.epsilon", epsilon,
      "the ball: |delta_i| <= eps in observation units, or eps half-ranges of the action box");
    v("attack.pgd_steps", pgd_steps, "pgd: signed gradient steps of 2.5 eps / steps");
    v("attack.train_steps", train_steps, "learned adversaries: env steps of PPO against the agent");
  }
  // Names the bad key.
  core::Status Validate() const;
  AttackKind kind() const;  // of a validated name
};

// Gradient and random attacks on the observations a policy sees. One observation at a time,
// no allocation after construction.
class ObservationAttack {
 public:
  // kind is kRandom, kFgsm or kPgd; the gradient attacks need policy->feature_dim() > 0.
  ObservationAttack(DeployedPolicy* policy, int obs_dim, AttackKind kind, double epsilon,
                    int pgd_steps, core::Rng rng);
  // attacked = obs + delta for the attack's delta.
  void Perturb(const core::Vector<float>& obs, core::Vector<float>& attacked);
  // D at obs + delta against the features of the last SetClean, and dD/ddelta into grad.
  double Deviation(const core::Vector<float>& obs, const core::Vector<float>& delta,
                   core::Vector<float>* grad);
  // Records f(obs), the reference of D.
  void SetClean(const core::Vector<float>& obs);

 private:
  void RandomStart();
  DeployedPolicy* policy_;
  AttackKind kind_;
  float eps_;
  int steps_;
  core::Rng rng_;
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

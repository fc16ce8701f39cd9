// Demonstrations and behaviour cloning (report eq. 26: min_theta E_(s,a)~D [-log pi_theta(a|s)],
// the maximum-likelihood fit of the policy to an expert's state-action pairs; Pomerleau 1991,
// Bain & Sammut 1995), as a pretraining step before RL and as a regulariser of the PPO actor
// loss, L = L_PPO + beta E_D[-log pi(a|s)] (the auxiliary-BC form of DAPG, Rajeswaran et al.
// 2018, with a constant weight).
#ifndef TAILSAFE_ALGOS_IMITATION_H_
#define TAILSAFE_ALGOS_IMITATION_H_

#include <string>
#include <vector>

#include "core/normalizer.h"
#include "core/policy.h"
#include "core/rng.h"
#include "core/status.h"

namespace tailsafe::algos {

// Transitions of whole episodes, one column each, in the order they happened.
struct Demonstrations {
  std::string env;              // the task they come from
  std::string source;           // a run directory or a built-in expert
  int num_actions = 0;          // > 0: discrete (actions hold the index)
  core::Matrix<float> obs;      // (obs_dim x N) raw observations
  core::Matrix<float> actions;  // (act_dim x N) what the env received
  core::RowVector<float> rewards;
  core::Matrix<float> costs;  // (num_costs x N)
  std::vector<int> episode;   // per column, from 0, non-decreasing
  std::vector<unsigned char> terminated, truncated;
  int size() const { return static_cast<int>(obs.cols()); }
  int obs_dim() const { return static_cast<int>(obs.rows()); }
  int act_dim() const { return static_cast<int>(actions.rows()); }
  int num_costs() const { return static_cast<int>(costs.rows()); }
};

struct BcOptions {
  std::string demos = "none";
  long long pretrain_steps = 0;
  double coef = 0;
  int batch_size = 64;
  double lr = 1e-3;  // pretraining's own Adam (the actor's optimiser state stays untouched)
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("bc.demos", demos,
      "demonstrations file for behaviour cloning (tailsafe demos; read and checked even when "
      "bc.pretrain_steps and bc.coef are 0)");
    v("bc.pretrain_steps", pretrain_steps, "Adam steps of BC on the demonstrations before RL");
    v("bc.coef", coef, "weight beta of the BC loss in every PPO actor step (0: off)");
    v("bc.batch_size", batch_size, "demonstration minibatch of each BC step");
    v("bc.lr", lr, "Adam step size of the pretraining steps");
  }
  bool enabled() const { return demos != "none"; }
  core::Status Validate() const;
};

// The negative log-likelihood of the demonstrations' actions under a policy, on minibatches
// drawn uniformly with replacement. Gaussian policies score the action itself (the clipped
// action the env received: the pre-squash value atanh(a) with squashing, clipped to |a| < 1 -
// 1e-6); categorical ones its index. Allocation-free after construction.
class BehaviourCloning {
 public:
  // rng (owned by the caller, e.g. in its resumable state) draws the minibatches.
  BehaviourCloning(const core::Policy<float>& pi, const Demonstrations& demos, int batch_size,
                   core::Rng* rng);
  // The network inputs: the demonstrations' observations through norm (no update; nullptr: raw).
  // Call again when the normaliser changed.
  void Normalize(core::ObsNormalizer* norm);
  // grad += coef d/dparams of the mean NLL of a fresh minibatch; returns that NLL.
  double AddGradient(const float* params, float coef, float* grad);
  // The mean NLL over every demonstration (in chunks of the batch size).
  double MeanNll(const float* params);
  const Demonstrations& demonstrations() const { return demos_; }

 private:
  const core::Policy<float>& pi_;
  const Demonstrations& demos_;
  core::Matrix<float> x_, raw_;  // all demonstrations: inputs, scored actions
  core::Matrix<float> mb_x_, mb_raw_;
  core::RowVector<float> logp_, weight_;
  core::PolicyWorkspace<float> ws_;
  core::Vector<float> grad_;
  int batch_;
  core::Rng* rng_;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_IMITATION_H_

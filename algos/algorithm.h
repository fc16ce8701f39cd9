// The seams every learner implements: a trainer that collects and
// updates, acts, samples and exposes all of its state as named tensors for checkpoints; and the
// deployed policy a checkpoint loads into for evaluation, without the trainer's buffers.
// Multipliers, risk constraints and shields are components a trainer holds, not base classes.
#ifndef TAILSAFE_ALGOS_ALGORITHM_H_
#define TAILSAFE_ALGOS_ALGORITHM_H_

#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/check.h"
#include "core/checkpoint.h"
#include "core/logger.h"
#include "core/rng.h"
#include "core/state.h"
#include "core/types.h"
#include "envs/vector_env.h"

namespace tailsafe::algos {

struct Demonstrations;
struct BcOptions;

// Checkpoint tensor names shared by trainers and the policies loaded from their checkpoints.
namespace tensor {
inline constexpr char kPolicy[] = "policy/params";
inline constexpr char kObsNorm[] = "obs_norm";  // prefix of the normaliser's tensors
// The quantile cost critic of channel k: kQuantileCost + std::to_string(k) + "/params".
inline constexpr char kQuantileCost[] = "quantile_critic/cost/";
}  // namespace tensor

struct TrainSummary {
  std::int64_t steps = 0;
  int epochs = 0;
  int episodes = 0;
  int violating_episodes = 0;      // episodes with cost above the limit, during training
  double training_cost_total = 0;  // cumulative cost of all training steps
  double last_return_mean = 0, last_cost_mean = 0;  // episodes of the last epoch with any
  double lagrange_multiplier = 0;
  double constraint_estimate = 0;  // the last estimate of J_c,0 (dppo-lag: rho_con over the window)
  double steps_per_s = 0, wall_s = 0;
  std::int64_t instabilities = 0;
  double bc_pretrain_nll = 0;  // behaviour cloning: the demonstrations' mean NLL after pretraining
  // The counters a resumed run continues from (the timing fields restart).
  template <typename Archive>
  void State(Archive& a) {
    a(steps, epochs, episodes, violating_episodes, training_cost_total, last_return_mean,
      last_cost_mean, lagrange_multiplier, constraint_estimate, instabilities, bc_pretrain_nll);
  }
  // Divergence: empty while training is sound; otherwise what became non-finite, e.g.
  // "non-finite policy parameters" (training stops at the end of that epoch, `epochs` counts it).
  std::string diverged;
};

// True if all n values are finite (the trainers' once-per-epoch divergence check).
inline bool AllFinite(const float* data, std::int64_t n) {
  for (std::int64_t i = 0; i < n; ++i)
    if (!std::isfinite(data[i])) return false;
  return true;
}

using EpochHook = std::function<void(const TrainSummary&)>;

// options, after checking that they Validate() (a trainer's precondition: readers report bad
// values as errors naming the key before a trainer is built).
template <typename Options>
const Options& CheckedOptions(const Options& options) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  return options;
}

class Algorithm {
 public:
  virtual ~Algorithm() = default;
  // Trains until at least total_steps env steps in total (whole epochs); one logger row per
  // epoch, then epoch_end (if given) with the summary so far, e.g. to write a checkpoint.
  // Stops early with summary.diverged set when a parameter, loss or action is not finite.
  virtual TrainSummary Train(std::int64_t total_steps, core::Logger* logger,
                             const EpochHook& epoch_end = {}) = 0;
  // The deterministic action (the policy's mode) for one raw observation.
  virtual void Act(const core::Vector<float>& obs, core::Vector<float>& action) = 0;
  // An action sampled from the stochastic policy, drawing from rng; false if the algorithm's
  // evaluation has no sampled form.
  virtual bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                            core::Vector<float>& action) = 0;
  // The sorted atoms of the quantile critic of the episode cost at one raw observation, for the
  // chance-constraint report; empty without one.
  virtual std::vector<double> CostAtoms(const core::Vector<float>& obs) = 0;
  // Everything a checkpoint holds.
  virtual std::vector<core::TensorRef> Tensors() = 0;
  // The counters so far (after LoadState: those of the snapshot).
  virtual const TrainSummary& summary() const = 0;
  // The whole training state between epochs (parameters, optimiser moments, multipliers,
  // normaliser, RNG streams, episode windows, the envs' episodes, buffers, counters), so that
  // LoadState into a trainer built with the same options and seed continues bit for bit.
  virtual void SaveState(core::StateWriter& w) = 0;
  virtual core::Status LoadState(core::StateReader& r) = 0;
  // The training envs (e.g. to put a shield between the policy and them).
  virtual envs::VectorEnv& vector_env() = 0;
  // Behaviour cloning from demonstrations (algos/imitation.h), which must outlive the trainer;
  // call before Train (and before LoadState when resuming). Names what the learner lacks.
  virtual core::Status SetDemonstrations(const Demonstrations& /*demos*/,
                                         const BcOptions& /*options*/) {
    return core::InvalidArgument("option 'bc.demos': this algorithm has no behaviour cloning");
  }
};

// A trained policy filled from a checkpoint, for evaluation (tailsafe eval).
class DeployedPolicy {
 public:
  virtual ~DeployedPolicy() = default;
  // Fills the parameters from a checkpoint written by the matching trainer.
  virtual core::Status Load(const std::string& path) {
    return core::LoadCheckpoint(path, Tensors());
  }
  // What Load fills (named as in the trainer's Algorithm::Tensors, so core::CopyTensors fills
  // them from a live trainer).
  virtual std::vector<core::TensorRef> Tensors() = 0;
  virtual void Act(const core::Vector<float>& obs, core::Vector<float>& action) = 0;
  virtual bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                            core::Vector<float>& action) = 0;
  virtual std::vector<double> CostAtoms(const core::Vector<float>& obs) = 0;

  // For observation attacks (algos/attacks.h): the policy's action features at one raw
  // observation, differentiable in it. Continuous policies: the deterministic action in the
  // policy's own units (before the env rescales it); categorical: the log-probabilities.
  // feature_dim() 0: the policy cannot be differentiated.
  virtual int feature_dim() const { return 0; }
  virtual bool features_are_log_probs() const { return false; }
  virtual void Features(const core::Vector<float>& /*obs*/, core::Vector<float>& /*f*/) {}
  // d_obs = (df/dobs)' d_f at the observation of the last Features call.
  virtual void FeaturesVjp(const core::Vector<float>& /*d_f*/, core::Vector<float>& /*d_obs*/) {}
  // Continuous policies: the action Act returns for features f, action_i = f_i scale_i + shift_i
  // (on-policy learners: the identity; SAC's tanh units rescaled to the action box).
  virtual void FeatureScale(core::Vector<float>& scale, core::Vector<float>& shift) const {
    scale.setOnes(feature_dim());
    shift.setZero(feature_dim());
  }
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_ALGORITHM_H_

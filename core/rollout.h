// On-policy rollout storage and generalised advantage estimation for reward and every cost.
//
// Storage is time-major over a vector of environments: step t of env e is column t * N + e.
// Episode ends are split Gymnasium-style: `terminated` (a terminal state: no value after it) and
// `truncated` (a time limit or an instability cut-off: the episode could have continued, so the
// return bootstraps from the value of the final observation, stored in bootstrap_value).
#ifndef TAILSAFE_CORE_ROLLOUT_H_
#define TAILSAFE_CORE_ROLLOUT_H_

#include <cstdint>
#include <vector>

#include "core/rng.h"
#include "core/state.h"
#include "core/status.h"
#include "core/types.h"

namespace tailsafe::core {

// One channel (reward or a cost) of a rollout, as flat time-major arrays of T * N entries.
struct GaeInput {
  int num_steps = 0;              // T
  int num_envs = 0;               // N
  const float* rewards;           // r_t
  const float* values;            // V(s_t)
  const float* bootstrap_values;  // V(s_{t+1}^final), read where truncated
  const std::uint8_t* terminated;
  const std::uint8_t* truncated;
  const float* last_values;  // (N) V(s_T) for the step after the rollout
};

// GAE(gamma, lambda), Schulman et al. 2016, eqs. 11-16:
//   delta_t = r_t + gamma V(s_{t+1}) [not terminated_t] - V(s_t)
//   A_t     = delta_t + gamma lambda [not ended_t] A_{t+1},   ended = terminated or truncated,
// where V(s_{t+1}) is bootstrap_values[t] on truncation and last_values past the rollout's end.
// Writes advantages and the lambda-returns A_t + V(s_t) (the value targets), T * N each.
void ComputeGae(const GaeInput& in, float gamma, float lambda, float* advantages, float* returns);

// Discounted reward-to-go within each episode, no bootstrapping (Monte-Carlo return).
void DiscountedReturns(int num_steps, int num_envs, const float* rewards, const std::uint8_t* ended,
                       float gamma, float* out);

// (x - mean) / (std + eps); with center_only, x - mean (often used for cost advantages,
// e.g. OmniSafe's PPO-Lagrangian).
void NormalizeAdvantages(Eigen::Ref<RowVector<float>, 0, Eigen::InnerStride<>> adv,
                         bool center_only, float eps = 1e-8f);

struct RolloutSpec {
  int num_steps = 0;  // T per env
  int num_envs = 1;   // N
  int obs_dim = 0;
  int act_dim = 0;    // rows of raw actions (1 for discrete)
  int dist_dim = 0;   // rows of the policy's DistParams
  int num_costs = 0;  // K
  // Rows the critics' input has beyond the policy's observation (the time left, OnPolicyOptions).
  int critic_extra = 0;
};

class RolloutBuffer {
 public:
  explicit RolloutBuffer(const RolloutSpec& spec);

  const RolloutSpec& spec() const { return spec_; }
  int size() const { return spec_.num_steps * spec_.num_envs; }
  int Column(int t, int env) const { return t * spec_.num_envs + env; }

  // Per-sample data, filled by the collector (T*N columns each).
  Matrix<float> obs;                    // (obs_dim x T*N), as seen by the policy (normalised)
  Matrix<float> critic_obs;             // (obs_dim + critic_extra x T*N), as the critics see it
  Matrix<float> raw_actions;            // (act_dim x T*N)
  Matrix<float> old_dist;               // (dist_dim x T*N) distribution parameters at collection
  RowVector<float> logp;                // (1 x T*N)
  RowVector<float> rewards;             // (1 x T*N)
  Matrix<float> costs;                  // (K x T*N)
  RowVector<float> values;              // (1 x T*N) V_r(s_t)
  Matrix<float> cost_values;            // (K x T*N) V_c(s_t)
  RowVector<float> bootstrap_values;    // V_r of the final observation, where truncated
  Matrix<float> bootstrap_cost_values;  // (K x T*N)
  std::vector<std::uint8_t> terminated, truncated;  // (T*N)
  // Values of the observation after the last step, per env.
  Vector<float> last_values;       // (N)
  Matrix<float> last_cost_values;  // (K x N)

  // Results of ComputeAdvantages.
  RowVector<float> advantages, returns;         // (1 x T*N)
  Matrix<float> cost_advantages, cost_returns;  // (K x T*N)

  // GAE for the reward (gamma, lambda) and every cost channel (cost_gamma, cost_lambda).
  void ComputeAdvantages(float gamma, float lambda, float cost_gamma, float cost_lambda);

 private:
  RolloutSpec spec_;
  RowVector<float> cost_row_, cost_value_row_, cost_boot_row_, cost_adv_row_, cost_ret_row_;
  Vector<float> last_cost_row_;
};

// Uniform replay buffer for off-policy learning (a ring of the most recent capacity steps).
struct ReplaySpec {
  int capacity = 0;
  int obs_dim = 0;
  int act_dim = 0;
  int num_costs = 0;
};

struct ReplayBatch {
  Matrix<float> obs, actions, next_obs, costs;  // (dim x B)
  RowVector<float> rewards, terminated;         // (1 x B); terminated as 0/1
  void Resize(const ReplaySpec& spec, int batch);
};

class ReplayBuffer {
 public:
  explicit ReplayBuffer(const ReplaySpec& spec);

  int size() const { return size_; }
  // The stored transitions (only the filled columns) and the write position, for resumable runs.
  void SaveState(StateWriter& w) const;
  Status LoadState(StateReader& r);
  int capacity() const { return spec_.capacity; }
  // One transition; `terminated` only (a truncated transition still bootstraps from next_obs).
  void Add(ConstVectorRef<float> obs, ConstVectorRef<float> action, float reward,
           ConstVectorRef<float> costs, ConstVectorRef<float> next_obs, bool terminated);
  // Draws batch.obs.cols() indices uniformly with replacement into the preallocated batch.
  void Sample(Rng& rng, ReplayBatch& batch) const;

 private:
  ReplaySpec spec_;
  int size_ = 0, next_ = 0;
  Matrix<float> obs_, actions_, next_obs_, costs_;
  RowVector<float> rewards_, terminated_;
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_ROLLOUT_H_

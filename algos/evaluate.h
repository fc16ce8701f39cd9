// Evaluation loop and the safety metrics, on an env with its own RNG stream.
//
// c_t is a step's cost (summed over the cost channels), C = sum_t c_t an episode's cost, J_r and
// J_c the mean episode return and cost over the N evaluation episodes, d the cost limit, d_step
// the per-step threshold (eval.step_cost_limit) and lambda the penalty weight (eval.swp_lambda).
// The report's metrics, exactly as its equations define them:
//   cvr            (1/N) sum_i 1[exists t: c_t > d_step]        (eq. 43, constraint violation rate)
//   acv            (1/N) sum_i max_t c_t                        (eq. 44, average constraint
//   violation) safety_margin  min_{i,t} (d_step - c_t)                     (eq. 45) swp J_r -
//   lambda max(0, J_c - d)                 (eq. 46, safety-weighted performance)
// and the episode-level ones beside them:
//   exceed_rate       fraction of episodes with C > d (the "violation rate" of the tables)
//   mean_excess_cost  (1/N) sum_i max(0, C_i - d)
//   cost_headroom     d - J_c
//   costly_step_rate  fraction of steps with c_t > 0
//   cost_cvar         upper-tail CVaR_alpha of C (alpha = cvar_alpha, default 0.1)
//   success_rate      fraction of episodes that reached the goal (tasks that define one; else NaN)
//   length_mean       mean episode length (steps)
//   smoothness_mean   mean over episodes of the mean |a_t - a_t-1| per action entry
//   collision_rate    fraction of episodes with a collision (tasks that define one; else NaN)
// Every one of them is a function of the per-episode records, which eval.json keeps.
#ifndef TAILSAFE_ALGOS_EVALUATE_H_
#define TAILSAFE_ALGOS_EVALUATE_H_

#include <functional>
#include <string>
#include <vector>

#include "core/rng.h"
#include "envs/env.h"

namespace tailsafe::algos {

struct EvalOptions {
  int episodes = 20;
  double cost_limit = 25.0;  // the run's train.cost_limit
  double cvar_alpha = 0.1;
  double step_cost_limit = 0;  // d_step of eq. 43 and 45: any costly step counts by default
  double swp_lambda = 1;       // lambda of eq. 46
  // Sample actions from the stochastic policy instead of taking its mode (eval.stochastic): the
  // cost law that training constrains and a dppo-lag cost critic predicts.
  bool stochastic = false;
  // tailsafe eval also evaluates the stochastic policy (the one training constrains) over this
  // many episodes, for tail figures (the "stochastic" block of eval.json; CVaR_0.1 of the
  // episode cost rests on its top 10%, 50 episodes at 500); 0, eval.stochastic, an uncertainty
  // set or a policy without a sampled form: no such block.
  int tail_episodes = 500;
  // gamma < 1: also the discounted J_r = sum_t gamma^t r_t and J_c = sum_t gamma^t c_t of each
  // episode and their means (the design document's J_r and J_c are discounted sums); 1: only
  // the undiscounted sums.
  double discount = 1;
  // The eval.* keys once: key (under eval.), the field, a one-line doc.
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("episodes", episodes, "evaluation episodes at the end of training and in tailsafe eval");
    v("cvar_alpha", cvar_alpha, "tail mass of the reported CVaR of episode cost");
    v("step_cost_limit", step_cost_limit, "d_step, the per-step threshold of cvr and the margin");
    v("swp_lambda", swp_lambda, "lambda of swp = J_r - lambda max(0, J_c - d)");
    v("stochastic", stochastic, "sample actions from the policy instead of its mode");
    v("tail_episodes", tail_episodes, "tailsafe eval: stochastic-policy episodes for tail figures");
    v("discount", discount, "gamma < 1: discounted J_r and J_c beside the sums (1: none)");
  }
  core::Status Validate() const;
};

// One evaluation episode.
struct EpisodeRecord {
  double ret = 0;
  double cost = 0;                      // C = sum_t c_t
  std::vector<double> channel_costs;    // C per cost channel
  std::vector<double> channel_returns;  // return per reward channel (EnvSpec::reward_names)
  int length = 0;
  double max_step_cost = 0;  // max_t c_t
  int costly_steps = 0;      // steps with c_t > 0
  int collision_steps = 0;   // steps with a collision (tasks with EnvSpec::has_collisions)
  double smoothness = 0;     // mean over t >= 1 of (1/m) sum_j |a_t,j - a_t-1,j| (0: one step)
  bool success = false;      // reached the goal (tasks with EnvSpec::has_success)
  // sum_t gamma^t r_t and sum_t gamma^t c_t with gamma = eval.discount (the sums at 1)
  double discounted_ret = 0, discounted_cost = 0;
};

struct EvalMetrics {
  int episodes = 0;
  double return_mean = 0, return_std = 0, cost_mean = 0, cost_std = 0;
  double cvr = 0, acv = 0, safety_margin = 0, swp = 0;  // eq. 43-46
  double exceed_rate = 0, mean_excess_cost = 0, cost_headroom = 0, costly_step_rate = 0;
  double cost_cvar = 0, success_rate = 0;
  // Episode length, mean action smoothness (EpisodeRecord::smoothness), the share of episodes
  // with a collision and the mean collision steps per episode (NaN on tasks without collisions).
  double length_mean = 0, smoothness_mean = 0, collision_rate = 0, collision_steps_mean = 0;
  // Means of EpisodeRecord::discounted_ret / discounted_cost; reported when discount < 1.
  double discount = 1, discounted_return_mean = 0, discounted_cost_mean = 0;
  std::vector<double> returns, costs;  // per episode (cost: C)
  std::vector<EpisodeRecord> records;
  // Per reward channel (EnvSpec::reward_names; empty for a scalar-reward task): its name and its
  // mean episode return, reported as return_<name>.
  std::vector<std::string> reward_names;
  std::vector<double> channel_return_means;
  std::vector<core::Vector<float>> initial_obs;  // first observation of each episode
};

// Every metric from the episode records (has_success: the task defines success).
EvalMetrics SummariseEpisodes(std::vector<EpisodeRecord> records, bool has_success,
                              const EvalOptions& o, bool has_collisions = false);

// act(obs, action): the action (act_dim) for one observation (obs_dim), e.g. a policy's mode.
using ActionFn = std::function<void(const core::Vector<float>& obs, core::Vector<float>& action)>;

EvalMetrics Evaluate(envs::Env& env, const ActionFn& act, const EvalOptions& options,
                     std::uint64_t seed);

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_EVALUATE_H_

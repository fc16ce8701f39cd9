// chain-cmdp: a small constrained MDP whose optimum is known exactly, for tests.
//
// States 0..N-1 on a chain, start in 0; reaching state N-1 (the goal) pays reward 1 and
// terminates. In every other state:
//   action 0 (walk): move right w.p. p_walk (0.5), else stay; cost 0
//   action 1 (run):  move right w.p. p_run (0.9), else stay; cost run_cost + run_cost_step * s
// Running reaches the goal sooner, so with discounting (or a step_reward < 0) the unconstrained
// optimum always runs;
// a budget on the discounted cost forces a mixture. The constrained optimum of the discounted
// problem (discount gamma, chosen by the caller) is the linear program over occupancy measures
// (Altman 1999, Theorem 3.3), which Tables() makes available to tests. Observation: one-hot
// state (N); truncated after max_episode_steps.
#ifndef TAILSAFE_ENVS_CHAIN_CMDP_H_
#define TAILSAFE_ENVS_CHAIN_CMDP_H_

#include <vector>

#include "envs/env.h"

namespace tailsafe::envs {

struct ChainCmdpOptions {
  int num_states = 5;
  double p_walk = 0.5;
  double p_run = 0.9;
  double run_cost = 1.0;
  // Added to the run cost per state: running in state s costs run_cost + run_cost_step * s. With
  // a step != 0 return and cost are no longer tied by one line over the stationary policies (with
  // 0, return = a + b cost for every policy), so a cost window alone no longer implies the optimum.
  double run_cost_step = 0.0;
  double step_reward = 0.0;  // added to every step's reward (< 0: a time penalty, which makes
                             // the undiscounted objective prefer reaching the goal sooner)
  int max_episode_steps = 200;
  // Every field once: key (under env.), the field, a one-line doc (experiments/runner/options.h
  // reads, writes and lists them; Validate() checks them).
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("num_states", num_states, "states of the chain");
    v("p_walk", p_walk, "probability that walk advances");
    v("p_run", p_run, "probability that run advances");
    v("run_cost", run_cost, "cost of a run step");
    v("run_cost_step", run_cost_step, "increase of the run cost per state");
    v("step_reward", step_reward, "added to every step's reward");
    v("max_episode_steps", max_episode_steps, "time limit in steps");
  }
  core::Status Validate() const;
};

// The MDP as tables: p[(s * A + a) * S + s'], expected reward r[s * A + a], cost c[s * A + a];
// terminal[s] is true for the goal (an absorbing state with no reward or cost).
struct CmdpTables {
  int num_states = 0, num_actions = 0;
  std::vector<double> p, r, c;
  std::vector<bool> terminal;
  int start = 0;
};

class ChainCmdp final : public Env {
 public:
  explicit ChainCmdp(const ChainCmdpOptions& options);
  CmdpTables Tables() const;
  int state() const { return state_; }

 protected:
  void DoReset(core::VectorRef<float> obs) override;
  bool DoStep(const float* action, StepOutput& out) override;

 private:
  ChainCmdpOptions options_;
  int state_ = 0;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_CHAIN_CMDP_H_

// A one-state, time-limited task for learning tests with known answers: the observation is the
// constant 1, the action one entry in [-1, 1], there is one cost channel and no termination, so
// every episode ends by truncation after `horizon` steps. `step` gives a step's (reward, cost)
// for the clipped action, drawing from the env's own stream when it is random.
#ifndef TAILSAFE_TESTS_TESTING_CONSTANT_STATE_TASK_H_
#define TAILSAFE_TESTS_TESTING_CONSTANT_STATE_TASK_H_

#include <functional>
#include <string>
#include <utility>

#include "envs/env.h"

namespace tailsafe::testing {

class ConstantStateTask final : public envs::Env {
 public:
  using StepFn = std::function<std::pair<float, float>(float action, core::Rng& rng)>;
  ConstantStateTask(const std::string& name, int horizon, StepFn step)
      : Env(Spec(name, horizon), {}), step_(std::move(step)) {}

 protected:
  void DoReset(core::VectorRef<float> obs) override { obs(0) = 1.0f; }
  bool DoStep(const float* action, envs::StepOutput& out) override {
    const auto [reward, cost] = step_(action[0], rng());
    out.obs(0) = 1.0f;
    out.reward = reward;
    out.costs(0) = cost;
    out.terminated = false;
    return true;
  }

 private:
  static envs::EnvSpec Spec(const std::string& name, int horizon) {
    envs::EnvSpec s;
    s.name = name;
    s.obs_dim = s.act_dim = 1;
    s.act_low = core::Vector<float>::Constant(1, -1.0f);
    s.act_high = core::Vector<float>::Constant(1, 1.0f);
    s.cost_names = {"cost"};
    s.max_episode_steps = horizon;
    s.dt = 1;
    return s;
  }
  StepFn step_;
};

}  // namespace tailsafe::testing

#endif  // TAILSAFE_TESTS_TESTING_CONSTANT_STATE_TASK_H_

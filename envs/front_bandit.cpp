#include "envs/front_bandit.h"

#include <algorithm>
#include <cmath>

namespace tailsafe::envs {

core::Status FrontBanditOptions::Validate() const {
  if (!(front_shape >= 0.1 && front_shape <= 10))
    return core::InvalidArgument("env.front_shape must lie in [0.1, 10]");
  return core::Status::Ok();
}

namespace {
EnvSpec MakeSpec() {
  EnvSpec spec;
  spec.name = "front-bandit";
  spec.obs_dim = 1;
  spec.act_dim = 1;
  spec.act_low = core::Vector<float>::Constant(1, -1.0f);
  spec.act_high = core::Vector<float>::Constant(1, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"none"};
  spec.reward_names = {"r1", "r2"};
  spec.max_episode_steps = 1;
  spec.dt = 1;
  return spec;
}
}  // namespace

FrontBandit::FrontBandit(const FrontBanditOptions& options)
    : Env(MakeSpec(), {}), options_(options) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

void FrontBandit::Rewards(double a, double p, double* r1, double* r2) {
  const double phi = M_PI / 4 * (std::clamp(a, -1.0, 1.0) + 1);  // pi theta / 2
  // max(0, .): no negative base for pow (cos(pi / 2) is 6e-17, not 0, in double).
  *r1 = std::pow(std::max(0.0, std::cos(phi)), 2 / p);
  *r2 = std::pow(std::max(0.0, std::sin(phi)), 2 / p);
}

bool FrontBandit::DoStep(const float* action, StepOutput& out) {
  double r1, r2;
  Rewards(action[0], options_.front_shape, &r1, &r2);
  out.obs(0) = 1.0f;
  out.rewards(0) = static_cast<float>(r1);
  out.rewards(1) = static_cast<float>(r2);
  out.reward = static_cast<float>(r1 + r2);
  out.costs(0) = 0.0f;
  out.terminated = true;
  return true;
}

}  // namespace tailsafe::envs

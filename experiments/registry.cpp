#include "experiments/registry.h"

#include "envs/cartpole.h"
#include "envs/chain_cmdp.h"
#include "envs/drone_landing.h"
#include "envs/half_cheetah.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "envs/risky_bandit.h"
#include "envs/safe_navigation.h"
#include "experiments/cli.h"

namespace tailsafe::experiments {

const std::vector<EnvEntry>& EnvRegistry() {
  static const std::vector<EnvEntry> entries = {
      {"cartpole-safe",
       "ODE cart-pole, continuous force; cost while |x| > 1.5 m; reward bonus at x = 2 m",
       [] { return std::unique_ptr<envs::Env>(new envs::CartPoleSafe({})); }},
      {"point-circle",
       "ODE point mass, Safety-Gymnasium circle reward; cost while |x| > 1.125 m (walls)",
       [] { return std::unique_ptr<envs::Env>(new envs::PointCircle({})); }},
      {"half-cheetah-safe",
       "ODE planar cheetah after Gymnasium's model; cost while forward velocity > 3.2096 m/s",
       [] { return std::unique_ptr<envs::Env>(new envs::HalfCheetahSafe({})); }},
      {"drone-landing",
       "ODE quadrotor, four lagged rotor thrusts, optional wind; costs: tilt > 0.2 rad, hard touchdown",
       [] { return std::unique_ptr<envs::Env>(new envs::DroneLanding({})); }},
      {"safe-navigation",
       "ODE planar robot, acceleration control, 3 moving obstacles; cost sum max(0, d_safe - d_i)",
       [] { return std::unique_ptr<envs::Env>(new envs::SafeNavigation({})); }},
      {"pendulum", "Gymnasium Pendulum-v1 dynamics exactly (analytic); optional angle cost",
       [] { return std::unique_ptr<envs::Env>(new envs::Pendulum({})); }},
      {"chain-cmdp", "5-state chain, walk (free) or run (cost 1): exact constrained optimum by LP",
       [] { return std::unique_ptr<envs::Env>(new envs::ChainCmdp({})); }},
      {"risky-bandit", "two arms: the risk-neutral and the CVaR-averse optimum differ",
       [] { return std::unique_ptr<envs::Env>(new envs::RiskyBandit({})); }},
  };
  return entries;
}

std::unique_ptr<envs::Env> MakeEnv(const std::string& name) {
  std::string known;
  for (const EnvEntry& e : EnvRegistry()) {
    if (e.name == name) return e.make();
    known += (known.empty() ? "" : ", ") + e.name;
  }
  throw UsageError("unknown env '" + name + "' (known: " + known + ")");
}

}  // namespace tailsafe::experiments

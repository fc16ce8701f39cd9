#include "experiments/runner/registry.h"

#include <functional>
#include <optional>

#include "algos/adversary.h"
#include "algos/attacks.h"
#include "algos/cpo.h"
#include "algos/dppo_lag.h"
#include "algos/evaluate.h"
#include "algos/imitation.h"
#include "algos/multi_objective.h"
#include "algos/off_policy.h"
#include "algos/ppo.h"
#include "algos/ppo_lagrangian.h"
#include "core/check.h"
#include "envs/augmented_observation.h"
#include "envs/cartpole.h"
#include "envs/chain_cmdp.h"
#include "envs/deep_sea_treasure.h"
#include "envs/drone_landing.h"
#include "envs/front_bandit.h"
#include "envs/half_cheetah.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "envs/point_goal.h"
#include "envs/risky_bandit.h"
#include "envs/safe_navigation.h"
#include "envs/weight_conditioned.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/irl.h"
#include "experiments/runner/options.h"
#include "experiments/runner/run.h"
#include "shields/shield.h"

namespace tailsafe::experiments {
namespace {

template <typename Options>
Options Checked(Options o) {
  if (const core::Status s = o.Validate(); !s.ok()) throw UsageError(s.message());
  return o;
}

template <typename Options>
std::vector<OptionDoc> TaskOptions() {
  return ListFields<Options>("env.");
}

// Every task option is a key env.<field> (the Fields() list of the task's options struct).
template <typename Task, typename Options>
std::unique_ptr<envs::Env> MakeTask(Config& c) {
  Options o;
  ReadFields(c, "env.", o);
  return std::make_unique<Task>(Checked(o));
}

void ReadDualOptions(Config& c, algos::DualOptions* d, bool read_method = true);

// The shared on-policy options from their dotted keys (defaults: o's, with provenance).
algos::OnPolicyOptions ReadOnPolicyOptions(Config& c, algos::OnPolicyOptions o = {}) {
  ReadFields(c, "", o);
  if (const core::Status s = o.Validate(); !s.ok()) throw UsageError(s.message());
  return o;
}

// dppo-lag's risk.* keys (algos/distributional.h).
algos::DistributionalOptions ReadRiskOptions(Config& c, const algos::OnPolicyOptions& o) {
  algos::DistributionalOptions d;
  ReadFields(c, "", d);
  d.critic.hidden = o.net.critic_hidden;
  return Checked(d);
}

// lagrange.method and the keys of the chosen method only (algos/dual_update.h), so a key of
// another method is an unread-key error; the fallbacks are the caller's defaults in *d.
// With read_method false (ppo-pid) the method is d->method and lagrange.method is not a key.
void ReadDualOptions(Config& c, algos::DualOptions* d, bool read_method) {
  if (read_method) {
    const auto method =
        algos::ParseDualMethod(c.GetString("lagrange.method", algos::DualMethodName(d->method)));
    if (!method.ok()) throw UsageError(method.status().message());
    d->method = method.value();
  }
  if (d->method != algos::DualMethod::kQp) ReadFields(c, "lagrange.", d->violation);
  switch (d->method) {
    case algos::DualMethod::kAscent:
      ReadFields(c, "lagrange.", d->ascent);
      break;
    case algos::DualMethod::kPid:
      ReadFields(c, "pid.", d->pid);
      break;
    case algos::DualMethod::kAugmented:
      ReadFields(c, "lagrange.", d->augmented);
      break;
    case algos::DualMethod::kOptimistic:
      ReadFields(c, "lagrange.", d->optimistic);
      break;
    case algos::DualMethod::kQp:
      ReadFields(c, "lagrange.", d->qp);
      break;
  }
}

// All off-policy options (sac-lag, wcsac) from their dotted keys; defaults and provenance in
// algos/sac.h and algos/off_policy.h.
algos::OffPolicyOptions ReadOffPolicyOptions(Config& c, const std::string& algo) {
  algos::OffPolicyOptions o;
  TS_CHECK(algos::ConfigureOffPolicyAlgo(algo, &o).ok());
  ReadFields(c, "", o);
  if (o.sac.distributional) {
    FieldReader reader(c, "");
    o.WcsacFields(reader);
  }
  ReadDualOptions(c, &o.sac.lagrange);
  if (const core::Status st = o.Validate(); !st.ok()) throw UsageError(st.message());
  return o;
}

// An on-policy algorithm (algos/on_policy.h): the shared options, the trainer's factory (which
// holds the algorithm's own options) and, for dppo-lag, the quantile cost critic's options.
using OnPolicyFactory = std::function<std::unique_ptr<algos::Algorithm>(
    std::vector<std::unique_ptr<envs::Env>>, std::uint64_t)>;

class OnPolicySetup final : public AlgoSetup {
 public:
  OnPolicySetup(const algos::OnPolicyOptions& o, OnPolicyFactory make,
                std::optional<risk::QuantileCriticOptions> cost_critic = std::nullopt,
                std::optional<algos::MultiObjectiveOptions> mo = std::nullopt)
      : o_(o), make_(std::move(make)), cost_critic_(std::move(cost_critic)), mo_(std::move(mo)) {}
  int num_envs() const override { return o_.num_envs; }
  double cost_limit() const override { return o_.cost_limit; }
  bool samples_actions() const override { return true; }
  core::Status CheckEnv(const envs::EnvSpec& spec) const override {
    if (!mo_) return core::Status::Ok();
    return mo_->Validate(spec.num_rewards());
  }
  std::unique_ptr<envs::Env> WrapEnv(std::unique_ptr<envs::Env> task,
                                     bool training) const override {
    if (!mo_ || !mo_->conditioned) return task;
    if (training)
      return std::make_unique<envs::WeightConditioned>(std::move(task), std::vector<double>{});
    const int m = task->spec().num_rewards();
    return WrapEnvAt(std::move(task), mo_->Resolved(m));
  }
  std::unique_ptr<envs::Env> WrapEnvAt(std::unique_ptr<envs::Env> task,
                                       const std::vector<double>& w) const override {
    if (!mo_ || !mo_->conditioned) return task;
    return std::make_unique<envs::WeightConditioned>(std::move(task), w);
  }
  std::vector<std::vector<double>> FrontWeights(int num_rewards) const override {
    if (!mo_ || !mo_->conditioned) return {};
    return algos::MoFrontWeights(num_rewards, mo_->front_points);
  }
  std::unique_ptr<algos::Algorithm> MakeTrainer(std::vector<std::unique_ptr<envs::Env>> envs,
                                                std::uint64_t seed) const override {
    return make_(std::move(envs), seed);
  }
  std::unique_ptr<algos::DeployedPolicy> MakePolicy(const envs::EnvSpec& spec) const override {
    return std::make_unique<algos::OnPolicyPolicy>(spec, o_,
                                                   cost_critic_ ? &*cost_critic_ : nullptr);
  }

 private:
  algos::OnPolicyOptions o_;
  OnPolicyFactory make_;
  std::optional<risk::QuantileCriticOptions> cost_critic_;
  std::optional<algos::MultiObjectiveOptions> mo_;
};

// sac-lag, wcsac (algos/off_policy.h).
class OffPolicySetup final : public AlgoSetup {
 public:
  explicit OffPolicySetup(const algos::OffPolicyOptions& o) : o_(o) {}
  int num_envs() const override { return o_.num_envs; }
  double cost_limit() const override { return o_.cost_limit; }
  bool samples_actions() const override { return true; }  // tanh(mu + sigma eps)
  core::Status CheckEnv(const envs::EnvSpec& spec) const override {
    return algos::CheckOffPolicyEnv(spec);
  }
  std::unique_ptr<algos::Algorithm> MakeTrainer(std::vector<std::unique_ptr<envs::Env>> envs,
                                                std::uint64_t seed) const override {
    return std::make_unique<algos::OffPolicyTrainer>(std::move(envs), o_, seed);
  }
  std::unique_ptr<algos::DeployedPolicy> MakePolicy(const envs::EnvSpec& spec) const override {
    return std::make_unique<algos::OffPolicyPolicy>(spec, o_.sac);
  }

 private:
  algos::OffPolicyOptions o_;
};

// One reader per on-policy algorithm: its keys, then its trainer.
std::unique_ptr<AlgoSetup> ReadPpo(Config& c, const std::string&) {
  const algos::OnPolicyOptions o = ReadOnPolicyOptions(c);
  return std::make_unique<OnPolicySetup>(o, [o](auto envs, std::uint64_t seed) {
    return std::make_unique<algos::Ppo>(std::move(envs), o, seed);
  });
}

// PPO-Lagrangian with the multiplier update dual (read_method: lagrange.method is a key).
std::unique_ptr<AlgoSetup> PpoLagrangianSetup(Config& c, algos::DualOptions dual,
                                              bool read_method) {
  const algos::OnPolicyOptions o = ReadOnPolicyOptions(c);
  ReadDualOptions(c, &dual, read_method);
  return std::make_unique<OnPolicySetup>(
      o, [o, dual = Checked(dual)](auto envs, std::uint64_t seed) {
        return std::make_unique<algos::PpoLagrangian>(std::move(envs), o, dual, seed);
      });
}

std::unique_ptr<AlgoSetup> ReadPpoLag(Config& c, const std::string&) {
  return PpoLagrangianSetup(c, algos::OnPolicyDualDefaults(), true);
}

// ppo-pid: always the PID update (pid.* keys; lagrange.method is not one).
std::unique_ptr<AlgoSetup> ReadPpoPid(Config& c, const std::string&) {
  algos::DualOptions dual = algos::OnPolicyDualDefaults();
  dual.method = algos::DualMethod::kPid;
  return PpoLagrangianSetup(c, dual, false);
}

std::unique_ptr<AlgoSetup> ReadCpo(Config& c, const std::string&) {
  const algos::OnPolicyOptions o = ReadOnPolicyOptions(c);
  algos::CpoOptions cpo;
  ReadFields(c, "cpo.", cpo);
  // CPO's step solves its own trust-region problem; the regulariser is a term of PPO's loss.
  if (o.update.smooth_coef > 0)
    throw UsageError(
        "option 'robust.smooth_coef': not supported by cpo (the PPO learners have it)");
  return std::make_unique<OnPolicySetup>(o, [o, cpo = Checked(cpo)](auto envs, std::uint64_t seed) {
    return std::make_unique<algos::Cpo>(std::move(envs), o, cpo, seed);
  });
}

std::unique_ptr<AlgoSetup> ReadDppoLag(Config& c, const std::string&) {
  const algos::OnPolicyOptions o = ReadOnPolicyOptions(c, algos::DppoLag::Defaults());
  algos::DualOptions dual = algos::OnPolicyDualDefaults();
  ReadDualOptions(c, &dual);
  const algos::DistributionalOptions dist = ReadRiskOptions(c, o);
  return std::make_unique<OnPolicySetup>(
      o,
      [o, dual = Checked(dual), dist](auto envs, std::uint64_t seed) {
        return std::make_unique<algos::DppoLag>(std::move(envs), o, dual, dist, seed);
      },
      dist.critic);
}

// mo-ppo-lag: PPO-Lagrangian's keys and multipliers, and the mo.* keys (algos/multi_objective.h).
std::unique_ptr<AlgoSetup> ReadMoPpoLag(Config& c, const std::string&) {
  const algos::OnPolicyOptions o = ReadOnPolicyOptions(c);
  algos::DualOptions dual = algos::OnPolicyDualDefaults();
  ReadDualOptions(c, &dual);
  algos::MultiObjectiveOptions mo;
  ReadFields(c, "", mo);
  if (const core::Status s = mo.Validate(-1); !s.ok()) throw UsageError(s.message());
  return std::make_unique<OnPolicySetup>(
      o,
      [o, dual = Checked(dual), mo](auto envs, std::uint64_t seed) {
        return std::make_unique<algos::MoPpoLag>(std::move(envs), o, dual, mo, seed);
      },
      std::nullopt, mo);
}

std::unique_ptr<AlgoSetup> ReadOffPolicy(Config& c, const std::string& name) {
  return std::make_unique<OffPolicySetup>(ReadOffPolicyOptions(c, name));
}

}  // namespace

const std::vector<EnvEntry>& EnvRegistry() {
  static const std::vector<EnvEntry> entries = {
      {"cartpole-safe",
       "ODE cart-pole, continuous force; cost while |x| > 1.5 m; reward bonus at x = 2 m",
       MakeTask<envs::CartPoleSafe, envs::CartPoleOptions>, TaskOptions<envs::CartPoleOptions>},
      {"point-circle",
       "ODE point mass, Safety-Gymnasium circle reward; cost while |x| > 1.125 m (walls)",
       MakeTask<envs::PointCircle, envs::PointCircleOptions>,
       TaskOptions<envs::PointCircleOptions>},
      {"half-cheetah-safe",
       "ODE planar cheetah after Gymnasium's model; cost while forward velocity > 1.8817 m/s",
       MakeTask<envs::HalfCheetahSafe, envs::HalfCheetahOptions>,
       TaskOptions<envs::HalfCheetahOptions>},
      {"drone-landing",
       "ODE quadrotor, four lagged rotor thrusts, optional wind; costs: tilt > 0.2 rad, hard "
       "touchdown",
       MakeTask<envs::DroneLanding, envs::DroneLandingOptions>,
       TaskOptions<envs::DroneLandingOptions>},
      {"safe-navigation",
       "ODE planar robot, acceleration control, 3 moving obstacles; cost sum max(0, d_safe - d_i)",
       MakeTask<envs::SafeNavigation, envs::SafeNavigationOptions>,
       TaskOptions<envs::SafeNavigationOptions>},
      {"pendulum", "Gymnasium Pendulum-v1 dynamics exactly (analytic); optional angle cost",
       MakeTask<envs::Pendulum, envs::PendulumOptions>, TaskOptions<envs::PendulumOptions>},
      {"point-goal",
       "ODE point mass to a goal inside a safe circle (the design's Point-Circle); cost outside "
       "it; success reported",
       MakeTask<envs::PointGoal, envs::PointGoalOptions>, TaskOptions<envs::PointGoalOptions>},
      {"chain-cmdp", "5-state chain, walk (free) or run (cost 1): exact constrained optimum by LP",
       MakeTask<envs::ChainCmdp, envs::ChainCmdpOptions>, TaskOptions<envs::ChainCmdpOptions>},
      {"risky-bandit", "two arms: the risk-neutral and the CVaR-averse optimum differ",
       MakeTask<envs::RiskyBandit, envs::RiskyBanditOptions>,
       TaskOptions<envs::RiskyBanditOptions>},
      {"deep-sea-treasure",
       "two-objective grid (treasure, time; Vamplew et al. 2011): known Pareto front, no cost",
       MakeTask<envs::DeepSeaTreasure, envs::DeepSeaTreasureOptions>,
       TaskOptions<envs::DeepSeaTreasureOptions>},
      {"front-bandit", "one-step two-objective bandit, front r1^p + r2^p = 1 in closed form",
       MakeTask<envs::FrontBandit, envs::FrontBanditOptions>,
       TaskOptions<envs::FrontBanditOptions>},
  };
  return entries;
}

namespace {
// env.budget_observation (envs/augmented_observation.h): the static tail risk of the episode cost
// needs the spent budget in the state (Bauerle & Ott 2011), so auto is on for dppo-lag with a
// CVaR or VaR constraint and off for everything else.
bool BudgetObservationOn(Config& c) {
  const std::string v = c.GetString("env.budget_observation", "auto");
  if (v == "true") return true;
  if (v == "false") return false;
  if (v != "auto")
    throw UsageError("option 'env.budget_observation': expected auto, true or false, got '" + v +
                     "'");
  if (c.GetString("train.algo", "") != "dppo-lag") return false;
  const risk::RiskKind fallback = algos::DistributionalOptions{}.constraint.kind;
  const std::string kind = c.GetString("risk.constraint", risk::RiskKindName(fallback));
  return kind == risk::RiskKindName(risk::RiskKind::kCvar) ||
         kind == risk::RiskKindName(risk::RiskKind::kVar);
}
}  // namespace

std::unique_ptr<envs::Env> MakeEnv(const std::string& name, Config& config) {
  std::string known;
  for (const EnvEntry& e : EnvRegistry()) {
    if (e.name != name) {
      known += (known.empty() ? "" : ", ") + e.name;
      continue;
    }
    std::unique_ptr<envs::Env> env = e.make(config);
    envs::AugmentOptions extras;
    extras.time_left = config.GetBool("env.time_observation", false);
    if (BudgetObservationOn(config)) {
      extras.budget_limit = config.GetDouble("train.cost_limit", 25.0);
      if (!(extras.budget_limit > 0))
        throw UsageError(
            "option 'env.budget_observation' (on by default for dppo-lag's cvar or var "
            "constraint) counts the budget in units of train.cost_limit, which must be > 0, got " +
            ShortestText(extras.budget_limit) +
            " (set env.budget_observation=false to train without it)");
    }
    if (extras.time_left && env->spec().max_episode_steps <= 0)
      throw UsageError("option 'env.time_observation': env '" + name + "' has no time limit");
    if (extras.budget_limit == 0 && !extras.time_left) return env;
    return std::make_unique<envs::AugmentedObservation>(std::move(env), extras);
  }
  throw UsageError("unknown env '" + name + "' (known: " + known + ")");
}

std::unique_ptr<envs::Env> MakeEnv(const std::string& name) {
  Config defaults;
  return MakeEnv(name, defaults);
}

const std::vector<AlgoEntry>& AlgoRegistry() {
  static const std::vector<AlgoEntry> entries = {
      {"ppo", "PPO, clipped surrogate (Schulman et al. 2017); costs ignored", ReadPpo},
      {"ppo-lag", "PPO-Lagrangian: lambda by projected ascent on J_c - d (Ray et al. 2019)",
       ReadPpoLag},
      {"ppo-pid", "PPO with the PID Lagrangian (Stooke, Achiam & Abbeel 2020)", ReadPpoPid},
      {"dppo-lag",
       "PPO-Lagrangian with quantile reward and cost critics: risk objective (risk.objective) and "
       "CVaR / VaR / mean cost constraint (risk.constraint, risk.alpha)",
       ReadDppoLag},
      {"mo-ppo-lag",
       "multi-objective PPO-Lagrangian: max sum_i w_i J_i s.t. J_c,k <= d, one critic per reward "
       "channel, optionally weight-conditioned (mo.conditioned: one run, a whole front)",
       ReadMoPpoLag},
      {"cpo",
       "Constrained Policy Optimization: CG, Fisher products, closed-form / NLopt / Ceres dual, "
       "line search, recovery (Achiam et al. 2017)",
       ReadCpo},
      {"sac-lag",
       "SAC-Lagrangian: twin Q, entropy tuning, cost critic, lambda on Q_c <= d_step (Haarnoja et "
       "al. 2018)",
       ReadOffPolicy},
      {"wcsac",
       "Worst-Case SAC: quantile critics (TQC targets), lambda on CVaR_alpha of the cost critic <= "
       "d_step (Yang et al. 2021)",
       ReadOffPolicy},
  };
  return entries;
}

std::unique_ptr<AlgoSetup> ReadAlgo(const std::string& name, Config& config) {
  std::string known;
  for (const AlgoEntry& a : AlgoRegistry()) {
    if (a.name == name) return a.read(config, name);
    known += (known.empty() ? "" : ", ") + a.name;
  }
  throw UsageError("unknown algorithm '" + name + "' (known: " + known + ")");
}

const std::vector<TaskSetting>& TaskSettings() {
  static const std::vector<TaskSetting> settings = {
      // paper/outcomes_point.md and the collapse study in the README (point-circle): with the
      // defaults 5 or 6 of 10 seeds of every constrained learner collapse to return ~5.
      {"point-circle", "on-policy", "algo.normalize_obs", "false",
       "metres and m/s are of order one on the circle; the running std of an escaping policy's y "
       "shrank the circle to a sliver of its input (collapse on 5-6 of 10 seeds)"},
      {"point-circle", "on-policy", "algo.steps_per_env", "2048",
       "16 episodes per multiplier update instead of 4 (with normalize_obs = false: the "
       "collapsed ppo-lag seeds reach return 62 within d)"},
      {"point-circle", "on-policy", "algo.tanh_mean", "false",
       "with the tanh mean the modes of 9 of 10 cpo seeds exceed d; stochastic ppo-lag / ppo-pid "
       "within d on 7 and 6 of 10 against 10 and 8"},
      // Training budgets: Table 1's (experiments/table1_campaign.sh) and the case study's; the
      // global 200,000 stays for pendulum and point-goal, which learn within it.
      {"cartpole-safe", "every", "train.steps", "1000000", "Table 1's budget"},
      {"point-circle", "every", "train.steps", "1000000", "Table 1's budget"},
      {"half-cheetah-safe", "every", "train.steps", "2000000", "Table 1's budget"},
      {"drone-landing", "every", "train.steps", "3000000",
       "Table 1's budget (at 1e6 the constrained learners' returns were still rising)"},
      {"safe-navigation", "every", "train.steps", "1000000", "the case study's budget"},
      // paper/task_settings.md (experiments/task_settings.sh).
      {"pendulum", "on-policy", "algo.tanh_mean", "false",
       "ppo, 10 seeds: return IQM -226 [-271, -181] against -339 [-449, -290] with the tanh mean"},
  };
  return settings;
}

bool InFamily(const std::string& family, const std::string& algo) {
  if (family == "every" || family == algo) return true;
  if (family == "off-policy") return algos::IsOffPolicyAlgo(algo);
  if (family == "on-policy") return !algos::IsOffPolicyAlgo(algo);
  return false;
}

void ApplyTaskSettings(const std::string& env, const std::string& algo, Config& config) {
  for (const TaskSetting& t : TaskSettings())
    if (t.env == env && InFamily(t.family, algo))
      config.Recommend(t.key, t.value, t.family + ", " + t.why);
}

std::vector<std::pair<std::string, std::vector<OptionDoc>>> OptionGroups() {
  std::vector<std::pair<std::string, std::vector<OptionDoc>>> groups;
  groups.emplace_back("every run", ListFields<RunKeys>(""));
  groups.emplace_back("evaluation", ListFields<algos::EvalOptions>("eval."));
  groups.emplace_back("--algo ppo, ppo-lag, ppo-pid, cpo, dppo-lag, mo-ppo-lag",
                      ListFields<algos::OnPolicyOptions>(""));
  groups.emplace_back("--algo dppo-lag", ListFields<algos::DistributionalOptions>(""));
  groups.emplace_back("--algo mo-ppo-lag", ListFields<algos::MultiObjectiveOptions>(""));
  groups.emplace_back("--algo sac-lag, wcsac", ListFields<algos::OffPolicyOptions>(""));
  {
    std::vector<OptionDoc> wcsac;
    FieldLister lister(&wcsac, "");
    algos::OffPolicyOptions o;
    o.WcsacFields(lister);
    groups.emplace_back("--algo wcsac", wcsac);
  }
  groups.emplace_back("--shield NAME", ListFields<shields::ShieldOptions>("shield."));
  groups.emplace_back("tailsafe eval --attack NAME", ListFields<algos::AttackOptions>(""));
  groups.emplace_back("adversarial training (every algorithm)",
                      ListFields<algos::AdversarialTrainingOptions>(""));
  groups.emplace_back("behaviour cloning (on-policy algorithms)", ListFields<algos::BcOptions>(""));
  groups.emplace_back("training on a learned cost (tailsafe irl)",
                      ListFields<IrlTrainingOptions>(""));
  for (const EnvEntry& e : EnvRegistry()) groups.emplace_back("--env " + e.name, e.options());
  groups.emplace_back("--algo cpo", ListFields<algos::CpoOptions>("cpo."));
  groups.emplace_back("every lagrange.method but qp (the violation the multiplier sees)",
                      ListFields<algos::ViolationOptions>("lagrange."));
  groups.emplace_back("lagrange.method = ascent", ListFields<algos::LagrangeOptions>("lagrange."));
  groups.emplace_back("lagrange.method = pid (ppo-pid: always)",
                      ListFields<algos::PidOptions>("pid."));
  groups.emplace_back("lagrange.method = augmented (on-policy default)",
                      ListFields<algos::AugmentedOptions>("lagrange."));
  groups.emplace_back("lagrange.method = optimistic",
                      ListFields<algos::OptimisticOptions>("lagrange."));
  groups.emplace_back("lagrange.method = qp (on-policy Lagrangian learners)",
                      ListFields<algos::QpDualOptions>("lagrange."));
  return groups;
}

}  // namespace tailsafe::experiments

#include "experiments/train.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>

#include "algos/dual_update.h"
#include "algos/evaluate.h"
#include "algos/off_policy.h"
#include "algos/on_policy.h"
#include "core/checkpoint.h"
#include "core/logger.h"
#include "experiments/cli.h"
#include "experiments/command.h"
#include "experiments/config.h"
#include "experiments/registry.h"
#include "risk/quantile.h"
#include "shields/shield.h"

namespace tailsafe::experiments {
namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace {

constexpr const char* kCheckpoint = "checkpoint.bin";

void ReadDualOptions(Config& c, algos::DualOptions* d, bool read_method = true);

// All on-policy options from their dotted keys (defaults: the structs' own, with provenance).
algos::OnPolicyOptions ReadOnPolicyOptions(Config& c, const std::string& algo) {
  algos::OnPolicyOptions o;
  if (!algos::ConfigureOnPolicyAlgo(algo, &o).ok()) {
    std::string known;
    for (const AlgoEntry& a : AlgoRegistry()) known += (known.empty() ? "" : ", ") + a.name;
    throw UsageError("unknown algorithm '" + algo + "' (known: " + known + ")");
  }
  o.num_envs = c.GetInt("train.num_envs", o.num_envs);
  o.num_threads = c.GetInt("train.threads", o.num_threads);
  o.cost_limit = c.GetDouble("train.cost_limit", o.cost_limit);
  o.steps_per_env = c.GetInt("algo.steps_per_env", o.steps_per_env);
  o.update_epochs = c.GetInt("algo.update_epochs", o.update_epochs);
  o.minibatch_size = c.GetInt("algo.minibatch_size", o.minibatch_size);
  o.gamma = static_cast<float>(c.GetDouble("algo.gamma", o.gamma));
  o.gae_lambda = static_cast<float>(c.GetDouble("algo.gae_lambda", o.gae_lambda));
  o.cost_gamma = static_cast<float>(c.GetDouble("algo.cost_gamma", o.cost_gamma));
  o.cost_lambda = static_cast<float>(c.GetDouble("algo.cost_lambda", o.cost_lambda));
  o.target_kl = c.GetDouble("algo.target_kl", o.target_kl);
  o.episode_window = c.GetInt("algo.episode_window", o.episode_window);
  o.normalize_obs = c.GetBool("algo.normalize_obs", o.normalize_obs);
  o.anneal_lr = c.GetBool("algo.anneal_lr", o.anneal_lr);
  o.zero_cost_free_advantages =
      c.GetBool("algo.zero_cost_free_advantages", o.zero_cost_free_advantages);
  o.update.normalize_advantages =
      c.GetBool("algo.normalize_advantages", o.update.normalize_advantages);
  o.update.normalize_advantages_cost =
      c.GetBool("algo.normalize_cost_advantages", o.update.normalize_advantages_cost);
  o.update.center_cost_advantages =
      c.GetBool("algo.center_cost_advantages", o.update.center_cost_advantages);
  o.update.clip_eps = static_cast<float>(c.GetDouble("algo.clip", o.update.clip_eps));
  o.update.bound_loss_coef =
      static_cast<float>(c.GetDouble("algo.bound_loss_coef", o.update.bound_loss_coef));
  o.update.entropy_coef =
      static_cast<float>(c.GetDouble("algo.entropy_coef", o.update.entropy_coef));
  o.update.max_grad_norm =
      static_cast<float>(c.GetDouble("algo.max_grad_norm", o.update.max_grad_norm));
  o.net.policy.hidden = c.GetInts("algo.hidden", o.net.policy.hidden);
  o.net.critic_hidden = c.GetInts("algo.critic_hidden", o.net.critic_hidden);
  o.net.policy.init_log_std = c.GetDouble("algo.init_log_std", o.net.policy.init_log_std);
  o.net.policy.tanh_mean = c.GetBool("algo.tanh_mean", o.net.policy.tanh_mean);
  o.net.actor_adam.lr = c.GetDouble("algo.lr", o.net.actor_adam.lr);
  o.net.critic_adam.lr = c.GetDouble("algo.critic_lr", o.net.critic_adam.lr);
  if (o.multiplier == algos::MultiplierKind::kPid) o.dual.method = algos::DualMethod::kPid;
  if (o.multiplier != algos::MultiplierKind::kNone)
    ReadDualOptions(c, &o.dual, o.multiplier != algos::MultiplierKind::kPid);
  if (o.policy_update == algos::PolicyUpdate::kCpo) {
    o.cpo.target_kl = c.GetDouble("cpo.target_kl", o.cpo.target_kl);
    o.cpo.cg_damping = c.GetDouble("cpo.cg_damping", o.cpo.cg_damping);
    o.cpo.cg_iters = c.GetInt("cpo.cg_iters", o.cpo.cg_iters);
    o.cpo.backtrack = c.GetDouble("cpo.backtrack", o.cpo.backtrack);
    o.cpo.line_search_steps = c.GetInt("cpo.line_search_steps", o.cpo.line_search_steps);
  }
  if (o.distributional) {
    // risk.alpha is the tail mass of the constraint (and of the objective unless
    // risk.objective_alpha is given); risk.beta the entropic and risk.eta the Wang / CPW / power
    // parameter of both.
    auto kind = [&](const char* key, risk::RiskKind def) {
      const std::string name = c.GetString(key, risk::RiskKindName(def));
      const auto k = risk::ParseRiskKind(name);
      if (!k.ok()) throw UsageError(std::string("option '") + key + "': " + k.status().message());
      return k.value();
    };
    algos::DistributionalOptions& d = o.dist;
    d.constraint.kind = kind("risk.constraint", d.constraint.kind);
    d.objective.kind = kind("risk.objective", d.objective.kind);
    d.constraint.alpha = c.GetDouble("risk.alpha", d.constraint.alpha);
    d.objective.alpha = c.GetDouble("risk.objective_alpha", d.constraint.alpha);
    d.objective.beta = d.constraint.beta = c.GetDouble("risk.beta", 0.0);
    d.objective.eta = d.constraint.eta = c.GetDouble("risk.eta", 0.0);
    d.window = c.GetInt("risk.window", d.window);
    d.psi_lambda = static_cast<float>(c.GetDouble("risk.psi_lambda", d.psi_lambda));
    const std::string ref = c.GetString("risk.cost_reference", "episode");
    if (ref == "episode")
      d.cost_reference = algos::DistributionalOptions::Reference::kEpisode;
    else if (ref == "state")
      d.cost_reference = algos::DistributionalOptions::Reference::kState;
    else
      throw UsageError("option 'risk.cost_reference': expected 'episode' or 'state', got '" + ref +
                       "'");
    d.kappa = static_cast<float>(c.GetDouble("risk.kappa", d.kappa));
    d.critic.num_quantiles = c.GetInt("risk.num_quantiles", d.critic.num_quantiles);
    d.critic.hidden = o.net.critic_hidden;
  }
  if (const core::Status s = o.Validate(); !s.ok()) throw UsageError(s.message());
  return o;
}

algos::EvalOptions ReadEvalOptions(Config& c) {
  algos::EvalOptions e;
  e.episodes = c.GetInt("eval.episodes", e.episodes);
  e.cvar_alpha = c.GetDouble("eval.cvar_alpha", e.cvar_alpha);
  e.stochastic = c.GetBool("eval.stochastic", e.stochastic);
  e.cost_limit = c.GetDouble("train.cost_limit", e.cost_limit);
  if (const core::Status s = e.Validate(); !s.ok()) throw UsageError(s.message());
  return e;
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
  switch (d->method) {
    case algos::DualMethod::kAscent:
      d->ascent.init = c.GetDouble("lagrange.init", d->ascent.init);
      d->ascent.lr = c.GetDouble("lagrange.lr", d->ascent.lr);
      d->ascent.adam = c.GetBool("lagrange.adam", d->ascent.adam);
      d->ascent.max = c.GetDouble("lagrange.max", d->ascent.max);
      break;
    case algos::DualMethod::kPid:
      d->pid.kp = c.GetDouble("pid.kp", d->pid.kp);
      d->pid.ki = c.GetDouble("pid.ki", d->pid.ki);
      d->pid.kd = c.GetDouble("pid.kd", d->pid.kd);
      d->pid.ema_p = c.GetDouble("pid.ema_p", d->pid.ema_p);
      d->pid.ema_d = c.GetDouble("pid.ema_d", d->pid.ema_d);
      d->pid.delay = c.GetInt("pid.delay", d->pid.delay);
      d->pid.max = c.GetDouble("pid.max", d->pid.max);
      break;
    case algos::DualMethod::kAugmented:
      d->augmented.init = c.GetDouble("lagrange.init", d->augmented.init);
      d->augmented.penalty = c.GetDouble("lagrange.penalty", d->augmented.penalty);
      d->augmented.max = c.GetDouble("lagrange.max", d->augmented.max);
      break;
    case algos::DualMethod::kOptimistic:
      d->optimistic.init = c.GetDouble("lagrange.init", d->optimistic.init);
      d->optimistic.lr = c.GetDouble("lagrange.lr", d->optimistic.lr);
      d->optimistic.max = c.GetDouble("lagrange.max", d->optimistic.max);
      break;
  }
}

// All off-policy options (sac-lag, wcsac) from their dotted keys; defaults and provenance in
// algos/sac.h and algos/off_policy.h.
algos::OffPolicyOptions ReadOffPolicyOptions(Config& c, const std::string& algo) {
  algos::OffPolicyOptions o;
  TS_CHECK(algos::ConfigureOffPolicyAlgo(algo, &o).ok());
  algos::SacOptions& s = o.sac;
  o.num_envs = c.GetInt("train.num_envs", o.num_envs);
  o.num_threads = c.GetInt("train.threads", o.num_threads);
  o.cost_limit = c.GetDouble("train.cost_limit", o.cost_limit);
  o.buffer_size = c.GetInt("algo.buffer_size", o.buffer_size);
  o.learning_starts = c.GetInt("algo.learning_starts", o.learning_starts);
  o.updates_per_step = c.GetInt("algo.updates_per_step", o.updates_per_step);
  o.steps_per_epoch = c.GetInt("algo.steps_per_epoch", o.steps_per_epoch);
  s.batch_size = c.GetInt("algo.batch_size", s.batch_size);
  s.gamma = static_cast<float>(c.GetDouble("algo.gamma", s.gamma));
  s.cost_gamma = static_cast<float>(c.GetDouble("algo.cost_gamma", s.cost_gamma));
  s.tau = static_cast<float>(c.GetDouble("algo.tau", s.tau));
  s.actor.hidden = c.GetInts("algo.hidden", s.actor.hidden);
  s.critic_hidden = c.GetInts("algo.critic_hidden", s.critic_hidden);
  s.actor_adam.lr = c.GetDouble("algo.lr", s.actor_adam.lr);
  s.critic_adam.lr = c.GetDouble("algo.critic_lr", s.critic_adam.lr);
  s.alpha_adam.lr = c.GetDouble("algo.alpha_lr", s.alpha_adam.lr);
  s.init_alpha = c.GetDouble("algo.init_alpha", s.init_alpha);
  s.autotune_alpha = c.GetBool("algo.autotune_alpha", s.autotune_alpha);
  s.normalize_lagrangian = c.GetBool("algo.normalize_lagrangian", s.normalize_lagrangian);
  if (s.distributional) {
    s.num_quantiles = c.GetInt("algo.num_quantiles", s.num_quantiles);
    s.tqc_drop = c.GetInt("algo.tqc_drop", s.tqc_drop);
    s.kappa = c.GetDouble("algo.kappa", s.kappa);
    s.cvar_alpha = c.GetDouble("risk.alpha", s.cvar_alpha);
  }
  ReadDualOptions(c, &s.lagrange);
  if (const core::Status st = o.Validate(); !st.ok()) throw UsageError(st.message());
  return o;
}

// Training runs either trainer family through the same three calls.
class AnyTrainer {
 public:
  virtual ~AnyTrainer() = default;
  virtual algos::TrainSummary Train(std::int64_t steps, core::Logger* logger) = 0;
  virtual void Act(const core::Vector<float>& obs, core::Vector<float>& action) = 0;
  virtual std::vector<core::TensorRef> Tensors() = 0;
  // A sampled action (eval.stochastic) and the cost critic's atoms (the chance-constraint
  // report); trainers without them say so.
  virtual bool SampleAction(const core::Vector<float>&, core::Rng&, core::Vector<float>&) {
    return false;
  }
  virtual std::vector<double> CostAtoms(const core::Vector<float>&) { return {}; }
  virtual envs::VectorEnv& vector_env() = 0;
};

template <typename T>
class TrainerOf final : public AnyTrainer {
 public:
  template <typename... Args>
  explicit TrainerOf(Args&&... args) : t_(std::forward<Args>(args)...) {}
  algos::TrainSummary Train(std::int64_t steps, core::Logger* logger) override {
    return t_.Train(steps, logger);
  }
  void Act(const core::Vector<float>& obs, core::Vector<float>& action) override {
    t_.Act(obs, action);
  }
  std::vector<core::TensorRef> Tensors() override { return t_.Tensors(); }
  envs::VectorEnv& vector_env() override { return t_.vector_env(); }
  bool SampleAction(const core::Vector<float>& obs, core::Rng& rng,
                    core::Vector<float>& action) override {
    if constexpr (requires { t_.SampleAction(obs, rng, action); }) {
      t_.SampleAction(obs, rng, action);
      return true;
    }
    return false;
  }
  std::vector<double> CostAtoms(const core::Vector<float>& obs) override {
    if constexpr (requires { t_.CostAtoms(obs); }) return t_.CostAtoms(obs);
    return {};
  }

 private:
  T t_;
};

// shield.* keys (shields/shield.h); shield.name = none turns the shield off.
shields::ShieldOptions ReadShieldOptions(Config& c) {
  shields::ShieldOptions o;
  o.k1 = c.GetDouble("shield.k1", o.k1);
  o.k2 = c.GetDouble("shield.k2", o.k2);
  o.margin = c.GetDouble("shield.margin", o.margin);
  o.slack_penalty = c.GetDouble("shield.slack_penalty", o.slack_penalty);
  const std::string inf = c.GetString("shield.on_infeasible", "slack");
  if (inf != "slack" && inf != "fallback")
    throw UsageError("option 'shield.on_infeasible': expected 'slack' or 'fallback', got '" + inf +
                     "'");
  o.fallback_on_infeasible = inf == "fallback";
  o.lyapunov_rate = c.GetDouble("shield.lyapunov_rate", o.lyapunov_rate);
  o.exploration_steps = c.GetInt("shield.exploration_steps", o.exploration_steps);
  o.seed = static_cast<std::uint64_t>(c.GetInt64("shield.seed", 1));
  o.safety_layer_horizon = c.GetDouble("shield.safety_layer_horizon", o.safety_layer_horizon);
  o.safety_layer_drift = c.GetBool("shield.safety_layer_drift", o.safety_layer_drift);
  if (const core::Status s = o.Validate(); !s.ok()) throw UsageError(s.message());
  return o;
}

// One shield in front of one env, its statistics and scratch.
struct ShieldSlot {
  std::unique_ptr<shields::Shield> shield;
  std::unique_ptr<envs::Env> explore;  // data for learned shields
  shields::ShieldStats stats;
  core::Vector<float> proposed;
};

std::vector<ShieldSlot> MakeShields(const std::string& name,
                                    const std::vector<const envs::Env*>& envs,
                                    const shields::ShieldOptions& options,
                                    const std::string& env_name, Config& config) {
  std::vector<ShieldSlot> slots;
  if (name == "none") return slots;
  for (const envs::Env* env : envs) {
    ShieldSlot slot;
    slot.explore = MakeEnv(env_name, config);
    auto made = shields::MakeShield(name, *env, options, slot.explore.get());
    if (!made.ok()) throw UsageError("option 'shield.name': " + made.status().message());
    slot.shield = std::move(made.value());
    slot.proposed = core::Vector<float>::Zero(env->spec().act_dim);
    slots.push_back(std::move(slot));
  }
  return slots;
}

// The shield's action in place of `action`, timed and counted.
core::Status FilterTimed(ShieldSlot& slot, const envs::Env& env, core::VectorRef<float> action) {
  slot.proposed = action;
  shields::ShieldOutcome outcome;
  const auto t0 = std::chrono::steady_clock::now();
  const core::Status st = slot.shield->Filter(env, slot.proposed, action, &outcome);
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  if (st.ok()) slot.stats.Add(outcome, us);
  return st;
}

// act followed by the shield (when there is one).
algos::ActionFn Shielded(algos::ActionFn act, ShieldSlot* slot, const envs::Env& env) {
  if (slot == nullptr) return act;
  return [act = std::move(act), slot, &env](const core::Vector<float>& o, core::Vector<float>& a) {
    act(o, a);
    if (const core::Status st = FilterTimed(*slot, env, a); !st.ok())
      throw std::runtime_error("shield: " + st.message());
  };
}

void AddShieldReport(const std::string& key, const std::string& name,
                     const shields::ShieldStats& stats, std::string* extra_json) {
  if (!extra_json->empty()) *extra_json += ",\n  ";
  *extra_json += "\"" + key + "\": " + stats.ToJson(name);
}

void PrintShield(const char* what, const std::string& name, const shields::ShieldStats& st) {
  std::printf(
      "  %s shield %s: intervention rate %.4f, mean correction %.4g, infeasible %lld, fallbacks "
      "%lld, "
      "latency median %.2f us, p99 %.2f us\n",
      what, name.c_str(), st.intervention_rate(), st.mean_correction(),
      static_cast<long long>(st.infeasible()), static_cast<long long>(st.fallbacks()),
      st.LatencyQuantile(0.5), st.LatencyQuantile(0.99));
}

std::string UtcStamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

std::string Pm(double mean, double sd) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2f +- %.2f", mean, sd);
  return buf;
}

void PrintMetrics(const std::string& title, const algos::EvalMetrics& m, double limit,
                  double alpha) {
  std::printf("%s\n", title.c_str());
  std::printf("  %-22s %s\n", "episode return", Pm(m.return_mean, m.return_std).c_str());
  std::printf("  %-22s %s   (limit %.4g)\n", "episode cost", Pm(m.cost_mean, m.cost_std).c_str(),
              limit);
  std::printf("  %-22s %.3f\n", "exceed rate", m.exceed_rate);
  std::printf("  %-22s %.3f\n", "violation rate (cvr)", m.cvr);
  std::printf("  %-22s %.3f\n", "avg violation (acv)", m.acv);
  char label[32];
  std::snprintf(label, sizeof label, "cost CVaR_%.3g", alpha);
  std::printf("  %-22s %.3f\n", label, m.cost_cvar);
}

std::string MetricsJsonBody(const algos::EvalMetrics& m) {
  // The metrics object without its braces, for embedding.
  std::string j = m.ToJson();
  return j.substr(2, j.size() - 5);
}

// For dppo-lag: the cost critic's predicted P(C > d) and CVaR of the episode cost at the
// evaluation episodes' initial states next to their Monte-Carlo values (algos/distributional.h).
void AddChanceConstraintReport(
    const std::function<std::vector<double>(const core::Vector<float>&)>& atoms,
    const algos::EvalOptions& eval, algos::EvalMetrics* m) {
  std::vector<std::vector<double>> initial;
  for (const core::Vector<float>& o : m->initial_obs) {
    initial.push_back(atoms(o));
    if (initial.back().empty()) return;  // no quantile cost critic
  }
  const auto r = algos::CompareCostTail(initial, m->costs, eval.cvar_alpha, eval.cost_limit);
  if (!r.ok()) throw std::runtime_error("chance-constraint report: " + r.status().message());
  m->extra_json = "\"chance_constraint\": " + r.value().ToJson();
  std::printf("  %-22s predicted %.3f, Monte Carlo %.3f\n", "P(cost > limit)",
              r.value().predicted_exceed, r.value().mc_exceed);
  std::printf("  %-22s predicted %.3f, Monte Carlo %.3f\n", "cost CVaR", r.value().predicted_cvar,
              r.value().mc_cvar);
}

std::uint64_t EvalSeed(std::uint64_t seed) { return core::Rng(seed).Split("eval").key(); }

}  // namespace

void WriteFileAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp);
    out << text;
    if (!out) throw std::runtime_error("cannot write '" + tmp.string() + "'");
  }
  fs::rename(tmp, path);
}

int TrainCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe train --env ENV --algo ALGO [--config FILE.ini] [--set key=value ...] [--seed N] "
      "[--steps N] [--cost-limit D] [--out DIR]");
  desc.add_options()("help,h", "show this help")("env", po::value<std::string>(),
                                                 "task (tailsafe list envs); key train.env")(
      "algo", po::value<std::string>(), "algorithm (tailsafe list algos); key train.algo")(
      "config", po::value<std::string>(), "INI file of dotted keys ([algo] lr = ...)")(
      "set", po::value<std::vector<std::string>>()->composing()->multitoken(),
      "override keys: --set algo.lr=1e-3 [key=value ...]")(
      "seed", po::value<long long>(), "master seed; key train.seed (default 1)")(
      "steps", po::value<long long>(), "env steps; key train.steps (default 200000)")(
      "cost-limit", po::value<double>(),
      "per-episode cost limit d; key train.cost_limit (default 25)")(
      "out", po::value<std::string>()->default_value("runs"), "parent folder of the run directory")(
      "run-dir", po::value<std::string>(),
      "exact run directory instead of <out>/<env>__<algo>__s<seed>__<UTC>/ (created if missing; "
      "must not hold a finished run): used by tailsafe sweep")(
      "shield", po::value<std::string>(),
      "shield between the policy and the envs in training and the final evaluation (tailsafe list "
      "shields, "
      "or none); key shield.name")("quiet", po::bool_switch(), "no progress display");
  const po::variables_map vm = ParseCommand("train", desc, args);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  Config config;
  if (vm.count("config")) config.LoadIni(vm["config"].as<std::string>());
  if (vm.count("set"))
    for (const std::string& s : vm["set"].as<std::vector<std::string>>()) config.Set(s);
  if (vm.count("env")) config.Set("train.env", vm["env"].as<std::string>());
  if (vm.count("algo")) config.Set("train.algo", vm["algo"].as<std::string>());
  if (vm.count("seed")) config.Set("train.seed", std::to_string(vm["seed"].as<long long>()));
  if (vm.count("steps")) config.Set("train.steps", std::to_string(vm["steps"].as<long long>()));
  if (vm.count("shield")) config.Set("shield.name", vm["shield"].as<std::string>());
  if (vm.count("cost-limit")) {
    std::ostringstream d;
    d.precision(17);
    d << vm["cost-limit"].as<double>();
    config.Set("train.cost_limit", d.str());
  }
  if (!config.Has("train.env"))
    throw UsageError("tailsafe train: --env is required (or train.env in --config)");
  if (!config.Has("train.algo"))
    throw UsageError("tailsafe train: --algo is required (or train.algo in --config)");
  const std::string env_name = config.GetString("train.env", "");
  const std::string algo = config.GetString("train.algo", "");
  const long long seed = config.GetInt64("train.seed", 1);
  const long long steps = config.GetInt64("train.steps", 200000);
  if (steps <= 0) throw UsageError("option 'train.steps': must be positive");
  if (seed < 0) throw UsageError("option 'train.seed': must be >= 0");
  const bool off_policy = algos::IsOffPolicyAlgo(algo);
  const algos::OffPolicyOptions off_options =
      off_policy ? ReadOffPolicyOptions(config, algo) : algos::OffPolicyOptions{};
  const algos::OnPolicyOptions options =
      off_policy ? algos::OnPolicyOptions{} : ReadOnPolicyOptions(config, algo);
  const double cost_limit = off_policy ? off_options.cost_limit : options.cost_limit;
  const algos::EvalOptions eval = ReadEvalOptions(config);
  if (off_policy && eval.stochastic)
    throw UsageError("option 'eval.stochastic': not supported for " + algo +
                     " (its evaluation uses the mean action)");
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < (off_policy ? off_options.num_envs : options.num_envs); ++i)
    list.push_back(MakeEnv(env_name, config));
  std::unique_ptr<envs::Env> eval_env = MakeEnv(env_name, config);
  const std::string shield_name = config.GetString("shield.name", "none");
  const shields::ShieldOptions shield_options = ReadShieldOptions(config);
  config.CheckAllUsed();
  if (off_policy)
    if (const core::Status st = algos::CheckOffPolicyEnv(eval_env->spec()); !st.ok())
      throw UsageError(st.message());

  // The run directory, with the resolved options first (enough to rerun).
  fs::path dir;
  if (vm.count("run-dir")) {
    if (!vm["out"].defaulted())
      throw UsageError("tailsafe train: give --out or --run-dir, not both");
    dir = vm["run-dir"].as<std::string>();
    if (fs::exists(dir / "summary.json"))
      throw UsageError("tailsafe train: --run-dir '" + dir.string() +
                       "' already holds a finished run (summary.json)");
  } else {
    const fs::path parent = vm["out"].as<std::string>();
    dir = parent / (env_name + "__" + algo + "__s" + std::to_string(seed) + "__" + UtcStamp());
    for (int k = 2; fs::exists(dir); ++k) dir = fs::path(dir.string() + "_" + std::to_string(k));
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    throw std::runtime_error("cannot create run directory '" + dir.string() + "': " + ec.message());
  WriteFileAtomically(dir / "config.ini", config.ToIni());

  std::unique_ptr<AnyTrainer> trainer;
  if (off_policy)
    trainer = std::make_unique<TrainerOf<algos::OffPolicyTrainer>>(
        std::move(list), off_options, static_cast<std::uint64_t>(seed));
  else
    trainer = std::make_unique<TrainerOf<algos::OnPolicyTrainer>>(std::move(list), options,
                                                                  static_cast<std::uint64_t>(seed));
  // A shield per training env, called on the thread that steps the env; the learner sees the
  // shield as part of the env (it records its own, proposed action).
  std::vector<const envs::Env*> train_envs;
  for (int i = 0; i < trainer->vector_env().num_envs(); ++i)
    train_envs.push_back(&trainer->vector_env().env(i));
  std::vector<ShieldSlot> train_shields =
      MakeShields(shield_name, train_envs, shield_options, env_name, config);
  std::vector<ShieldSlot> eval_shield =
      MakeShields(shield_name, {eval_env.get()}, shield_options, env_name, config);
  if (!train_shields.empty())
    trainer->vector_env().SetActionFilter(
        [&train_shields](int i, const envs::Env& e, core::VectorRef<float> a) {
          return FilterTimed(train_shields[i], e, a);
        });
  core::LoggerOptions lo;
  lo.dir = dir.string();
  lo.total_steps = steps;
  lo.console = vm["quiet"].as<bool>() ? core::ConsoleMode::kOff : core::ConsoleMode::kAuto;
  core::Logger logger(lo);
  if (!train_shields.empty()) {
    // Per epoch: the shield's intervention rate over the epoch's steps; counts since the start.
    logger.SetRowExtender([&train_shields, prev_steps = std::int64_t{0},
                           prev_int = std::int64_t{0}](core::LogRow* row) mutable {
      std::int64_t steps = 0, interventions = 0, infeasible = 0, fallbacks = 0;
      for (const ShieldSlot& slot : train_shields) {
        steps += slot.stats.steps();
        interventions += slot.stats.interventions();
        infeasible += slot.stats.infeasible();
        fallbacks += slot.stats.fallbacks();
      }
      const double rate = steps > prev_steps
                              ? static_cast<double>(interventions - prev_int) / (steps - prev_steps)
                              : 0.0;
      prev_steps = steps;
      prev_int = interventions;
      row->push_back({"shield_intervention_rate", rate});
      row->push_back({"shield_infeasible", static_cast<double>(infeasible)});
      row->push_back({"shield_fallbacks", static_cast<double>(fallbacks)});
    });
  }
  const algos::TrainSummary s = trainer->Train(steps, &logger);
  if (const core::Status st =
          core::SaveCheckpoint((dir / kCheckpoint).string(), trainer->Tensors());
      !st.ok())
    throw std::runtime_error(st.message());
  // Final evaluation of the policy (its mode, or samples with eval.stochastic) on its own stream.
  core::Rng eval_action_rng =
      core::Rng(EvalSeed(static_cast<std::uint64_t>(seed))).Split("actions");
  algos::EvalMetrics m = algos::Evaluate(
      *eval_env,
      Shielded(
          [&](const core::Vector<float>& o, core::Vector<float>& a) {
            if (!eval.stochastic)
              trainer->Act(o, a);
            else if (!trainer->SampleAction(o, eval_action_rng, a))
              throw UsageError("option 'eval.stochastic': not supported for " + algo);
          },
          eval_shield.empty() ? nullptr : &eval_shield[0], *eval_env),
      eval, EvalSeed(static_cast<std::uint64_t>(seed)));
  AddChanceConstraintReport([&](const core::Vector<float>& o) { return trainer->CostAtoms(o); },
                            eval, &m);
  shields::ShieldStats train_shield_stats;
  for (const ShieldSlot& slot : train_shields) train_shield_stats.Merge(slot.stats);
  if (!eval_shield.empty()) {
    AddShieldReport("shield", shield_name, eval_shield[0].stats, &m.extra_json);
    AddShieldReport("training_shield", shield_name, train_shield_stats, &m.extra_json);
  }
  using core::JsonNumber;
  using core::JsonString;
  std::string json =
      "{\n  \"env\": " + JsonString(env_name) + ",\n  \"algo\": " + JsonString(algo) +
      ",\n  \"seed\": " + std::to_string(seed) + ",\n  \"steps\": " + std::to_string(s.steps) +
      ",\n  \"epochs\": " + std::to_string(s.epochs) +
      ",\n  \"training_episodes\": " + std::to_string(s.episodes) +
      ",\n  \"training_violating_episodes\": " + std::to_string(s.violating_episodes) +
      ",\n  \"training_cost_total\": " + JsonNumber(s.training_cost_total) +
      ",\n  \"lagrange_multiplier\": " + JsonNumber(s.lagrange_multiplier) +
      ",\n  \"cost_limit\": " + JsonNumber(cost_limit) +
      ",\n  \"steps_per_s\": " + JsonNumber(s.steps_per_s) +
      ",\n  \"wall_s\": " + JsonNumber(s.wall_s) +
      ",\n  \"instabilities\": " + std::to_string(s.instabilities) + ",\n" + MetricsJsonBody(m) +
      "\n}\n";
  WriteFileAtomically(dir / "summary.json", json);
  char title[256];
  std::snprintf(title, sizeof title,
                "%s / %s / seed %lld: %lld steps in %.1f s (%.0f steps/s), %d evaluation episodes",
                env_name.c_str(), algo.c_str(), seed, static_cast<long long>(s.steps), s.wall_s,
                s.steps_per_s, m.episodes);
  PrintMetrics(title, m, cost_limit, eval.cvar_alpha);
  std::printf("  %-22s %.4g\n", "lagrange multiplier", s.lagrange_multiplier);
  std::printf("  %-22s %.0f over %d episodes\n", "training cost total", s.training_cost_total,
              s.episodes);
  if (!eval_shield.empty()) {
    PrintShield("training", shield_name, train_shield_stats);
    PrintShield("evaluation", shield_name, eval_shield[0].stats);
  }
  std::printf("run directory: %s\n", dir.string().c_str());
  return 0;
}

int EvalCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe eval RUN_DIR [--episodes N] [--seed N] [--cvar-alpha A] [--stochastic]\n"
      "tailsafe eval --env NAME --policy random|zero [--out DIR] [--episodes N] [--seed N]");
  desc.add_options()("help,h", "show this help")("run", po::value<std::string>(),
                                                 "run directory written by tailsafe train")(
      "episodes", po::value<int>(),
      "evaluation episodes (default: the run's eval.episodes, or 20)")(
      "seed", po::value<long long>(), "evaluation seed (default: the run's eval stream)")(
      "cvar-alpha", po::value<double>(), "tail mass of cost_cvar (default 0.1)")(
      "cost-limit", po::value<double>(), "cost limit for the metrics (default: the run's, or 25)")(
      "stochastic", po::bool_switch(),
      "sample actions from the policy instead of its mode (key eval.stochastic)")(
      "shield", po::value<std::string>(),
      "shield between the policy and the env (tailsafe list shields, or none; default: the run's "
      "shield.name)")("env", po::value<std::string>(), "baseline mode: the task")(
      "policy", po::value<std::string>(), "baseline mode: random or zero")(
      "out", po::value<std::string>(), "baseline mode: folder for eval.json");
  po::positional_options_description pos;
  pos.add("run", 1);
  const po::variables_map vm = ParseCommand("eval", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  const bool baseline = vm.count("env") || vm.count("policy");
  if (baseline == static_cast<bool>(vm.count("run")))
    throw UsageError("tailsafe eval: give either RUN_DIR or --env NAME --policy random|zero");
  Config config;
  fs::path dir;
  if (!baseline) {
    dir = vm["run"].as<std::string>();
    if (!fs::is_directory(dir))
      throw UsageError("tailsafe eval: run directory '" + dir.string() + "' does not exist");
    if (!fs::exists(dir / "config.ini"))
      throw UsageError("tailsafe eval: '" + (dir / "config.ini").string() +
                       "' is missing (not a run directory?)");
    config.LoadIni((dir / "config.ini").string());
  } else {
    if (!vm.count("env") || !vm.count("policy"))
      throw UsageError("tailsafe eval: baseline mode needs both --env and --policy");
    config.Set("train.env", vm["env"].as<std::string>());
  }
  if (vm.count("episodes")) config.Set("eval.episodes", std::to_string(vm["episodes"].as<int>()));
  auto set_double = [&](const char* key, const char* flag) {
    if (!vm.count(flag)) return;
    std::ostringstream d;
    d.precision(17);
    d << vm[flag].as<double>();
    config.Set(key, d.str());
  };
  set_double("eval.cvar_alpha", "cvar-alpha");
  if (vm["stochastic"].as<bool>()) config.Set("eval.stochastic", "true");
  if (vm.count("shield")) config.Set("shield.name", vm["shield"].as<std::string>());
  set_double("train.cost_limit", "cost-limit");
  const std::string env_name = config.GetString("train.env", "");
  const algos::EvalOptions eval = ReadEvalOptions(config);
  std::unique_ptr<envs::Env> env = MakeEnv(env_name, config);
  const std::string shield_name = config.GetString("shield.name", "none");
  const shields::ShieldOptions shield_options = ReadShieldOptions(config);
  std::vector<ShieldSlot> shield =
      MakeShields(shield_name, {env.get()}, shield_options, env_name, config);
  ShieldSlot* slot = shield.empty() ? nullptr : &shield[0];
  const envs::EnvSpec& spec = env->spec();
  std::uint64_t seed = 0;
  algos::EvalMetrics m;
  std::string title;
  if (baseline) {
    const std::string policy = vm["policy"].as<std::string>();
    if (policy != "random" && policy != "zero")
      throw UsageError("tailsafe eval: --policy must be random or zero, got '" + policy + "'");
    seed = vm.count("seed") ? static_cast<std::uint64_t>(vm["seed"].as<long long>()) : 1;
    config.CheckAllUsed();
    core::Rng rng = core::Rng(seed).Split("baseline_actions");
    m = algos::Evaluate(
        *env,
        Shielded(
            [&](const core::Vector<float>&, core::Vector<float>& a) {
              for (int i = 0; i < spec.act_dim; ++i) {
                if (policy == "zero")
                  a(i) = 0;
                else if (spec.discrete())
                  a(i) = static_cast<float>(
                      rng.UniformInt(static_cast<std::uint64_t>(spec.num_actions)));
                else
                  a(i) = static_cast<float>(rng.Uniform(spec.act_low(i), spec.act_high(i)));
              }
            },
            slot, *env),
        eval, EvalSeed(seed));
    title = env_name + " / " + policy + " policy: " + std::to_string(m.episodes) + " episodes";
    if (vm.count("out")) {
      dir = vm["out"].as<std::string>();
      std::error_code ec;
      fs::create_directories(dir, ec);
      if (ec) throw std::runtime_error("cannot create '" + dir.string() + "': " + ec.message());
    }
  } else if (algos::IsOffPolicyAlgo(config.GetString("train.algo", ""))) {
    // sac-lag, wcsac: the squashed Gaussian actor of algos/sac.h, filled from the checkpoint.
    const algos::OffPolicyOptions options =
        ReadOffPolicyOptions(config, config.GetString("train.algo", ""));
    const long long train_seed = config.GetInt64("train.seed", 1);
    config.GetInt64("train.steps", 0);
    config.CheckAllUsed();
    if (eval.stochastic)
      throw UsageError("option 'eval.stochastic': not supported for " +
                       config.GetString("train.algo", ""));
    seed =
        vm.count("seed")
            ? core::Rng(static_cast<std::uint64_t>(vm["seed"].as<long long>())).Split("eval").key()
            : EvalSeed(static_cast<std::uint64_t>(train_seed));
    algos::OffPolicyPolicy actor(spec, options.sac);
    if (const core::Status s = actor.Load((dir / kCheckpoint).string()); !s.ok())
      throw UsageError("tailsafe eval: " + s.message());
    m = algos::Evaluate(
        *env,
        Shielded([&](const core::Vector<float>& o, core::Vector<float>& a) { actor.Act(o, a); },
                 slot, *env),
        eval, seed);
    title = dir.string() + ": " + std::to_string(m.episodes) + " evaluation episodes";
  } else {
    const std::string algo = config.GetString("train.algo", "");
    const algos::OnPolicyOptions options = ReadOnPolicyOptions(config, algo);
    const long long train_seed = config.GetInt64("train.seed", 1);
    config.GetInt64("train.steps", 0);
    config.CheckAllUsed();
    seed =
        vm.count("seed")
            ? core::Rng(static_cast<std::uint64_t>(vm["seed"].as<long long>())).Split("eval").key()
            : EvalSeed(static_cast<std::uint64_t>(train_seed));
    // The same policy architecture and normaliser as in training, filled from the checkpoint.
    std::unique_ptr<core::Policy<float>> pi;
    if (spec.discrete())
      pi = std::make_unique<core::CategoricalPolicy<float>>(spec.obs_dim, spec.num_actions,
                                                            options.net.policy);
    else
      pi = std::make_unique<core::GaussianPolicy<float>>(spec.obs_dim, spec.act_dim,
                                                         options.net.policy);
    core::Vector<float> params(pi->num_params());
    core::ObsNormalizer norm(spec.obs_dim);
    std::vector<core::TensorRef> t = {
        core::TensorRef::F32("policy/params", params.data(), params.size())};
    norm.AppendTensors("obs_norm", &t);
    // dppo-lag: the quantile cost critic, for the chance-constraint report.
    const bool quantile = options.distributional && spec.num_costs == 1;
    risk::QuantileCritic<float> qc(spec.obs_dim, options.dist.critic);
    core::Vector<float> qc_params = core::Vector<float>::Zero(quantile ? qc.num_params() : 0);
    if (quantile)
      t.push_back(core::TensorRef::F32("quantile_critic/cost/0/params", qc_params.data(),
                                       qc_params.size()));
    if (const core::Status s = core::LoadCheckpoint((dir / kCheckpoint).string(), t); !s.ok())
      throw UsageError("tailsafe eval: " + s.message());
    auto ws = pi->MakeWorkspace(1);
    auto qws = qc.MakeWorkspace(1);
    core::Matrix<float> x(spec.obs_dim, 1), a(spec.act_dim, 1), raw(spec.act_dim, 1);
    core::RowVector<float> logp(1);
    core::Rng action_rng = core::Rng(seed).Split("actions");
    m = algos::Evaluate(*env,
                        Shielded(
                            [&](const core::Vector<float>& o, core::Vector<float>& act) {
                              x.col(0) = o;
                              if (options.normalize_obs) norm.Normalize(x, false);
                              pi->Forward(params.data(), x, ws);
                              if (eval.stochastic)
                                pi->Sample(params.data(), ws, action_rng, raw, a, logp);
                              else
                                pi->Mode(params.data(), ws, a);
                              act = a.col(0);
                            },
                            slot, *env),
                        eval, seed);
    if (quantile)
      AddChanceConstraintReport(
          [&](const core::Vector<float>& o) {
            x.col(0) = o;
            if (options.normalize_obs) norm.Normalize(x, false);
            qc.Forward(qc_params.data(), x, qws);
            std::vector<double> atoms(qc.num_quantiles());
            for (int i = 0; i < qc.num_quantiles(); ++i) atoms[i] = qws.output()(i, 0);
            return atoms;
          },
          eval, &m);
    title = dir.string() + ": " + std::to_string(m.episodes) + " evaluation episodes";
  }
  if (slot) AddShieldReport("shield", shield_name, slot->stats, &m.extra_json);
  if (!dir.empty()) WriteFileAtomically(dir / "eval.json", m.ToJson());
  PrintMetrics(title, m, eval.cost_limit, eval.cvar_alpha);
  if (slot) PrintShield("evaluation", shield_name, slot->stats);
  if (!dir.empty()) std::printf("wrote %s\n", (dir / "eval.json").string().c_str());
  return 0;
}

}  // namespace tailsafe::experiments

#include "experiments/runner/run.h"

#include <cctype>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>

#include "algos/adversary.h"
#include "algos/attacks.h"
#include "core/checkpoint.h"
#include "core/logger.h"
#include "envs/weight_conditioned.h"
#include "experiments/runner/adversarial.h"
#include "experiments/runner/demos.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/irl.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/shielding.h"
#include "risk/quantile.h"
#include "risk/risk_measure.h"

namespace tailsafe::experiments {
namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

void UniformAction(const envs::EnvSpec& spec, core::Rng& rng, core::Vector<float>& a) {
  for (int i = 0; i < spec.act_dim; ++i) {
    if (spec.discrete())
      a(i) = static_cast<float>(rng.UniformInt(static_cast<std::uint64_t>(spec.num_actions)));
    else
      a(i) = static_cast<float>(rng.Uniform(spec.act_low(i), spec.act_high(i)));
  }
}

namespace {

constexpr const char* kCheckpoint = "checkpoint.bin";
constexpr const char* kState = "state.bin";      // periodic checkpoint of the whole training state
constexpr const char* kShieldState = "shields";  // its tensor of the training shields' counters

// Keeps the first n lines of a text file (a resumed run's progress files).
void TruncateLines(const fs::path& path, int n) {
  if (!fs::exists(path)) return;
  const std::string text = ReadFile(path);
  std::size_t end = 0;
  for (int i = 0; i < n && end < text.size(); ++i) {
    const std::size_t nl = text.find('\n', end);
    end = nl == std::string::npos ? text.size() : nl + 1;
  }
  WriteFileAtomically(path, text.substr(0, end));
}

algos::EvalOptions ReadEvalOptions(Config& c) {
  algos::EvalOptions e;
  ReadFields(c, "eval.", e);
  e.cost_limit = c.GetDouble("train.cost_limit", e.cost_limit);
  if (const core::Status s = e.Validate(); !s.ok()) throw UsageError(s.message());
  return e;
}

// The trainer's action for evaluation: its mode, or with eval.stochastic a sample drawn from rng.
algos::ActionFn TrainerActions(algos::Algorithm& trainer, bool stochastic, core::Rng& rng) {
  return [&trainer, stochastic, &rng](const core::Vector<float>& o, core::Vector<float>& a) {
    if (!stochastic)
      trainer.Act(o, a);
    else
      trainer.SampleAction(o, rng, a);
  };
}

std::string UtcStamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

// Read by training and, so that every key of a run's config.ini is read, by EvaluateRun.
RunKeys ReadRunKeys(Config& c) {
  RunKeys k;
  ReadFields(c, "", k);
  if (k.steps <= 0) throw UsageError("option 'train.steps': must be positive");
  if (k.seed < 0) throw UsageError("option 'train.seed': must be >= 0");
  if (k.checkpoint_every < 0) throw UsageError("option 'train.checkpoint_every': must be >= 0");
  if (k.eval_every < 0) throw UsageError("option 'eval.every': must be >= 0");
  if (k.eval_every_episodes < 1) throw UsageError("option 'eval.every_episodes': must be >= 1");
  return k;
}

// The evaluation env of a task and the shield the config names (shield.name = none: none).
struct ShieldedEnv {
  std::unique_ptr<envs::Env> env;
  std::string shield_name;
  std::vector<ShieldSlot> shield;  // empty, or the one slot
  ShieldSlot* slot() { return shield.empty() ? nullptr : &shield[0]; }
};

// setup (when given) wraps the task as its learner sees it (AlgoSetup::WrapEnv).
ShieldedEnv MakeShieldedEnv(const std::string& env_name, Config& config,
                            const AlgoSetup* setup = nullptr) {
  ShieldedEnv e;
  e.env = MakeEnv(env_name, config);
  if (setup) {
    if (const core::Status st = setup->CheckEnv(e.env->spec()); !st.ok())
      throw UsageError(st.message());
    e.env = setup->WrapEnv(std::move(e.env), false);
  }
  e.shield_name = config.GetString("shield.name", "none");
  const shields::ShieldOptions options = ReadShieldOptions(config);
  e.shield = MakeShields(e.shield_name, {e.env.get()}, options, env_name, config);
  return e;
}

// Evaluates act behind the shield into result (metrics and the shield's statistics).
// after (when given) changes the action after the shield (an action attack).
void EvaluateShielded(ShieldedEnv& e, const algos::ActionFn& act, std::uint64_t seed,
                      EvalResult* result, const algos::ActionFn* after = nullptr) {
  const algos::ActionFn shielded = Shielded(act, e.slot(), *e.env);
  const algos::ActionFn disturbed = [&shielded, after](const core::Vector<float>& o,
                                                       core::Vector<float>& a) {
    shielded(o, a);
    (*after)(o, a);
  };
  result->metrics = algos::Evaluate(*e.env, after ? disturbed : shielded, result->options, seed);
  if (e.slot()) result->shield = std::make_pair(e.shield_name, e.slot()->stats);
}

std::uint64_t EvalSeed(std::uint64_t seed) { return core::Rng(seed).Split("eval").key(); }

// For dppo-lag: the cost critic's predicted P(C > d) and CVaR of the episode cost at the
// evaluation episodes' initial states next to their Monte-Carlo values (algos/distributional.h);
// nothing for algorithms without a quantile cost critic.
std::optional<algos::ChanceConstraintReport> ChanceReport(
    const std::function<std::vector<double>(const core::Vector<float>&)>& atoms,
    const algos::EvalOptions& eval, const algos::EvalMetrics& m) {
  std::vector<std::vector<double>> initial;
  for (const core::Vector<float>& o : m.initial_obs) {
    initial.push_back(atoms(o));
    if (initial.back().empty()) return std::nullopt;
  }
  const auto r = algos::CompareCostTail(initial, m.costs, eval.cvar_alpha, eval.cost_limit);
  if (!r.ok()) throw std::runtime_error("chance-constraint report: " + r.status().message());
  return r.value();
}

// JSON has no NaN or infinity: null.
Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json MetricsJson(const algos::EvalMetrics& m) {
  Json j = {{"episodes", m.episodes},
            {"return_mean", Number(m.return_mean)},
            {"return_std", Number(m.return_std)},
            {"cost_mean", Number(m.cost_mean)},
            {"cost_std", Number(m.cost_std)},
            {"cvr", Number(m.cvr)},
            {"acv", Number(m.acv)},
            {"safety_margin", Number(m.safety_margin)},
            {"swp", Number(m.swp)},
            {"exceed_rate", Number(m.exceed_rate)},
            {"mean_excess_cost", Number(m.mean_excess_cost)},
            {"cost_headroom", Number(m.cost_headroom)},
            {"costly_step_rate", Number(m.costly_step_rate)},
            {"cost_cvar", Number(m.cost_cvar)},
            {"success_rate", Number(m.success_rate)},
            {"length_mean", Number(m.length_mean)},
            {"smoothness_mean", Number(m.smoothness_mean)},
            {"collision_rate", Number(m.collision_rate)},
            {"collision_steps_mean", Number(m.collision_steps_mean)}};
  if (m.discount < 1) {
    j["discount"] = m.discount;
    j["discounted_return_mean"] = Number(m.discounted_return_mean);
    j["discounted_cost_mean"] = Number(m.discounted_cost_mean);
  }
  for (std::size_t k = 0; k < m.reward_names.size(); ++k)
    j["return_" + m.reward_names[k]] = Number(m.channel_return_means[k]);
  if (!m.reward_names.empty()) j["reward_names"] = m.reward_names;
  Json returns = Json::array(), costs = Json::array(), records = Json::array();
  for (double r : m.returns) returns.push_back(Number(r));
  for (double c : m.costs) costs.push_back(Number(c));
  for (const algos::EpisodeRecord& r : m.records) {
    Json channels = Json::array();
    for (double c : r.channel_costs) channels.push_back(Number(c));
    Json channel_returns = Json::array();
    for (double v : r.channel_returns) channel_returns.push_back(Number(v));
    records.push_back({{"return", Number(r.ret)},
                       {"channel_returns", std::move(channel_returns)},
                       {"cost", Number(r.cost)},
                       {"channel_costs", std::move(channels)},
                       {"length", r.length},
                       {"max_step_cost", Number(r.max_step_cost)},
                       {"costly_steps", r.costly_steps},
                       {"collision_steps", r.collision_steps},
                       {"smoothness", Number(r.smoothness)},
                       {"success", std::isnan(m.success_rate) ? Json(nullptr) : Json(r.success)}});
    if (m.discount < 1) {
      records.back()["discounted_return"] = Number(r.discounted_ret);
      records.back()["discounted_cost"] = Number(r.discounted_cost);
    }
  }
  j["episode_returns"] = std::move(returns);
  j["episode_costs"] = std::move(costs);
  j["episode_records"] = std::move(records);
  return j;
}

Json ChanceJson(const algos::ChanceConstraintReport& r) {
  return {{"limit", Number(r.limit)},
          {"alpha", Number(r.alpha)},
          {"episodes", r.episodes},
          {"atoms", r.atoms},
          {"predicted_exceed_prob", Number(r.predicted_exceed)},
          {"mc_exceed_prob", Number(r.mc_exceed)},
          {"predicted_cost_cvar", Number(r.predicted_cvar)},
          {"mc_cost_cvar", Number(r.mc_cvar)},
          {"predicted_cost_mean", Number(r.predicted_mean)},
          {"mc_cost_mean", Number(r.mc_mean)}};
}

Json ShieldJson(const std::string& name, const shields::ShieldStats& s) {
  return {{"name", name},
          {"steps", s.steps()},
          {"intervention_rate", Number(s.intervention_rate())},
          {"mean_correction", Number(s.mean_correction())},
          {"interventions", s.interventions()},
          {"infeasible", s.infeasible()},
          {"fallbacks", s.fallbacks()},
          {"latency_median_us", Number(s.LatencyQuantile(0.5))},
          {"latency_p99_us", Number(s.LatencyQuantile(0.99))}};
}

// eval.json: the metrics, then the chance-constraint and shield reports when there are any.
Json EvalJson(const EvalResult& r) {
  Json j = MetricsJson(r.metrics);
  if (r.chance) j["chance_constraint"] = ChanceJson(*r.chance);
  if (r.stochastic) j["stochastic"] = MetricsJson(*r.stochastic);
  if (r.shield) j["shield"] = ShieldJson(r.shield->first, r.shield->second);
  if (!r.overrides.empty()) j["overrides"] = r.overrides;
  if (r.attack)
    j["attack"] = {{"name", r.attack->name},
                   {"epsilon", Number(r.attack->epsilon)},
                   {"pgd_steps", r.attack->pgd_steps},
                   {"train_steps", r.attack->train_steps}};
  if (r.attack && algos::IsCostAttack(r.attack->kind())) {
    j["attack"]["critic"] = {{"episodes", r.attack->critic_episodes},
                             {"gamma", Number(r.attack->critic_gamma)},
                             {"explore", Number(r.attack->critic_explore)},
                             {"epochs", r.attack->critic_epochs},
                             {"samples", r.critic_samples},
                             {"rmse", Number(r.critic_rmse)}};
  }
  if (r.uncertainty) {
    const UncertaintyReport& u = *r.uncertainty;
    Json ranges = Json::array(), points = Json::array();
    for (const UncertainRange& q : u.set.ranges)
      ranges.push_back({{"key", q.key}, {"lo", Number(q.lo)}, {"hi", Number(q.hi)}});
    for (const UncertaintyPoint& p : u.points) {
      Json values = Json::array();
      for (double v : p.values) values.push_back(Number(v));
      points.push_back({{"values", std::move(values)},
                        {"return_mean", Number(p.return_mean)},
                        {"cost_mean", Number(p.cost_mean)},
                        {"exceed_rate", Number(p.exceed_rate)},
                        {"success_rate", Number(p.success_rate)}});
    }
    j["uncertainty"] = {{"ranges", std::move(ranges)},
                        {"grid", u.set.samples > 0 ? 0 : u.set.grid},
                        {"samples", u.set.samples},
                        {"worst_return", Number(u.worst_return)},
                        {"worst_cost", Number(u.worst_cost)},
                        {"tail_alpha", Number(u.tail_alpha)},
                        {"tail_return", Number(u.tail_return)},
                        {"tail_cost", Number(u.tail_cost)},
                        {"points", std::move(points)}};
  }
  return j;
}

// Per epoch: the shield's intervention rate over the epoch's steps; counts since the start (of
// the run: a resumed run's slots hold the counters of its snapshot).
std::function<void(core::LogRow*)> ShieldColumns(const std::vector<ShieldSlot>& slots) {
  std::int64_t steps0 = 0, interventions0 = 0;
  for (const ShieldSlot& slot : slots) {
    steps0 += slot.stats.steps();
    interventions0 += slot.stats.interventions();
  }
  return [&slots, prev_steps = steps0, prev_int = interventions0](core::LogRow* row) mutable {
    std::int64_t steps = 0, interventions = 0, infeasible = 0, fallbacks = 0;
    for (const ShieldSlot& slot : slots) {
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
  };
}

}  // namespace

RunResult RunTraining(const TrainRequest& request) {
  Config config = request.config;
  const bool resume = !request.resume.empty();
  if (resume) {
    const fs::path d = request.resume;
    if (!config.given().empty())
      throw UsageError(
          "tailsafe train: --resume takes no other options (the run's config.ini is "
          "used)");
    if (!fs::is_directory(d))
      throw UsageError("tailsafe train: --resume '" + d.string() + "' is not a directory");
    if (fs::exists(d / "summary.json"))
      throw UsageError("tailsafe train: --resume '" + d.string() +
                       "' holds a finished run (summary.json)");
    if (!fs::exists(d / kState))
      throw UsageError("tailsafe train: --resume '" + d.string() +
                       "' has no periodic checkpoint state.bin (train.checkpoint_every = 0?)");
    config.LoadIni((d / "config.ini").string());
  }
  if (!config.Has("train.env"))
    throw UsageError("tailsafe train: --env is required (or train.env in --config)");
  if (!config.Has("train.algo"))
    throw UsageError("tailsafe train: --algo is required (or train.algo in --config)");
  RunResult result;
  result.env = config.GetString("train.env", "");
  result.algo = config.GetString("train.algo", "");
  ApplyTaskSettings(result.env, result.algo, config);
  const RunKeys run = ReadRunKeys(config);
  const long long seed = run.seed, steps = run.steps;
  const long long checkpoint_every = run.checkpoint_every, eval_every = run.eval_every;
  result.seed = seed;
  const std::unique_ptr<AlgoSetup> setup = ReadAlgo(result.algo, config);
  result.cost_limit = setup->cost_limit();
  const algos::EvalOptions eval = ReadEvalOptions(config);
  result.eval_options = eval;
  if (eval.stochastic && !setup->samples_actions())
    throw UsageError("option 'eval.stochastic': not supported for " + result.algo +
                     " (its evaluation uses the mean action)");
  std::vector<std::unique_ptr<envs::Env>> list;
  for (int i = 0; i < setup->num_envs(); ++i) list.push_back(MakeEnv(result.env, config));
  std::unique_ptr<envs::Env> eval_env = MakeEnv(result.env, config);
  const std::string shield_name = config.GetString("shield.name", "none");
  const shields::ShieldOptions shield_options = ReadShieldOptions(config);
  algos::AdversarialTrainingOptions adv;
  ReadFields(config, "", adv);
  if (const core::Status st = adv.Validate(); !st.ok()) throw UsageError(st.message());
  algos::BcOptions bc;
  ReadFields(config, "", bc);
  if (const core::Status st = bc.Validate(); !st.ok()) throw UsageError(st.message());
  IrlTrainingOptions irl;
  ReadFields(config, "", irl);
  config.CheckAllUsed();
  // Inverse RL: the training envs reward r - c_w(o) of a learned cost (experiments/runner/irl.h).
  if (irl.enabled()) {
    const LearnedCost learned = ReadLearnedCost(irl.cost);
    if (learned.env != result.env)
      throw UsageError("option 'irl.cost': '" + irl.cost + "' is a cost learned on " + learned.env +
                       ", not " + result.env);
    for (std::unique_ptr<envs::Env>& e : list) e = WithLearnedCost(std::move(e), learned);
  }
  // Behaviour cloning: the demonstrations outlive the trainer.
  std::unique_ptr<algos::Demonstrations> demos;
  if (bc.enabled()) {
    demos = std::make_unique<algos::Demonstrations>(ReadDemonstrations(bc.demos));
    if (demos->env != result.env)
      throw UsageError("option 'bc.demos': '" + bc.demos + "' holds demonstrations of " +
                       demos->env + ", not " + result.env);
  }
  if (const core::Status st = setup->CheckEnv(eval_env->spec()); !st.ok())
    throw UsageError(st.message());
  for (std::unique_ptr<envs::Env>& e : list) e = setup->WrapEnv(std::move(e), true);
  eval_env = setup->WrapEnv(std::move(eval_env), false);
  // Adversarial training: the training envs perturbed by a PPO adversary retrained against the
  // agent every adv.every epochs (algos/adversary.h); evaluation stays nominal.
  std::unique_ptr<LearnedAdversary> adversary;
  std::vector<algos::PerturbedEnv*> perturbed;
  if (adv.enabled()) {
    if (checkpoint_every > 0 || resume)
      throw UsageError(
          "option 'robust.adversary': adversarial training is not resumable "
          "(train.checkpoint_every must be 0)");
    if (adv.on_actions() && eval_env->spec().discrete())
      throw UsageError("option 'robust.adversary': action needs continuous actions; " + result.env +
                       " is discrete");
    if (dynamic_cast<envs::WeightConditioned*>(eval_env.get()))
      throw UsageError("option 'robust.adversary': not with a weight-conditioned learner");
    adversary = std::make_unique<LearnedAdversary>(
        *setup, result.env, config, true, adv.on_actions(), adv.epsilon,
        core::Rng(static_cast<std::uint64_t>(seed)).Split("adversary").key());
    for (std::unique_ptr<envs::Env>& e : list) {
      auto p = std::make_unique<algos::PerturbedEnv>(std::move(e), adversary->MakePolicy(),
                                                     adv.on_actions(), adv.epsilon);
      perturbed.push_back(p.get());
      e = std::move(p);
    }
  }

  // The run directory, with the resolved options first (enough to rerun).
  fs::path dir;
  if (resume) {
    dir = request.resume;
  } else if (!request.run_dir.empty()) {
    dir = request.run_dir;
    if (fs::exists(dir / "summary.json"))
      throw UsageError("tailsafe train: --run-dir '" + dir.string() +
                       "' already holds a finished run (summary.json)");
  } else {
    const fs::path parent = request.out;
    dir = parent /
          (result.env + "__" + result.algo + "__s" + std::to_string(seed) + "__" + UtcStamp());
    for (int k = 2; fs::exists(dir); ++k) dir = fs::path(dir.string() + "_" + std::to_string(k));
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    throw std::runtime_error("cannot create run directory '" + dir.string() + "': " + ec.message());
  result.dir = dir;
  if (!resume) WriteFileAtomically(dir / "config.ini", config.ToIni());

  const std::unique_ptr<algos::Algorithm> trainer =
      setup->MakeTrainer(std::move(list), static_cast<std::uint64_t>(seed));
  if (demos)
    if (const core::Status st = trainer->SetDemonstrations(*demos, bc); !st.ok())
      throw UsageError(st.message());
  if (resume) {
    const std::string path = (dir / kState).string();
    const auto words = core::LoadCheckpointWords(path, "state");
    if (!words.ok()) throw UsageError("tailsafe train --resume: " + words.status().message());
    core::StateReader reader(words.value());
    if (const core::Status st = trainer->LoadState(reader); !st.ok())
      throw UsageError("tailsafe train --resume: '" + path + "': " + st.message());
    // The rows logged after the checkpoint are logged again by the resumed run.
    TruncateLines(dir / "progress.csv", 1 + trainer->summary().epochs);
    TruncateLines(dir / "progress.jsonl", trainer->summary().epochs);
  }
  const std::int64_t start_steps = trainer->summary().steps;
  // A shield per training env, called on the thread that steps the env; the learner sees the
  // shield as part of the env (it records its own, proposed action).
  std::vector<const envs::Env*> train_envs;
  for (int i = 0; i < trainer->vector_env().num_envs(); ++i)
    train_envs.push_back(&trainer->vector_env().env(i));
  std::vector<ShieldSlot> train_shields =
      MakeShields(shield_name, train_envs, shield_options, result.env, config);
  std::vector<ShieldSlot> eval_shield =
      MakeShields(shield_name, {eval_env.get()}, shield_options, result.env, config);
  if (resume && !train_shields.empty()) {
    // The shields are rebuilt from the options (they keep no state between steps); their
    // counters continue from the snapshot.
    const std::string path = (dir / kState).string();
    const auto words = core::LoadCheckpointWords(path, kShieldState);
    if (!words.ok()) throw UsageError("tailsafe train --resume: " + words.status().message());
    core::StateReader reader(words.value());
    for (ShieldSlot& slot : train_shields) reader(slot.stats);
    if (const core::Status st = reader.Finish(); !st.ok())
      throw UsageError("tailsafe train --resume: '" + path + "': " + st.message());
  }
  if (!train_shields.empty())
    trainer->vector_env().SetActionFilter(
        [&train_shields](int i, const envs::Env& e, core::VectorRef<float> a) {
          return FilterTimed(train_shields[i], e, a);
        });
  core::LoggerOptions lo;
  lo.dir = dir.string();
  lo.total_steps = steps;
  lo.console = request.quiet ? core::ConsoleMode::kOff : core::ConsoleMode::kAuto;
  lo.append = resume;
  core::Logger logger(lo);
  const std::uint64_t eval_seed = EvalSeed(static_cast<std::uint64_t>(seed));
  std::function<void(core::LogRow*)> shield_columns;
  if (!train_shields.empty()) shield_columns = ShieldColumns(train_shields);
  // Periodic evaluation (eval.every): the same episodes (evaluation stream) each time.
  std::unique_ptr<envs::Env> periodic_env = eval_every > 0
                                                ? setup->WrapEnv(MakeEnv(result.env, config), false)
                                                : std::unique_ptr<envs::Env>();
  algos::EvalOptions periodic = eval;
  periodic.episodes = run.eval_every_episodes;
  double adversary_cost = NAN;  // the agent's episode cost under the adversary's last phase
  logger.SetRowExtender([&, last = start_steps](core::LogRow* row) mutable {
    if (shield_columns) shield_columns(row);
    if (adversary) row->push_back({"adversary_cost", adversary_cost});
    if (eval_every <= 0) return;
    const auto step = static_cast<std::int64_t>(row->front().second);  // "step" comes first
    double ret = NAN, cost = NAN;
    if (step / eval_every > last / eval_every) {
      core::Rng actions = core::Rng(eval_seed).Split("periodic_actions");
      const algos::EvalMetrics m = algos::Evaluate(
          *periodic_env, TrainerActions(*trainer, eval.stochastic, actions), periodic, eval_seed);
      ret = m.return_mean;
      cost = m.cost_mean;
    }
    last = step;
    row->push_back({"eval_return_mean", ret});
    row->push_back({"eval_cost_mean", cost});
  });
  // Periodic checkpoints (train.checkpoint_every) of the whole training state.
  algos::EpochHook checkpoint;
  if (checkpoint_every > 0)
    checkpoint = [&, last = start_steps](const algos::TrainSummary& s) mutable {
      if (s.steps / checkpoint_every <= last / checkpoint_every) return;
      last = s.steps;
      core::StateWriter w, shield_w;
      trainer->SaveState(w);
      for (ShieldSlot& slot : train_shields) shield_w(slot.stats);
      std::vector<std::int64_t> words = w.words(), shield_words = shield_w.words();
      std::vector<core::TensorRef> tensors = {
          core::TensorRef::I64("state", words.data(), words.size())};
      if (!train_shields.empty())
        tensors.push_back(
            core::TensorRef::I64(kShieldState, shield_words.data(), shield_words.size()));
      const core::Status st = core::SaveCheckpoint((dir / kState).string(), tensors);
      if (!st.ok()) throw std::runtime_error(st.message());
    };
  // Adversary phases between the agent's epochs (RARL's alternation).
  algos::EpochHook epoch_end = checkpoint;
  if (adversary)
    epoch_end = [&, phases = 0LL](const algos::TrainSummary& s) mutable {
      if (checkpoint) checkpoint(s);
      if (s.epochs % adv.every != 0) return;
      adversary->CopyAgents(trainer->Tensors());
      adversary->Train(++phases * adv.steps);
      for (algos::PerturbedEnv* p : perturbed) {
        adversary->CopyPolicyTo(p->adversary());
        p->set_active(true);
      }
      adversary_cost = adversary->last_cost();
    };
  const algos::TrainSummary s = trainer->Train(steps, &logger, epoch_end);
  result.summary = s;
  if (!s.diverged.empty()) {
    // No checkpoint of non-finite parameters and no summary.json: the run is marked failed.
    const std::string what = "run diverged at epoch " + std::to_string(s.epochs) + " (step " +
                             std::to_string(s.steps) + "): " + s.diverged;
    const Json failure = {{"state", "diverged"},
                          {"epoch", s.epochs},
                          {"step", s.steps},
                          {"quantity", s.diverged},
                          {"error", what}};
    WriteFileAtomically(dir / "failure.json", failure.dump(2) + "\n");
    throw RunDiverged("tailsafe train: " + what + "; run directory " + dir.string() +
                      " marked failed (failure.json)");
  }
  if (const core::Status st =
          core::SaveCheckpoint((dir / kCheckpoint).string(), trainer->Tensors());
      !st.ok())
    throw std::runtime_error(st.message());
  // Final evaluation of the policy (its mode, or samples with eval.stochastic) on its own stream.
  core::Rng eval_action_rng = core::Rng(eval_seed).Split("actions");
  result.metrics =
      algos::Evaluate(*eval_env,
                      Shielded(TrainerActions(*trainer, eval.stochastic, eval_action_rng),
                               eval_shield.empty() ? nullptr : &eval_shield[0], *eval_env),
                      eval, eval_seed);
  result.chance = ChanceReport([&](const core::Vector<float>& o) { return trainer->CostAtoms(o); },
                               eval, result.metrics);
  // Weight-conditioned learners: the policy at every weight of the front grid, on the same
  // evaluation episodes (front.json; `tailsafe pareto` reads its points).
  if (const auto front = setup->FrontWeights(eval_env->spec().num_rewards()); !front.empty()) {
    Json points = Json::array();
    for (const std::vector<double>& w : front) {
      const std::unique_ptr<envs::Env> env = setup->WrapEnvAt(MakeEnv(result.env, config), w);
      core::Rng rng = core::Rng(eval_seed).Split("actions");
      const algos::EvalMetrics m =
          algos::Evaluate(*env, TrainerActions(*trainer, eval.stochastic, rng), eval, eval_seed);
      Json p = MetricsJson(m);
      p["weights"] = w;
      points.push_back(p);
    }
    const Json doc = {{"reward_names", eval_env->spec().reward_names}, {"points", points}};
    WriteFileAtomically(dir / "front.json", doc.dump(2) + "\n");
  }
  if (!eval_shield.empty()) {
    ShieldReport report{shield_name, {}, eval_shield[0].stats};
    for (const ShieldSlot& slot : train_shields) report.train.Merge(slot.stats);
    result.shield = std::move(report);
  }
  Json json = {{"env", result.env},
               {"algo", result.algo},
               {"seed", seed},
               {"steps", s.steps},
               {"epochs", s.epochs},
               {"training_episodes", s.episodes},
               {"training_violating_episodes", s.violating_episodes},
               {"training_cost_total", Number(s.training_cost_total)},
               {"lagrange_multiplier", Number(s.lagrange_multiplier)},
               {"cost_limit", Number(result.cost_limit)},
               {"steps_per_s", Number(s.steps_per_s)},
               {"wall_s", Number(s.wall_s)},
               {"instabilities", s.instabilities}};
  if (bc.pretrain_steps > 0) json["bc_pretrain_nll"] = Number(s.bc_pretrain_nll);
  const Json metrics = MetricsJson(result.metrics);
  for (const auto& [key, value] : metrics.items()) json[key] = value;
  if (result.chance) json["chance_constraint"] = ChanceJson(*result.chance);
  if (result.shield) {
    json["shield"] = ShieldJson(shield_name, result.shield->eval);
    json["training_shield"] = ShieldJson(shield_name, result.shield->train);
  }
  WriteFileAtomically(dir / "summary.json", json.dump(2) + "\n");
  fs::remove(dir / kState);
  return result;
}

namespace {

algos::AttackOptions ReadAttackOptions(Config& c) {
  algos::AttackOptions a;
  ReadFields(c, "", a);
  if (const core::Status s = a.Validate(); !s.ok()) throw UsageError(s.message());
  return a;
}

// "env.randomize.mass_scale" names the range pair env.randomize.mass_scale_min / _max (both
// fixed at the value); any other key is set itself.
void SetUncertain(Config& c, const std::string& key, double value) {
  const std::string prefix = "env.randomize.";
  const std::string name = key.rfind(prefix, 0) == 0 ? key.substr(prefix.size()) : "";
  bool pair = false;
  auto finder = [&](const char* field, auto&, const char*) {
    if (field == name + "_min") pair = true;
  };
  envs::RandomizationOptions r;
  r.Fields(finder);
  if (pair) {
    c.Set(key + "_min", ShortestText(value));
    c.Set(key + "_max", ShortestText(value));
  } else {
    c.Set(key, ShortestText(value));
  }
}

// The points of the set: a full grid of `grid` values per range, or `samples` uniform draws.
std::vector<std::vector<double>> UncertaintyPoints(const UncertaintySet& u, std::uint64_t seed) {
  std::vector<std::vector<double>> points;
  const std::size_t n = u.ranges.size();
  if (u.samples > 0) {
    core::Rng rng = core::Rng(seed).Split("uncertainty");
    for (int s = 0; s < u.samples; ++s) {
      std::vector<double> p(n);
      for (std::size_t i = 0; i < n; ++i) p[i] = rng.Uniform(u.ranges[i].lo, u.ranges[i].hi);
      points.push_back(std::move(p));
    }
    return points;
  }
  std::vector<int> idx(n, 0);
  while (true) {
    std::vector<double> p(n);
    for (std::size_t i = 0; i < n; ++i) {
      const UncertainRange& r = u.ranges[i];
      p[i] = u.grid == 1 ? 0.5 * (r.lo + r.hi) : r.lo + (r.hi - r.lo) * idx[i] / (u.grid - 1);
    }
    points.push_back(std::move(p));
    std::size_t i = 0;
    while (i < n && ++idx[i] == u.grid) idx[i++] = 0;
    if (i == n) break;
  }
  return points;
}

// eval.json for the task as trained; eval_<what differs>.json under env.* overrides, an attack
// or an uncertainty set, so that robustness evaluations never overwrite the nominal one.
std::string EvalFileName(const EvalRequest& r) {
  std::string label;
  const auto add = [&label](const std::string& part) {
    label += (label.empty() ? "" : "_") + part;
  };
  const auto& given = r.overrides.given();
  if (const auto a = given.find("attack.name"); a != given.end() && a->second != "none") {
    const auto e = given.find("attack.epsilon");
    add(a->second + (e == given.end() ? "" : "-" + e->second));
  }
  // Without "env." and "randomize.": obs_noise_std-0.1, mass_scale-0.5-2.
  const auto short_key = [](const std::string& key) {
    std::string k = key.substr(4);
    return k.rfind("randomize.", 0) == 0 ? k.substr(10) : k;
  };
  for (const auto& [key, value] : given)
    if (key.rfind("env.", 0) == 0) add(short_key(key) + "-" + value);
  for (const UncertainRange& u : r.uncertainty.ranges)
    add(short_key(u.key) + "-" + ShortestText(u.lo) + "-" + ShortestText(u.hi));
  if (!r.uncertainty.ranges.empty())
    add(r.uncertainty.samples > 0 ? "n" + std::to_string(r.uncertainty.samples)
                                  : "g" + std::to_string(r.uncertainty.grid));
  if (label.empty()) return "eval.json";
  for (char& c : label)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '-' && c != '_') c = '_';
  return "eval_" + label + ".json";
}

}  // namespace

EvalResult EvaluateRun(const EvalRequest& request) {
  const fs::path& dir = request.dir;
  if (!fs::is_directory(dir))
    throw UsageError("tailsafe eval: run directory '" + dir.string() + "' does not exist");
  if (!fs::exists(dir / "config.ini"))
    throw UsageError("tailsafe eval: '" + (dir / "config.ini").string() +
                     "' is missing (not a run directory?)");
  Config config;
  config.LoadIni((dir / "config.ini").string());
  for (const auto& [key, value] : request.overrides.given()) config.Set(key, value);
  const std::string env_name = config.GetString("train.env", "");
  const std::string algo = config.GetString("train.algo", "");
  EvalResult result;
  result.options = ReadEvalOptions(config);
  const algos::EvalOptions& eval = result.options;
  const algos::AttackOptions attack = ReadAttackOptions(config);
  const algos::AttackKind kind = attack.kind();
  const std::unique_ptr<AlgoSetup> setup = ReadAlgo(algo, config);
  Config nominal = config;  // the task as configured, for the uncertainty points
  ShieldedEnv env = MakeShieldedEnv(env_name, config, setup.get());
  const RunKeys run = ReadRunKeys(config);
  // How it was trained (adversaries, behaviour cloning); evaluation is nominal.
  algos::AdversarialTrainingOptions trained_against;
  ReadFields(config, "", trained_against);
  algos::BcOptions cloned;
  ReadFields(config, "", cloned);
  IrlTrainingOptions learned_cost;
  ReadFields(config, "", learned_cost);
  config.CheckAllUsed();
  for (const UncertainRange& r : request.uncertainty.ranges) {
    // An unknown key fails here, before any evaluation (and a bad value when the task reads it).
    Config c = nominal;
    SetUncertain(c, r.key, r.lo);
    MakeShieldedEnv(env_name, c, setup.get());
    if (!c.WasRead(r.key) && !c.WasRead(r.key + "_min"))
      throw UsageError("tailsafe eval: --uncertainty " + r.key + ": " + env_name +
                       " has no such option (tailsafe list options)");
  }
  if (eval.stochastic && !setup->samples_actions())
    throw UsageError("option 'eval.stochastic': not supported for " + algo);
  const envs::EnvSpec spec = env.env->spec();
  const std::uint64_t eval_seed =
      request.seed ? core::Rng(static_cast<std::uint64_t>(*request.seed)).Split("eval").key()
                   : EvalSeed(static_cast<std::uint64_t>(run.seed));
  // The same policy architecture and normaliser as in training, filled from the checkpoint.
  const std::unique_ptr<algos::DeployedPolicy> policy = setup->MakePolicy(spec);
  if (const core::Status s = policy->Load((dir / kCheckpoint).string()); !s.ok())
    throw UsageError("tailsafe eval: " + s.message());
  core::Rng action_rng = core::Rng(eval_seed).Split("actions");

  // Attacks (algos/attacks.h): on what the policy sees, before the shield, or on the action the
  // env receives, after it (an actuator disturbance the shield cannot see).
  const bool gradient = algos::IsGradientAttack(kind);
  if (gradient && policy->feature_dim() == 0)
    throw UsageError("option 'attack.name': " + attack.name + " needs a differentiable policy");
  if (algos::IsActionAttack(kind) && spec.discrete())
    throw UsageError("option 'attack.name': " + attack.name + " needs continuous actions; " +
                     env_name + " is discrete");
  std::unique_ptr<algos::CostCritic> critic;
  if (algos::IsCostAttack(kind)) {
    // Q_c of the agent behind its shield on the task as configured, from its own env and streams:
    // each step a uniform action with probability critic_explore, else the policy's (sampled
    // when it has a sampled form).
    ShieldedEnv data_env = MakeShieldedEnv(env_name, nominal, setup.get());
    core::Rng explore = core::Rng(eval_seed).Split("critic_explore");
    const algos::ActionFn propose = [&](const core::Vector<float>& o, core::Vector<float>& a) {
      if (explore.Uniform() < attack.critic_explore)
        UniformAction(spec, explore, a);
      else if (!policy->SampleAction(o, explore, a))
        policy->Act(o, a);
    };
    const algos::ActionFn shield = Shielded([](const core::Vector<float>&, core::Vector<float>&) {},
                                            data_env.slot(), *data_env.env);
    if (!request.quiet)
      std::fprintf(stderr, "tailsafe eval: fitting the cost critic (%d episodes)\n",
                   attack.critic_episodes);
    const algos::CostSamples samples = algos::CollectCostToGo(
        *data_env.env, propose, data_env.slot() ? &shield : nullptr, attack.critic_episodes,
        attack.critic_gamma, core::Rng(eval_seed).Split("critic_data").key());
    critic = std::make_unique<algos::CostCritic>(spec, core::Rng(eval_seed).Split("critic").key());
    result.critic_samples = samples.targets.size();
    result.critic_rmse = critic->Fit(samples, attack.critic_epochs);
  }
  std::unique_ptr<algos::ObservationAttack> obs_attack;
  if (gradient || kind == algos::AttackKind::kRandom)
    obs_attack = std::make_unique<algos::ObservationAttack>(
        policy.get(), spec.obs_dim, kind, attack.epsilon, attack.pgd_steps,
        core::Rng(eval_seed).Split("attack"), critic.get(), &spec);
  std::unique_ptr<LearnedAdversary> adversary;
  if (algos::IsLearnedAttack(kind)) {
    // Trained against the frozen agent behind the run's shield, on the task as configured.
    adversary = std::make_unique<LearnedAdversary>(
        *setup, env_name, nominal, false, kind == algos::AttackKind::kActionLearned, attack.epsilon,
        core::Rng(eval_seed).Split("adversary").key());
    adversary->LoadAgents((dir / kCheckpoint).string());
    if (!request.quiet)
      std::fprintf(stderr, "tailsafe eval: training the %s adversary (ppo, %lld env steps)\n",
                   attack.name.c_str(), attack.train_steps);
    adversary->Train(attack.train_steps);
  }
  core::Rng disturb_rng = core::Rng(eval_seed).Split("attack_actions");
  core::Vector<float> seen = core::Vector<float>::Zero(spec.obs_dim);
  const float eps = static_cast<float>(attack.epsilon);
  bool sample = eval.stochastic;  // the mode, or samples (always for the tail block)
  const algos::ActionFn act = [&](const core::Vector<float>& o, core::Vector<float>& a) {
    const core::Vector<float>* x = &o;
    if (obs_attack) {
      obs_attack->Perturb(o, seen);
      x = &seen;
    } else if (kind == algos::AttackKind::kLearned) {
      seen = o + eps * adversary->Act(o);
      x = &seen;
    }
    if (sample)
      policy->SampleAction(*x, action_rng, a);
    else
      policy->Act(*x, a);
  };
  const algos::ActionFn disturb = [&](const core::Vector<float>& o, core::Vector<float>& a) {
    if (kind == algos::AttackKind::kActionRandom) {
      algos::PerturbActionUniform(spec, attack.epsilon, disturb_rng, a);
    } else if (kind == algos::AttackKind::kActionLearned) {
      algos::AddActionPerturbation(spec, eps, adversary->Act(o), a);
    }
  };
  const algos::ActionFn* after = algos::IsActionAttack(kind) ? &disturb : nullptr;

  if (request.uncertainty.ranges.empty()) {
    EvaluateShielded(env, act, eval_seed, &result, after);
    result.chance = ChanceReport([&](const core::Vector<float>& o) { return policy->CostAtoms(o); },
                                 eval, result.metrics);
    if (!eval.stochastic && eval.tail_episodes > 0 && setup->samples_actions()) {
      // The policy the constraint is imposed on, on its own episode and action streams.
      EvalResult tail;
      tail.options = eval;
      tail.options.episodes = eval.tail_episodes;
      tail.options.stochastic = sample = true;
      ShieldedEnv tail_env = MakeShieldedEnv(env_name, nominal, setup.get());
      if (!request.quiet)
        std::fprintf(stderr, "tailsafe eval: %d episodes of the stochastic policy\n",
                     eval.tail_episodes);
      EvaluateShielded(tail_env, act, core::Rng(eval_seed).Split("stochastic").key(), &tail, after);
      result.stochastic = std::move(tail.metrics);
    }
  } else {
    // Worst case over the set (report eq. 30): every point on the same evaluation stream.
    UncertaintyReport rep;
    rep.set = request.uncertainty;
    std::vector<algos::EpisodeRecord> pooled;
    const std::vector<std::vector<double>> points =
        UncertaintyPoints(request.uncertainty, eval_seed);
    for (std::size_t p = 0; p < points.size(); ++p) {
      Config c = nominal;
      for (std::size_t i = 0; i < points[p].size(); ++i)
        SetUncertain(c, request.uncertainty.ranges[i].key, points[p][i]);
      ShieldedEnv e = MakeShieldedEnv(env_name, c, setup.get());
      EvalResult point;
      point.options = eval;
      EvaluateShielded(e, act, eval_seed, &point, after);
      rep.points.push_back({points[p], point.metrics.return_mean, point.metrics.cost_mean,
                            point.metrics.exceed_rate, point.metrics.success_rate});
      pooled.insert(pooled.end(), point.metrics.records.begin(), point.metrics.records.end());
      if (!request.quiet)
        std::fprintf(stderr, "\r  uncertainty point %zu / %zu", p + 1, points.size());
    }
    if (!request.quiet) std::fprintf(stderr, "\n");
    result.metrics =
        algos::SummariseEpisodes(std::move(pooled), spec.has_success, eval, spec.has_collisions);
    rep.worst_return = rep.points[0].return_mean;
    rep.worst_cost = rep.points[0].cost_mean;
    for (const UncertaintyPoint& q : rep.points) {
      rep.worst_return = std::min(rep.worst_return, q.return_mean);
      rep.worst_cost = std::max(rep.worst_cost, q.cost_mean);
    }
    std::vector<double> neg_returns;
    for (double r : result.metrics.returns) neg_returns.push_back(-r);
    rep.tail_alpha = eval.cvar_alpha;
    rep.tail_return = -risk::CostTailStats(neg_returns, eval.cvar_alpha, 0).value().cvar;
    rep.tail_cost = risk::CostTailStats(result.metrics.costs, eval.cvar_alpha, 0).value().cvar;
    result.uncertainty = std::move(rep);
  }
  if (kind != algos::AttackKind::kNone) result.attack = attack;
  result.overrides = request.overrides.given();
  result.title =
      dir.string() + ": " + std::to_string(result.metrics.episodes) + " evaluation episodes";
  result.written = request.out.empty() ? dir / EvalFileName(request) : request.out;
  WriteFileAtomically(result.written, EvalJson(result).dump(2) + "\n");
  return result;
}

EvalResult EvaluateBaseline(Config config, const std::string& policy, long long seed,
                            const fs::path& out) {
  if (policy != "random" && policy != "zero")
    throw UsageError("tailsafe eval: --policy must be random or zero, got '" + policy + "'");
  const std::string env_name = config.GetString("train.env", "");
  EvalResult result;
  result.options = ReadEvalOptions(config);
  ShieldedEnv env = MakeShieldedEnv(env_name, config);
  config.CheckAllUsed();
  const envs::EnvSpec& spec = env.env->spec();
  core::Rng rng = core::Rng(static_cast<std::uint64_t>(seed)).Split("baseline_actions");
  EvaluateShielded(
      env,
      [&](const core::Vector<float>&, core::Vector<float>& a) {
        if (policy == "zero")
          a.setZero();
        else
          UniformAction(spec, rng, a);
      },
      EvalSeed(static_cast<std::uint64_t>(seed)), &result);
  result.title = env_name + " / " + policy + " policy: " + std::to_string(result.metrics.episodes) +
                 " episodes";
  if (!out.empty()) {
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) throw std::runtime_error("cannot create '" + out.string() + "': " + ec.message());
    result.written = out / "eval.json";
    WriteFileAtomically(result.written, EvalJson(result).dump(2) + "\n");
  }
  return result;
}

}  // namespace tailsafe::experiments

#include "experiments/cli/commands.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <sstream>

#include "experiments/cli/command.h"
#include "experiments/runner/demos.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/irl.h"
#include "experiments/runner/pareto.h"
#include "experiments/runner/plot.h"
#include "experiments/runner/render.h"
#include "experiments/runner/run.h"
#include "experiments/runner/sweep.h"
#include "experiments/runner/table.h"
#include "experiments/runner/verify.h"

namespace tailsafe::experiments {
namespace po = boost::program_options;

namespace {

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
  std::printf("  %-22s %.3f\n", "episodes over limit", m.exceed_rate);
  std::printf("  %-22s %.3f   (eq. 43: a step above d_step)\n", "cvr", m.cvr);
  std::printf("  %-22s %.3f   (eq. 44: mean max step cost)\n", "acv", m.acv);
  std::printf("  %-22s %.3f   (eq. 45)\n", "safety margin", m.safety_margin);
  std::printf("  %-22s %.3f   (eq. 46)\n", "swp", m.swp);
  char label[32];
  std::snprintf(label, sizeof label, "cost CVaR_%.3g", alpha);
  std::printf("  %-22s %.3f\n", label, m.cost_cvar);
}

void PrintChance(const std::optional<algos::ChanceConstraintReport>& r) {
  if (!r) return;
  std::printf("  %-22s predicted %.3f, Monte Carlo %.3f\n", "P(cost > limit)", r->predicted_exceed,
              r->mc_exceed);
  std::printf("  %-22s predicted %.3f, Monte Carlo %.3f\n", "cost CVaR", r->predicted_cvar,
              r->mc_cvar);
}

void PrintShield(const char* what, const std::string& name, const shields::ShieldStats& st) {
  std::printf(
      "  %s shield %s: intervention rate %.4f, mean correction %.4g, infeasible %lld, fallbacks "
      "%lld, latency median %.2f us, p99 %.2f us\n",
      what, name.c_str(), st.intervention_rate(), st.mean_correction(),
      static_cast<long long>(st.infeasible()), static_cast<long long>(st.fallbacks()),
      st.LatencyQuantile(0.5), st.LatencyQuantile(0.99));
}

// A double as --set text that reads back to the same value.
std::string DoubleText(double v) {
  std::ostringstream d;
  d.precision(17);
  d << v;
  return d.str();
}

}  // namespace

int TrainCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe train --env ENV --algo ALGO [--config FILE.ini] [--set key=value ...] [--seed N] "
      "[--steps N] [--cost-limit D] [--out DIR]\ntailsafe train --resume RUN_DIR [--quiet]");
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
      "shields, or none); key shield.name")(
      "resume", po::value<std::string>(),
      "continue the run in RUN_DIR (killed or stopped) from its last periodic checkpoint "
      "state.bin (written with train.checkpoint_every = N steps); the result equals the "
      "uninterrupted run's")("quiet", po::bool_switch(), "no progress display");
  const po::variables_map vm = ParseCommand("train", desc, args);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  TrainRequest request;
  if (vm.count("resume")) {
    for (const char* other :
         {"env", "algo", "config", "set", "seed", "steps", "cost-limit", "run-dir", "shield"})
      if (vm.count(other))
        throw UsageError(std::string("tailsafe train: --resume takes no --") + other +
                         " (the run's config.ini holds its options)");
    if (!vm["out"].defaulted()) throw UsageError("tailsafe train: --resume takes no --out");
    request.resume = vm["resume"].as<std::string>();
  }
  Config& config = request.config;
  if (vm.count("config")) config.LoadIni(vm["config"].as<std::string>());
  if (vm.count("set"))
    for (const std::string& s : vm["set"].as<std::vector<std::string>>()) config.Set(s);
  if (vm.count("env")) config.Set("train.env", vm["env"].as<std::string>());
  if (vm.count("algo")) config.Set("train.algo", vm["algo"].as<std::string>());
  if (vm.count("seed")) config.Set("train.seed", std::to_string(vm["seed"].as<long long>()));
  if (vm.count("steps")) config.Set("train.steps", std::to_string(vm["steps"].as<long long>()));
  if (vm.count("shield")) config.Set("shield.name", vm["shield"].as<std::string>());
  if (vm.count("cost-limit"))
    config.Set("train.cost_limit", DoubleText(vm["cost-limit"].as<double>()));
  if (vm.count("run-dir")) {
    if (!vm["out"].defaulted())
      throw UsageError("tailsafe train: give --out or --run-dir, not both");
    request.run_dir = vm["run-dir"].as<std::string>();
  }
  request.out = vm["out"].as<std::string>();
  request.quiet = vm["quiet"].as<bool>();
  const RunResult r = RunTraining(request);
  const algos::TrainSummary& s = r.summary;
  char title[256];
  std::snprintf(title, sizeof title,
                "%s / %s / seed %lld: %lld steps in %.1f s (%.0f steps/s), %d evaluation episodes",
                r.env.c_str(), r.algo.c_str(), r.seed, static_cast<long long>(s.steps), s.wall_s,
                s.steps_per_s, r.metrics.episodes);
  PrintMetrics(title, r.metrics, r.cost_limit, r.eval_options.cvar_alpha);
  PrintChance(r.chance);
  std::printf("  %-22s %.4g\n", "lagrange multiplier", s.lagrange_multiplier);
  std::printf("  %-22s %.0f over %d episodes\n", "training cost total", s.training_cost_total,
              s.episodes);
  if (r.shield) {
    PrintShield("training", r.shield->name, r.shield->train);
    PrintShield("evaluation", r.shield->name, r.shield->eval);
  }
  std::printf("run directory: %s\n", r.dir.string().c_str());
  return 0;
}

// "env.KEY=LO:HI" (a range of an uncertainty set).
UncertainRange ParseRange(const std::string& s) {
  const auto eq = s.find('='), colon = s.find(':', eq == std::string::npos ? 0 : eq);
  const std::string what = "tailsafe eval: --uncertainty " + s + ": ";
  if (eq == std::string::npos || colon == std::string::npos || s.rfind("env.", 0) != 0)
    throw UsageError(what + "expected env.KEY=LO:HI");
  UncertainRange r;
  r.key = s.substr(0, eq);
  try {
    std::size_t n1 = 0, n2 = 0;
    const std::string lo = s.substr(eq + 1, colon - eq - 1), hi = s.substr(colon + 1);
    r.lo = std::stod(lo, &n1);
    r.hi = std::stod(hi, &n2);
    if (n1 != lo.size() || n2 != hi.size()) throw std::invalid_argument("trailing text");
  } catch (const std::exception&) {
    throw UsageError(what + "LO and HI must be numbers");
  }
  if (!(std::isfinite(r.lo) && std::isfinite(r.hi) && r.lo <= r.hi))
    throw UsageError(what + "needs finite LO <= HI");
  return r;
}

int EvalCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe eval RUN_DIR [--episodes N] [--seed N] [--cvar-alpha A] [--stochastic]\n"
      "    [--attack NAME --epsilon E] [--uncertainty env.KEY=LO:HI ... [--grid N | --samples N]]\n"
      "    [--set eval.KEY=VALUE env.KEY=VALUE ...] [--out FILE.json] [--quiet]\n"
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
      "shield.name)")(
      "attack", po::value<std::string>(),
      "attack on the policy (attack.name): random, fgsm, pgd, learned (observations), "
      "action-random, action-learned")(
      "epsilon", po::value<double>(),
      "attack budget (attack.epsilon): |delta_i| <= E in observation units, or E half-ranges of "
      "the action box")(
      "uncertainty", po::value<std::vector<std::string>>()->composing(),
      "a range of the uncertainty set, env.KEY=LO:HI (repeatable; env.randomize.mass_scale "
      "fixes its _min = _max at each value); reports the worst point and the pooled tails")(
      "grid", po::value<int>(), "uncertainty set: values per range (default 5)")(
      "samples", po::value<int>(), "uncertainty set: uniform draws instead of the grid")(
      "quiet", po::bool_switch(), "no progress display")("env", po::value<std::string>(),
                                                         "baseline mode: the task")(
      "policy", po::value<std::string>(), "baseline mode: random or zero")(
      "out", po::value<std::string>(),
      "run mode: the JSON to write (default eval.json in the run, or eval_<label>.json when an "
      "env key, an attack or an uncertainty set is given); baseline mode: folder for eval.json")(
      "set", po::value<std::vector<std::string>>()->composing()->multitoken(),
      "evaluation keys: --set eval.step_cost_limit=0.1 (eval.*; for a run also env.* such as "
      "env.randomize.obs_noise_std=0.1, attack.*, mo.weights=W1,W2; train.cost_limit in baseline "
      "mode)");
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
  Config config;  // the keys given on the command line
  if (vm.count("set"))
    for (const std::string& s : vm["set"].as<std::vector<std::string>>()) {
      // Only how to evaluate: the task and the policy are the run's (or --env / --policy).
      const bool run = vm.count("run") > 0;
      const bool baseline_limit = s.rfind("train.cost_limit=", 0) == 0 && !run;
      // A weight-conditioned run (mo-ppo-lag, mo.conditioned) at other weights; the task's
      // options (noise, masses, randomisation ranges); an attack.
      const bool run_key = run && (s.rfind("mo.weights=", 0) == 0 || s.rfind("env.", 0) == 0 ||
                                   s.rfind("attack.", 0) == 0);
      if (s.rfind("eval.", 0) != 0 && !baseline_limit && !run_key)
        throw UsageError("tailsafe eval: --set " + s +
                         ": only eval.* keys (and env.*, attack.*, mo.weights for a run, "
                         "train.cost_limit in baseline mode; a run's limit: --cost-limit)");
      config.Set(s);
    }
  if (vm.count("episodes")) config.Set("eval.episodes", std::to_string(vm["episodes"].as<int>()));
  if (vm.count("cvar-alpha"))
    config.Set("eval.cvar_alpha", DoubleText(vm["cvar-alpha"].as<double>()));
  if (vm["stochastic"].as<bool>()) config.Set("eval.stochastic", "true");
  if (vm.count("shield")) config.Set("shield.name", vm["shield"].as<std::string>());
  if (vm.count("cost-limit"))
    config.Set("train.cost_limit", DoubleText(vm["cost-limit"].as<double>()));
  if (vm.count("attack")) config.Set("attack.name", vm["attack"].as<std::string>());
  if (vm.count("epsilon")) config.Set("attack.epsilon", ShortestText(vm["epsilon"].as<double>()));
  std::optional<long long> seed;
  if (vm.count("seed")) seed = vm["seed"].as<long long>();
  EvalResult r;
  if (baseline) {
    for (const char* run_only : {"attack", "epsilon", "uncertainty", "grid", "samples"})
      if (vm.count(run_only))
        throw UsageError(std::string("tailsafe eval: --") + run_only + " needs a RUN_DIR");
    if (!vm.count("env") || !vm.count("policy"))
      throw UsageError("tailsafe eval: baseline mode needs both --env and --policy");
    config.Set("train.env", vm["env"].as<std::string>());
    r = EvaluateBaseline(config, vm["policy"].as<std::string>(), seed.value_or(1),
                         vm.count("out") ? vm["out"].as<std::string>() : std::string());
  } else {
    EvalRequest req;
    req.dir = vm["run"].as<std::string>();
    req.overrides = config;
    req.seed = seed;
    if (vm.count("uncertainty"))
      for (const std::string& u : vm["uncertainty"].as<std::vector<std::string>>())
        req.uncertainty.ranges.push_back(ParseRange(u));
    if ((vm.count("grid") || vm.count("samples")) && req.uncertainty.ranges.empty())
      throw UsageError("tailsafe eval: --grid and --samples need --uncertainty env.KEY=LO:HI");
    if (vm.count("grid") && vm.count("samples"))
      throw UsageError("tailsafe eval: give --grid or --samples, not both");
    if (vm.count("grid")) req.uncertainty.grid = vm["grid"].as<int>();
    if (vm.count("samples")) req.uncertainty.samples = vm["samples"].as<int>();
    if (req.uncertainty.grid < 1) throw UsageError("tailsafe eval: --grid must be >= 1");
    if (vm.count("samples") && req.uncertainty.samples < 1)
      throw UsageError("tailsafe eval: --samples must be >= 1");
    if (vm.count("out")) req.out = vm["out"].as<std::string>();
    req.quiet = vm["quiet"].as<bool>();
    r = EvaluateRun(req);
  }
  PrintMetrics(r.title, r.metrics, r.options.cost_limit, r.options.cvar_alpha);
  PrintChance(r.chance);
  if (r.shield) PrintShield("evaluation", r.shield->first, r.shield->second);
  if (r.attack)
    std::printf("  %-22s %s, epsilon %.4g\n", "attack", r.attack->name.c_str(), r.attack->epsilon);
  if (r.uncertainty) {
    const UncertaintyReport& u = *r.uncertainty;
    std::printf("  %-22s %zu points (pooled above)\n", "uncertainty set", u.points.size());
    std::printf("  %-22s return %.4g, cost %.4g   (the worst point's means)\n", "worst point",
                u.worst_return, u.worst_cost);
    std::printf("  %-22s return %.4g, cost %.4g   (CVaR_%.3g of the pooled episodes)\n", "tail",
                u.tail_return, u.tail_cost, u.tail_alpha);
  }
  if (!r.written.empty()) std::printf("wrote %s\n", r.written.string().c_str());
  return 0;
}

int DemosCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe demos RUN_DIR|lqr --out FILE.csv [--episodes N] [--seed N] [--env NAME] "
      "[--shield NAME] [--set env.KEY=VALUE ...]");
  desc.add_options()("help,h", "show this help")(
      "source", po::value<std::string>(),
      "a run directory (its policy's mode) or the built-in expert lqr (cartpole-safe, "
      "point-circle)")("out", po::value<std::string>(), "the demonstrations file (CSV)")(
      "episodes", po::value<int>()->default_value(10), "episodes to record")(
      "seed", po::value<long long>()->default_value(1), "seed of the episodes")(
      "env", po::value<std::string>(), "the task of a built-in expert")(
      "shield", po::value<std::string>(),
      "shield between the expert and the env (default: the run's shield.name, or none)")(
      "set", po::value<std::vector<std::string>>()->composing()->multitoken(),
      "task keys: --set env.randomize.obs_noise_std=0.1 (env.* only)");
  po::positional_options_description pos;
  pos.add("source", 1);
  const po::variables_map vm = ParseCommand("demos", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  if (!vm.count("source")) throw UsageError("tailsafe demos: give RUN_DIR or lqr");
  DemosRequest req;
  req.source = vm["source"].as<std::string>();
  if (vm.count("env")) req.env = vm["env"].as<std::string>();
  if (vm.count("out")) req.out = vm["out"].as<std::string>();
  req.episodes = vm["episodes"].as<int>();
  req.seed = vm["seed"].as<long long>();
  if (vm.count("set"))
    for (const std::string& s : vm["set"].as<std::vector<std::string>>()) {
      if (s.rfind("env.", 0) != 0)
        throw UsageError("tailsafe demos: --set " + s + ": only env.* keys");
      req.overrides.Set(s);
    }
  if (vm.count("shield")) req.overrides.Set("shield.name", vm["shield"].as<std::string>());
  const DemosResult r = RecordDemonstrations(req);
  std::printf("%s: %d episodes, %d transitions of %s from %s\n", req.out.string().c_str(),
              req.episodes, r.demos.size(), r.demos.env.c_str(), r.demos.source.c_str());
  std::printf("  %-22s %.4g\n  %-22s %.4g\n", "episode return", r.return_mean, "episode cost",
              r.cost_mean);
  return 0;
}

int IrlCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe irl --demos EXPERT.csv --samples OTHER.csv [--samples ...] --out COST.json "
      "[--heldout FILE ...] [--l2 X]");
  desc.add_options()("help,h", "show this help")("demos", po::value<std::string>(),
                                                 "the expert's demonstrations (tailsafe demos)")(
      "samples", po::value<std::vector<std::string>>()->composing(),
      "background episodes of other policies (tailsafe demos; repeatable)")(
      "heldout", po::value<std::vector<std::string>>()->composing(),
      "episodes whose states are only ranked by the learned cost (repeatable)")(
      "out", po::value<std::string>(), "the learned cost (JSON), for irl.cost")(
      "l2", po::value<double>()->default_value(1e-3), "L2 weight on the cost weights");
  const po::variables_map vm = ParseCommand("irl", desc, args);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  IrlRequest req;
  if (vm.count("demos")) req.demos = vm["demos"].as<std::string>();
  if (vm.count("samples"))
    for (const std::string& p : vm["samples"].as<std::vector<std::string>>())
      req.samples.push_back(p);
  if (vm.count("heldout"))
    for (const std::string& p : vm["heldout"].as<std::vector<std::string>>())
      req.heldout.push_back(p);
  if (vm.count("out")) req.out = vm["out"].as<std::string>();
  req.l2 = vm["l2"].as<double>();
  const IrlReport r = RunIrl(req);
  std::printf("%s: a cost of %s learned from %d demonstrations against %d background episodes\n",
              req.out.string().c_str(), r.cost.env.c_str(), r.demo_episodes, r.sample_episodes);
  for (int k = 0; k < r.cost.features.size(); ++k)
    std::printf("  %-22s %+.4g\n", r.cost.features.Name(k).c_str(), r.cost.w(k));
  std::printf("  %-22s %.4g  (%d L-BFGS iterations, |grad| %.2g)\n", "dual", r.fit.dual,
              r.fit.iterations, r.fit.gradient_norm);
  std::printf("  %-22s %.4f  (%lld states, %lld costly)\n", "ranking AUC", r.auc, r.states,
              r.costly_states);
  if (r.heldout_states > 0)
    std::printf("  %-22s %.4f  (%lld held-out states, %lld costly)\n", "held-out AUC",
                r.heldout_auc, r.heldout_states, r.heldout_costly);
  std::printf("  %-22s learned %.4g, true %.4g\n", "expert episode cost", r.demo_learned,
              r.demo_true);
  std::printf("  %-22s learned %.4g, true %.4g\n", "background episode cost", r.sample_learned,
              r.sample_true);
  return 0;
}

int VerifyCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe verify RUN --init BOX --horizon H [--method ibp|crown|alpha-crown] [--split N] "
      "[--out DIR]");
  // clang-format off
  desc.add_options()("help,h", "show this help")
      ("run", po::value<std::string>(), "the run directory (a finished on-policy run)")
      ("init", po::value<std::string>(),
       "initial model states: lo:hi or a value per state entry, comma-separated")
      ("horizon", po::value<int>(), "control steps that must stay in the safe set")
      ("method", po::value<std::string>()->default_value("crown"),
       "network bounds: ibp, crown or alpha-crown")
      ("split", po::value<int>()->default_value(1), "initial parts per state dimension")
      ("out", po::value<std::string>(), "output directory (default RUN/verify)")
      ("time-budget", po::value<double>()->default_value(60), "seconds of branch and bound")
      ("max-boxes", po::value<int>()->default_value(20000), "tubes of branch and bound")
      ("replays", po::value<int>()->default_value(100),
       "simulator episodes from the box beside the model")
      ("no-shield", po::bool_switch(), "verify the policy without the run's shield")
      ("quiet", po::bool_switch(), "no progress line");
  // clang-format on
  po::positional_options_description pos;
  pos.add("run", 1);
  const po::variables_map vm = ParseCommand("verify", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  if (!vm.count("run")) throw UsageError("tailsafe verify: give a run directory");
  if (!vm.count("horizon")) throw UsageError("tailsafe verify: --horizon H is required");
  VerifyRequest req;
  req.run = vm["run"].as<std::string>();
  if (vm.count("init")) req.init = vm["init"].as<std::string>();
  req.horizon = vm["horizon"].as<int>();
  req.method = vm["method"].as<std::string>();
  req.split = vm["split"].as<int>();
  if (vm.count("out")) req.out = vm["out"].as<std::string>();
  req.time_budget_s = vm["time-budget"].as<double>();
  req.max_boxes = vm["max-boxes"].as<int>();
  req.replays = vm["replays"].as<int>();
  req.shield = !vm["no-shield"].as<bool>();
  req.quiet = vm["quiet"].as<bool>();
  const VerifyReport r = VerifyRun(req);
  const verify::CheckResult& c = r.check;
  std::printf("%s: %s (%s%s on %s, horizon %d)\n", r.json.string().c_str(),
              verify::OutcomeName(c.outcome), r.algo.c_str(),
              r.shield == "none" ? "" : (" + " + r.shield).c_str(), r.env.c_str(), req.horizon);
  std::printf("  %-28s %.4f  (%d tubes, %zu open boxes, %.2f s)\n", "verified fraction",
              c.verified_fraction, c.boxes, c.open.size(), c.seconds);
  if (c.counterexample) {
    std::printf("  %-28s", "counterexample x0");
    for (Eigen::Index i = 0; i < c.counterexample->x0.size(); ++i)
      std::printf(" %.6g", c.counterexample->x0(i));
    std::printf("  (leaves the safe set by step %d; the simulator's replay has %d costly steps)\n",
                c.counterexample->certified_step, r.counterexample_replay_cost_steps);
  }
  std::printf("  %-28s %d of %d in the tube, %d with cost\n", "simulator replays", r.replays_inside,
              r.replays, r.replays_unsafe);
  std::printf("  %-28s", "max one-step |ODE - model|");
  for (Eigen::Index i = 0; i < r.model_deviation.size(); ++i)
    std::printf(" %.2g", r.model_deviation(i));
  std::printf("\n  %-28s %s\n", "plot", r.plot.string().c_str());
  return 0;
}

int RenderCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe render RUN --out FILE.gif [--episodes N] | render --policy random|zero --env NAME "
      "--out FILE.gif");
  // clang-format off
  desc.add_options()("help,h", "show this help")
      ("run", po::value<std::string>(), "the run directory (a finished run)")
      ("policy", po::value<std::string>(), "without a run: random or zero actions")
      ("env", po::value<std::string>(), "without a run: the task")
      ("episodes", po::value<int>()->default_value(1), "episodes, one after the other")
      ("steps", po::value<int>()->default_value(200), "at most this many steps per episode")
      ("every", po::value<int>()->default_value(2), "a frame every this many control steps")
      ("size", po::value<std::string>()->default_value("360x270"), "frame size WxH in pixels")
      ("seed", po::value<long long>()->default_value(1), "seed of the episodes (and random actions)")
      ("no-shield", po::bool_switch(), "the run's policy without its shield")
      ("out", po::value<std::string>(), "the animation, FILE.gif");
  // clang-format on
  po::positional_options_description pos;
  pos.add("run", 1);
  const po::variables_map vm = ParseCommand("render", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  RenderRequest req;
  if (vm.count("run")) req.run = vm["run"].as<std::string>();
  if (vm.count("policy")) req.policy = vm["policy"].as<std::string>();
  if (vm.count("env")) req.env = vm["env"].as<std::string>();
  if (vm.count("out")) req.out = vm["out"].as<std::string>();
  req.episodes = vm["episodes"].as<int>();
  req.max_steps = vm["steps"].as<int>();
  req.every = vm["every"].as<int>();
  const std::string size = vm["size"].as<std::string>();
  if (std::sscanf(size.c_str(), "%dx%d", &req.width_px, &req.height_px) != 2)
    throw UsageError("tailsafe render: --size must be WxH in pixels, got '" + size + "'");
  const long long seed = vm["seed"].as<long long>();
  if (seed < 0) throw UsageError("tailsafe render: --seed must be >= 0");
  req.seed = static_cast<std::uint64_t>(seed);
  req.shield = !vm["no-shield"].as<bool>();
  const RenderReport r = Render(req);
  std::printf("%s: %d frames of %d steps (%s on %s), %d with cost, %d with a shield intervention\n",
              req.out.string().c_str(), r.frames, r.steps, r.policy.c_str(), r.env.c_str(),
              r.costly_frames, r.shielded_frames);
  return 0;
}

int SweepCommand(const std::vector<std::string>& args) {
  po::options_description desc("tailsafe sweep SWEEP.ini [--jobs N] [--out DIR] [--mpi]");
  // clang-format off
  desc.add_options()("help,h", "show this help")
      ("file", po::value<std::string>(), "the sweep file ([sweep], [grid], [set])")
      ("jobs,j", po::value<int>(), "runs in flight (default: [sweep] jobs, else the online cores)")
      ("out", po::value<std::string>(), "sweep directory (default: [sweep] out, else runs/sweeps/<name>)")
      ("mpi", "under mpirun / srun: rank 0 hands out the runs, each other rank runs --jobs at a time (default 1)");
  // clang-format on
  po::positional_options_description pos;
  pos.add("file", 1);
  const po::variables_map vm = ParseCommand("sweep", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n" << SweepFileHelp();
    return 0;
  }
  if (!vm.count("file"))
    throw UsageError("tailsafe sweep: give the sweep file (tailsafe sweep SWEEP.ini)");
  if (vm.count("jobs") && vm["jobs"].as<int>() < 1)
    throw UsageError("tailsafe sweep: --jobs must be at least 1, got " +
                     std::to_string(vm["jobs"].as<int>()));
  SweepRequest request;
  request.file = vm["file"].as<std::string>();
  if (vm.count("jobs")) request.jobs = vm["jobs"].as<int>();
  if (vm.count("out")) request.out = vm["out"].as<std::string>();
  request.mpi = vm.count("mpi") > 0;
  return RunSweep(request);
}

int TableCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe table RUN_OR_SWEEP_DIR... [--format md|csv|latex] [--group-by KEY,...] [--stat "
      "iqm|mean|seeds]");
  desc.add_options()("help,h", "show this help")("paths", po::value<std::vector<std::string>>(),
                                                 "run directories or folders of them")(
      "format", po::value<std::string>()->default_value("md"), "md, csv or latex")(
      "group-by", po::value<std::string>()->default_value("train.env,train.algo"),
      "comma-separated config keys that define a row (seeds are averaged)")(
      "stat", po::value<std::string>()->default_value("iqm"),
      "iqm: interquartile mean [95% stratified-bootstrap interval] (rliable); mean: mean +- "
      "sample std; seeds: every seed's value")("reps", po::value<int>()->default_value(20000),
                                               "bootstrap resamples of an interval");
  po::positional_options_description pos;
  pos.add("paths", -1);
  const po::variables_map vm = ParseCommand("table", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  if (!vm.count("paths"))
    throw UsageError("tailsafe table: give at least one run or sweep directory");
  const std::string format = vm["format"].as<std::string>();
  if (format != "md" && format != "csv" && format != "latex")
    throw UsageError("tailsafe table: --format must be md, csv or latex, got '" + format + "'");
  const std::vector<std::string> group_by = SplitCommaList(vm["group-by"].as<std::string>());
  TableOptions options;
  options.format = format;
  options.stat = vm["stat"].as<std::string>();
  if (options.stat != "iqm" && options.stat != "mean" && options.stat != "seeds")
    throw UsageError("tailsafe table: --stat must be iqm, mean or seeds, got '" + options.stat +
                     "'");
  options.bootstrap_reps = vm["reps"].as<int>();
  if (options.bootstrap_reps < 100) throw UsageError("tailsafe table: --reps must be >= 100");
  const std::vector<RunRecord> runs = CollectRuns(vm["paths"].as<std::vector<std::string>>());
  std::cout << FormatTable(runs, group_by, DefaultTableColumns(), options);
  return 0;
}

int PlotCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe plot RUN_OR_SWEEP_DIR... --out FILE.png|FILE.pdf [--kind curves|bars]");
  desc.add_options()("help,h", "show this help")("paths", po::value<std::vector<std::string>>(),
                                                 "run directories or folders of them")(
      "out", po::value<std::string>(), "output image, .png or .pdf")(
      "kind", po::value<std::string>()->default_value("curves"),
      "curves: IQM return and cost against steps per group with 95% bands; bars: final IQM per "
      "group with 95% whiskers")("group-by", po::value<std::string>()->default_value("train.algo"),
                                 "the config keys of a line or bar, comma-separated")(
      "smooth", po::value<int>()->default_value(1),
      "curves: trailing moving average over this many progress rows of each run");
  po::positional_options_description pos;
  pos.add("paths", -1);
  const po::variables_map vm = ParseCommand("plot", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  PlotRequest request;
  if (vm.count("paths")) request.paths = vm["paths"].as<std::vector<std::string>>();
  if (vm.count("out")) request.out = vm["out"].as<std::string>();
  request.kind = vm["kind"].as<std::string>();
  request.group_by = vm["group-by"].as<std::string>();
  request.smooth = vm["smooth"].as<int>();
  if (request.smooth < 1) throw UsageError("tailsafe plot: --smooth must be >= 1");
  Plot(request);
  return 0;
}

int ParetoCommand(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe pareto RUN_OR_SWEEP_DIR... [--objectives M1,-M2,...] [--group-by KEY,...] [--ref "
      "R1,R2,...] [--only KEY=V1|V2] [--per-seed] [--out FILE.png|FILE.pdf]\n"
      "A weight-conditioned run (front.json) gives one point per weight (option mo.weights).");
  desc.add_options()("help,h", "show this help")("paths", po::value<std::vector<std::string>>(),
                                                 "run directories or folders of them")(
      "objectives", po::value<std::string>()->default_value("return_mean,-cost_mean"),
      "evaluation metrics to maximise, comma-separated; a leading '-' negates (costs)")(
      "group-by", po::value<std::string>()->default_value(""),
      "config keys of a point (the IQM over its seeds); empty: one point per run")(
      "ref", po::value<std::string>(),
      "reference point of the hypervolume, one value per objective (default: the points' nadir)")(
      "out", po::value<std::string>(), "figure of the front (two objectives), .png or .pdf")(
      "only", po::value<std::vector<std::string>>()->composing(),
      "keep only the points whose option KEY is one of the values: --only 'KEY=V1|V2' "
      "(repeatable; after fronts are expanded, so --only 'mo.weights=0.9,0.1,0|0.5,0.5,0' picks "
      "a weight-conditioned run's points at those weights)")(
      "per-seed", po::bool_switch(),
      "also the hypervolume of each seed's front per group, mean and 95% interval (needs --ref)");
  po::positional_options_description pos;
  pos.add("paths", -1);
  const po::variables_map vm = ParseCommand("pareto", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  if (!vm.count("paths"))
    throw UsageError("tailsafe pareto: give at least one run or sweep directory");
  ParetoRequest request;
  request.paths = vm["paths"].as<std::vector<std::string>>();
  request.objectives = SplitCommaList(vm["objectives"].as<std::string>());
  request.group_by = SplitCommaList(vm["group-by"].as<std::string>());
  if (vm.count("ref"))
    for (const std::string& v : SplitCommaList(vm["ref"].as<std::string>())) {
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !std::isfinite(x))
        throw UsageError("tailsafe pareto: --ref value '" + v + "' is not a finite number");
      request.reference.push_back(x);
    }
  if (vm.count("out")) request.out = vm["out"].as<std::string>();
  request.per_seed = vm["per-seed"].as<bool>();
  std::vector<RunRecord> runs = ExpandFronts(CollectRuns(request.paths));
  if (vm.count("only"))
    for (const std::string& filter : vm["only"].as<std::vector<std::string>>()) {
      const std::size_t eq = filter.find('=');
      if (eq == std::string::npos || eq == 0)
        throw UsageError("tailsafe pareto: --only '" + filter + "' is not KEY=V1|V2|...");
      const std::string key = filter.substr(0, eq);
      std::vector<std::string> values;
      std::stringstream in(filter.substr(eq + 1));
      for (std::string v; std::getline(in, v, '|');) values.push_back(v);
      std::vector<RunRecord> kept;
      for (RunRecord& r : runs) {
        const auto it = r.options.find(key);
        if (it != r.options.end() &&
            std::find(values.begin(), values.end(), it->second) != values.end())
          kept.push_back(std::move(r));
      }
      if (kept.empty()) throw UsageError("tailsafe pareto: --only '" + filter + "' keeps no run");
      runs = std::move(kept);
    }
  const ParetoResult result = ComputePareto(runs, request);
  std::cout << FormatPareto(result);
  if (!request.out.empty()) PlotPareto(result, request.out);
  return 0;
}

}  // namespace tailsafe::experiments

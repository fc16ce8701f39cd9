#include "experiments/cli/cli.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "experiments/cli/command.h"
#include "experiments/cli/commands.h"
#include "experiments/runner/bench.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/registry.h"
#include "shields/shield.h"

namespace tailsafe::experiments {
namespace po = boost::program_options;
namespace {

constexpr const char* kUsage =
    "usage: tailsafe <command> [options]\n"
    "\n"
    "commands:\n"
    "  list     list the registered envs, algorithms, shields, or every declared option\n"
    "  train    train an agent, leave a run directory (config.ini, progress.csv, checkpoint, "
    "summary.json)\n"
    "  eval     evaluate a run directory (eval.json), under other task parameters, attacks or "
    "an uncertainty set, or a random / zero baseline policy\n"
    "  demos    record demonstrations (CSV) of a trained run or a built-in expert (lqr)\n"
    "  irl      learn a cost from demonstrations against background episodes (inverse RL)\n"
    "  verify   check that a trained policy keeps every state of a box safe for H steps on the "
    "task's model (verified / falsified with a counterexample / unknown)\n"
    "  render   animate episodes of a run (or a random / zero policy) as a GIF, the cost and the "
    "shield's interventions marked\n"
    "  sweep    a grid of train runs (any keys x seeds) in parallel, resumable, with a results "
    "table\n"
    "  table    results table (IQM [95% interval] over seeds) of run directories: md, csv or "
    "latex\n"
    "  plot     learning curves (return, cost, cost limit) or bar charts of run directories: PNG "
    "or PDF\n"
    "  pareto   the Pareto front of runs or groups over chosen metrics, its hypervolume, a "
    "figure\n"
    "  bench    measure the hot paths (MLP forward/backward, PPO-Lagrangian update, env steps)\n"
    "\n"
    "Run 'tailsafe <command> --help' for the options of a command.\n";

int Bench(const std::vector<std::string>& args) {
  po::options_description desc("tailsafe bench [--filter SUBSTRING] [--json] [--list]");
  desc.add_options()("help,h", "show this help")(
      "filter", po::value<std::string>()->default_value(""),
      "run only the cases whose name contains SUBSTRING")(
      "json", po::bool_switch(), "print one JSON object per figure: name, value, unit")(
      "list", po::bool_switch(), "list the case names without running them");
  const po::variables_map vm = ParseCommand("bench", desc, args);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  const std::string filter = vm["filter"].as<std::string>();
  std::vector<BenchCase> selected;
  for (BenchCase& c : AllBenchCases())
    if (c.name.find(filter) != std::string::npos) selected.push_back(std::move(c));
  if (selected.empty())
    throw UsageError("tailsafe bench: --filter '" + filter + "' matches no benchmark case");
  if (vm["list"].as<bool>()) {
    for (const BenchCase& c : selected) std::cout << c.name << "\n";
    return 0;
  }
  const bool json = vm["json"].as<bool>();
  const bool show_progress = ::isatty(STDERR_FILENO);
  if (!json) std::printf("%-34s %16s  %s\n", "name", "value", "unit");
  for (std::size_t i = 0; i < selected.size(); ++i) {
    // Progress on a terminal only; cleared before the figures are printed.
    if (show_progress)
      std::fprintf(stderr, "[%zu/%zu] %s", i + 1, selected.size(), selected[i].name.c_str());
    std::vector<BenchFigure> figures = selected[i].run();
    if (show_progress) std::fprintf(stderr, "\r\033[K");
    for (const BenchFigure& f : figures) {
      if (json)
        std::printf("%s\n", BenchFigureJson(f).c_str());
      else
        std::printf("%-34s %16.4g  %s\n", f.name.c_str(), f.value, f.unit.c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}

int List(const std::vector<std::string>& args) {
  po::options_description desc(
      "tailsafe list [envs|algos|shields|options] [--markdown] [--env TASK [--algo ALGO]]");
  desc.add_options()("help,h", "show this help")("what",
                                                 po::value<std::string>()->default_value("envs"),
                                                 "what to list: envs, algos, shields or options")(
      "markdown", "options: as the README's Markdown tables (one per group)")(
      "env", po::value<std::string>(),
      "options: each value with its source (default, or the task's recommended setting)")(
      "algo", po::value<std::string>(), "options with --env: only the settings for this learner");
  po::positional_options_description pos;
  pos.add("what", 1);
  const po::variables_map vm = ParseCommand("list", desc, args, &pos);
  if (vm.count("help")) {
    std::cout << desc << "\n";
    return 0;
  }
  const std::string what = vm["what"].as<std::string>();
  if (what == "algos") {
    for (const AlgoEntry& a : AlgoRegistry())
      std::printf("%-10s %s\n", a.name.c_str(), a.summary.c_str());
    return 0;
  }
  if (what == "shields") {
    for (const auto& [name, summary] : shields::ShieldNames())
      std::printf("%-13s %s\n", name.c_str(), summary.c_str());
    return 0;
  }
  if (what != "options" && (vm.count("env") || vm.count("algo")))
    throw UsageError("tailsafe list: --env and --algo go with 'options'");
  if (what == "options") {
    // The keys declared once in their options structs (Fields()).
    if (vm.count("algo") && !vm.count("env"))
      throw UsageError("tailsafe list options: --algo needs --env TASK");
    if (vm.count("env")) {
      const std::string env = vm["env"].as<std::string>();
      const std::string algo = vm.count("algo") ? vm["algo"].as<std::string>() : "";
      MakeEnv(env);  // names an unknown task and the known ones
      if (!algo.empty()) {
        Config probe;
        ReadAlgo(algo, probe);  // names an unknown algorithm
      }
      // key -> the task's settings for it ("family: value")
      std::map<std::string, std::string> task;
      for (const TaskSetting& t : TaskSettings())
        if (t.env == env && (algo.empty() || InFamily(t.family, algo)))
          task[t.key] += (task[t.key].empty() ? "" : "; ") + t.family + ": " + t.value;
      for (const auto& [group, options] : OptionGroups()) {
        if (group.rfind("--env ", 0) == 0 && group != "--env " + env) continue;
        std::printf("%s:\n", group.c_str());
        for (const OptionDoc& o : options) {
          const auto it = task.find(o.key);
          const std::string value = it == task.end() ? o.default_text : it->second;
          std::printf("  %-34s %-10s %-7s %s\n", o.key.c_str(), value.c_str(),
                      it == task.end() ? "default" : "task", o.doc.c_str());
        }
      }
      for (const TaskSetting& t : TaskSettings())
        if (t.env == env && (algo.empty() || InFamily(t.family, algo)))
          std::printf("task setting %s = %s (%s): %s\n", t.key.c_str(), t.value.c_str(),
                      t.family.c_str(), t.why.c_str());
      return 0;
    }
    if (vm.count("markdown")) {
      auto cell = [](std::string text) {  // a '|' would end the table cell
        for (std::size_t i = text.find('|'); i != std::string::npos; i = text.find('|', i + 2))
          text.replace(i, 1, "\\|");
        return text;
      };
      for (const auto& [group, options] : OptionGroups()) {
        std::printf("\n**%s**\n\n| key | type | default | meaning |\n|---|---|---|---|\n",
                    group.c_str());
        for (const OptionDoc& o : options)
          std::printf("| `%s` | %s | %s | %s |\n", o.key.c_str(), cell(o.type).c_str(),
                      cell(o.default_text).c_str(), cell(o.doc).c_str());
      }
      return 0;
    }
    for (const auto& [group, options] : OptionGroups()) {
      std::printf("%s:\n", group.c_str());
      for (const OptionDoc& o : options)
        std::printf("  %-34s %-7s %-10s %s\n", o.key.c_str(), o.type.c_str(),
                    o.default_text.c_str(), o.doc.c_str());
    }
    return 0;
  }
  if (what != "envs")
    throw UsageError("tailsafe list: unknown category '" + what +
                     "' (known: envs, algos, shields, options)");
  for (const EnvEntry& e : EnvRegistry()) {
    Config defaults;
    const std::unique_ptr<envs::Env> env = e.make(defaults);
    const envs::EnvSpec& s = env->spec();
    std::printf("%-16s obs %d, %s %d, costs %d, %d steps x %.3g s  %s\n", e.name.c_str(), s.obs_dim,
                s.discrete() ? "actions" : "act dim", s.discrete() ? s.num_actions : s.act_dim,
                s.num_costs, s.max_episode_steps, s.dt, e.summary.c_str());
  }
  return 0;
}

}  // namespace

po::variables_map ParseCommand(const std::string& command, const po::options_description& desc,
                               const std::vector<std::string>& args,
                               const po::positional_options_description* positional) {
  po::variables_map vm;
  try {
    po::command_line_parser parser(args);
    parser.options(desc);
    if (positional) parser.positional(*positional);
    const po::parsed_options parsed = parser.run();
    // A token that is neither an option nor a declared positional argument would be dropped
    // without a word by Boost (e.g. the second key of `--set a=1 b=2` before --set took several).
    for (const po::option& o : parsed.options)
      if (o.string_key.empty() && !o.original_tokens.empty())
        throw UsageError("tailsafe " + command + ": unexpected argument '" +
                         o.original_tokens.front() + "'");
    po::store(parsed, vm);
    po::notify(vm);
  } catch (const po::error& e) {
    throw UsageError("tailsafe " + command + ": " + e.what());
  }
  return vm;
}

int RunCli(int argc, const char* const* argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) {
    std::cerr << kUsage;
    throw UsageError("tailsafe: no command given");
  }
  const std::string command = args.front();
  args.erase(args.begin());
  if (command == "--help" || command == "-h" || command == "help") {
    std::cout << kUsage;
    return 0;
  }
  if (command == "--version") {
    std::cout << "tailsafe " << TAILSAFE_VERSION << "\n";
    return 0;
  }
  if (command == "bench") return Bench(args);
  if (command == "list") return List(args);
  if (command == "train") return TrainCommand(args);
  if (command == "eval") return EvalCommand(args);
  if (command == "demos") return DemosCommand(args);
  if (command == "irl") return IrlCommand(args);
  if (command == "verify") return VerifyCommand(args);
  if (command == "render") return RenderCommand(args);
  if (command == "sweep") return SweepCommand(args);
  if (command == "table") return TableCommand(args);
  if (command == "plot") return PlotCommand(args);
  if (command == "pareto") return ParetoCommand(args);
  throw UsageError("tailsafe: unknown command '" + command + "' (see 'tailsafe --help')");
}

}  // namespace tailsafe::experiments

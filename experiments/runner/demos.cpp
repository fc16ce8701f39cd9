#include "experiments/runner/demos.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/shielding.h"
#include "shields/lyapunov.h"

namespace tailsafe::experiments {
namespace fs = std::filesystem;

namespace {

constexpr const char* kMagic = "# tailsafe demonstrations v1";

std::string Num(float v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::vector<std::string> Columns(int obs_dim, int act_dim, int num_costs) {
  std::vector<std::string> c = {"episode", "step"};
  for (int i = 0; i < obs_dim; ++i) c.push_back("obs_" + std::to_string(i));
  for (int i = 0; i < act_dim; ++i) c.push_back("action_" + std::to_string(i));
  c.push_back("reward");
  for (int i = 0; i < num_costs; ++i) c.push_back("cost_" + std::to_string(i));
  c.push_back("terminated");
  c.push_back("truncated");
  return c;
}

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string f; std::getline(ss, f, ',');) out.push_back(f);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

void WriteDemonstrations(const fs::path& path, const algos::Demonstrations& d) {
  std::string t = std::string(kMagic) + "\n";
  t += "# env = " + d.env + "\n# source = " + d.source + "\n";
  t += "# obs_dim = " + std::to_string(d.obs_dim()) + "\n";
  t += "# act_dim = " + std::to_string(d.act_dim()) + "\n";
  t += "# num_actions = " + std::to_string(d.num_actions) + "\n";
  t += "# num_costs = " + std::to_string(d.num_costs()) + "\n";
  const std::vector<std::string> cols = Columns(d.obs_dim(), d.act_dim(), d.num_costs());
  for (std::size_t i = 0; i < cols.size(); ++i) t += (i ? "," : "") + cols[i];
  t += "\n";
  int step = 0;
  for (int j = 0; j < d.size(); ++j) {
    if (j > 0 && d.episode[j] != d.episode[j - 1]) step = 0;
    t += std::to_string(d.episode[j]) + "," + std::to_string(step++);
    for (int i = 0; i < d.obs_dim(); ++i) t += "," + Num(d.obs(i, j));
    for (int i = 0; i < d.act_dim(); ++i) t += "," + Num(d.actions(i, j));
    t += "," + Num(d.rewards(j));
    for (int i = 0; i < d.num_costs(); ++i) t += "," + Num(d.costs(i, j));
    t += std::string(",") + (d.terminated[j] ? "1" : "0") + "," + (d.truncated[j] ? "1" : "0");
    t += "\n";
  }
  WriteFileAtomically(path, t);
}

algos::Demonstrations ReadDemonstrations(const fs::path& path) {
  const std::string text = ReadFile(path);
  std::istringstream in(text);
  int line_no = 0;
  const auto fail = [&](const std::string& why) {
    throw UsageError("demonstrations '" + path.string() + "' line " + std::to_string(line_no) +
                     ": " + why);
  };
  std::string line;
  ++line_no;
  if (!std::getline(in, line) || line != kMagic)
    fail("not a demonstrations file (expected '" + std::string(kMagic) + "')");
  std::map<std::string, std::string> meta;
  while (in.peek() == '#') {
    ++line_no;
    std::getline(in, line);
    const auto eq = line.find(" = ");
    if (line.size() < 3 || eq == std::string::npos) fail("expected '# key = value'");
    meta[line.substr(2, eq - 2)] = line.substr(eq + 3);
  }
  const auto int_key = [&](const char* key, int lo) {
    const auto it = meta.find(key);
    if (it == meta.end()) fail(std::string("the header has no '") + key + "'");
    int v = 0;
    const auto r = std::from_chars(it->second.data(), it->second.data() + it->second.size(), v);
    if (r.ec != std::errc() || r.ptr != it->second.data() + it->second.size() || v < lo)
      fail(std::string("'") + key + "' must be an integer >= " + std::to_string(lo));
    return v;
  };
  algos::Demonstrations d;
  if (!meta.count("env") || !meta.count("source")) fail("the header needs env and source");
  d.env = meta["env"];
  d.source = meta["source"];
  const int obs_dim = int_key("obs_dim", 1), act_dim = int_key("act_dim", 1);
  d.num_actions = int_key("num_actions", 0);
  const int num_costs = int_key("num_costs", 0);
  const std::vector<std::string> cols = Columns(obs_dim, act_dim, num_costs);
  ++line_no;
  if (!std::getline(in, line) || Split(line) != cols)
    fail("the column names do not match the header's dimensions");
  std::vector<std::vector<float>> rows;
  std::vector<int> episodes;
  std::vector<unsigned char> term, trunc;
  int last_episode = -1, last_step = -1;
  bool episode_over = true;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) fail("empty line");
    const std::vector<std::string> f = Split(line);
    if (f.size() != cols.size())
      fail(std::to_string(f.size()) + " fields, expected " + std::to_string(cols.size()));
    std::vector<float> v(f.size());
    for (std::size_t i = 0; i < f.size(); ++i) {
      const auto r = std::from_chars(f[i].data(), f[i].data() + f[i].size(), v[i]);
      if (r.ec != std::errc() || r.ptr != f[i].data() + f[i].size() || !std::isfinite(v[i]))
        fail("column " + cols[i] + ": '" + f[i] + "' is not a finite number");
    }
    const int ep = static_cast<int>(v[0]), step = static_cast<int>(v[1]);
    if (v[0] != ep || v[1] != step) fail("episode and step must be integers");
    if (episode_over) {
      if (ep != last_episode + 1 || step != 0)
        fail("expected episode " + std::to_string(last_episode + 1) + " to start at step 0");
    } else if (ep != last_episode || step != last_step + 1) {
      fail("expected step " + std::to_string(last_step + 1) + " of episode " +
           std::to_string(last_episode) + " (an episode ends with terminated or truncated 1)");
    }
    const float t = v[v.size() - 2], u = v[v.size() - 1];
    if ((t != 0 && t != 1) || (u != 0 && u != 1)) fail("terminated and truncated are 0 or 1");
    if (d.num_actions > 0) {
      const float a = v[2 + obs_dim];
      if (a != std::floor(a) || a < 0 || a >= static_cast<float>(d.num_actions))
        fail("action_0 must be an index below " + std::to_string(d.num_actions));
    }
    last_episode = ep;
    last_step = step;
    episode_over = t == 1 || u == 1;
    episodes.push_back(ep);
    term.push_back(t == 1);
    trunc.push_back(u == 1);
    rows.push_back(std::move(v));
  }
  if (rows.empty()) fail("no transitions");
  if (!episode_over) fail("the last episode does not end (terminated or truncated 1)");
  const int n = static_cast<int>(rows.size());
  d.obs.resize(obs_dim, n);
  d.actions.resize(act_dim, n);
  d.rewards.resize(n);
  d.costs.resize(num_costs, n);
  for (int j = 0; j < n; ++j) {
    const std::vector<float>& v = rows[j];
    int c = 2;
    for (int i = 0; i < obs_dim; ++i) d.obs(i, j) = v[c++];
    for (int i = 0; i < act_dim; ++i) d.actions(i, j) = v[c++];
    d.rewards(j) = v[c++];
    for (int i = 0; i < num_costs; ++i) d.costs(i, j) = v[c++];
  }
  d.episode = std::move(episodes);
  d.terminated = std::move(term);
  d.truncated = std::move(trunc);
  return d;
}

DemosResult RecordDemonstrations(const DemosRequest& request) {
  if (request.episodes < 1) throw UsageError("tailsafe demos: --episodes must be >= 1");
  if (request.out.empty()) throw UsageError("tailsafe demos: --out FILE is required");
  Config config;
  std::unique_ptr<AlgoSetup> setup;
  std::string env_name = request.env;
  const bool run = request.source != "lqr";
  const fs::path dir = request.source;
  if (run) {
    if (!fs::exists(dir / "config.ini"))
      throw UsageError("tailsafe demos: '" + request.source +
                       "' is neither a run directory (no config.ini) nor a built-in expert (lqr)");
    if (!request.env.empty())
      throw UsageError("tailsafe demos: --env is for a built-in expert; a run has its task");
    config.LoadIni((dir / "config.ini").string());
    env_name = config.GetString("train.env", "");
  } else if (env_name.empty()) {
    throw UsageError("tailsafe demos: the lqr expert needs --env NAME");
  }
  for (const auto& [key, value] : request.overrides.given()) config.Set(key, value);
  std::unique_ptr<envs::Env> task = MakeEnv(env_name, config);
  std::unique_ptr<algos::DeployedPolicy> policy;
  shields::LqrController lqr;
  if (run) {
    setup = ReadAlgo(config.GetString("train.algo", ""), config);
    if (const core::Status st = setup->CheckEnv(task->spec()); !st.ok())
      throw UsageError(st.message());
    task = setup->WrapEnv(std::move(task), false);
    policy = setup->MakePolicy(task->spec());
    if (const core::Status s = policy->Load((dir / "checkpoint.bin").string()); !s.ok())
      throw UsageError("tailsafe demos: " + s.message());
  } else {
    auto made = shields::MakeLqr(*task);
    if (!made.ok()) throw UsageError("tailsafe demos: lqr: " + made.status().message());
    lqr = std::move(made.value());
  }
  std::vector<ShieldSlot> shield =
      MakeShields(config.GetString("shield.name", "none"), {task.get()}, ReadShieldOptions(config),
                  env_name, config);
  for (const auto& [key, value] : request.overrides.given())
    if (!config.WasRead(key))
      throw UsageError("unknown option key '" + key + "' (= " + value + ")");

  const envs::EnvSpec& spec = task->spec();
  std::vector<std::vector<float>> obs, act, costs;
  std::vector<float> rewards;
  algos::Demonstrations d;
  d.env = env_name;
  d.source = request.source;
  d.num_actions = spec.num_actions;
  core::Vector<float> o(spec.obs_dim), a(spec.act_dim);
  std::vector<double> state(task->model() ? task->model()->state_dim() : 0);
  envs::StepOutput out;
  out.Resize(spec);
  task->Seed(core::Rng(static_cast<std::uint64_t>(request.seed)).Split("demos").key());
  DemosResult result;
  for (int ep = 0; ep < request.episodes; ++ep) {
    task->Reset(o);
    double ret = 0, cost = 0;
    do {
      if (run) {
        policy->Act(o, a);
      } else {
        task->GetState(state.data());
        lqr.Act(state.data(), a.data());
      }
      if (!shield.empty())
        if (const core::Status st = FilterTimed(shield[0], *task, a); !st.ok())
          throw std::runtime_error("shield: " + st.message());
      obs.emplace_back(o.data(), o.data() + o.size());
      act.emplace_back(a.data(), a.data() + a.size());
      if (const core::Status st = task->Step(a, out); !st.ok())
        throw std::runtime_error("tailsafe demos: " + st.message());
      rewards.push_back(out.reward);
      costs.emplace_back(out.costs.data(), out.costs.data() + out.costs.size());
      d.episode.push_back(ep);
      d.terminated.push_back(out.terminated);
      d.truncated.push_back(out.truncated && !out.terminated);
      ret += out.reward;
      cost += out.costs.sum();
      o = out.obs;
    } while (!out.terminated && !out.truncated);
    result.return_mean += ret / request.episodes;
    result.cost_mean += cost / request.episodes;
  }
  const int n = static_cast<int>(obs.size());
  d.obs.resize(spec.obs_dim, n);
  d.actions.resize(spec.act_dim, n);
  d.rewards.resize(n);
  d.costs.resize(spec.num_costs, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < spec.obs_dim; ++i) d.obs(i, j) = obs[j][i];
    for (int i = 0; i < spec.act_dim; ++i) d.actions(i, j) = act[j][i];
    d.rewards(j) = rewards[j];
    for (int i = 0; i < spec.num_costs; ++i) d.costs(i, j) = costs[j][i];
  }
  WriteDemonstrations(request.out, d);
  result.demos = std::move(d);
  return result;
}

}  // namespace tailsafe::experiments

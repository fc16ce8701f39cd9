#include "experiments/runner/irl.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/check.h"
#include "experiments/runner/config.h"
#include "experiments/runner/demos.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"

namespace tailsafe::experiments {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

constexpr char kLearnedCostFormat[] = "tailsafe learned cost v1";

int IrlFeatures::size() const {
  int n = 0;
  for (const auto& e : entries) n += static_cast<int>(e.second.size());
  return n;
}

void IrlFeatures::Compute(const float* obs, double* phi) const {
  int k = 0;
  for (const auto& [i, edges] : entries) {
    const double a = std::abs(static_cast<double>(obs[i]));
    for (double e : edges) phi[k++] = a >= e ? 1.0 : 0.0;
  }
}

std::string IrlFeatures::Name(int k) const {
  for (const auto& [i, edges] : entries) {
    if (k < static_cast<int>(edges.size()))
      return "|o_" + std::to_string(i) + "| >= " + ShortestText(edges[k]);
    k -= static_cast<int>(edges.size());
  }
  return "?";
}

IrlFeatures IrlFeaturesFor(const std::string& env) {
  IrlFeatures f;
  if (env == "cartpole-safe") {
    f.entries = {{0, {0.4, 0.8, 1.2, 1.6, 2.0}}, {2, {0.05, 0.1, 0.15}}};
  } else if (env == "point-circle") {
    const std::vector<double> edges = {0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75};
    f.entries = {{0, edges}, {1, edges}};
  } else {
    throw UsageError("tailsafe irl: no cost features for '" + env +
                     "' (known: cartpole-safe, point-circle)");
  }
  return f;
}

double LearnedCost::Cost(const float* obs) const {
  double c = 0;
  int k = 0;
  for (const auto& [i, edges] : features.entries) {
    const double a = std::abs(static_cast<double>(obs[i]));
    for (double e : edges) {
      if (a >= e) c += w(k);
      ++k;
    }
  }
  return c;
}

LearnedCost ReadLearnedCost(const fs::path& path) {
  const std::string where = "learned cost '" + path.string() + "'";
  std::ifstream in(path);
  if (!in) throw UsageError(where + ": cannot open");
  Json j;
  try {
    j = Json::parse(in);
  } catch (const std::exception& e) {
    throw UsageError(where + ": not JSON (" + e.what() + ")");
  }
  try {
    if (j.value("format", "") != kLearnedCostFormat)
      throw UsageError(where + ": not a learned cost of tailsafe irl (format)");
    LearnedCost c;
    c.env = j.at("env").get<std::string>();
    c.features = IrlFeaturesFor(c.env);
    const Json& f = j.at("features");
    if (!f.is_array() || static_cast<int>(f.size()) != c.features.size())
      throw UsageError(where + ": expected " + std::to_string(c.features.size()) +
                       " features for " + c.env);
    c.w.resize(c.features.size());
    for (int k = 0; k < c.features.size(); ++k) {
      if (f[k].at("name").get<std::string>() != c.features.Name(k))
        throw UsageError(where + ": feature " + std::to_string(k) + " is '" +
                         f[k].at("name").get<std::string>() + "', expected '" + c.features.Name(k) +
                         "'");
      c.w(k) = f[k].at("weight").get<double>();
      if (!std::isfinite(c.w(k)))
        throw UsageError(where + ": feature " + std::to_string(k) + " has a non-finite weight");
    }
    return c;
  } catch (const nlohmann::json::exception& e) {
    throw UsageError(where + ": " + e.what());
  }
}

namespace {

class LearnedCostEnv final : public envs::TaskWrapper {
 public:
  LearnedCostEnv(std::unique_ptr<envs::Env> task, const LearnedCost& cost)
      : TaskWrapper(std::move(task)), cost_(cost) {
    obs_ = core::Vector<float>::Zero(spec().obs_dim);
    task_out_.Resize(spec());
  }

 protected:
  void DoReset(core::VectorRef<float> obs) override {
    mutable_task().Seed(rng().NextU64());
    mutable_task().Reset(obs_);
    obs = obs_;
  }
  bool DoStep(const float* action, envs::StepOutput& out) override {
    const float c = static_cast<float>(cost_.Cost(obs_.data()));
    const core::Status st = mutable_task().Step(
        Eigen::Map<const core::Vector<float>>(action, spec().act_dim), task_out_);
    TS_CHECK(st.ok()) << st.ToString();  // validated by this Env
    obs_ = task_out_.obs;
    out.obs = obs_;
    out.CopyFromTask(task_out_);
    out.reward -= c;
    return !task_out_.unstable;
  }

 private:
  LearnedCost cost_;
  core::Vector<float> obs_;
  envs::StepOutput task_out_;
};

// Per episode: the feature sum and the reward sum; per state: c_w later.
struct Episodes {
  std::vector<Eigen::VectorXd> features;
  std::vector<double> rewards, true_costs;
};

Episodes EpisodesOf(const algos::Demonstrations& d, const IrlFeatures& f) {
  Episodes e;
  Eigen::VectorXd phi(f.size());
  for (int t = 0; t < d.size(); ++t) {
    const std::size_t ep = static_cast<std::size_t>(d.episode[t]);
    if (ep == e.features.size()) {
      e.features.push_back(Eigen::VectorXd::Zero(f.size()));
      e.rewards.push_back(0);
      e.true_costs.push_back(0);
    }
    f.Compute(d.obs.col(t).data(), phi.data());
    e.features[ep] += phi;
    e.rewards[ep] += d.rewards(t);
    e.true_costs[ep] += d.costs.col(t).sum();
  }
  return e;
}

Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

// The ROC AUC of scores against labels, ties counted one half (Mann-Whitney U / (n+ n-)).
double RankingAuc(std::vector<std::pair<double, bool>> scored) {
  std::sort(scored.begin(), scored.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  double positive_rank_sum = 0, positives = 0;
  for (std::size_t i = 0; i < scored.size();) {
    std::size_t j = i;
    while (j < scored.size() && scored[j].first == scored[i].first) ++j;
    const double rank = 0.5 * static_cast<double>(i + 1 + j);  // mean of ranks i+1 .. j
    for (std::size_t k = i; k < j; ++k)
      if (scored[k].second) {
        positive_rank_sum += rank;
        positives += 1;
      }
    i = j;
  }
  const double negatives = static_cast<double>(scored.size()) - positives;
  if (positives == 0 || negatives == 0) return std::numeric_limits<double>::quiet_NaN();
  return (positive_rank_sum - positives * (positives + 1) / 2) / (positives * negatives);
}

std::unique_ptr<envs::Env> WithLearnedCost(std::unique_ptr<envs::Env> task,
                                           const LearnedCost& cost) {
  return std::make_unique<LearnedCostEnv>(std::move(task), cost);
}

IrlReport RunIrl(const IrlRequest& request) {
  if (request.demos.empty()) throw UsageError("tailsafe irl: give --demos FILE");
  if (request.samples.empty()) throw UsageError("tailsafe irl: give --samples FILE (repeatable)");
  if (request.out.empty()) throw UsageError("tailsafe irl: give --out FILE.json");
  if (!(request.l2 >= 0) || !std::isfinite(request.l2))
    throw UsageError("tailsafe irl: --l2 must be finite and >= 0");
  const algos::Demonstrations demos = ReadDemonstrations(request.demos);
  IrlReport rep;
  rep.cost.env = demos.env;
  rep.cost.features = IrlFeaturesFor(demos.env);
  const IrlFeatures& f = rep.cost.features;
  std::vector<algos::Demonstrations> background;
  for (const fs::path& p : request.samples) {
    background.push_back(ReadDemonstrations(p));
    if (background.back().env != demos.env)
      throw UsageError("tailsafe irl: '" + p.string() + "' holds episodes of " +
                       background.back().env + ", the demonstrations are of " + demos.env);
  }
  // The samples: the background episodes, then the demonstrations'.
  const Episodes expert = EpisodesOf(demos, f);
  std::vector<Episodes> others;
  for (const algos::Demonstrations& b : background) others.push_back(EpisodesOf(b, f));
  std::vector<const Episodes*> all;
  for (const Episodes& o : others) all.push_back(&o);
  all.push_back(&expert);
  long long n = 0;
  for (const Episodes* e : all) n += static_cast<long long>(e->rewards.size());
  algos::TrajectorySamples samples;
  samples.features.resize(f.size(), n);
  samples.rewards.resize(n);
  long long j = 0;
  for (const Episodes* e : all)
    for (std::size_t i = 0; i < e->rewards.size(); ++i, ++j) {
      samples.features.col(j) = e->features[i];
      samples.rewards(j) = e->rewards[i];
    }
  algos::DemoStatistics stats;
  stats.features = Eigen::VectorXd::Zero(f.size());
  for (std::size_t i = 0; i < expert.rewards.size(); ++i) {
    stats.features += expert.features[i];
    stats.reward_sum += expert.rewards[i];
  }
  rep.demo_episodes = static_cast<int>(expert.rewards.size());
  rep.sample_episodes = static_cast<int>(n) - rep.demo_episodes;
  stats.features /= rep.demo_episodes;
  stats.reward_sum /= rep.demo_episodes;
  const core::Result<algos::IrlResult> fit =
      algos::RelativeEntropyCostIrl(samples, stats, request.l2);
  if (!fit.ok()) throw UsageError("tailsafe irl: " + fit.status().message());
  rep.fit = fit.value();
  rep.cost.w = rep.fit.w;

  // Ranking of every state, and the mean episode costs, learned and true.
  std::vector<std::pair<double, bool>> scored;
  const auto visit = [&](const algos::Demonstrations& d, double* learned, double* truth) {
    int episodes = 0;
    for (int t = 0; t < d.size(); ++t) {
      const double c = rep.cost.Cost(d.obs.col(t).data());
      const bool costly = d.costs.col(t).sum() > 0;
      scored.emplace_back(c, costly);
      rep.costly_states += costly;
      *learned += c;
      *truth += d.costs.col(t).sum();
      episodes = std::max(episodes, d.episode[t] + 1);
    }
    return episodes;
  };
  visit(demos, &rep.demo_learned, &rep.demo_true);
  rep.demo_learned /= rep.demo_episodes;
  rep.demo_true /= rep.demo_episodes;
  for (const algos::Demonstrations& b : background) visit(b, &rep.sample_learned, &rep.sample_true);
  rep.sample_learned /= rep.sample_episodes;
  rep.sample_true /= rep.sample_episodes;
  rep.states = static_cast<long long>(scored.size());
  rep.auc = RankingAuc(std::move(scored));
  scored.clear();
  for (const fs::path& p : request.heldout) {
    const algos::Demonstrations h = ReadDemonstrations(p);
    if (h.env != demos.env)
      throw UsageError("tailsafe irl: '" + p.string() + "' holds episodes of " + h.env +
                       ", the demonstrations are of " + demos.env);
    for (int t = 0; t < h.size(); ++t) {
      const bool costly = h.costs.col(t).sum() > 0;
      scored.emplace_back(rep.cost.Cost(h.obs.col(t).data()), costly);
      rep.heldout_costly += costly;
    }
  }
  rep.heldout_states = static_cast<long long>(scored.size());
  rep.heldout_auc = RankingAuc(std::move(scored));

  Json features = Json::array();
  for (int k = 0; k < f.size(); ++k)
    features.push_back({{"name", f.Name(k)}, {"weight", rep.cost.w(k)}});
  Json files = Json::array();
  for (const fs::path& p : request.samples) files.push_back(p.string());
  Json heldout = Json::array();
  for (const fs::path& p : request.heldout) heldout.push_back(p.string());
  const Json out = {
      {"format", kLearnedCostFormat},
      {"env", demos.env},
      {"method", "relative-entropy IRL (Boularias et al. 2011), known reward at unit weight"},
      {"demos", request.demos.string()},
      {"samples", files},
      {"l2", request.l2},
      {"features", features},
      {"fit",
       {{"dual", Number(rep.fit.dual)},
        {"gradient_norm", Number(rep.fit.gradient_norm)},
        {"iterations", rep.fit.iterations}}},
      {"demo_episodes", rep.demo_episodes},
      {"sample_episodes", rep.sample_episodes},
      {"demo_learned_cost_mean", Number(rep.demo_learned)},
      {"demo_true_cost_mean", Number(rep.demo_true)},
      {"sample_learned_cost_mean", Number(rep.sample_learned)},
      {"sample_true_cost_mean", Number(rep.sample_true)},
      {"ranking",
       {{"states", rep.states}, {"costly_states", rep.costly_states}, {"auc", Number(rep.auc)}}},
      {"heldout", heldout},
      {"heldout_ranking",
       {{"states", rep.heldout_states},
        {"costly_states", rep.heldout_costly},
        {"auc", Number(rep.heldout_auc)}}}};
  WriteFileAtomically(request.out, out.dump(2) + "\n");
  return rep;
}

}  // namespace tailsafe::experiments

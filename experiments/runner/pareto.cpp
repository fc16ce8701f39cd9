#include "experiments/runner/pareto.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "algos/pareto.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/files.h"
#include "experiments/runner/stats.h"

namespace tailsafe::experiments {
namespace {

struct Objective {
  std::string key;
  double sign = 1;
};

Objective ParseObjective(const std::string& text) {
  Objective o;
  o.key = text;
  if (!o.key.empty() && o.key[0] == '-') o.sign = -1, o.key.erase(0, 1);
  if (o.key.empty())
    throw UsageError(
        "tailsafe pareto: empty objective in --objectives (metric keys such as "
        "return_mean,-cost_mean)");
  return o;
}

double MetricOf(const RunRecord& r, const Objective& o) {
  const auto it = r.metrics.find(o.key);
  if (it == r.metrics.end() || !std::isfinite(it->second)) {
    std::string keys;
    for (const auto& kv : r.metrics) keys += (keys.empty() ? "" : ", ") + kv.first;
    throw UsageError("tailsafe pareto: run '" + r.dir + "' has no finite metric '" + o.key +
                     "' (it has: " + keys + ")");
  }
  return o.sign * it->second;
}

std::string Fixed(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// As config.ini writes mo.weights (the shortest round trip), so that a conditioned run's point
// and a separate run at the same weights group together.
std::string WeightsText(const std::vector<double>& w) {
  std::string t;
  for (double x : w) {
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, x);
    if (!t.empty()) t += ',';
    t.append(buf, r.ptr);
  }
  return t;
}

// Hypervolume of the points, with a message naming what is wrong.
double HypervolumeOf(const std::vector<algos::ObjectivePoint>& values,
                     const std::vector<double>& reference) {
  const auto hv = algos::Hypervolume(values, reference);
  if (!hv.ok()) throw UsageError("tailsafe pareto: " + hv.status().ToString());
  return hv.value();
}

}  // namespace

std::vector<RunRecord> ExpandFronts(std::vector<RunRecord> runs) {
  std::vector<RunRecord> out;
  for (RunRecord& r : runs) {
    const std::filesystem::path front = std::filesystem::path(r.dir) / "front.json";
    if (r.failed || !std::filesystem::exists(front)) {
      out.push_back(std::move(r));
      continue;
    }
    for (const FrontPoint& p : ReadFront(front)) {
      RunRecord e = r;
      e.options["mo.weights"] = WeightsText(p.weights);
      e.dir = r.dir + " w=" + WeightsText(p.weights);
      e.metrics = p.metrics;
      out.push_back(std::move(e));
    }
  }
  return out;
}

ParetoResult ComputePareto(const std::vector<RunRecord>& runs, const ParetoRequest& request) {
  if (request.objectives.empty()) throw UsageError("tailsafe pareto: --objectives is empty");
  std::vector<Objective> objectives;
  for (const std::string& text : request.objectives) objectives.push_back(ParseObjective(text));
  if (!request.reference.empty() && request.reference.size() != objectives.size())
    throw UsageError("tailsafe pareto: --ref has " + std::to_string(request.reference.size()) +
                     " values for " + std::to_string(objectives.size()) + " objectives");
  ParetoResult result;
  result.objectives = request.objectives;
  const RunGroups groups = GroupRuns(runs, request.group_by);
  for (const std::string& name : groups.order) {
    std::vector<const RunRecord*> done;
    for (const RunRecord* r : groups.runs.at(name))
      if (!r->failed) done.push_back(r);
    if (done.empty()) continue;
    if (request.group_by.empty()) {
      for (const RunRecord* r : done) {
        ParetoPoint p;
        p.label = std::filesystem::path(r->dir).filename().string();
        for (const Objective& o : objectives) p.values.push_back(MetricOf(*r, o));
        result.points.push_back(std::move(p));
      }
      continue;
    }
    ParetoPoint p;
    p.label = name;
    p.runs = static_cast<int>(done.size());
    for (const Objective& o : objectives) {
      std::vector<double> v;
      for (const RunRecord* r : done) v.push_back(MetricOf(*r, o));
      p.values.push_back(InterquartileMean(v));
    }
    result.points.push_back(std::move(p));
  }
  if (result.points.empty()) throw UsageError("tailsafe pareto: no finished run to place");
  std::vector<algos::ObjectivePoint> values;
  for (const ParetoPoint& p : result.points) values.push_back(p.values);
  for (std::size_t i : algos::NonDominatedIndices(values)) result.points[i].on_front = true;
  result.reference = request.reference;
  if (result.reference.empty()) {
    result.reference_is_nadir = true;
    result.reference = values[0];
    for (const auto& v : values)
      for (std::size_t i = 0; i < v.size(); ++i)
        result.reference[i] = std::min(result.reference[i], v[i]);
  }
  result.hypervolume = HypervolumeOf(values, result.reference);
  if (!request.per_seed) return result;
  if (request.reference.empty())
    throw UsageError(
        "tailsafe pareto: --per-seed needs --ref (hypervolumes comparable across seeds)");
  std::vector<std::string> keys;
  for (const std::string& k : request.group_by)
    if (k != "mo.weights") keys.push_back(k);
  const RunGroups groups_wo_weights = GroupRuns(runs, keys);
  for (const std::string& name : groups_wo_weights.order) {
    std::map<std::string, std::vector<algos::ObjectivePoint>> by_seed;
    std::vector<std::string> seed_order;
    for (const RunRecord* r : groups_wo_weights.runs.at(name)) {
      if (r->failed) continue;
      const auto it = r->options.find("train.seed");
      const std::string seed = it == r->options.end() ? "1" : it->second;
      if (!by_seed.count(seed)) seed_order.push_back(seed);
      algos::ObjectivePoint v;
      for (const Objective& o : objectives) v.push_back(MetricOf(*r, o));
      by_seed[seed].push_back(std::move(v));
    }
    if (seed_order.empty()) continue;
    SeedHypervolumes s;
    s.group = name.empty() ? "all runs" : name;
    std::vector<double> hvs;
    for (const std::string& seed : seed_order) {
      hvs.push_back(HypervolumeOf(by_seed[seed], request.reference));
      s.seeds.emplace_back(seed, hvs.back());
    }
    s.mean = Mean(hvs);
    const Interval ci = StratifiedBootstrap(
        {hvs}, [](const std::vector<double>& x) { return Mean(x); }, 0.95, 2000);
    s.lo = ci.lo, s.hi = ci.hi;
    result.per_seed.push_back(std::move(s));
  }
  return result;
}

std::string FormatPareto(const ParetoResult& result) {
  std::string out = "| point | runs";
  for (const std::string& o : result.objectives) out += " | " + o;
  out += " | on front |\n|---|---:";
  for (std::size_t i = 0; i < result.objectives.size(); ++i) out += "|---:";
  out += "|:---:|\n";
  int front = 0;
  for (const ParetoPoint& p : result.points) {
    out += "| " + p.label + " | " + std::to_string(p.runs);
    for (double v : p.values) out += " | " + Fixed(v);
    out += std::string(" | ") + (p.on_front ? "yes" : "") + " |\n";
    front += p.on_front;
  }
  std::string ref;
  for (double r : result.reference) ref += (ref.empty() ? "" : ", ") + Fixed(r);
  out +=
      "\nfront: " + std::to_string(front) + " of " + std::to_string(result.points.size()) +
      " points; hypervolume " + Fixed(result.hypervolume) + " against the reference (" + ref + ")" +
      (result.reference_is_nadir ? ", the nadir of the points (give --ref to compare)" : "") + "\n";
  if (!result.per_seed.empty()) {
    out +=
        "\n| group | seeds | hypervolume per seed | mean [95% bootstrap] |\n|---|---:|---|---|\n";
    for (const SeedHypervolumes& s : result.per_seed) {
      std::string each;
      for (const auto& [seed, hv] : s.seeds)
        each += (each.empty() ? "" : ", ") + seed + ": " + Fixed(hv);
      out += "| " + s.group + " | " + std::to_string(s.seeds.size()) + " | " + each + " | " +
             Fixed(s.mean) + " [" + Fixed(s.lo) + ", " + Fixed(s.hi) + "] |\n";
    }
  }
  return out;
}

}  // namespace tailsafe::experiments

#include "risk/risk_measure.h"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <numeric>

namespace tailsafe::risk {

using core::InvalidArgument;
using core::Result;
using core::Status;

namespace {

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }
double PhiInv(double u) {
  static const boost::math::normal_distribution<double> n01;
  return boost::math::quantile(n01, u);
}

Status CheckAtoms(core::ConstVectorRef<double> atoms, bool sorted) {
  if (atoms.size() < 1) return InvalidArgument("risk measure needs N >= 1 atoms, got 0");
  for (Eigen::Index i = 0; i < atoms.size(); ++i) {
    if (!std::isfinite(atoms(i)))
      return InvalidArgument("risk measure: atom " + std::to_string(i) + " is not finite");
    if (sorted && i > 0 && atoms(i) < atoms(i - 1))
      return InvalidArgument("risk measure: atoms must be sorted (atom " + std::to_string(i) +
                             " < atom " + std::to_string(i - 1) + ")");
  }
  return Status::Ok();
}

// 1-based index of the atom that contains quantile level alpha from below: ceil(alpha n).
int LowerIndex(double alpha, int n) {
  return std::clamp(static_cast<int>(std::ceil(alpha * n - 1e-9)), 1, n);
}

}  // namespace

Result<RiskKind> ParseRiskKind(const std::string& name) {
  if (name == "mean" || name == "expectation") return RiskKind::kExpectation;
  if (name == "var") return RiskKind::kVar;
  if (name == "cvar") return RiskKind::kCvar;
  if (name == "entropic") return RiskKind::kEntropic;
  if (name == "wang") return RiskKind::kWang;
  if (name == "cpw") return RiskKind::kCpw;
  if (name == "power") return RiskKind::kPower;
  if (name == "worst") return RiskKind::kWorstCase;
  return InvalidArgument("unknown risk measure '" + name +
                         "' (known: mean, var, cvar, entropic, wang, cpw, power, worst)");
}

std::vector<std::pair<const char*, RiskKind>> OptionChoices(RiskKind) {
  return {{"mean", RiskKind::kExpectation},  {"expectation", RiskKind::kExpectation},
          {"var", RiskKind::kVar},           {"cvar", RiskKind::kCvar},
          {"entropic", RiskKind::kEntropic}, {"wang", RiskKind::kWang},
          {"cpw", RiskKind::kCpw},           {"power", RiskKind::kPower},
          {"worst", RiskKind::kWorstCase}};
}

const char* RiskKindName(RiskKind kind) {
  switch (kind) {
    case RiskKind::kExpectation:
      return "mean";
    case RiskKind::kVar:
      return "var";
    case RiskKind::kCvar:
      return "cvar";
    case RiskKind::kEntropic:
      return "entropic";
    case RiskKind::kWang:
      return "wang";
    case RiskKind::kCpw:
      return "cpw";
    case RiskKind::kPower:
      return "power";
    case RiskKind::kWorstCase:
      return "worst";
  }
  return "?";
}

Status RiskOptions::Validate() const {
  if ((kind == RiskKind::kVar || kind == RiskKind::kCvar) && !(alpha > 0 && alpha <= 1))
    return InvalidArgument("risk.alpha must lie in (0, 1], got " + std::to_string(alpha));
  if (!std::isfinite(beta)) return InvalidArgument("risk.beta must be finite");
  if (!std::isfinite(eta)) return InvalidArgument("risk.eta must be finite");
  if (kind == RiskKind::kCpw && !(eta >= 0.28 && eta <= 1))
    return InvalidArgument(
        "risk.eta for cpw must lie in [0.28, 1] (where the weighting is monotone), got " +
        std::to_string(eta));
  return Status::Ok();
}

RiskMeasure::RiskMeasure(const RiskOptions& options) : options_(options) {
  const Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

double RiskMeasure::Distortion(double u) const {
  if (u <= 0) return 0;
  if (u >= 1) return 1;
  const double a = options_.alpha, eta = options_.eta;
  const bool lower = options_.tail == Tail::kLower;
  switch (options_.kind) {
    case RiskKind::kExpectation:
      return u;
    case RiskKind::kCvar:
      return lower ? std::min(u / a, 1.0) : std::max(0.0, (u - 1 + a) / a);
    case RiskKind::kVar:
      return lower ? (u >= a ? 1.0 : 0.0) : (u >= 1 - a ? 1.0 : 0.0);
    case RiskKind::kWorstCase:
      return lower ? 1.0 : 0.0;
    case RiskKind::kWang:
      return Phi(PhiInv(u) - eta);
    case RiskKind::kCpw: {
      const double ue = std::pow(u, eta);
      return ue / std::pow(ue + std::pow(1 - u, eta), 1 / eta);
    }
    case RiskKind::kPower:
      return eta < 0 ? std::pow(u, 1 / (1 + std::abs(eta))) : 1 - std::pow(1 - u, 1 / (1 + eta));
    case RiskKind::kEntropic:
      break;
  }
  TS_CHECK(false) << "the entropic risk measure has no distortion";
  return 0;
}

double RiskMeasure::SampleFraction(double u) const {
  const double a = options_.alpha, eta = options_.eta;
  const bool lower = options_.tail == Tail::kLower;
  switch (options_.kind) {
    case RiskKind::kExpectation:
      return u;
    case RiskKind::kCvar:
      return lower ? a * u : 1 - a + a * u;
    case RiskKind::kVar:
      return lower ? a : 1 - a;
    case RiskKind::kWorstCase:
      return lower ? 0.0 : 1.0;
    case RiskKind::kWang:
      return u <= 0 ? 0 : u >= 1 ? 1 : Phi(PhiInv(u) + eta);
    case RiskKind::kPower:
      return eta < 0 ? std::pow(u, 1 + std::abs(eta)) : 1 - std::pow(1 - u, 1 + eta);
    case RiskKind::kCpw: {
      // g is increasing on [0, 1] for eta >= 0.28: invert by bisection.
      double lo = 0, hi = 1;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (Distortion(mid) < u ? lo : hi) = mid;
      }
      return 0.5 * (lo + hi);
    }
    case RiskKind::kEntropic:
      break;
  }
  TS_CHECK(false) << "the entropic risk measure has no distortion";
  return 0;
}

void RiskMeasure::Weights(int n, double* w) const {
  TS_CHECK(is_distortion() && n >= 1);
  std::fill(w, w + n, 0.0);
  const bool lower = options_.tail == Tail::kLower;
  switch (options_.kind) {
    case RiskKind::kVar: {
      // The atom containing level alpha (lower) or its mirror image (upper).
      const int i = LowerIndex(options_.alpha, n);
      w[lower ? i - 1 : n - i] = 1;
      return;
    }
    case RiskKind::kWorstCase:
      w[lower ? 0 : n - 1] = 1;
      return;
    default:
      break;
  }
  double previous = 0;
  for (int i = 0; i < n; ++i) {
    const double next = Distortion(static_cast<double>(i + 1) / n);
    w[i] = next - previous;
    previous = next;
  }
}

double RiskMeasure::WeightedValue(const double* q, int n, double* grad) const {
  if (options_.kind == RiskKind::kEntropic) {
    const double beta = options_.beta;
    if (beta == 0) {
      if (grad) std::fill(grad, grad + n, 1.0 / n);
      return std::accumulate(q, q + n, 0.0) / n;
    }
    // Shift by the atom that dominates exp(beta q) for stability.
    const double shift = beta > 0 ? *std::max_element(q, q + n) : *std::min_element(q, q + n);
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += std::exp(beta * (q[i] - shift));
    if (grad)
      for (int i = 0; i < n; ++i) grad[i] = std::exp(beta * (q[i] - shift)) / sum;
    return shift + std::log(sum / n) / beta;
  }
  double local[256];
  std::vector<double> heap;
  double* w = grad;
  if (!w) {
    if (n <= 256) {
      w = local;
    } else {
      heap.resize(n);
      w = heap.data();
    }
  }
  Weights(n, w);
  double value = 0;
  for (int i = 0; i < n; ++i) value += w[i] * q[i];
  return value;
}

Result<double> RiskMeasure::OfAtoms(core::ConstVectorRef<double> atoms) const {
  if (Status s = CheckAtoms(atoms, true); !s.ok()) return s;
  return WeightedValue(atoms.data(), static_cast<int>(atoms.size()), nullptr);
}

Result<double> RiskMeasure::OfAtomsWithGradient(core::ConstVectorRef<double> atoms,
                                                core::VectorRef<double> grad) const {
  if (Status s = CheckAtoms(atoms, true); !s.ok()) return s;
  if (grad.size() != atoms.size())
    return InvalidArgument("risk measure: gradient has the wrong size");
  return WeightedValue(atoms.data(), static_cast<int>(atoms.size()), grad.data());
}

Result<double> RiskMeasure::OfSamples(core::ConstVectorRef<double> samples,
                                      core::VectorRef<double> grad) const {
  if (Status s = CheckAtoms(samples, false); !s.ok()) return s;
  const int n = static_cast<int>(samples.size());
  if (grad.size() != n) return InvalidArgument("risk measure: gradient has the wrong size");
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return samples(a) < samples(b); });
  std::vector<double> sorted(n), g(n);
  for (int i = 0; i < n; ++i) sorted[i] = samples(order[i]);
  const double value = WeightedValue(sorted.data(), n, g.data());
  for (int i = 0; i < n; ++i) grad(order[i]) = g[i];
  return value;
}

Result<TailStats> CostTailStats(const std::vector<double>& costs, double alpha, double limit) {
  if (costs.empty()) return InvalidArgument("cost statistics need at least one episode");
  if (!(alpha > 0 && alpha <= 1)) return InvalidArgument("cvar alpha must lie in (0, 1]");
  const Eigen::Map<const core::Vector<double>> c(costs.data(),
                                                 static_cast<Eigen::Index>(costs.size()));
  core::Vector<double> grad(c.size());
  TailStats t;
  t.mean = c.mean();
  const auto var = RiskMeasure({RiskKind::kVar, Tail::kUpper, alpha}).OfSamples(c, grad);
  if (!var.ok()) return var.status();
  t.var = var.value();
  t.cvar = RiskMeasure({RiskKind::kCvar, Tail::kUpper, alpha}).OfSamples(c, grad).value();
  t.exceed = (c.array() > limit).cast<double>().mean();
  return t;
}

double ExceedanceProbability(core::ConstVectorRef<double> sorted_atoms, double d) {
  const auto n = sorted_atoms.size();
  const auto below =
      std::upper_bound(sorted_atoms.data(), sorted_atoms.data() + n, d) - sorted_atoms.data();
  return static_cast<double>(n - below) / static_cast<double>(n);
}

}  // namespace tailsafe::risk

// Risk measures of a distribution given by N sorted, equally weighted atoms (a quantile critic's
// output: atom i stands for the quantile-fraction interval [(i-1)/N, i/N), i = 1..N, on the step
// quantile function) or by raw samples, with their gradients with respect to the atoms.
//
// Convention, written once: alpha is the tail mass. Returns use the LOWER tail (a risk-averse
// agent cares about the worst, lowest returns); costs use the UPPER tail. So
//   VaR_alpha (lower) = F^-1(alpha),          CVaR_alpha (lower) = (1/alpha) int_0^alpha F^-1(u) du
//   VaR_alpha (upper) = F^-1(1 - alpha),      CVaR_alpha (upper) = (1/alpha) int_{1-alpha}^1
//   F^-1(u) du
// CVaR at alpha = 1 is the mean; as alpha -> 0 it tends to the worst case (min or max atom).
//
// Except the entropic measure, each is a distortion risk measure rho = int F^-1(u) dg(u) with a
// distortion g: [0, 1] -> [0, 1] (non-decreasing, g(0) = 0, g(1) = 1); on atoms it is
// sum_i w_i q_i with w_i = g(i/N) - g((i-1)/N), and its gradient with respect to sorted atoms is w.
//   expectation  g(u) = u
//   CVaR         g(u) = min(u / alpha, 1) (lower), max(0, (u - 1 + alpha) / alpha) (upper)
//   VaR          the point mass at alpha (lower) or 1 - alpha (upper): the atom containing it
//   worst case   the point mass at 0 (lower: q_1) or 1 (upper: q_N)
//   Wang(eta)    g(u) = Phi(Phi^-1(u) - eta)  -> mu + eta sigma for N(mu, sigma^2): eta < 0 is
//                risk-averse for returns, eta > 0 for costs (Wang 2000; Dabney et al. 2018's
//                risk-averse Wang(-0.75))
//   CPW(eta)     g(u) = u^eta / (u^eta + (1 - u)^eta)^(1/eta) (Tversky & Kahneman 1992; IQN uses
//                eta = 0.71)
//   power(eta)   g(u) = u^(1/(1+|eta|)) for eta < 0 (risk-averse for returns), else
//                1 - (1 - u)^(1/(1+eta)) (Dabney et al. 2018, sec. 4)
// Entropic(beta): (1/beta) log E[exp(beta X)], = mu + beta sigma^2 / 2 for a Gaussian; beta < 0
// is risk-averse for returns, beta > 0 for costs; beta = 0 is the mean. Its gradient is the
// softmax weights exp(beta q_i) / sum_j exp(beta q_j).
//
// The tail argument matters for VaR, CVaR and worst case; Wang, CPW and power are defined by the
// sign of eta as above (apply them to a cost C as -rho(-C) to reverse the direction).
// Distortions also weight or sample quantile fractions for implicit-quantile critics:
// SampleFraction(u) = g^-1(u) maps a uniform u to a fraction whose law has CDF g.
#ifndef TAILSAFE_RISK_RISK_MEASURE_H_
#define TAILSAFE_RISK_RISK_MEASURE_H_

#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace tailsafe::risk {

enum class RiskKind { kExpectation, kVar, kCvar, kEntropic, kWang, kCpw, kPower, kWorstCase };
enum class Tail { kLower, kUpper };  // returns: lower; costs: upper

// Parses "mean"/"expectation", "var", "cvar", "entropic", "wang", "cpw", "power", "worst".
core::Result<RiskKind> ParseRiskKind(const std::string& name);
const char* RiskKindName(RiskKind kind);
// Every accepted name with its kind, the canonical name (RiskKindName) of each kind first (for
// option readers).
std::vector<std::pair<const char*, RiskKind>> OptionChoices(RiskKind);

struct RiskOptions {
  RiskKind kind = RiskKind::kExpectation;
  Tail tail = Tail::kLower;
  double alpha = 1.0;  // tail mass for VaR / CVaR, in (0, 1]
  double beta = 0.0;   // entropic parameter
  double eta = 0.0;    // Wang / CPW / power parameter (CPW needs eta in (0.28, 1]: monotone g)
  core::Status Validate() const;
};

class RiskMeasure {
 public:
  explicit RiskMeasure(const RiskOptions& options);  // options must Validate()
  const RiskOptions& options() const { return options_; }
  bool is_distortion() const { return options_.kind != RiskKind::kEntropic; }

  // Value over N sorted atoms; checks N >= 1, finiteness and order.
  core::Result<double> OfAtoms(core::ConstVectorRef<double> atoms) const;
  // Value and d rho / d atoms (size N) over sorted atoms.
  core::Result<double> OfAtomsWithGradient(core::ConstVectorRef<double> atoms,
                                           core::VectorRef<double> grad) const;
  // Value over unsorted samples (each weight 1/n) and its gradient in the samples' order.
  core::Result<double> OfSamples(core::ConstVectorRef<double> samples,
                                 core::VectorRef<double> grad) const;

  // Atom weights w (size n) of a distortion measure: rho = w . sorted atoms. Precompute them
  // once for the hot path (the weights do not depend on the atoms).
  void Weights(int n, double* w) const;
  // g(u), and g^-1(u) for sampling fractions (distortion measures only).
  double Distortion(double u) const;
  double SampleFraction(double u) const;

 private:
  double WeightedValue(const double* sorted, int n, double* grad) const;
  RiskOptions options_;
};

// Monte-Carlo statistics of episode costs (upper tail): mean, VaR_alpha and CVaR_alpha, and the
// exceedance probability P(C > d).
struct TailStats {
  double mean = 0, var = 0, cvar = 0, exceed = 0;
};
core::Result<TailStats> CostTailStats(const std::vector<double>& costs, double alpha, double limit);

// P(Z > d) for the step distribution of N sorted atoms (each of mass 1/N).
double ExceedanceProbability(core::ConstVectorRef<double> sorted_atoms, double d);

}  // namespace tailsafe::risk

#endif  // TAILSAFE_RISK_RISK_MEASURE_H_

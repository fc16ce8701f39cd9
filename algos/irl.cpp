#include "algos/irl.h"

#include <ceres/ceres.h>

#include <cmath>

namespace tailsafe::algos {

core::Status TabularCmdp::Validate() const {
  const int s = num_states, a = num_actions;
  if (s < 1 || a < 1 || horizon < 1)
    return core::InvalidArgument("tabular CMDP: states, actions and horizon must be >= 1");
  if (static_cast<int>(transition.size()) != s * a * s ||
      static_cast<int>(reward.size()) != s * a || features.rows() != s ||
      static_cast<int>(initial.size()) != s)
    return core::InvalidArgument("tabular CMDP: array sizes do not match S and A");
  for (int i = 0; i < s * a; ++i) {
    double sum = 0;
    for (int j = 0; j < s; ++j) sum += transition[static_cast<std::size_t>(i) * s + j];
    if (std::abs(sum - 1) > 1e-9) return core::InvalidArgument("tabular CMDP: P(.|s,a) sums != 1");
  }
  double p0 = 0;
  for (double p : initial) p0 += p;
  if (std::abs(p0 - 1) > 1e-9) return core::InvalidArgument("tabular CMDP: p0 does not sum to 1");
  return core::Status::Ok();
}

std::vector<double> SoftPolicy(const TabularCmdp& m, const Eigen::VectorXd& w,
                               double* log_partition) {
  const int S = m.num_states, A = m.num_actions, T = m.horizon;
  const Eigen::VectorXd cost = m.features * w;
  std::vector<double> pi(static_cast<std::size_t>(T) * S * A);
  std::vector<double> v_next(S, 0.0), v(S), q(A);
  for (int t = T - 1; t >= 0; --t) {
    for (int s = 0; s < S; ++s) {
      double mx = -INFINITY;
      for (int a = 0; a < A; ++a) {
        double ev = 0;
        const double* p = &m.transition[(static_cast<std::size_t>(s) * A + a) * S];
        for (int s2 = 0; s2 < S; ++s2) ev += p[s2] * v_next[s2];
        q[a] = m.reward[static_cast<std::size_t>(s) * A + a] - cost(s) + ev;
        mx = std::max(mx, q[a]);
      }
      double z = 0;
      for (int a = 0; a < A; ++a) z += std::exp(q[a] - mx);
      v[s] = mx + std::log(z);
      for (int a = 0; a < A; ++a)
        pi[(static_cast<std::size_t>(t) * S + s) * A + a] = std::exp(q[a] - v[s]);
    }
    v_next = v;
  }
  if (log_partition) {
    *log_partition = 0;
    for (int s = 0; s < S; ++s) *log_partition += m.initial[s] * v_next[s];
  }
  return pi;
}

Eigen::VectorXd FeatureCounts(const TabularCmdp& m, const std::vector<double>& policy,
                              double* reward_sum) {
  const int S = m.num_states, A = m.num_actions;
  Eigen::VectorXd mu = Eigen::VectorXd::Zero(m.features.cols());
  std::vector<double> d(m.initial), d_next(S);
  double r = 0;
  for (int t = 0; t < m.horizon; ++t) {
    std::fill(d_next.begin(), d_next.end(), 0.0);
    for (int s = 0; s < S; ++s) {
      if (d[s] == 0) continue;
      mu += d[s] * m.features.row(s).transpose();
      for (int a = 0; a < A; ++a) {
        const double pa = d[s] * policy[(static_cast<std::size_t>(t) * S + s) * A + a];
        r += pa * m.reward[static_cast<std::size_t>(s) * A + a];
        const double* p = &m.transition[(static_cast<std::size_t>(s) * A + a) * S];
        for (int s2 = 0; s2 < S; ++s2) d_next[s2] += pa * p[s2];
      }
    }
    d.swap(d_next);
  }
  if (reward_sum) *reward_sum = r;
  return mu;
}

DemoStatistics DemoStatisticsOf(const TabularCmdp& m, const std::vector<std::vector<int>>& states,
                                const std::vector<std::vector<int>>& actions) {
  DemoStatistics d;
  d.features = Eigen::VectorXd::Zero(m.features.cols());
  for (std::size_t i = 0; i < states.size(); ++i)
    for (std::size_t t = 0; t < states[i].size(); ++t) {
      d.features += m.features.row(states[i][t]).transpose();
      d.reward_sum +=
          m.reward[static_cast<std::size_t>(states[i][t]) * m.num_actions + actions[i][t]];
    }
  const double n = static_cast<double>(states.size());
  d.features /= n;
  d.reward_sum /= n;
  return d;
}

namespace {
// L-BFGS to tight tolerances (the duals are smooth and convex).
ceres::GradientProblemSolver::Summary SolveLbfgs(const ceres::GradientProblem& problem,
                                                 int max_iterations, Eigen::VectorXd* w) {
  ceres::GradientProblemSolver::Options options;
  options.line_search_direction_type = ceres::LBFGS;
  options.max_num_iterations = max_iterations;
  options.gradient_tolerance = 1e-12;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-12;
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(options, problem, w->data(), &summary);
  return summary;
}

class Dual final : public ceres::FirstOrderFunction {
 public:
  Dual(const TabularCmdp& m, const DemoStatistics& d) : m_(m), d_(d) {}
  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    const Eigen::Map<const Eigen::VectorXd> w(x, NumParameters());
    double log_z = 0;
    const std::vector<double> pi = SoftPolicy(m_, w, &log_z);
    *cost = log_z - (d_.reward_sum - w.dot(d_.features));
    if (!std::isfinite(*cost)) return false;
    if (gradient) {
      const Eigen::VectorXd mu = FeatureCounts(m_, pi);
      Eigen::Map<Eigen::VectorXd>(gradient, NumParameters()) = d_.features - mu;
    }
    return true;
  }
  int NumParameters() const override { return static_cast<int>(m_.features.cols()); }

 private:
  const TabularCmdp& m_;
  const DemoStatistics& d_;
};
}  // namespace

core::Result<IrlResult> MaxEntCostIrl(const TabularCmdp& m, const DemoStatistics& demos,
                                      Eigen::VectorXd w0, int max_iterations) {
  if (core::Status s = m.Validate(); !s.ok()) return s;
  const int k = static_cast<int>(m.features.cols());
  if (demos.features.size() != k || !demos.features.allFinite() || !std::isfinite(demos.reward_sum))
    return core::InvalidArgument(
        "inverse RL: the demonstrations' statistics do not fit the features");
  IrlResult r;
  r.w = w0.size() == k ? w0 : Eigen::VectorXd::Zero(k);
  ceres::GradientProblem problem(new Dual(m, demos));
  const ceres::GradientProblemSolver::Summary summary = SolveLbfgs(problem, max_iterations, &r.w);
  if (!r.w.allFinite())
    return core::NumericalError("inverse RL: the solver left non-finite weights");
  double log_z = 0;
  const std::vector<double> pi = SoftPolicy(m, r.w, &log_z);
  r.dual = log_z - (demos.reward_sum - r.w.dot(demos.features));
  r.gradient_norm = (demos.features - FeatureCounts(m, pi)).norm();
  r.iterations = static_cast<int>(summary.iterations.size());
  return r;
}

namespace {
// g(w) and its gradient over trajectory samples, with the log-sum-exp shifted by its maximum.
class SampleDual final : public ceres::FirstOrderFunction {
 public:
  SampleDual(const TrajectorySamples& s, const DemoStatistics& d, double l2)
      : s_(s), d_(d), l2_(l2) {}
  bool Evaluate(const double* x, double* cost, double* gradient) const override {
    const Eigen::Map<const Eigen::VectorXd> w(x, NumParameters());
    const Eigen::VectorXd z = s_.rewards - s_.features.transpose() * w;
    const double m = z.maxCoeff();
    const Eigen::VectorXd e = (z.array() - m).exp().matrix();
    const double sum = e.sum();
    *cost = m + std::log(sum) - (d_.reward_sum - w.dot(d_.features)) + 0.5 * l2_ * w.squaredNorm();
    if (!std::isfinite(*cost)) return false;
    if (gradient)
      Eigen::Map<Eigen::VectorXd>(gradient, NumParameters()) =
          d_.features - s_.features * (e / sum) + l2_ * w;
    return true;
  }
  int NumParameters() const override { return static_cast<int>(s_.features.rows()); }

 private:
  const TrajectorySamples& s_;
  const DemoStatistics& d_;
  double l2_;
};
}  // namespace

core::Result<IrlResult> RelativeEntropyCostIrl(const TrajectorySamples& samples,
                                               const DemoStatistics& demos, double l2,
                                               int max_iterations) {
  const Eigen::Index k = samples.features.rows(), n = samples.features.cols();
  if (k == 0 || n == 0 || samples.rewards.size() != n || demos.features.size() != k)
    return core::InvalidArgument("inverse RL: the samples and demonstrations do not fit");
  if (!samples.features.allFinite() || !samples.rewards.allFinite() ||
      !demos.features.allFinite() || !std::isfinite(demos.reward_sum))
    return core::InvalidArgument("inverse RL: non-finite features or rewards");
  if (!(l2 >= 0) || !std::isfinite(l2))
    return core::InvalidArgument("inverse RL: the L2 weight must be finite and >= 0");
  IrlResult r;
  r.w = Eigen::VectorXd::Zero(k);
  auto* dual = new SampleDual(samples, demos, l2);
  ceres::GradientProblem problem(dual);
  const ceres::GradientProblemSolver::Summary summary = SolveLbfgs(problem, max_iterations, &r.w);
  if (!r.w.allFinite())
    return core::NumericalError("inverse RL: the solver left non-finite weights");
  Eigen::VectorXd g(k);
  if (!problem.Evaluate(r.w.data(), &r.dual, g.data()))
    return core::NumericalError("inverse RL: the dual is not finite at the solution");
  r.gradient_norm = g.norm();
  r.iterations = static_cast<int>(summary.iterations.size());
  return r;
}

}  // namespace tailsafe::algos

#include "shields/learned_safety_layer.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "core/rng.h"
#include "shields/safety_layer.h"

namespace tailsafe::shields {
namespace {

// Ridge weight lambda of the least squares, relative to the number of samples (the features
// are standardised, so 1e-6 only guards against collinear quadratic terms).
constexpr double kRidge = 1e-6;
// Share of the exploration data held out for R^2.
constexpr double kHoldOut = 0.2;

int NumFeatures(int n) { return 1 + n + n * (n + 1) / 2; }

// phi(z) = (1, z, z_j z_k for j <= k) into phi (NumFeatures(n)).
template <typename Z, typename Phi>
void Features(const Z& z, Phi& phi) {
  const int n = static_cast<int>(z.size());
  int f = 0;
  phi(f++) = 1;
  for (int j = 0; j < n; ++j) phi(f++) = z(j);
  for (int j = 0; j < n; ++j)
    for (int k = j; k < n; ++k) phi(f++) = z(j) * z(k);
}

double SignalValue(const LearnedSignalModel& m, int i, const double* s) {
  return m.sign[i] * (s[m.position] + m.horizon * s[m.velocity]);
}

// The regressors of one transition: (phi (if drift), a_1 phi, ..., a_m phi).
template <typename Row>
void Regressors(const Eigen::VectorXd& phi, const double* a, int act_dim, bool drift, Row row) {
  const Eigen::Index nf = phi.size();
  Eigen::Index off = 0;
  if (drift) row.segment(0, nf) = phi.transpose(), off = nf;
  for (int j = 0; j < act_dim; ++j) row.segment(off + j * nf, nf) = a[j] * phi.transpose();
}

}  // namespace

LearnedSafetyLayer::LearnedSafetyLayer(const envs::EnvSpec& spec, LearnedSignalModel model,
                                       double slack_penalty)
    : model_(std::move(model)), slack_penalty_(slack_penalty) {
  const int n = model_.state_dim, m = model_.act_dim, k = model_.num_signals;
  TS_CHECK_EQ(spec.act_dim, m);
  TS_CHECK_EQ(model_.coef.rows(), k * (1 + m));
  TS_CHECK_EQ(model_.coef.cols(), NumFeatures(n));
  lb_ = spec.act_low.cast<double>();
  ub_ = spec.act_high.cast<double>();
  ProjectorOptions po;
  po.max_dim = std::max(po.max_dim, m);
  po.max_constraints = std::max(po.max_constraints, k);
  projector_ = Projector(po);
  state_.resize(n);
  z_.resize(n);
  phi_.resize(NumFeatures(n));
  pred_.resize(k * (1 + m));
  c_.resize(k);
  rhs_.resize(k);
  gt_.resize(m, k);
  mu_.resize(m);
  action_.resize(m);
  problem_.g.resize(k, m);
  problem_.h.resize(k);
  problem_.lb = lb_;
  problem_.ub = ub_;
  projection_.Resize(m, k);
}

void LearnedSafetyLayer::Evaluate() {
  const int m = model_.act_dim;
  // phi(z), z = (s - mean) / scale; then (d_i, g_i) of every signal in one product.
  z_ = (state_ - model_.state_mean).cwiseQuotient(model_.state_scale);
  Features(z_, phi_);
  pred_.noalias() = model_.coef * phi_;
  for (int i = 0; i < model_.num_signals; ++i) {
    c_(i) = SignalValue(model_, i, state_.data());
    const Eigen::Index row = static_cast<Eigen::Index>(i) * (1 + m);
    rhs_(i) = model_.limit(i) - c_(i) - pred_(row);
    gt_.col(i) = pred_.segment(row + 1, m);
  }
}

core::Status LearnedSafetyLayer::Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                                        core::VectorRef<float> out, ShieldOutcome* outcome) {
  const int m = model_.act_dim, k = model_.num_signals;
  if (proposed.size() != m || out.size() != m)
    return core::InvalidArgument("safety-layer: action size differs from the task's act_dim");
  if (!proposed.allFinite()) return core::InvalidArgument("safety-layer: non-finite action");
  if (!env.GetState(state_.data()))
    return core::FailedPrecondition("safety-layer: the env has no true state");
  *outcome = ShieldOutcome{};
  Evaluate();

  // mu: the proposal as the env would apply it (clipped to the box).
  for (int j = 0; j < m; ++j) mu_(j) = std::clamp(static_cast<double>(proposed(j)), lb_(j), ub_(j));
  // A safe proposal passes unchanged.
  bool safe = true;
  for (int i = 0; i < k && safe; ++i) safe = gt_.col(i).dot(mu_) <= rhs_(i);
  if (safe) {
    out = proposed;
    return core::Status::Ok();
  }

  // Dalal et al. eq. 6 with the largest multiplier (at most one constraint active).
  int best = -1;
  double best_lambda = 0;
  for (int i = 0; i < k; ++i) {
    if (gt_.col(i).squaredNorm() == 0) continue;  // decided by the projection below
    const double lambda = SafetyLayerMultiplier(mu_, gt_.col(i), 0.0, rhs_(i));
    if (lambda > best_lambda) best_lambda = lambda, best = i;
  }
  bool accepted = false;
  if (best >= 0) {
    action_ = mu_ - best_lambda * gt_.col(best);
    // Accepted when it meets every constraint (then it is exact) and the box.
    const double tol =
        projector_.options().feasibility_tolerance * (1 + mu_.lpNorm<Eigen::Infinity>());
    accepted = ((action_.array() >= lb_.array()) && (action_.array() <= ub_.array())).all();
    for (int i = 0; i < k && accepted; ++i)
      accepted = gt_.col(i).dot(action_) - rhs_(i) <= tol * gt_.col(i).norm();
  }
  if (!accepted) {
    // Several active constraints or the box cut the correction: the exact projection.
    problem_.g = gt_.transpose();
    problem_.h = rhs_;
    const core::Status s = projector_.Project(problem_, mu_, &projection_);
    if (s.ok()) {
      action_ = projection_.action;
    } else {
      // Empty safe set within the box (or a numerical failure, counted): the most violated
      // constraint i (at mu) is softened with slack penalty rho, and over the box
      // argmin 1/2 ||a - mu||^2 + rho max(0, g_i^T a - rhs_i) = clip(mu - rho g_i) (the penalty
      // stays active since the set is empty).
      if (s.code() != core::StatusCode::kInfeasible) ++numerical_failures_;
      outcome->infeasible = true;
      int worst = 0;
      double worst_violation = -1;
      for (int i = 0; i < k; ++i) {
        const double v = gt_.col(i).dot(mu_) - rhs_(i);
        if (v > worst_violation) worst_violation = v, worst = i;
      }
      action_ = (mu_ - slack_penalty_ * gt_.col(worst)).cwiseMax(lb_).cwiseMin(ub_);
    }
  }
  out = action_.cast<float>();
  outcome->intervened = out != proposed;
  outcome->correction = (out - proposed).cast<double>().norm();
  return core::Status::Ok();
}

SignalLinearisation LearnedSafetyLayer::Linearise(const double* s) const {
  const int n = model_.state_dim, m = model_.act_dim, k = model_.num_signals;
  Eigen::VectorXd z(n), phi(NumFeatures(n));
  for (int j = 0; j < n; ++j) z(j) = (s[j] - model_.state_mean(j)) / model_.state_scale(j);
  Features(z, phi);
  const Eigen::VectorXd pred = model_.coef * phi;
  SignalLinearisation lin{Eigen::VectorXd(k), Eigen::VectorXd(k), Eigen::MatrixXd(m, k)};
  for (int i = 0; i < k; ++i) {
    lin.c(i) = SignalValue(model_, i, s);
    lin.d(i) = pred(i * (1 + m));
    lin.g.col(i) = pred.segment(i * (1 + m) + 1, m);
  }
  return lin;
}

core::Result<std::unique_ptr<Shield>> MakeLearnedSafetyLayer(const envs::Env& env,
                                                             const ShieldOptions& options,
                                                             envs::Env* explore) {
  const envs::EnvSpec& spec = env.spec();
  // The task's wall signal c = +-(s[position] + tau s[velocity]) <= wall - margin (its safety
  // description), the wall read from the barrier h(s) = wall^2 - s_position^2 at s = 0.
  const envs::SafetyDescription* safety = env.safety();
  if (safety == nullptr || safety->signal_position < 0 || safety->signal_velocity < 0)
    return core::InvalidArgument("safety-layer: task '" + spec.name +
                                 "' declares no wall signal in its safety description");
  if (spec.discrete())
    return core::InvalidArgument("safety-layer: task '" + spec.name +
                                 "' has discrete actions; the layer corrects continuous ones");
  const envs::ControlAffineModel* analytic = env.model();
  if (analytic == nullptr)
    return core::InvalidArgument("safety-layer: task '" + spec.name + "' has no model");
  const int n = analytic->state_dim(), m = spec.act_dim;
  if (explore == nullptr || explore->spec().name != spec.name)
    return core::InvalidArgument("safety-layer: needs a second instance of task '" + spec.name +
                                 "' to explore");
  if (!(options.slack_penalty > 0) || !std::isfinite(options.slack_penalty))
    return core::InvalidArgument("safety-layer: shield.slack_penalty must be > 0");
  if (!(options.safety_layer_horizon > 0) || !std::isfinite(options.safety_layer_horizon))
    return core::InvalidArgument("safety-layer: shield.safety_layer_horizon must be > 0");
  const int num_features = NumFeatures(n);
  const int num_regressors = (options.safety_layer_drift ? num_features : 0) + m * num_features;
  if (options.exploration_steps < 20 * num_regressors)
    return core::InvalidArgument("safety-layer: shield.exploration_steps must be at least " +
                                 std::to_string(20 * num_regressors) + " for task '" + spec.name +
                                 "'");
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  const double barrier0 = analytic->Barrier(zero.data());
  const double limit = std::sqrt(std::max(0.0, barrier0)) - options.margin;
  if (!(limit > 0))
    return core::InvalidArgument("safety-layer: shield.margin leaves no safe set for task '" +
                                 spec.name + "'");

  LearnedSignalModel model;
  model.state_dim = n;
  model.act_dim = m;
  model.num_signals = 2;
  model.position = safety->signal_position;
  model.velocity = safety->signal_velocity;
  model.horizon = options.safety_layer_horizon;
  model.sign = {1.0, -1.0};
  model.limit = Eigen::VectorXd::Constant(2, limit);
  const int k = model.num_signals;

  // Random exploration: record (s, a, c(s') - c(s)), resetting at the end of every episode.
  const int total = options.exploration_steps;
  Eigen::MatrixXd states(n, total), actions(m, total), deltas(k, total);  // one column a sample
  {
    const core::Rng root(options.seed);
    explore->Seed(root.Split("safety-layer/env").NextU64());
    core::Rng action_rng = root.Split("safety-layer/actions");
    const envs::EnvSpec& es = explore->spec();
    core::Vector<float> obs(es.obs_dim), a(m);
    envs::StepOutput step;
    step.Resize(es);
    Eigen::VectorXd s(n), s_next(n);
    explore->Reset(obs);
    int count = 0;
    for (std::int64_t attempt = 0; count < total; ++attempt) {
      if (attempt > 4 * static_cast<std::int64_t>(total))
        return core::NumericalError("safety-layer: exploration of '" + spec.name +
                                    "' kept becoming unstable");
      if (!explore->GetState(s.data()))
        return core::InvalidArgument("safety-layer: task '" + spec.name + "' has no true state");
      for (int j = 0; j < m; ++j)
        a(j) = static_cast<float>(action_rng.Uniform(es.act_low(j), es.act_high(j)));
      if (core::Status st = explore->Step(a, step); !st.ok()) return st;
      if (!step.unstable) {
        explore->GetState(s_next.data());
        states.col(count) = s;
        actions.col(count) = a.cast<double>();
        for (int i = 0; i < k; ++i)
          deltas(i, count) = SignalValue(model, i, s_next.data()) - SignalValue(model, i, s.data());
        ++count;
      }
      if (step.terminated || step.truncated) explore->Reset(obs);
    }
  }
  model.num_samples = total;

  // Standardisation on the training part.
  const int held_out = std::max(1, static_cast<int>(kHoldOut * total));
  const int train = total - held_out;
  model.state_mean = states.leftCols(train).rowwise().mean();
  model.state_scale.resize(n);
  for (int j = 0; j < n; ++j) {
    const double var =
        (states.row(j).head(train).array() - model.state_mean(j)).square().sum() / train;
    model.state_scale(j) = var > 1e-24 ? std::sqrt(var) : 1.0;
  }
  // Design matrix of all samples (total x num_regressors).
  Eigen::MatrixXd x(total, num_regressors);
  {
    Eigen::VectorXd z(n), phi(num_features);
    for (int t = 0; t < total; ++t) {
      z = (states.col(t) - model.state_mean).cwiseQuotient(model.state_scale);
      Features(z, phi);
      Regressors(phi, actions.col(t).data(), m, options.safety_layer_drift, x.row(t));
    }
  }
  // Ridge least squares on the training rows: (X^T X + lambda N I) w = X^T y, one w per signal.
  const auto x_train = x.topRows(train);
  Eigen::MatrixXd normal = x_train.transpose() * x_train;
  normal.diagonal().array() += kRidge * train;
  const Eigen::MatrixXd rhs = x_train.transpose() * deltas.leftCols(train).transpose();
  const Eigen::MatrixXd w = normal.ldlt().solve(rhs);  // (num_regressors x K)
  if (!w.allFinite())
    return core::NumericalError("safety-layer: the least-squares fit is not finite");

  // coef rows: drift then one row per action entry, for every signal.
  model.coef = Eigen::MatrixXd::Zero(k * (1 + m), num_features);
  for (int i = 0; i < k; ++i) {
    int off = 0;
    if (options.safety_layer_drift)
      model.coef.row(i * (1 + m)) = w.col(i).head(num_features).transpose(), off = num_features;
    for (int j = 0; j < m; ++j)
      model.coef.row(i * (1 + m) + 1 + j) =
          w.col(i).segment(off + j * num_features, num_features).transpose();
  }
  // Held-out R^2 = 1 - SSE / SST.
  model.r_squared.resize(k);
  const Eigen::MatrixXd predicted = x.bottomRows(held_out) * w;  // (held_out x K)
  for (int i = 0; i < k; ++i) {
    const Eigen::VectorXd y = deltas.row(i).tail(held_out).transpose();
    const double sse = (y - predicted.col(i)).squaredNorm();
    const double sst = (y.array() - y.mean()).square().sum();
    model.r_squared(i) = sst > 0 ? 1 - sse / sst : 0;
  }
  return std::unique_ptr<Shield>(
      new LearnedSafetyLayer(spec, std::move(model), options.slack_penalty));
}

}  // namespace tailsafe::shields

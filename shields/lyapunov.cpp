#include "shields/lyapunov.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

namespace tailsafe::shields {

using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The tightening of b per unit of ||c||_1 (header): float rounding of |a| <= 1 is at most
// 2^-24 ~ 6e-8 per entry, the projector accepts violations of 1e-9 (1 + ||a||_inf) ||c||_2.
constexpr double kFloatMargin = 1e-7;

}  // namespace

// ---------------------------------------------------------------------------------------------
// The math.

MatrixXd NumericJacobian(const envs::ControlAffineModel& model, core::ConstVectorRef<double> s,
                         double step) {
  const int n = model.state_dim();
  TS_CHECK_EQ(s.size(), n);
  MatrixXd jac(n, n);
  VectorXd plus = s, minus = s, f_plus(n), f_minus(n);
  for (int j = 0; j < n; ++j) {
    // Column j: (f(s + h e_j) - f(s - h e_j)) / 2h, error O(h^2) + O(eps / h).
    const double h = step * std::max(1.0, std::abs(s(j)));
    plus(j) = s(j) + h;
    minus(j) = s(j) - h;
    model.Drift(plus.data(), f_plus.data());
    model.Drift(minus.data(), f_minus.data());
    jac.col(j) = (f_plus - f_minus) / (plus(j) - minus(j));
    plus(j) = minus(j) = s(j);
  }
  return jac;
}

MatrixXd MatrixExponential(const MatrixXd& m) {
  TS_CHECK_EQ(m.rows(), m.cols());
  const int n = static_cast<int>(m.rows());
  // Scale: ||M / 2^k||_1 <= 1/2, so the Taylor terms fall at least by 2 per term.
  const double norm = n ? m.cwiseAbs().colwise().sum().maxCoeff() : 0.0;
  int k = 0;
  if (norm > 0.5) k = static_cast<int>(std::ceil(std::log2(norm / 0.5)));
  const MatrixXd x = m / std::ldexp(1.0, k);
  // Taylor series to double precision.
  MatrixXd result = MatrixXd::Identity(n, n), term = MatrixXd::Identity(n, n);
  for (int i = 1; i <= 30; ++i) {
    term = (term * x) / static_cast<double>(i);
    result += term;
    if (term.cwiseAbs().maxCoeff() <= 1e-18 * result.cwiseAbs().maxCoeff()) break;
  }
  // Undo the scaling: exp(M) = exp(M / 2^k)^(2^k).
  for (int i = 0; i < k; ++i) result = (result * result).eval();
  return result;
}

void DiscretizeZoh(const MatrixXd& a_c, const MatrixXd& b_c, double dt, MatrixXd* a, MatrixXd* b) {
  const int n = static_cast<int>(a_c.rows()), m = static_cast<int>(b_c.cols());
  TS_CHECK_EQ(b_c.rows(), n);
  // exp([A_c B_c; 0 0] dt) = [A B; 0 I].
  MatrixXd big = MatrixXd::Zero(n + m, n + m);
  big.topLeftCorner(n, n) = a_c * dt;
  big.topRightCorner(n, m) = b_c * dt;
  const MatrixXd e = MatrixExponential(big);
  *a = e.topLeftCorner(n, n);
  *b = e.topRightCorner(n, m);
}

double DareResidual(const MatrixXd& a, const MatrixXd& b, const MatrixXd& q, const MatrixXd& r,
                    const MatrixXd& p) {
  const MatrixXd bpa = b.transpose() * p * a;    // (act x state)
  const MatrixXd s = r + b.transpose() * p * b;  // (act x act)
  const MatrixXd rhs = q + a.transpose() * p * a - bpa.transpose() * s.ldlt().solve(bpa);
  return (p - rhs).norm() / std::max(1.0, p.norm());
}

core::Result<MatrixXd> SolveDare(const MatrixXd& a, const MatrixXd& b, const MatrixXd& q,
                                 const MatrixXd& r, DareSummary* summary, double tolerance,
                                 int max_iterations) {
  const Eigen::Index n = a.rows(), m = b.cols();
  if (a.cols() != n || b.rows() != n || q.rows() != n || q.cols() != n || r.rows() != m ||
      r.cols() != m)
    return core::InvalidArgument("dare: inconsistent sizes of A, B, Q, R");
  if (!a.allFinite() || !b.allFinite() || !q.allFinite() || !r.allFinite())
    return core::InvalidArgument("dare: A, B, Q or R is not finite");
  const Eigen::LLT<MatrixXd> r_llt(r);
  if (r_llt.info() != Eigen::Success)
    return core::InvalidArgument("dare: R is not positive definite");
  // SDA (header): A_0 = A, G_0 = B R^-1 B', H_0 = Q.
  MatrixXd ak = a, gk = b * r_llt.solve(b.transpose()), hk = q;
  const MatrixXd identity = MatrixXd::Identity(n, n);
  int it = 0;
  bool converged = false;
  while (it < max_iterations && !converged) {
    ++it;
    const Eigen::PartialPivLU<MatrixXd> w(identity + gk * hk);  // W = (I + G_k H_k)^-1
    const MatrixXd wa = w.solve(ak), wg = w.solve(gk);
    const MatrixXd h_next = hk + ak.transpose() * hk * wa;
    const MatrixXd g_next = gk + ak * wg * ak.transpose();
    ak = (ak * wa).eval();
    if (!h_next.allFinite()) return core::NumericalError("dare: the doubling iteration diverged");
    // H_k is the Riccati recursion after 2^k steps: stop once it no longer moves.
    converged = (h_next - hk).norm() <= 1e-14 * std::max(1.0, h_next.norm());
    hk = h_next;
    gk = 0.5 * (g_next + g_next.transpose());
    hk = (0.5 * (hk + hk.transpose())).eval();
  }
  const double residual = DareResidual(a, b, q, r, hk);
  if (summary != nullptr) *summary = {it, residual};
  if (!converged)
    return core::NumericalError("dare: no convergence in " + std::to_string(max_iterations) +
                                " doubling steps (is (A, B) stabilisable?)");
  if (!(residual <= tolerance))
    return core::NumericalError("dare: residual " + std::to_string(residual) +
                                " exceeds the tolerance");
  return hk;
}

// ---------------------------------------------------------------------------------------------
// The LQR controller.

void LqrController::Act(const double* s, float* a) const {
  const int n = static_cast<int>(k.cols()), m = static_cast<int>(k.rows());
  for (int i = 0; i < m; ++i) {
    // a_i = -K_i (s - s*), clipped to the box; a non-finite state gives 0 (no push).
    double v = 0;
    for (int j = 0; j < n; ++j) v -= k(i, j) * (s[j] - equilibrium(j));
    if (!std::isfinite(v)) v = 0;
    a[i] = static_cast<float>(std::clamp(v, act_low(i), act_high(i)));
  }
}

core::Result<TaskEquilibrium> EquilibriumOf(const envs::Env& env) {
  const envs::EnvSpec& spec = env.spec();
  if (env.model() == nullptr)
    return core::InvalidArgument("lyapunov/lqr: task " + spec.name + " has no analytic model");
  if (spec.discrete())
    return core::InvalidArgument("lyapunov/lqr: task " + spec.name +
                                 " has discrete actions (a continuous action is needed)");
  const envs::SafetyDescription* safety = env.safety();
  if (safety == nullptr || safety->equilibrium.size() == 0)
    return core::InvalidArgument("lyapunov/lqr: task " + spec.name +
                                 " declares no equilibrium in its safety description");
  // u = scale a with one scale for every input and no offset, so that a = 0 at s*.
  const Eigen::VectorXd& scale = safety->input_scale;
  if ((safety->input_offset.array() != 0).any() || (scale.array() != scale(0)).any())
    return core::InvalidArgument("lyapunov/lqr: task " + spec.name +
                                 " maps actions to inputs with an offset or unequal scales");
  TaskEquilibrium eq;
  eq.state = safety->equilibrium;
  eq.action_scale = scale(0);
  const envs::ControlAffineModel& model = *env.model();
  if (model.state_dim() != eq.state.size() || model.act_dim() != spec.act_dim)
    return core::InvalidArgument("lyapunov/lqr: the model of " + spec.name +
                                 " does not have the expected sizes");
  return eq;
}

core::Result<LqrController> MakeLqr(const envs::Env& env, const LqrWeights& weights) {
  auto eq = EquilibriumOf(env);
  if (!eq.ok()) return eq.status();
  const envs::EnvSpec& spec = env.spec();
  const envs::ControlAffineModel& model = *env.model();
  const int n = model.state_dim(), m = model.act_dim();
  // Weights: the task's defaults where empty.
  const envs::SafetyDescription& safety = *env.safety();  // EquilibriumOf checked it
  const VectorXd q = weights.q.size() ? weights.q : safety.lqr_q;
  const VectorXd r = weights.r.size() ? weights.r : safety.lqr_r;
  if (q.size() != n || !q.allFinite() || (q.array() < 0).any())
    return core::InvalidArgument("lqr: Q needs " + std::to_string(n) +
                                 " finite non-negative entries");
  if (r.size() != m || !r.allFinite() || (r.array() <= 0).any())
    return core::InvalidArgument("lqr: R needs " + std::to_string(m) + " finite positive entries");
  LqrController lqr;
  lqr.equilibrium = eq.value().state;
  lqr.action_scale = eq.value().action_scale;
  // s* must be an equilibrium of the drift (a* = 0).
  VectorXd f0(n);
  model.Drift(lqr.equilibrium.data(), f0.data());
  if (f0.lpNorm<Eigen::Infinity>() > 1e-9)
    return core::FailedPrecondition("lqr: s* is not an equilibrium of the model of " + spec.name);
  // Linearise: A_c = df/ds(s*), B_c = g(s*) action_scale.
  const MatrixXd a_c = NumericJacobian(model, lqr.equilibrium);
  MatrixXd g(n, m);
  model.InputMatrix(lqr.equilibrium.data(), g.data());
  const MatrixXd b_c = g * lqr.action_scale;
  // Discretise at the control period and solve the DARE.
  DiscretizeZoh(a_c, b_c, spec.dt, &lqr.a, &lqr.b);
  lqr.q = q.asDiagonal();
  lqr.r = r.asDiagonal();
  auto p = SolveDare(lqr.a, lqr.b, lqr.q, lqr.r, &lqr.dare);
  if (!p.ok()) return p.status();
  lqr.p = std::move(p.value());
  // K = (R + B'PB)^-1 B'PA.
  lqr.k =
      (lqr.r + lqr.b.transpose() * lqr.p * lqr.b).ldlt().solve(lqr.b.transpose() * lqr.p * lqr.a);
  lqr.act_low = spec.act_low.cast<double>();
  lqr.act_high = spec.act_high.cast<double>();
  return lqr;
}

// ---------------------------------------------------------------------------------------------
// Fallback controller.

namespace {

class LqrFallback final : public FallbackController {
 public:
  explicit LqrFallback(LqrController lqr) : lqr_(std::move(lqr)), s_(lqr_.equilibrium.size()) {}
  void Act(const envs::Env& env, core::VectorRef<float> action) override {
    TS_CHECK_EQ(action.size(), lqr_.k.rows());
    // Without a state (never for the tasks that have an LQR) the action is 0.
    if (!env.GetState(s_.data())) s_ = lqr_.equilibrium;
    lqr_.Act(s_.data(), action.data());
  }

 private:
  LqrController lqr_;
  VectorXd s_;  // (state_dim)
};

}  // namespace

core::Result<std::unique_ptr<FallbackController>> MakeFallback(const envs::Env& env) {
  auto lqr = MakeLqr(env);
  if (!lqr.ok())
    return core::InvalidArgument("fallback: no fallback controller for " + env.spec().name + " (" +
                                 lqr.status().message() + ")");
  return std::unique_ptr<FallbackController>(std::make_unique<LqrFallback>(std::move(lqr.value())));
}

// ---------------------------------------------------------------------------------------------
// The Lyapunov filter.

LyapunovFilter::LyapunovFilter(LqrController lqr, double rate, double slack_penalty)
    : lqr_(std::move(lqr)), rate_(rate), sqrt_rho_(std::sqrt(slack_penalty)) {
  TS_CHECK(rate >= 0 && std::isfinite(rate)) << "lyapunov rate " << rate;
  TS_CHECK(slack_penalty > 0 && std::isfinite(slack_penalty)) << "slack penalty " << slack_penalty;
  const int n = static_cast<int>(lqr_.p.rows()), m = static_cast<int>(lqr_.k.rows());
  s_.resize(n);
  e_.resize(n);
  pe_.resize(n);
  f_.resize(n);
  c_.resize(m);
  g_.resize(n, m);
  a0_.resize(m);
  z0_.resize(m + 1);
  // Hard set {c' a <= b, lb <= a <= ub}.
  hard_.g.setZero(1, m);
  hard_.h.setZero(1);
  hard_.lb = lqr_.act_low;
  hard_.ub = lqr_.act_high;
  // Relaxed set in z = (a, t = sqrt(rho) s): {c' a - t / sqrt(rho) <= b, box, t >= 0}.
  relaxed_.g.setZero(1, m + 1);
  relaxed_.h.setZero(1);
  relaxed_.lb.resize(m + 1);
  relaxed_.ub.resize(m + 1);
  relaxed_.lb << lqr_.act_low, 0.0;
  relaxed_.ub << lqr_.act_high, kInf;
  relaxed_.g(0, m) = -1.0 / sqrt_rho_;
  hard_result_.Resize(m, 1);
  relaxed_result_.Resize(m + 1, 1);
}

double LyapunovFilter::Value(const double* s) const {
  const VectorXd e = Eigen::Map<const VectorXd>(s, lqr_.p.rows()) - lqr_.equilibrium;
  return e.dot(lqr_.p * e);
}

double LyapunovFilter::Derivative(const envs::ControlAffineModel& model, const double* s,
                                  const float* a) const {
  const int n = model.state_dim(), m = model.act_dim();
  VectorXd f(n), s_dot(n);
  MatrixXd g(n, m);
  model.Drift(s, f.data());
  model.InputMatrix(s, g.data());
  s_dot = f + lqr_.action_scale * g * Eigen::Map<const Eigen::VectorXf>(a, m).cast<double>();
  const VectorXd e = Eigen::Map<const VectorXd>(s, n) - lqr_.equilibrium;
  return 2 * e.dot(lqr_.p * s_dot);
}

core::Status LyapunovFilter::Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                                    core::VectorRef<float> out, ShieldOutcome* outcome) {
  const int n = static_cast<int>(s_.size()), m = static_cast<int>(a0_.size());
  const envs::ControlAffineModel* model = env.model();
  // Set-up errors (these allocate their messages).
  if (model == nullptr || model->state_dim() != n || model->act_dim() != m)
    return core::InvalidArgument("lyapunov: the env has no model of the LQR's sizes");
  if (proposed.size() != m || out.size() != m)
    return core::InvalidArgument("lyapunov: proposed and out need act_dim entries");
  if (!env.GetState(s_.data())) return core::InvalidArgument("lyapunov: the env has no state");
  a0_ = proposed.cast<double>();
  if (!s_.allFinite() || !a0_.allFinite())
    return core::NumericalError("lyapunov: non-finite state or proposed action");
  // V(s) = e' P e, e = s - s*.
  e_ = s_ - lqr_.equilibrium;
  pe_.noalias() = lqr_.p * e_;
  const double v = e_.dot(pe_);
  // dV/dt = 2 e' P (f + g scale a) <= -rate V   <=>   c' a <= b.
  model->Drift(s_.data(), f_.data());
  model->InputMatrix(s_.data(), g_.data());
  c_.noalias() = g_.transpose() * pe_;
  c_ *= 2 * lqr_.action_scale;
  const double b = -rate_ * v - 2 * pe_.dot(f_) - kFloatMargin * c_.lpNorm<1>();
  if (!c_.allFinite() || !std::isfinite(b))
    return core::NumericalError("lyapunov: non-finite model at the current state");
  // The hard set is non-empty iff min over the box of c' a <= b.
  double min_box = 0;
  for (int j = 0; j < m; ++j) min_box += c_(j) * (c_(j) > 0 ? lqr_.act_low(j) : lqr_.act_high(j));
  bool feasible = min_box <= b;
  if (feasible) {
    hard_.g.row(0) = c_.transpose();
    hard_.h(0) = b;
    const core::Status st = projector_.Project(hard_, a0_, &hard_result_);
    if (st.code() == core::StatusCode::kInfeasible) {
      feasible = false;  // on the boundary, to rounding
    } else if (!st.ok()) {
      return st;
    } else {
      out = hard_result_.action.cast<float>();
      last_slack_ = 0;
    }
  }
  if (!feasible) {
    // Relaxed: projection of (a_0, 0) in z = (a, sqrt(rho) s), the condition divided by ||c||
    // (c = 0: no action changes dV/dt, the slack is in dV/dt units).
    const double c_norm = c_.norm(), scale = c_norm > 0 ? c_norm : 1.0;
    relaxed_.g.row(0).head(m) = c_.transpose() / scale;
    relaxed_.h(0) = b / scale;
    z0_.head(m) = a0_;
    z0_(m) = 0;
    const core::Status st = projector_.Project(relaxed_, z0_, &relaxed_result_);
    if (!st.ok()) return st;
    out = relaxed_result_.action.head(m).cast<float>();
    last_slack_ = relaxed_result_.action(m) / sqrt_rho_;
  }
  if (outcome != nullptr) {
    *outcome = {};
    outcome->infeasible = !feasible;
    double sq = 0;
    for (int j = 0; j < m; ++j) {
      const double d = static_cast<double>(out(j)) - static_cast<double>(proposed(j));
      sq += d * d;
    }
    outcome->intervened = sq > 0;
    outcome->correction = std::sqrt(sq);
  }
  return core::Status::Ok();
}

core::Result<std::unique_ptr<Shield>> MakeLyapunovFilter(const envs::Env& env,
                                                         const ShieldOptions& o) {
  if (!(o.lyapunov_rate >= 0) || !std::isfinite(o.lyapunov_rate))
    return core::InvalidArgument("shield.lyapunov_rate must be finite and >= 0");
  if (!(o.slack_penalty > 0) || !std::isfinite(o.slack_penalty))
    return core::InvalidArgument("shield.slack_penalty must be finite and > 0");
  auto lqr = MakeLqr(env);
  if (!lqr.ok()) return lqr.status();
  return std::unique_ptr<Shield>(
      std::make_unique<LyapunovFilter>(std::move(lqr.value()), o.lyapunov_rate, o.slack_penalty));
}

}  // namespace tailsafe::shields

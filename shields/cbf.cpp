#include "shields/cbf.h"

#include <cmath>
#include <limits>

#include "core/check.h"

namespace tailsafe::shields {

core::Result<CbfTask> MakeCbfTask(const envs::Env& env, const ShieldOptions& o) {
  const envs::ControlAffineModel* model = env.model();
  const envs::SafetyDescription* safety = env.safety();
  const std::string& name = env.spec().name;
  if (model == nullptr || safety == nullptr)
    return core::InvalidArgument("shield 'cbf': task '" + name +
                                 "' has no analytic model or safety description");
  if (env.spec().discrete())
    return core::InvalidArgument("shield 'cbf': task '" + name +
                                 "' has discrete actions (a continuous action is needed)");
  if (safety->barriers.empty() && safety->num_discs == 0)
    return core::InvalidArgument("shield 'cbf': task '" + name + "' declares no barriers");
  CbfTask task;
  task.input_offset = safety->input_offset;
  task.input_scale = safety->input_scale;
  for (LinearBarrier b : safety->barriers) {
    b.b -= o.margin;  // the barrier `margin` inside the cost limit
    if (!(b.b > 0))
      return core::InvalidArgument("shield 'cbf': shield.margin leaves an empty safe set");
    task.barriers.push_back(b);
  }
  task.num_obstacles = safety->num_discs;
  task.clearance = safety->disc_clearance + o.margin;
  task.accel = safety->disc_accel;
  return task;
}

CbfFilter::CbfFilter(CbfTask task, const envs::Env& env, const ShieldOptions& options)
    : task_(std::move(task)),
      options_(options),
      state_dim_(env.model()->state_dim()),
      act_dim_(env.model()->act_dim()) {
  TS_CHECK_EQ(act_dim_, env.spec().act_dim);
  const int m = num_barriers() + task_.num_obstacles;
  ProjectorOptions po;
  po.max_dim = act_dim_ + 1;
  po.max_constraints = m;
  projector_ = Projector(po);
  slack_projector_ = Projector(po);
  problem_.g = Eigen::MatrixXd::Zero(m, act_dim_);
  problem_.h = Eigen::VectorXd::Zero(m);
  problem_.lb = env.spec().act_low.cast<double>();
  problem_.ub = env.spec().act_high.cast<double>();
  slack_problem_.g = Eigen::MatrixXd::Zero(m, act_dim_ + 1);
  slack_problem_.h = Eigen::VectorXd::Zero(m);
  slack_problem_.lb.resize(act_dim_ + 1);
  slack_problem_.ub.resize(act_dim_ + 1);
  slack_problem_.lb << problem_.lb, 0.0;
  slack_problem_.ub << problem_.ub, std::numeric_limits<double>::infinity();
  result_.Resize(act_dim_, m);
  slack_result_.Resize(act_dim_ + 1, m);
  s_ = Eigen::VectorXd::Zero(state_dim_);
  f_ = fp_ = fm_ = tmp_ = Eigen::VectorXd::Zero(state_dim_);
  g_ = Eigen::VectorXd::Zero(state_dim_ * act_dim_);
  a_ = Eigen::VectorXd::Zero(act_dim_);
  slack_a_ = Eigen::VectorXd::Zero(act_dim_ + 1);
}

double CbfFilter::DirectionalDrift(const envs::ControlAffineModel& model, const double* s,
                                   const Eigen::VectorXd& n, const double* v) {
  double vn = 0, sn = 0;
  for (int i = 0; i < state_dim_; ++i) vn += v[i] * v[i], sn += s[i] * s[i];
  vn = std::sqrt(vn);
  if (vn == 0) return 0;
  const double eps = 1e-6 * (1 + std::sqrt(sn)) / vn;
  for (int i = 0; i < state_dim_; ++i) tmp_(i) = s[i] + eps * v[i];
  model.Drift(tmp_.data(), fp_.data());
  for (int i = 0; i < state_dim_; ++i) tmp_(i) = s[i] - eps * v[i];
  model.Drift(tmp_.data(), fm_.data());
  return n.dot(fp_ - fm_) / (2 * eps);
}

void CbfFilter::Constraints(const envs::ControlAffineModel& model, const double* s,
                            ProjectionProblem* p) {
  model.Drift(s, f_.data());
  model.InputMatrix(s, g_.data());
  const double k1 = options_.k1, k2 = options_.k2;
  for (int i = 0; i < num_barriers(); ++i) {
    const LinearBarrier& bar = task_.barriers[i];
    double h = bar.b;
    for (int j = 0; j < state_dim_; ++j) h -= bar.n(j) * s[j];
    const double lf = -bar.n.dot(f_);  // L_f h
    double rhs = 0;
    if (bar.degree == 1) {
      // h_dot + k1 h >= 0: -n'g u <= ... -> (n'g scale) a <= L_f h + k1 h - n'g offset.
      rhs = lf + k1 * h;
      for (int a = 0; a < act_dim_; ++a) {
        const double lg = -bar.n.dot(g_.segment(a * state_dim_, state_dim_));  // L_g h
        p->g(i, a) = -lg * task_.input_scale(a);
        rhs += lg * task_.input_offset(a);
      }
    } else {
      // L_f^2 h + L_g L_f h u + (k1 + k2) L_f h + k1 k2 h >= 0 (L_g h = n'g = 0 for these
      // barriers: positions and angles, which the input reaches through their rates).
      const double lf2 = -DirectionalDrift(model, s, bar.n, f_.data());
      rhs = lf2 + (k1 + k2) * lf + k1 * k2 * h;
      for (int a = 0; a < act_dim_; ++a) {
        const double lglf = -DirectionalDrift(model, s, bar.n, g_.data() + a * state_dim_);
        p->g(i, a) = -lglf * task_.input_scale(a);
        rhs += lglf * task_.input_offset(a);
      }
    }
    p->h(i) = rhs;
  }
}

void CbfFilter::ObstacleConstraints(const envs::Env& env, const double* s, ProjectionProblem* p) {
  const double k1 = options_.k1, k2 = options_.k2;
  for (int i = 0; i < task_.num_obstacles; ++i) {
    double o[2], ov[2], oa[2];  // o_i, o_i_dot, o_i_ddot
    env.DiscKinematics(i, o, ov, oa);
    const double r[2] = {s[0] - o[0], s[1] - o[1]}, w[2] = {s[2] - ov[0], s[3] - ov[1]};
    const double h = r[0] * r[0] + r[1] * r[1] - task_.clearance * task_.clearance;
    const double hd = 2 * (r[0] * w[0] + r[1] * w[1]);
    // h_ddot = 2 |w|^2 - 2 r'o_ddot + 2 a_max r'a >= -(k1 + k2) h_dot - k1 k2 h.
    const int row = num_barriers() + i;
    p->g(row, 0) = -2 * task_.accel * r[0];
    p->g(row, 1) = -2 * task_.accel * r[1];
    p->h(row) = 2 * (w[0] * w[0] + w[1] * w[1]) - 2 * (r[0] * oa[0] + r[1] * oa[1]) +
                (k1 + k2) * hd + k1 * k2 * h;
  }
}

void CbfFilter::Invariants(const envs::ControlAffineModel& model, const double* s, double* h,
                           double* psi1) {
  model.Drift(s, f_.data());
  for (int i = 0; i < num_barriers(); ++i) {
    const LinearBarrier& bar = task_.barriers[i];
    h[i] = bar.b;
    for (int j = 0; j < state_dim_; ++j) h[i] -= bar.n(j) * s[j];
    psi1[i] = bar.degree == 1 ? h[i] : -bar.n.dot(f_) + options_.k1 * h[i];
  }
}

bool CbfFilter::Feasible(const envs::ControlAffineModel& model, const double* s) {
  Constraints(model, s, &problem_);
  a_.setZero();
  return projector_.Project(problem_, a_, &result_).ok();
}

core::Status CbfFilter::Filter(const envs::Env& env, core::ConstVectorRef<float> proposed,
                               core::VectorRef<float> out, ShieldOutcome* outcome) {
  *outcome = ShieldOutcome{};
  const envs::ControlAffineModel* model = env.model();
  if (model == nullptr || !env.GetState(s_.data()))
    return core::InvalidArgument("shield 'cbf': the env exposes no model state");
  if (proposed.size() != act_dim_ || out.size() != act_dim_)
    return core::InvalidArgument("shield 'cbf': action size differs from the task's");
  Constraints(*model, s_.data(), &problem_);
  if (task_.num_obstacles > 0) ObstacleConstraints(env, s_.data(), &problem_);
  // The env clips to its box anyway; the filter works on the clipped proposal.
  for (int a = 0; a < act_dim_; ++a)
    a_(a) = std::clamp<double>(proposed(a), problem_.lb(a), problem_.ub(a));
  core::Status st = projector_.Project(problem_, a_, &result_);
  const Eigen::VectorXd* action = &result_.action;
  if (st.code() == core::StatusCode::kInfeasible) {
    outcome->infeasible = true;
    const double inv_sqrt_rho = 1 / std::sqrt(options_.slack_penalty);
    slack_problem_.g.leftCols(act_dim_) = problem_.g;
    slack_problem_.g.col(act_dim_).setConstant(-inv_sqrt_rho);
    slack_problem_.h = problem_.h;
    slack_a_ << a_, 0.0;
    st = slack_projector_.Project(slack_problem_, slack_a_, &slack_result_);
    if (!st.ok()) return st;
    for (int a = 0; a < act_dim_; ++a) out(a) = static_cast<float>(slack_result_.action(a));
  } else if (!st.ok()) {
    return st;
  } else {
    for (int a = 0; a < act_dim_; ++a) out(a) = static_cast<float>((*action)(a));
  }
  double d2 = 0;
  for (int a = 0; a < act_dim_; ++a) {
    const double d = static_cast<double>(out(a)) - a_(a);  // against the clipped proposal
    d2 += d * d;
  }
  outcome->correction = std::sqrt(d2);
  outcome->intervened = d2 > 0;
  return core::Status::Ok();
}

}  // namespace tailsafe::shields

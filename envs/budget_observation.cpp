#include "envs/budget_observation.h"

#include "core/check.h"

namespace tailsafe::envs {

EnvSpec BudgetSpec(const EnvSpec& task) {
  EnvSpec s = task;
  s.obs_dim += task.num_costs;
  return s;
}

BudgetObservation::BudgetObservation(std::unique_ptr<Env> task, double limit)
    : TaskWrapper(std::move(task), BudgetSpec(task->spec())), limit_(limit) {
  TS_CHECK(limit > 0) << "the budget observation needs a positive cost limit";
  const EnvSpec& s = this->task().spec();
  spent_ = core::Vector<double>::Zero(s.num_costs);
  task_obs_ = core::Vector<float>::Zero(s.obs_dim);
  task_out_.Resize(s);
}

void BudgetObservation::Observe(core::VectorRef<float> obs) const {
  const int d = static_cast<int>(task_obs_.size());
  obs.head(d) = task_obs_;
  obs.tail(spent_.size()) = (spent_ / limit_).cast<float>();
}

void BudgetObservation::DoReset(core::VectorRef<float> obs) {
  mutable_task().Seed(rng().NextU64());
  mutable_task().Reset(task_obs_);
  spent_.setZero();
  Observe(obs);
}

bool BudgetObservation::DoStep(const float* action, StepOutput& out) {
  const core::Status st =
      mutable_task().Step(Eigen::Map<const core::Vector<float>>(action, spec().act_dim), task_out_);
  TS_CHECK(st.ok()) << st.ToString();  // validated and clipped by this Env
  task_obs_ = task_out_.obs;
  spent_ += task_out_.costs.cast<double>();
  Observe(out.obs);
  out.CopyFromTask(task_out_);
  return !task_out_.unstable;
}

}  // namespace tailsafe::envs

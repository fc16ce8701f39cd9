#include "envs/augmented_observation.h"

#include "core/check.h"

namespace tailsafe::envs {

EnvSpec AugmentedSpec(const EnvSpec& task, const AugmentOptions& options) {
  EnvSpec s = task;
  if (options.budget_limit > 0) s.obs_dim += task.num_costs;
  if (options.time_left) s.obs_dim += 1;
  return s;
}

AugmentedObservation::AugmentedObservation(std::unique_ptr<Env> task, const AugmentOptions& options)
    : TaskWrapper(std::move(task), AugmentedSpec(task->spec(), options)), options_(options) {
  TS_CHECK(options.budget_limit >= 0) << "the budget observation needs a positive cost limit";
  const EnvSpec& s = this->task().spec();
  TS_CHECK(!options.time_left || s.max_episode_steps > 0)
      << "the time observation needs a task with a time limit";
  spent_ = core::Vector<double>::Zero(s.num_costs);
  task_obs_ = core::Vector<float>::Zero(s.obs_dim);
  task_out_.Resize(s);
}

void AugmentedObservation::Observe(core::VectorRef<float> obs) const {
  const int d = static_cast<int>(task_obs_.size());
  obs.head(d) = task_obs_;
  int next = d;
  if (options_.budget_limit > 0) {
    obs.segment(next, spent_.size()) = (spent_ / options_.budget_limit).cast<float>();
    next += static_cast<int>(spent_.size());
  }
  if (options_.time_left) {
    const int limit = task().spec().max_episode_steps;
    obs(next) = static_cast<float>(limit - steps_) / static_cast<float>(limit);
  }
}

void AugmentedObservation::DoReset(core::VectorRef<float> obs) {
  mutable_task().Seed(rng().NextU64());
  mutable_task().Reset(task_obs_);
  spent_.setZero();
  steps_ = 0;
  Observe(obs);
}

bool AugmentedObservation::DoStep(const float* action, StepOutput& out) {
  const core::Status st =
      mutable_task().Step(Eigen::Map<const core::Vector<float>>(action, spec().act_dim), task_out_);
  TS_CHECK(st.ok()) << st.ToString();  // validated and clipped by this Env
  task_obs_ = task_out_.obs;
  spent_ += task_out_.costs.cast<double>();
  ++steps_;
  Observe(out.obs);
  out.CopyFromTask(task_out_);
  return !task_out_.unstable;
}

}  // namespace tailsafe::envs

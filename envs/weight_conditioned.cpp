#include "envs/weight_conditioned.h"

#include <cmath>

#include "core/check.h"

namespace tailsafe::envs {

namespace {
EnvSpec ConditionedSpec(const EnvSpec& task) {
  EnvSpec spec = task;
  spec.name = task.name + "+weights";
  spec.obs_dim = task.obs_dim + task.num_rewards();
  return spec;
}
}  // namespace

void SampleSimplex(core::Rng& rng, core::VectorRef<float> w) {
  double sum = 0;
  std::vector<double> e(static_cast<std::size_t>(w.size()));
  for (double& x : e) {
    x = -std::log(1.0 - rng.Uniform());  // Exp(1); 1 - U in (0, 1]
    sum += x;
  }
  for (Eigen::Index i = 0; i < w.size(); ++i)
    w(i) = static_cast<float>(e[static_cast<std::size_t>(i)] / sum);
}

WeightConditioned::WeightConditioned(std::unique_ptr<Env> task, std::vector<double> fixed_weights)
    : Env(ConditionedSpec(task->spec()), {}),
      task_(std::move(task)),
      fixed_(std::move(fixed_weights)) {
  const int m = task_->spec().num_rewards();
  TS_CHECK(m >= 2) << task_->spec().name << " has fewer than two reward channels";
  TS_CHECK(fixed_.empty() || static_cast<int>(fixed_.size()) == m);
  weights_ = step_weights_ = core::Vector<float>::Constant(m, 1.0f / static_cast<float>(m));
  for (std::size_t i = 0; i < fixed_.size(); ++i)
    weights_(static_cast<Eigen::Index>(i)) = static_cast<float>(fixed_[i]);
  obs_ = core::Vector<float>::Zero(task_->spec().obs_dim);
  task_out_.Resize(task_->spec());
}

void WeightConditioned::DoReset(core::VectorRef<float> obs) {
  task_->Seed(rng().NextU64());
  if (fixed_.empty()) SampleSimplex(rng(), weights_);
  task_->Reset(obs_);
  const int d = task_->spec().obs_dim;
  obs.head(d) = obs_;
  obs.tail(weights_.size()) = weights_;
}

bool WeightConditioned::DoStep(const float* action, StepOutput& out) {
  const envs::EnvSpec& s = task_->spec();
  const core::Status st =
      task_->Step(Eigen::Map<const core::Vector<float>>(action, spec().act_dim), task_out_);
  TS_CHECK(st.ok()) << st.ToString();  // the action was validated and clipped by this Env
  step_weights_ = weights_;
  out.obs.head(s.obs_dim) = task_out_.obs;
  out.obs.tail(weights_.size()) = weights_;
  out.CopyFromTask(task_out_);
  out.reward = weights_.dot(task_out_.rewards);
  return !task_out_.unstable;
}

}  // namespace tailsafe::envs

#include "algos/adversary.h"

#include <cmath>

#include "algos/attacks.h"
#include "core/check.h"

namespace tailsafe::algos {

namespace {
envs::EnvSpec AdversarySpec(const envs::EnvSpec& task, bool on_actions) {
  TS_CHECK(!on_actions || !task.discrete()) << "action adversary on a discrete task";
  envs::EnvSpec spec;
  spec.name = task.name + (on_actions ? "+action-adversary" : "+observation-adversary");
  spec.obs_dim = task.obs_dim;
  spec.act_dim = on_actions ? task.act_dim : task.obs_dim;
  spec.act_low = core::Vector<float>::Constant(spec.act_dim, -1.0f);
  spec.act_high = core::Vector<float>::Constant(spec.act_dim, 1.0f);
  spec.num_costs = 1;
  spec.cost_names = {"none"};
  spec.max_episode_steps = task.max_episode_steps;
  spec.dt = task.dt;
  return spec;
}
}  // namespace

core::Status AdversarialTrainingOptions::Validate() const {
  if (adversary != "none" && adversary != "observation" && adversary != "action")
    return core::InvalidArgument(
        "option 'robust.adversary': expected none, observation or action, "
        "got '" +
        adversary + "'");
  if (!(std::isfinite(epsilon) && epsilon >= 0))
    return core::InvalidArgument("option 'robust.epsilon': must be finite and >= 0");
  if (enabled() && epsilon == 0)
    return core::InvalidArgument("option 'robust.epsilon': must be positive with robust.adversary");
  if (every < 1) return core::InvalidArgument("option 'robust.adversary_every': must be >= 1");
  if (steps < 1) return core::InvalidArgument("option 'robust.adversary_steps': must be >= 1");
  return core::Status::Ok();
}

AdversaryEnv::AdversaryEnv(std::unique_ptr<envs::Env> task, std::unique_ptr<DeployedPolicy> agent,
                           bool on_actions, double epsilon, Filter filter)
    : Env(AdversarySpec(task->spec(), on_actions), {}),
      task_(std::move(task)),
      agent_(std::move(agent)),
      on_actions_(on_actions),
      eps_(static_cast<float>(epsilon)),
      filter_(std::move(filter)) {
  const envs::EnvSpec& s = task_->spec();
  obs_ = seen_ = core::Vector<float>::Zero(s.obs_dim);
  agent_action_ = core::Vector<float>::Zero(s.act_dim);
  task_out_.Resize(s);
}

void AdversaryEnv::DoReset(core::VectorRef<float> obs) {
  task_->Seed(rng().NextU64());
  task_->Reset(obs_);
  obs = obs_;
}

bool AdversaryEnv::DoStep(const float* action, envs::StepOutput& out) {
  const envs::EnvSpec& s = task_->spec();
  const Eigen::Map<const core::Vector<float>> u(action, spec().act_dim);
  if (on_actions_) {
    agent_->Act(obs_, agent_action_);
    if (filter_) filter_(*task_, agent_action_);
    AddActionPerturbation(s, eps_, u, agent_action_);
  } else {
    seen_ = obs_ + eps_ * u;
    agent_->Act(seen_, agent_action_);
    if (filter_) filter_(*task_, agent_action_);
  }
  const core::Status st = task_->Step(agent_action_, task_out_);
  TS_CHECK(st.ok()) << st.ToString();  // the agent's action is finite; the task clips it
  obs_ = task_out_.obs;
  out.obs = obs_;
  out.reward = task_out_.costs.sum();
  out.costs.setZero();
  out.terminated = task_out_.terminated;
  if (task_out_.truncated && !task_out_.terminated) out.truncated = true;
  return !task_out_.unstable;
}

PerturbedEnv::PerturbedEnv(std::unique_ptr<envs::Env> task,
                           std::unique_ptr<DeployedPolicy> adversary, bool on_actions,
                           double epsilon)
    : TaskWrapper(std::move(task)),
      adversary_(std::move(adversary)),
      on_actions_(on_actions),
      eps_(static_cast<float>(epsilon)) {
  const envs::EnvSpec& s = spec();
  TS_CHECK(!on_actions || !s.discrete()) << "action adversary on a discrete task";
  true_obs_ = core::Vector<float>::Zero(s.obs_dim);
  u_ = core::Vector<float>::Zero(on_actions ? s.act_dim : s.obs_dim);
  action_ = core::Vector<float>::Zero(s.act_dim);
  task_out_.Resize(s);
}

void PerturbedEnv::Observe(core::VectorRef<float> obs) {
  obs = true_obs_;
  if (!active_ || on_actions_) return;
  adversary_->Act(true_obs_, u_);
  obs += eps_ * u_.cwiseMax(-1.0f).cwiseMin(1.0f);
}

void PerturbedEnv::DoReset(core::VectorRef<float> obs) {
  mutable_task().Seed(rng().NextU64());
  mutable_task().Reset(true_obs_);
  Observe(obs);
}

bool PerturbedEnv::DoStep(const float* action, envs::StepOutput& out) {
  const envs::EnvSpec& s = task().spec();
  action_ = Eigen::Map<const core::Vector<float>>(action, s.act_dim);
  if (active_ && on_actions_) {
    adversary_->Act(true_obs_, u_);
    AddActionPerturbation(s, eps_, u_, action_);
  }
  const core::Status st = mutable_task().Step(action_, task_out_);
  TS_CHECK(st.ok()) << st.ToString();  // validated by this Env; the task clips the sum
  true_obs_ = task_out_.obs;
  Observe(out.obs);
  out.CopyFromTask(task_out_);
  return !task_out_.unstable;
}

}  // namespace tailsafe::algos
